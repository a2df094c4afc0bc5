//! `springbench convergence`.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use springbench_core::convergence::{
    ConvergenceStudy, SceneStudy, StartState, Within, convergence_study_within, default_labels, within,
};
use springbench_core::{AnyScene, Scene};

use crate::Failure;
use crate::charts::convergence::{TARGET_M, chart, csv};
use crate::scene_args::SceneArgs;

/// Convergence within one time step: for each method (plain and accelerated), the error of
/// its iterate against the converged backward-Euler step (implicit-midpoint, newmark and
/// bdf2: against their own converged step) and the relative incremental-potential gap, against iterations and wall time. Writes convergence.csv and one chart per
/// (dt, start state) into --out, and prints, per method, the iterations from which it stays
/// within --target (not its first crossing: "crosses at N, leaves at M (diverges)" when it
/// leaves again) and the wall time of that step; --json prints the same as JSON.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench convergence --stiffness 1e6 --dt 0.01 --out out/convergence\n  \
    springbench convergence --scene cloth --dt 0.01 --state initial,mid-fall --max-iterations 3000\n  \
    springbench convergence --methods fast-mass-spring,fast-mass-spring+anderson,vbd --stiffness 1e6")]
pub struct Args {
    #[command(flatten)]
    scene: SceneArgs,
    /// Time steps (s: seconds, a fraction `1/60` or a frame rate `60fps`), comma separated.
    #[arg(long, value_delimiter = ',', default_value = "0.01", allow_hyphen_values = true, value_parser = crate::scene_args::parse_dt)]
    dt: Vec<f64>,
    /// Start states: initial (the scene at rest) and/or mid-fall (t = 0.3 s of converged
    /// backward Euler).
    #[arg(long, value_delimiter = ',', default_value = "mid-fall", value_parser = parse_state)]
    state: Vec<StartState>,
    /// Method labels (a method with iterations, or NAME+ACCELERATION) [default: backward-euler,
    /// xpbd, fast-mass-spring(+chebyshev, +anderson), admm-pd(+chebyshev, +anderson),
    /// vbd(+chebyshev), quasi-newton].
    #[arg(long, value_delimiter = ',')]
    methods: Option<Vec<String>>,
    /// Largest iteration count on the ladder 1, 2, 3, 5, 7, 10, 15, 20, …
    #[arg(long, default_value_t = 1000)]
    max_iterations: usize,
    /// Accuracy the summary asks for (m).
    #[arg(long, default_value_t = TARGET_M)]
    target: f64,
    /// Output folder.
    #[arg(long, default_value = "out/convergence")]
    out: PathBuf,
    /// Print the summary as JSON on stdout: one object per (dt, state) with, per method,
    /// `within` (its words), `stays_within_from` (iterations or null), `crosses_at`,
    /// `leaves_at`, `diverges`, and the wall time and error at `stays_within_from`.
    #[arg(long)]
    json: bool,
    /// Refuse to start (exit code 2) when the estimate printed before the studies (a short
    /// probe: each method's step timed at 1 and 10 iterations, every rung of the ladder
    /// and its timing repeats costed from them) exceeds this wall time (s); the message
    /// names the flags that shorten it. See docs/estimate.md.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    budget: Option<f64>,
}

/// The estimate of the studies: one job per (dt, state), probed by
/// [`springbench_core::estimate::probe_convergence`].
fn estimate<const D: usize>(
    scene: &Scene<D>,
    args: &Args,
    labels: &[String],
) -> Result<springbench_core::estimate::Estimate, Failure> {
    use springbench_core::estimate::{Estimate, StageKind, probe_convergence};
    let mut e = Estimate::new(1);
    let limits = args.scene.limits()?;
    for &dt in &args.dt {
        for &state in &args.state {
            probe_convergence(&mut e, StageKind::Convergence, scene, dt, state, labels, args.max_iterations, &limits)?;
        }
    }
    Ok(e)
}

/// One method's line of the summary, as JSON.
fn within_json(label: &str, w: &Within<'_>) -> serde_json::Value {
    let (crosses, leaves, diverges) = match w {
        Within::Leaves { crosses, leaves, diverges } => (Some(crosses.iterations), Some(leaves.iterations), *diverges),
        Within::Stays(p) => (Some(p.iterations), None, false),
        Within::Never => (None, None, false),
    };
    let stays = match w {
        Within::Stays(p) => Some(*p),
        _ => None,
    };
    serde_json::json!({
        "method": label,
        "within": w.describe(),
        "stays_within_from": stays.map(|p| p.iterations),
        "crosses_at": crosses,
        "leaves_at": leaves,
        "diverges": diverges,
        "wall_s": stays.map(|p| p.wall_s),
        "error_m": stays.map(|p| p.error_m),
    })
}

fn parse_state(text: &str) -> Result<StartState, String> {
    match text.trim() {
        "initial" => Ok(StartState::Initial),
        "mid-fall" => Ok(StartState::MidFall),
        other => Err(format!("`{other}`: expected initial or mid-fall")),
    }
}

fn studies<const D: usize>(scene: &Scene<D>, args: &Args, labels: &[String]) -> Result<Vec<ConvergenceStudy>, Failure> {
    let mut out = Vec::new();
    let limits = args.scene.limits()?;
    // Before any work: the estimate, and --budget.
    let e = estimate(scene, args, labels)?;
    crate::estimate::preflight("convergence", &e, args.budget, &crate::estimate::default_remedy)?;
    let total = args.dt.len() * args.state.len();
    for &dt in &args.dt {
        for &state in &args.state {
            let stage = format!("study {} of {total} (dt {} s, {})", out.len() + 1, short(dt), state.name());
            let per_study = e.cpu_s() / total as f64;
            let _line = crate::estimate::StageLine::start("convergence", &stage, Some(per_study), None);
            out.push(convergence_study_within(scene, dt, state, labels, args.max_iterations, &limits)?);
        }
    }
    Ok(out)
}

fn short(v: f64) -> String {
    springbench_core::units::fmt_short(v)
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    if !(args.target.is_finite() && args.target > 0.0) {
        return Err(Failure::input(format!("--target {}: must be a positive length (m)", args.target)));
    }
    let labels: Vec<String> = args.methods.clone().unwrap_or_else(default_labels);
    let scene = args.scene.load()?;
    // Opened (and locked) before the studies run: a bad output path fails at once.
    let out = crate::output::OutputDir::open(&args.out, "convergence")?;
    let k = match &scene {
        AnyScene::Planar(s) => s.springs().first().map_or(0.0, |s| s.stiffness),
        AnyScene::Spatial(s) => s.springs().first().map_or(0.0, |s| s.stiffness),
    };
    let name = args.scene.scene.clone().unwrap_or_else(|| "rope".to_string());
    let list = match &scene {
        AnyScene::Planar(s) => studies(s, &args, &labels)?,
        AnyScene::Spatial(s) => studies(s, &args, &labels)?,
    };
    let tagged: Vec<SceneStudy> =
        list.into_iter().map(|study| SceneStudy { scene: name.clone(), stiffness: k, study }).collect();
    out.write("convergence.csv", &csv(&tagged)?)?;
    let mut text = String::new();
    let mut json = Vec::new();
    for tagged in &tagged {
        let study = &tagged.study;
        let built = chart(tagged);
        crate::charts::save(&built.figure, &out, &built.stem)?;
        use std::fmt::Write as _;
        let short = springbench_core::units::fmt_short;
        let _ = writeln!(
            text,
            "# {name}, k = {} N/m, dt = {} s, from the {} state: iterations from which each method stays within {} m of the converged step (backward Euler's; implicit-midpoint, newmark, bdf2: their own), up to {}",
            short(k),
            short(study.time_step_s),
            study.state.name(),
            short(args.target),
            args.max_iterations
        );
        let _ = writeln!(text, "{:<28} {:>12} {:>12} {:>14}  within", "method", "stays from", "wall_s", "error_m");
        let mut methods = Vec::new();
        for label in &labels {
            let w = within(study, label, args.target);
            let _ = match &w {
                Within::Stays(p) => writeln!(
                    text,
                    "{label:<28} {:>12} {:>12.3e} {:>14.3e}  {}",
                    p.iterations,
                    p.wall_s,
                    p.error_m,
                    w.describe()
                ),
                _ => writeln!(
                    text,
                    "{label:<28} {:>12} {:>12} {:>14}  {}",
                    format!(">{}", args.max_iterations),
                    "-",
                    "-",
                    w.describe()
                ),
            };
            methods.push(within_json(label, &w));
        }
        json.push(serde_json::json!({
            "scene": name,
            "stiffness_n_per_m": k,
            "time_step_s": study.time_step_s,
            "state": study.state.name(),
            "target_m": args.target,
            "max_iterations": args.max_iterations,
            "methods": methods,
        }));
    }
    eprintln!("springbench: wrote convergence.csv and {} charts to {}", tagged.len(), args.out.display());
    out.remove_stale()?;
    if args.json {
        let text =
            serde_json::to_string_pretty(&json).map_err(|e| Failure::input(format!("cannot write JSON: {e}")))?;
        return crate::output::print(&format!("{text}\n"));
    }
    crate::output::print(&text)
}
