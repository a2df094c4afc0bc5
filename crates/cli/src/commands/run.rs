//! `springbench run`.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use springbench_core::{AnyScene, RunOptions, Scene, simulate};

use super::MethodArgs;
use crate::Failure;
use crate::output::{OutputDir, energy_csv, json_bytes, trajectory_csv};
use crate::scene_args::SceneArgs;

/// Simulate a scene with one method, time step and iteration count, then compare the
/// final shape with the exact equilibrium.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench run --method backward-euler --iterations 5 --dt 0.001 --stiffness 1e6 --json\n  \
    springbench run --method xpbd --iterations 20 --dt 0.01 --out out/xpbd\n  \
    springbench run --dim 3 --out out/rope3d --frames vtu,obj   # open out/rope3d/trajectory.pvd in ParaView")]
pub struct Args {
    #[command(flatten)]
    method: MethodArgs,
    /// Time step (s: seconds, a fraction `1/60` or a frame rate `60fps`).
    #[arg(long, allow_hyphen_values = true, default_value = "0.01", value_parser = crate::scene_args::parse_dt)]
    dt: f64,
    #[command(flatten)]
    scene: SceneArgs,
    /// Simulated time limit (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 60.0)]
    horizon: f64,
    /// Kinetic energy below which a run may be at rest (J), absolute; it wins over the scene's own [default: the scene's, min(1e-3 J × S/S_rope, 2 % of the energy its fall releases): exactly 1e-3 J on the study's rope, 1.74e-5 J on the default block; docs/rest-rule.md].
    #[arg(long, allow_negative_numbers = true)]
    rest_threshold: Option<f64>,
    /// How long Ek must stay below the threshold to count as rest (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    settle: f64,
    /// Record positions every N steps [default: every 10 ms of simulated time].
    #[arg(long, allow_negative_numbers = true)]
    record_every: Option<usize>,
    /// Keep simulating after coming to rest, up to the horizon.
    #[arg(long)]
    no_stop_at_rest: bool,
    /// Write trajectory.csv, energy.csv and summary.json into this folder.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out, also write the recorded frames for other tools, comma separated: vtu
    /// (ParaView time series, DIR/trajectory.pvd + DIR/vtu/), obj, ply (DIR/obj/, DIR/ply/).
    #[arg(long, value_delimiter = ',', requires = "out")]
    frames: Vec<crate::output::FrameFormat>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Skip the exact equilibrium (the error columns are then empty): for a scene too
    /// large to solve, or a run shorter than its solve.
    #[arg(long)]
    no_equilibrium: bool,
    /// With --method reference: estimate its own error over the first SECONDS (at most the
    /// horizon) by a second solve at tighter settings (DOP853: rtol and atol / 100; RK4:
    /// half the internal step), reported as reference_error_estimate_m [default: 0,
    /// skipped: on the 30 x 30 cloth a 1 s window costs far more than the run].
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, allow_negative_numbers = true)]
    reference_error_window: f64,
    /// Refuse to start (exit code 2) when the estimate printed before the run (a short
    /// probe: the equilibrium solved and timed, a few steps of the method; stages
    /// equilibrium, cells, reference for --reference-error-window) exceeds this wall time
    /// (s); the message names the stages and the flags that shorten them. See
    /// docs/estimate.md.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    budget: Option<f64>,
}

/// The estimate of a run: the exact equilibrium (solved and timed, unless
/// --no-equilibrium), the run itself ([`springbench_core::estimate::REST_FRACTION`] of the
/// horizon when it may stop at rest — the whole horizon for the reference on an undamped
/// scene, which conserves energy and never rests — else the horizon) and, for
/// --reference-error-window, the second solve (its window at 100^(1/8) ≈ 1.8× the steps:
/// rtol / 100 on an 8th-order pair).
fn estimate<const D: usize>(
    scene: &Scene<D>,
    args: &Args,
    options: &springbench_core::MethodOptions,
    run_options: &RunOptions,
) -> Result<springbench_core::estimate::Estimate, Failure> {
    use springbench_core::estimate::{Estimate, REST_FRACTION, StageKind, probe_method};
    let start = std::time::Instant::now();
    let mut e = Estimate::new(1);
    if !args.no_equilibrium {
        let t = std::time::Instant::now();
        // Within the run's memory limit (a refused equilibrium is refused here, before
        // it is built); a scene whose equilibrium cannot be solved otherwise runs without
        // it (the run warns).
        springbench_core::simulation::check_equilibrium_memory(
            &springbench_core::Footprint::new(scene),
            &run_options.limits,
        )?;
        let _ = springbench_core::equilibrium(scene);
        e.add(StageKind::Equilibrium, 0.0, t.elapsed().as_secs_f64());
    }
    let methods = springbench_core::Methods::builtin();
    let method = args.method.method.as_str();
    let p = probe_method(scene, method, options, args.dt, None, &methods)?;
    let full = run_options.max_steps(args.dt);
    let conserves = method == "reference" && !scene.is_damped();
    let steps = if run_options.stop_at_rest && !conserves { (full * REST_FRACTION).max(1.0) } else { full };
    e.add(StageKind::Cells, steps, p.build_s + steps * p.step_s);
    if method == "reference" && args.reference_error_window > 0.0 {
        let window = args.reference_error_window.min(run_options.horizon);
        let steps = (window / args.dt).ceil() * (1.0 + 100f64.powf(1.0 / 8.0));
        e.add(StageKind::Reference, steps, steps * p.step_s);
    }
    e.probe_s = start.elapsed().as_secs_f64();
    Ok(e)
}

/// What shortens each stage of a run.
fn remedy(kind: springbench_core::estimate::StageKind) -> String {
    use springbench_core::estimate::StageKind;
    match kind {
        StageKind::Equilibrium => "skip the exact equilibrium (--no-equilibrium)".into(),
        StageKind::Reference => "a shorter --reference-error-window, or 0 to skip it".into(),
        StageKind::Cells => "a shorter --horizon, a larger --dt or fewer --iterations".into(),
        other => crate::estimate::default_remedy(other),
    }
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    match args.scene.load()? {
        AnyScene::Planar(s) => run_scene(&s, &args),
        AnyScene::Spatial(s) => run_scene(&s, &args),
    }
}

fn run_scene<const D: usize>(scene: &Scene<D>, args: &Args) -> Result<(), Failure> {
    let options = args.method.options()?;
    let window = args.reference_error_window;
    if !(window.is_finite() && window >= 0.0) {
        return Err(Failure::input(format!("--reference-error-window {window}: must be finite and >= 0")));
    }
    let run_options = RunOptions {
        horizon: args.horizon,
        rest_threshold: args.rest_threshold,
        settle: args.settle,
        record_every: args.record_every,
        stop_at_rest: !args.no_stop_at_rest,
        limits: args.scene.limits()?,
        ..RunOptions::default()
    };
    // Checked before the progress bar appears: a refused run says so at once.
    run_options.check_method(scene, &args.method.method, args.dt, &options)?;
    // Before any work: the estimate, and --budget.
    let estimate = estimate(scene, args, &options, &run_options)?;
    crate::estimate::preflight("run", &estimate, args.budget, &remedy)?;
    // Opened (and locked) before the run: a bad output path fails at once.
    let out = args.out.as_deref().map(|dir| OutputDir::open(dir, "run")).transpose()?;
    let bar = crate::output::progress_bar("run {bar:40} {pos}/{len} steps, {elapsed} elapsed, ~{eta} left");
    let mut progress = |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    };
    let compare = !args.no_equilibrium;
    let methods = springbench_core::Methods::builtin();
    let outcome =
        simulate(scene, &args.method.method, args.dt, &options, &run_options, compare, &mut progress, &methods);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let (result, summary) = outcome?;
    let estimate = reference_error(scene, args, &options, &run_options)?;
    // The summary's fields in their declared order, then the reference's error estimate
    // when one was asked for (a Value object would sort the keys).
    #[derive(serde::Serialize)]
    struct WithEstimate<'a, S: serde::Serialize> {
        #[serde(flatten)]
        summary: &'a S,
        #[serde(skip_serializing_if = "Option::is_none")]
        reference_scheme: Option<String>,
        #[serde(skip_serializing_if = "Option::is_none")]
        reference_error_estimate_m: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        reference_error_window_s: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        reference_error_against: Option<&'static str>,
    }
    let summary_json = WithEstimate {
        summary: &summary,
        reference_scheme: estimate.as_ref().map(|e| format!("{:?}", e.scheme).to_lowercase()),
        reference_error_estimate_m: estimate.as_ref().map(|e| e.max_deviation_m),
        reference_error_window_s: estimate.as_ref().map(|e| e.window_s),
        reference_error_against: estimate.as_ref().map(|e| e.tighter),
    };
    if let Some(e) = summary.equilibrium_error.as_ref().filter(|_| compare) {
        eprintln!("springbench: warning: no exact equilibrium to compare with ({e}); the error columns are empty");
    }
    if let Some(out) = &out {
        out.write("trajectory.csv", &trajectory_csv(&result)?)?;
        out.write("energy.csv", &energy_csv(&result)?)?;
        out.write("summary.json", &json_bytes(&summary_json))?;
        for &format in &args.frames {
            crate::output::write_frames(out, scene, &result, format)?;
        }
        out.remove_stale()?;
    }
    if args.json {
        crate::output::print(&(serde_json::to_string(&summary_json).expect("JSON of plain data") + "\n"))?;
    } else {
        let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
        crate::output::print(&format!(
            "{} dt={} s iterations={}: {} after {} steps ({} s simulated), time to rest {} s, error vs exact equilibrium max {} m rms {} m, {:.3} s wall\n",
            summary.method,
            crate::charts::short(summary.time_step_s),
            summary.iterations.map_or("-".into(), |i| i.to_string()),
            match summary.diverged_at_s {
                Some(t) => format!(
                    "diverged at t = {t} s ({})",
                    summary.divergence.as_ref().map_or(String::new(), |d| d.to_string())
                ),
                None => summary.outcome.to_string(),
            },
            summary.steps,
            (summary.simulated_s * 1e9).round() / 1e9,
            fmt(summary.time_to_rest_s),
            fmt(summary.error_max_m),
            fmt(summary.error_rms_m),
            summary.wall_s
        ))?;
        if let Some(e) = &estimate {
            crate::output::print(&format!(
                "reference ({:?}): error estimate {:.3e} m over the first {} s (largest distance to a second solve \
                 at {})\n",
                e.scheme, e.max_deviation_m, e.window_s, e.tighter
            ))?;
        }
    }
    Ok(())
}

/// The reference's own error estimate over `--reference-error-window` (at most the
/// horizon), if the method is the reference and the window is > 0.
fn reference_error<const D: usize>(
    scene: &Scene<D>,
    args: &Args,
    options: &springbench_core::MethodOptions,
    run_options: &RunOptions,
) -> Result<Option<springbench_core::method::reference::ErrorEstimate>, Failure> {
    let window = args.reference_error_window;
    if window == 0.0 || args.method.method != "reference" {
        return Ok(None);
    }
    let window = window.min(run_options.horizon);
    Ok(Some(springbench_core::method::reference::error_estimate(scene, args.dt, options, window, &run_options.cancel)?))
}
