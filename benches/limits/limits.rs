//! springbench's step through `run` against each method's limit kernel (`kernels.rs`),
//! side by side in one process (docs/performance.md, "Limits").
//!
//!     limits time [SCENE...]          per method × scene: CPU and wall time per step of
//!                                     `springbench::run` (run loop included; stop_at_rest
//!                                     off, no frames; not on rope-1000000 and
//!                                     cloth-300x300, whose run start-up takes minutes),
//!                                     of `Integrator::step` alone, and of the kernel, alternated over
//!                                     3 rounds (the fastest of each; 1 round of 2 steps
//!                                     on rope-1000000 and cloth-300x300), and their ratios
//!     limits count LABEL SCENE WHO N  N steps of `core` (through `run`) or `limit`, for
//!                                     callgrind: the instruction count of N steps minus
//!                                     that of N/2 is N/2 steps, setup cancelled
//!                                     (benches/limits/callgrind.sh)
//!
//! SCENE: rope-1000, rope-100000, rope-1000000 (2-D, k = 1e3 N/m, 0.1 kg a node, both
//! ends pinned), cloth-100x100, cloth-300x300 (3-D, the default cloth refined). Every
//! method runs from the scene's initial state at dt = 0.01 s (symplectic Euler at half its
//! stability bound, 1/√max(Σ2k/m)) with the study's middle iteration count (backward
//! Euler: 5 full Newton iterations, tolerance 0). Everything runs on one thread (core in a
//! 1-thread rayon pool, so its large-scene parallel loops run serially), since the
//! kernels are serial.

#[allow(dead_code)]
mod kernels;

use std::process::ExitCode;
use std::time::Instant;

use kernels::{iterations, options, time_step};
use springbench::cpu::thread_cpu_s;
use springbench::{Cloth, Rope, RunOptions, Scene, State, build_integrator, run};

const SCENES: [&str; 5] = ["rope-1000", "rope-100000", "rope-1000000", "cloth-100x100", "cloth-300x300"];

/// (steps timed per round, rounds) on each scene: the largest get one round of 2 steps.
fn steps_of(scene: &str) -> (usize, usize) {
    match scene {
        "rope-1000" => (200, 3),
        "rope-100000" | "cloth-100x100" => (10, 3),
        _ => (2, 1),
    }
}

/// Per-step (CPU s, wall s) of `steps` steps through `run`, and the run's outcome.
fn core_run<const D: usize>(label: &str, scene: &Scene<D>, steps: usize) -> (f64, f64, String) {
    let dt = time_step(label, scene);
    let mut integrator = build_integrator(label, scene, dt, &options(label)).unwrap();
    let options = RunOptions {
        // Half a step short of steps + 1, so the run takes exactly `steps` steps.
        horizon: (steps as f64 + 0.5) * dt,
        stop_at_rest: false,
        record_frames: false,
        ..RunOptions::default()
    };
    let result = run(scene, integrator.as_mut(), None, &options).unwrap();
    let n = result.steps.max(1) as f64;
    (result.cpu_s / n, result.wall_s / n, format!("{:?}/{}", result.outcome, result.steps))
}

/// Per-step (CPU s, wall s) of `steps` calls of springbench's `Integrator::step` after one
/// untimed step from the scene's initial state: what `run` calls each step, without the
/// run loop's checks.
fn core_steps<const D: usize>(label: &str, scene: &Scene<D>, steps: usize) -> (f64, f64) {
    let dt = time_step(label, scene);
    let mut integrator = build_integrator(label, scene, dt, &options(label)).unwrap();
    let mut state = State::initial(scene);
    let mut next = state.clone();
    // One untimed step first, as for the kernel: its buffers' first touch (page faults)
    // is not a step's cost.
    integrator.step(&state, &mut next).unwrap();
    std::mem::swap(&mut state, &mut next);
    let (cpu, wall) = (thread_cpu_s(), Instant::now());
    for _ in 0..steps {
        integrator.step(&state, &mut next).unwrap();
        std::mem::swap(&mut state, &mut next);
    }
    std::hint::black_box(&state);
    ((thread_cpu_s() - cpu) / steps as f64, wall.elapsed().as_secs_f64() / steps as f64)
}

/// Whether `run` is timed on `scene`: not on the two largest, whose run start-up (the
/// exact equilibrium of the divergence rule, a Newton solve of the whole scene) takes
/// minutes of CPU per method on a loaded machine.
fn through_run(scene: &str) -> bool {
    !matches!(scene, "rope-1000000" | "cloth-300x300")
}

/// Per-step (CPU s, wall s) of `steps` kernel steps after one untimed step from the
/// scene's initial state.
fn limit_run<const D: usize>(label: &str, scene: &Scene<D>, steps: usize) -> (f64, f64) {
    let dt = time_step(label, scene);
    let mut kernel = kernels::build(label, scene, dt, iterations(label));
    let (mut x, mut v) = kernels::pack(&State::initial(scene));
    kernel.step(&mut x, &mut v);
    let (cpu, wall) = (thread_cpu_s(), Instant::now());
    for _ in 0..steps {
        kernel.step(&mut x, &mut v);
    }
    std::hint::black_box(&x);
    ((thread_cpu_s() - cpu) / steps as f64, wall.elapsed().as_secs_f64() / steps as f64)
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn time_scene<const D: usize>(name: &str, scene: &Scene<D>) {
    let (steps, rounds) = steps_of(name);
    // LIMITS_METHODS=vbd,pbd times only those labels (a before/after of one method).
    let only = std::env::var("LIMITS_METHODS").ok();
    for label in kernels::METHODS {
        if only.as_deref().is_some_and(|o| !o.split(',').any(|m| m == label)) {
            continue;
        }
        let inf = (f64::INFINITY, f64::INFINITY);
        let (mut core, mut bare, mut limit) = (inf, inf, inf);
        let mut outcome = String::from("-");
        for _ in 0..rounds {
            if through_run(name) {
                let (c, w, o) = core_run(label, scene, steps);
                core = (core.0.min(c), core.1.min(w));
                outcome = o;
            }
            let (c, w) = core_steps(label, scene, steps);
            bare = (bare.0.min(c), bare.1.min(w));
            let (c, w) = limit_run(label, scene, steps);
            limit = (limit.0.min(c), limit.1.min(w));
        }
        println!(
            "{label:<17} {name:<14} {steps:>5} {:>10.4} {:>10.4} {:>10.4} {:>6.2} {:>6.2} {:>10.4} {:>10.4} {:>10.4} {:>6.2} {:>6.2}  {outcome:<14} {}",
            core.0 * 1e3,
            bare.0 * 1e3,
            limit.0 * 1e3,
            core.0 / limit.0,
            bare.0 / limit.0,
            core.1 * 1e3,
            bare.1 * 1e3,
            limit.1 * 1e3,
            core.1 / limit.1,
            bare.1 / limit.1,
            load()
        );
    }
}

fn with_scene(name: &str, f2: impl FnOnce(&Scene<2>), f3: impl FnOnce(&Scene<3>)) -> Result<(), String> {
    match name {
        "rope-1000" | "rope-100000" | "rope-1000000" => {
            let n: usize = name[5..].parse().unwrap();
            f2(&Rope::with_nodes(n).build().map_err(|e| e.to_string())?);
        }
        "cloth-100x100" | "cloth-300x300" => {
            let n: usize = name[6..name.find('x').unwrap()].parse().unwrap();
            f3(&Cloth { nx: n, ny: n, ..Cloth::default() }.build().map_err(|e| e.to_string())?);
        }
        other => return Err(format!("scene = {other:?}: not one of {}", SCENES.join(", "))),
    }
    Ok(())
}

fn count<const D: usize>(label: &str, scene: &Scene<D>, who: &str, steps: usize) {
    match who {
        "core" => {
            core_run(label, scene, steps);
        }
        _ => {
            limit_run(label, scene, steps);
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let words: Vec<&str> = args.iter().map(String::as_str).collect();
    let result = match words.as_slice() {
        ["time", scenes @ ..] => {
            let scenes = if scenes.is_empty() { &SCENES[..] } else { scenes };
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            println!("# load at start {}", load());
            println!("# CPU ms per step: run = springbench::run, step = Integrator::step alone, limit = kernel;");
            println!("# ratios are run ÷ limit and step ÷ limit; then the same in wall ms");
            println!(
                "{:<17} {:<14} {:>5} {:>10} {:>10} {:>10} {:>6} {:>6} {:>10} {:>10} {:>10} {:>6} {:>6}  {:<14} load",
                "method",
                "scene",
                "steps",
                "run_cpu",
                "step_cpu",
                "limit_cpu",
                "r/l",
                "s/l",
                "run_wall",
                "step_wall",
                "limit_wall",
                "r/l",
                "s/l",
                "outcome/steps"
            );
            pool.install(|| {
                scenes.iter().try_for_each(|s| with_scene(s, |sc| time_scene(s, sc), |sc| time_scene(s, sc)))
            })
        }
        ["count", label, scene, who @ ("core" | "limit"), n] => match n.parse::<usize>() {
            Ok(n) if kernels::METHODS.contains(label) => {
                with_scene(scene, |s| count(label, s, who, n), |s| count(label, s, who, n))
            }
            _ => Err(format!("count {label} {scene} {who} {n}: LABEL one of {:?}, N a step count", kernels::METHODS)),
        },
        _ => Err(format!("arguments {words:?}: usage: limits time [SCENE...] | limits count LABEL SCENE core|limit N")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("limits: {message}");
            ExitCode::FAILURE
        }
    }
}
