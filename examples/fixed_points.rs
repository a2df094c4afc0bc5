//! Times every method's static fixed point on one scene, the sweep's way (each method at
//! its preset's iteration counts, from the exact equilibrium, tolerance 1e-14 m, at most
//! 100 000 applications), with [`springbench::fixed_point::solve`]:
//!
//!     cargo run --release --example fixed_points -- [SPEC] [K] [DT] [study|extended|advise] [PLAIN_BUDGET] [METHOD...]
//!
//! defaults `cloth:nx=30,ny=30 1e4 0.016666666666666666 advise 5e7` (PLAIN_BUDGET `inf`
//! keeps plain iteration throughout, `0` switches to Anderson as soon as the rate is measured).
use std::time::Instant;

use springbench::fixed_point::{FixedPointOptions, solve};
use springbench::sweep::SweepGrid;
use springbench::{AnyScene, Limits, MethodOptions, Scene, build_integrator, equilibrium, set_iterations};

/// This thread's CPU time (s) from /proc/thread-self/schedstat (ns on the CPU), so the table
/// is not inflated by other processes on a shared machine; NaN where it is unavailable.
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn measure<const D: usize>(scene: &Scene<D>, dt: f64, grid: &SweepGrid, budget: f64, only: &[String]) {
    let t = Instant::now();
    let exact = equilibrium(scene).unwrap().positions;
    println!(
        "{} nodes, {} springs; exact equilibrium {:.3} s",
        scene.len(),
        scene.springs().len(),
        t.elapsed().as_secs_f64()
    );
    // FIXED_POINT_WINDOW overrides the Anderson window m (for measuring its effect).
    let window =
        std::env::var("FIXED_POINT_WINDOW").ok().map_or(FixedPointOptions::default().window, |w| w.parse().unwrap());
    // FIXED_POINT_RTOL overrides the relative tolerance (0: the absolute 1e-14 m only).
    let relative_tolerance = std::env::var("FIXED_POINT_RTOL")
        .ok()
        .map_or(FixedPointOptions::default().relative_tolerance, |w| w.parse().unwrap());
    let options = FixedPointOptions { plain_budget: budget, window, relative_tolerance, ..Default::default() };
    let size = (scene.len() + scene.springs().len()) as f64;
    let (mut total, mut total_cpu) = (0.0, 0.0);
    println!(
        "{:28} {:>8} {:>8} {:>8} {:>7} {:>7} {:>9} {:>10} {:>14} {:>9} {:>11} {:>22}",
        "method",
        "wall_s",
        "cpu_s",
        "status",
        "apps",
        "plain",
        "restarts",
        "rho",
        "cost",
        "residual",
        "error_bound",
        "bias_m"
    );
    for m in &grid.methods {
        if !only.is_empty() && !only.contains(m) {
            continue;
        }
        let counts = grid.iterations.get(m).cloned().unwrap_or_default();
        let counts: Vec<Option<usize>> =
            if counts.is_empty() { vec![None] } else { counts.into_iter().map(Some).collect() };
        for n in counts {
            let mut o = MethodOptions::new();
            if let Some(n) = n {
                set_iterations(m, n, &mut o).unwrap();
            }
            let mut it = build_integrator(m, scene, dt, &o).unwrap();
            let (t, c) = (Instant::now(), cpu_s());
            let r = solve(scene, it.as_mut(), &exact, &options).unwrap();
            let (s, cpu) = (t.elapsed().as_secs_f64(), cpu_s() - c);
            total += s;
            total_cpu += cpu;
            let label = format!("{m} {}", n.map_or(String::new(), |n| n.to_string()));
            let bias = springbench::metrics::shape_error(&r.positions, &exact).0;
            println!(
                "{label:28} {s:8.3} {cpu:8.3} {:>8} {:7} {:7} {:9} {:>10} {:14.4e} {:9.2e} {:>11} {:>22}",
                r.status.label(),
                r.applications,
                r.plain_applications,
                r.restarts,
                r.contraction.map_or("-".into(), |c| format!("{c:.6}")),
                r.work as f64 * size,
                r.residual_m,
                r.error_bound_m.map_or("-".into(), |b| format!("{b:.2e}")),
                if r.status.converged() { format!("{bias:e}") } else { r.failure.unwrap_or_default() }
            );
        }
    }
    println!("total {total:.3} s wall, {total_cpu:.3} s CPU");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let spec = args.first().map_or("cloth:nx=30,ny=30", String::as_str);
    let k: f64 = args.get(1).map_or(1e4, |a| a.parse().unwrap());
    let dt: f64 = args.get(2).map_or(1.0 / 60.0, |a| a.parse().unwrap());
    let grid = match args.get(3).map_or("advise", String::as_str) {
        "study" => SweepGrid::default(),
        "extended" => SweepGrid::extended(),
        // `springbench advise`'s methods, every iterative one at its ladder.
        _ => {
            let q = springbench::advise::Question {
                scene: spec.parse().expect("a builder spec"),
                dt,
                stiffness: k,
                accuracy: springbench::advise::DEFAULT_ACCURACY,
            };
            springbench::advise::grid(&q, None)
        }
    };
    let budget: f64 = args.get(4).map_or(springbench::fixed_point::PLAIN_BUDGET, |a| a.parse().unwrap());
    let only: Vec<String> = args.iter().skip(5).cloned().collect();
    println!("{spec} k {k:e} dt {dt} plain budget {budget:e}");
    match springbench::spec::build_spec(spec, Some(k), &Limits::default()).unwrap() {
        AnyScene::Planar(s) => measure(&s, dt, &grid, budget, &only),
        AnyScene::Spatial(s) => measure(&s, dt, &grid, budget, &only),
    }
}
