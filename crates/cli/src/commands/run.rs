//! `springbench run`.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use springbench_core::{AnyScene, RunOptions, Scene, simulate_with};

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
    let outcome = simulate_with(scene, &args.method.method, args.dt, &options, &run_options, compare, &mut progress);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let (result, summary) = outcome?;
    if let Some(e) = summary.equilibrium_error.as_ref().filter(|_| compare) {
        eprintln!("springbench: warning: no exact equilibrium to compare with ({e}); the error columns are empty");
    }
    if let Some(out) = &out {
        out.write("trajectory.csv", &trajectory_csv(&result)?)?;
        out.write("energy.csv", &energy_csv(&result)?)?;
        out.write("summary.json", &json_bytes(&summary))?;
        for &format in &args.frames {
            crate::output::write_frames(out, scene, &result, format)?;
        }
        out.remove_stale()?;
    }
    if args.json {
        crate::output::print(&(serde_json::to_string(&summary).expect("JSON of plain data") + "\n"))?;
    } else {
        let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
        crate::output::print(&format!(
            "{} dt={} s iterations={}: {} after {} steps ({} s simulated), time to rest {} s, error vs exact equilibrium max {} m rms {} m, {:.3} s wall\n",
            summary.method,
            summary.time_step_s,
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
    }
    Ok(())
}
