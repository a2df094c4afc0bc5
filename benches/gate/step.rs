//! The performance gate's measured program (`scripts/perf-gate`, docs/ci.md): one step of
//! a method label on a rope of 1 000 nodes or on the default 10 × 10 cloth, for callgrind
//! to count the instructions of.
//!
//!     gate --list            the cases, one `LABEL SCENE` a line (SCENE: rope-1000, cloth-10x10)
//!     gate LABEL SCENE       builds the case, warms up with one step, then runs one step
//!                            inside `gate_step`, the only function callgrind collects
//!                            (`--toggle-collect=*gate_step*`)
//!     gate                   every case once, natively (a smoke run)
//!
//! The setup (scene, the mid-fall state, the integrator with its factorisation, the
//! warm-up step) runs outside `gate_step`, so only the measured step is counted. Every
//! label of the catalogue (plain and accelerated) at the options of `benches/step.rs`:
//! the study's middle iteration count (or the method's default) and backward Euler's full
//! 5 Newton iterations, k = 1e3 N/m, dt = 0.01 s, from the state after 0.05 s of falling.
//! Each case is deterministic: the same binary counts the same instructions every run.

use std::process::ExitCode;

use springbench::method::catalogue::labels;
use springbench::{
    Cloth, Error, Integrator, MethodOptions, OptionValue, Rope, Scene, State, build_integrator, method_info,
};

/// Time step of every case (s), as in `benches/step.rs`.
const DT: f64 = 0.01;

/// The scenes, by the name the baseline uses.
const SCENES: [&str; 2] = ["rope-1000", "cloth-10x10"];

/// The options of `label`: its study's middle iteration count (its plain method's for an
/// accelerated label; the default count for a method outside the study), and backward
/// Euler's 5 Newton iterations without the early exit.
fn options(label: &str) -> MethodOptions {
    let mut options = MethodOptions::new();
    let info = method_info(label).expect("a catalogue label");
    if let Some(n) = info.study_middle_iterations() {
        options.insert("iterations".into(), OptionValue::Int(i64::try_from(n).expect("a small count")));
    }
    if info.name == "backward-euler" {
        options.insert("tolerance".into(), OptionValue::Float(0.0));
    }
    options
}

/// The scene after 0.05 s of falling (5 backward-Euler steps), so every spring is
/// stretched and moving, as in `benches/step.rs`.
fn mid_fall<const D: usize>(scene: &Scene<D>) -> Result<State<D>, Error> {
    let mut be = build_integrator("backward-euler", scene, DT, &MethodOptions::new())?;
    let mut state = State::initial(scene);
    let mut next = state.clone();
    for _ in 0..5 {
        be.step(&state, &mut next)?;
        std::mem::swap(&mut state, &mut next);
    }
    Ok(state)
}

/// The measured step: callgrind collects only while this runs. Never inlined, so the
/// symbol exists for `--toggle-collect`.
#[inline(never)]
fn gate_step<const D: usize>(
    integrator: &mut dyn Integrator<D>,
    current: &State<D>,
    next: &mut State<D>,
) -> Result<(), Error> {
    integrator.step(current, next).map(|_| ())
}

/// Builds `label` on `scene`, warms it up with one step, then runs the measured step from
/// the same state.
fn run_case<const D: usize>(label: &str, scene: &Scene<D>) -> Result<(), Error> {
    let state = mid_fall(scene)?;
    let mut integrator = build_integrator(label, scene, DT, &options(label))?;
    let mut next = state.clone();
    integrator.step(&state, &mut next)?;
    gate_step(integrator.as_mut(), std::hint::black_box(&state), &mut next)?;
    std::hint::black_box(&next);
    Ok(())
}

fn case(label: &str, scene: &str) -> Result<(), String> {
    let result = match scene {
        "rope-1000" => run_case(label, &Rope::with_nodes(1000).build::<2>().map_err(|e| e.to_string())?),
        "cloth-10x10" => run_case(label, &Cloth::default().build().map_err(|e| e.to_string())?),
        // The study's rope, for measuring by hand (docs/performance.md), not gated.
        "rope-10" => run_case(label, &Rope::default().build::<2>().map_err(|e| e.to_string())?),
        other => return Err(format!("scene = {other:?}: not one of {}", SCENES.join(", "))),
    };
    result.map_err(|e| format!("{label} on {scene}: {e}"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let words: Vec<&str> = args.iter().map(String::as_str).collect();
    let cases: Vec<(String, &str)> = labels().flat_map(|l| SCENES.map(|s| (l.to_string(), s))).collect();
    let result = match words.as_slice() {
        ["--list"] => {
            for (label, scene) in &cases {
                println!("{label} {scene}");
            }
            Ok(())
        }
        [label, scene] if !label.starts_with("--") => case(label, scene),
        [] => cases.iter().try_for_each(|(label, scene)| case(label, scene)),
        _ => Err(format!("arguments {words:?}: usage: gate --list | gate LABEL SCENE | gate")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("gate: {message}");
            ExitCode::FAILURE
        }
    }
}
