//! `springbench chart`: the charts of a sweep table.

use std::path::PathBuf;

use clap::Args as ClapArgs;

use crate::Failure;
use crate::charts::{ChartOptions, read_sweep, render_all};

/// What the dynamics and rest-shape charts re-run (they need trajectories, which the
/// table does not hold).
#[derive(ClapArgs, Debug, Clone)]
pub struct DynamicsArgs {
    /// Stiffness of the dynamics runs (N/m).
    #[arg(long, default_value_t = 1e3, allow_negative_numbers = true)]
    pub dynamics_stiffness: f64,
    /// Time step of the dynamics and rest-shape runs (s: seconds, a fraction `1/60` or a frame rate `60fps`).
    #[arg(long, default_value = "0.01", allow_hyphen_values = true, value_parser = crate::scene_args::parse_dt)]
    pub dynamics_dt: f64,
    /// Simulated time shown by the dynamics charts (s).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub dynamics_seconds: f64,
    /// Scene the sweep ran on, a scene file or a builder spec, brought to each stiffness
    /// as `run` and `sweep` do: a spec is rebuilt with it as its structural stiffness (a
    /// cloth's shear and bend keep their ratios), a file has every spring set to it
    /// [default: each row's `scene`, or for a table without that column the rope of its
    /// node count].
    #[arg(long, value_name = "FILE|SPEC")]
    pub scene: Option<PathBuf>,
    /// Refuse rebuilt scenes and re-made runs whose estimated memory exceeds this (GiB)
    /// [default: 8].
    #[arg(long, allow_negative_numbers = true, value_name = "GiB")]
    pub max_memory: Option<f64>,
    /// Refuse re-made runs of more steps than this [default: 1e8].
    #[arg(long, allow_negative_numbers = true)]
    pub max_steps: Option<f64>,
    /// Refuse re-made runs of more work than this (iterations summed over steps)
    /// [default: 1e10].
    #[arg(long, allow_negative_numbers = true)]
    pub max_work: Option<f64>,
    /// Do not re-run the reference: the dynamics charts then have no reference curve and
    /// the player no reference ghost (what a sweep with --reference-window 0 does).
    #[arg(long)]
    pub no_reference: bool,
    /// Refuse to start (exit code 2) when the estimate printed before the charts (a short
    /// probe of the runs they re-make: dynamics traces, rest shapes' fixed points,
    /// convergence studies) exceeds this wall time (s); the message names the stages and
    /// the flags that shorten them. See docs/estimate.md.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub budget: Option<f64>,
    #[arg(long, value_name = "cpu|wall", value_parser = crate::scene_args::parse_cost, help = crate::scene_args::COST_HELP)]
    pub cost: Option<springbench_core::CostMeasure>,
}

/// The estimate of the charts of `rows` ([`crate::charts::estimate`]), printed, and
/// `--budget` applied; `command` names it, `no_charts` is the flag that drops them all
/// (report's), if any.
pub fn preflight(
    command: &str,
    rows: &[springbench_core::sweep::SweepRow],
    options: &ChartOptions,
    budget: Option<f64>,
    no_charts: Option<&str>,
) -> Result<springbench_core::estimate::Estimate, Failure> {
    use springbench_core::estimate::{Estimate, StageKind};
    let mut e = Estimate::new(1);
    crate::charts::estimate(rows, options, &mut e)?;
    let drop_all = no_charts.map_or(String::new(), |flag| format!(", or no charts at all ({flag})"));
    let remedy = |kind: StageKind| match kind {
        StageKind::Charts => format!(
            "skip the reference (--no-reference), a shorter --dynamics-seconds or a larger --dynamics-dt{drop_all}"
        ),
        StageKind::Convergence => {
            format!("one study per stiffness and time step of the table: a table with fewer of them{drop_all}")
        }
        other => crate::estimate::default_remedy(other),
    };
    crate::estimate::preflight(command, &e, budget, &remedy)?;
    Ok(e)
}

/// The convergence studies the charts of `rows` draw, made once by core
/// ([`springbench_core::convergence::sweep_studies`] at
/// [`SWEEP_ITERATIONS`](springbench_core::convergence::SWEEP_ITERATIONS)) on the scenes
/// the rows name ([`crate::charts::convergence_subjects`]): what `sweep` hands its charts
/// after its rows, and what `chart` and `report` compute for a table read from disk.
pub(crate) fn convergence_studies(
    rows: &[springbench_core::sweep::SweepRow],
    options: &ChartOptions,
) -> Result<Vec<springbench_core::convergence::SceneStudy>, Failure> {
    use springbench_core::convergence::{SWEEP_ITERATIONS, sweep_studies};
    let subjects = crate::charts::convergence_subjects(rows, options)?;
    Ok(sweep_studies(&subjects, SWEEP_ITERATIONS, &options.limits)?)
}

/// The convergence studies ([`convergence_studies`]) and [`render_all`] with a live line
/// on a terminal (its estimate, the elapsed time).
pub fn render_with_progress(
    command: &str,
    rows: &[springbench_core::sweep::SweepRow],
    out: &crate::output::OutputDir,
    options: &ChartOptions,
    e: &springbench_core::estimate::Estimate,
) -> Result<Vec<crate::charts::Chart>, Failure> {
    let _line = crate::estimate::StageLine::start(
        command,
        "charts (dynamics, rest shapes, convergence)",
        Some(e.wall_s()),
        None,
    );
    let studies = convergence_studies(rows, options)?;
    render_all(rows, &studies, out, options)
}

impl DynamicsArgs {
    /// The chart options these flags describe.
    pub fn options(&self) -> Result<ChartOptions, Failure> {
        for (name, v) in [
            ("--dynamics-stiffness", self.dynamics_stiffness),
            ("--dynamics-dt", self.dynamics_dt),
            ("--dynamics-seconds", self.dynamics_seconds),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Failure::input(format!("{name} {v}: must be finite and > 0")));
            }
        }
        let scene = match self.scene.as_deref() {
            None => None,
            Some(path) => match path.to_str() {
                Some(item) => Some(crate::scene_args::resolve_scene(item)?),
                None => return Err(Failure::input(format!("--scene {}: not UTF-8", path.display()))),
            },
        };
        Ok(ChartOptions {
            dynamics_stiffness: self.dynamics_stiffness,
            dynamics_dt: self.dynamics_dt,
            dynamics_seconds: self.dynamics_seconds,
            scene,
            scenes: Vec::new(),
            limits: crate::scene_args::limits_from(self.max_memory, self.max_steps, self.max_work)?,
            reference: !self.no_reference,
            cost: self.cost.unwrap_or_default(),
            shown: Vec::new(),
        })
    }

    /// [`Self::options`] for the rows of a table: `--cost`, or its default for them
    /// ([`springbench_core::CostMeasure::resolve`]: wall for a table without `cpu_s`), and
    /// the scenes of the rows parsed once (without `--scene`), each chart then building
    /// its scene from them. A name that does not parse is left for the chart that needs
    /// it to report.
    pub fn options_for(&self, rows: &[springbench_core::sweep::SweepRow]) -> Result<ChartOptions, Failure> {
        let mut options = self.options()?;
        options.cost = springbench_core::CostMeasure::resolve(self.cost, rows)?;
        if options.scene.is_none() {
            for r in rows {
                if !r.scene.is_empty()
                    && !options.scenes.iter().any(|s| s.name() == r.scene)
                    && let Ok(scene) = crate::scene_args::resolve_scene(&r.scene)
                {
                    options.scenes.push(scene);
                }
            }
        }
        Ok(options)
    }
}

/// Draw the charts of a sweep table as PNG and SVG: static error against dt (against the
/// study's base solution, the exact equilibrium, and the static bias), accuracy against
/// cost (CPU or wall time, `--cost`) with the Pareto front, one chart per stiffness; kinetic and total energy over
/// time against the reference, and rest shapes (these re-run a few short simulations).
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench chart out/sweep.csv --out out\n  \
    springbench chart out/sweep.csv --out charts --dynamics-stiffness 1e6 --dynamics-dt 0.001 --dynamics-seconds 2")]
pub struct Args {
    /// The sweep table (`sweep.csv` written by `springbench sweep`).
    #[arg(value_name = "SWEEP.csv")]
    pub csv: PathBuf,
    /// Output folder for the charts.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub dynamics: DynamicsArgs,
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    args.dynamics.options()?;
    let rows = read_sweep(&args.csv)?;
    let options = args.dynamics.options_for(&rows)?;
    // Before any work: the estimate, and --budget.
    let e = preflight("chart", &rows, &options, args.dynamics.budget, None)?;
    let out = crate::output::OutputDir::open(&args.out, "chart")?;
    let charts = render_with_progress("chart", &rows, &out, &options, &e)?;
    let mut diverged: Vec<String> = charts.iter().flat_map(|c| c.diverged.iter().cloned()).collect();
    diverged.sort();
    diverged.dedup();
    eprintln!("springbench: wrote {} charts (PNG and SVG) to {}", charts.len(), args.out.display());
    for c in &charts {
        eprintln!("  {}.png  {}", c.stem, c.title);
    }
    if !diverged.is_empty() {
        eprintln!("  diverged runs drawn as ×: {}", diverged.join("; "));
    }
    out.remove_stale()?;
    Ok(())
}
