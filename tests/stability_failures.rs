//! Where methods fail, each failure tied to its mechanism: the explicit limit
//! dt = 2/ω_max, the linearised (one-Newton-iteration) step at large dt and its cure by
//! line search, converged Newton that never fails, PBD's iteration-dependent stiffness,
//! and the damping of truncated local/global iterations.

mod common;
use common::*;
use springbench::fixed_point::static_fixed_point;
use springbench::metrics::{energy_loss_per_oscillation, peaks};
use springbench::run::{RunOptions, run};
use springbench::spectrum::max_angular_frequency;
use springbench::stability::{Class, StabilityGrid, critical_time_step, log_space, stability_map};
use springbench::{MethodOptions, OptionValue, Outcome, Rope, Scene, equilibrium};

fn rope(k: f64) -> Scene<2> {
    Rope { stiffness: k, ..Rope::default() }.build().unwrap()
}

fn explicit_limit(scene: &Scene<2>) -> f64 {
    2.0 / max_angular_frequency(scene, &equilibrium(scene).unwrap().positions)
}

#[test]
fn symplectic_euler_fails_at_two_over_omega_max_and_the_map_agrees() {
    for k in [1e2, 1e4, 1e6] {
        let scene = rope(k);
        let limit = explicit_limit(&scene);
        let c = critical_time_step(
            &scene,
            "symplectic-euler",
            &MethodOptions::new(),
            (0.05 * limit, 10.0),
            2000,
            1e-3,
            &springbench::Methods::builtin(),
        )
        .unwrap();
        let critical = (c.stable_s * c.diverged_s.unwrap()).sqrt();
        eprintln!("k = {k:e}: critical dt {critical:.6e} s, 2/ω_max {limit:.6e} s, ratio {:.4}", critical / limit);
        // The limit 2/ω_max is that of the linearisation at the exact equilibrium. The stiff
        // ropes blow up there to 0.05 %. The soft one (k = 1e2) already blows up 21 % below
        // it: at dt = 0.0258 s its energy stays < 2 J for 40 s, then grows to 42 J by 45 s
        // and 1e3-2e4 J after (an independent numpy-free Python loop agrees), although
        // every state it passes through has 2/ω_max(x) ≥ 1.25 dt — a nonlinear
        // instability, not the linear one. The old bound (1e4·Σm|g|(extent + 1 m) =
        // 1.96e5 J) was never reached, and gave the ratio 1.00 here.
        if k < 1e3 {
            assert!((0.7..0.9).contains(&(critical / limit)), "k = {k}: critical {critical} vs limit {limit}");
        } else {
            assert!((critical / limit - 1.0).abs() <= 0.005, "k = {k}: critical {critical} vs limit {limit}");
        }
        let grid = StabilityGrid {
            methods: vec!["symplectic-euler".into()],
            time_steps: vec![0.9 * critical, 1.1 * critical],
            stiffnesses: vec![k],
            // The soft rope's blow-up starts late (~39 s at 1.1 × critical): the map runs as
            // many steps as the bisection's probes (0.9 × 2000 at 0.9 × critical).
            horizon: if k < 1e3 { 1800.0 * critical } else { StabilityGrid::default().horizon },
            ..StabilityGrid::default()
        };
        let rows = stability_map(&grid, Some(2), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
        assert_ne!(rows[0].class, Class::Diverged, "k = {k}: 0.9 × critical diverged on the map");
        assert_eq!(rows[1].class, Class::Diverged, "k = {k}: 1.1 × critical did not diverge on the map");
        assert!((rows[0].explicit_limit_dt_s - limit).abs() <= 1e-12 * limit);
    }
}

/// The map's axes, coarsened to keep the test short.
fn map_cells() -> Vec<(f64, f64)> {
    let mut cells = Vec::new();
    for k in log_space(1e2, 1e8, 4) {
        for dt in log_space(1e-3, 1e-1, 3) {
            cells.push((k, dt));
        }
    }
    cells
}

/// The outcome and the largest residual (`None` if no step was taken: a run diverged at
/// its first step).
fn outcome(k: f64, dt: f64, options: &MethodOptions) -> (Outcome, Option<f64>) {
    let scene = rope(k);
    let mut be = integrator("backward-euler", &scene, dt, options);
    let r = run(&scene, be.as_mut(), None, &RunOptions { horizon: 5.0, ..RunOptions::default() }).unwrap();
    (r.outcome, r.max_residual)
}

#[test]
fn converged_newton_never_diverges_on_the_map() {
    for (k, dt) in map_cells() {
        let (o, residual) = outcome(k, dt, &iterations(100, &[]));
        assert!(!matches!(o, Outcome::Diverged { .. }), "k = {k}, dt = {dt}: {o:?}");
        let residual = residual.expect("backward Euler reports a residual");
        // The tolerance in effect: 1e-9 N, or the residual's round-off floor.
        let floor = 64.0 * f64::EPSILON * (k / 9.0 + 0.1 * 2.0 / (dt * dt));
        assert!(residual <= 1e-9f64.max(floor), "k = {k}, dt = {dt}: Newton did not converge, residual {residual} N");
    }
}

#[test]
fn one_newton_iteration_fails_on_the_map_and_line_search_removes_it() {
    let mut failures = Vec::new();
    for (k, dt) in map_cells() {
        if let (Outcome::Diverged { time, .. }, _) = outcome(k, dt, &iterations(1, &[])) {
            failures.push((k, dt, time));
            let (o, _) = outcome(k, dt, &iterations(1, &[("line_search", OptionValue::Bool(true))]));
            assert!(!matches!(o, Outcome::Diverged { .. }), "k = {k}, dt = {dt}: line search still diverges: {o:?}");
        }
    }
    eprintln!("backward Euler with one Newton iteration diverges at (k, dt, t): {failures:?}");
    assert!(failures.iter().any(|&(k, dt, _)| k >= 1e8 && dt >= 0.1), "{failures:?}");
    assert!(failures.iter().all(|&(k, _, _)| k >= 1e4), "soft ropes should not fail: {failures:?}");
}

#[test]
fn pbd_rest_stretch_falls_as_iterations_rise_at_every_map_dt() {
    let scene = rope(1e3);
    let exact = equilibrium(&scene).unwrap().positions;
    for dt in log_space(1e-3, 1e-1, 3) {
        let strain: Vec<f64> = [1, 5, 20, 100]
            .iter()
            .map(|&n| {
                let mut pbd = integrator("pbd", &scene, dt, &iterations(n, &[]));
                max_strain(&scene, &static_fixed_point(&scene, pbd.as_mut(), &exact, 1e-15, 1_000_000).unwrap().0)
            })
            .collect();
        eprintln!("PBD rest strain at dt = {dt:.4}: 1/5/20/100 iterations {strain:?}");
        for w in strain.windows(2) {
            assert!(w[1] < w[0], "dt = {dt}: {strain:?}");
        }
    }
}

/// Energy lost per Ek period of a run (see `sweep.csv`).
fn damping(method: &str, k: f64, dt: f64, n: i64, extra: &[(&str, OptionValue)]) -> Option<f64> {
    let scene = rope(k);
    let exact = equilibrium(&scene).unwrap().positions;
    let v_eq =
        springbench::energy::elastic_energy(&scene, &exact) + springbench::energy::gravity_energy(&scene, &exact);
    let mut it = integrator(method, &scene, dt, &iterations(n, extra));
    let r = run(&scene, it.as_mut(), None, &RunOptions { horizon: 10.0, stop_at_rest: false, ..RunOptions::default() })
        .unwrap();
    let ek: Vec<f64> = r.energies.iter().map(|e| e.kinetic).collect();
    let total: Vec<f64> = r.energies.iter().map(|e| e.total()).collect();
    let p = peaks(&r.time, &ek, 0.05);
    energy_loss_per_oscillation(&r.time, &total, v_eq, &p, 10)
}

#[test]
fn truncated_local_global_damping_depends_on_the_warm_start() {
    // The study saw "fewer iterations → more damping" for fast mass-spring. Measured: that
    // holds when the iterations start from the previous positions (x⁰ = xₙ), and is
    // reversed with the papers' inertial start (x⁰ = y): a truncated step from y keeps
    // more of the inertial motion than the converged implicit step does.
    let previous = [("warm_start", OptionValue::Text("previous".into()))];
    for method in ["fast-mass-spring", "admm-pd"] {
        for (k, dt) in [(1e3, 0.01), (1e6, 0.001)] {
            let from_previous: Vec<Option<f64>> =
                [1, 5, 100].iter().map(|&n| damping(method, k, dt, n, &previous)).collect();
            let from_inertial: Vec<Option<f64>> = [1, 5, 100].iter().map(|&n| damping(method, k, dt, n, &[])).collect();
            eprintln!(
                "{method} k = {k:e} dt = {dt}: energy loss per Ek period at 1/5/100 iterations: previous {from_previous:.4?}, inertial {from_inertial:.4?}"
            );
            // No second Ek peak within 10 s means no oscillation at all: over-damped (1).
            let p = |i: usize| from_previous[i].unwrap_or(1.0);
            assert!(p(0) >= p(1) && p(1) > p(2), "{method} k = {k}: {from_previous:?}");
            let q = |i: usize| from_inertial[i].expect("the inertial start oscillates");
            assert!(q(0) < q(2), "{method} k = {k}: {from_inertial:?}");
        }
    }
}
