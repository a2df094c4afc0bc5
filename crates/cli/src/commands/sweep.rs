//! `springbench sweep`: the study's grid (or any other) in one command.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use clap::Args as ClapArgs;
use serde::Serialize;
use springbench_core::estimate::StageKind;
use springbench_core::sweep::{GridOverrides, LocalRun, SweepGrid, SweepPlan, SweepRow, run_plan, split_scene_list};

use crate::Failure;
use crate::cell_log::{CellLog, FILE_NAME};
use crate::output::{OutputDir, csv_bytes, json_bytes};

/// Run a grid of methods × iterations × time steps × stiffnesses × rope sizes and write
/// one row per run: static error (against the exact equilibrium and the study's base
/// solution), static bias, Ek peaks and period (against a reference trajectory), energy
/// lost per oscillation, measured damping of the lowest mode against its target, time to
/// rest and cost. With no flags: the study's preset.
///
/// Rows are streamed: each is appended to OUT/sweep-cells.jsonl (with its cell's grid
/// index) as its run finishes, and sweep.csv/sweep.json are written in grid order at the
/// end. Ctrl-C stops cleanly: no new run starts, the running ones finish (Ctrl-C again
/// stops at once), every finished row stays in sweep-cells.jsonl, and `--resume OUT` with
/// the same flags runs only the missing cells.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Rows are streamed to OUT/sweep-cells.jsonl (with each cell's grid index) as runs \
    finish; sweep.csv and sweep.json are written in grid order at the end. Ctrl-C stops cleanly: no new run \
    starts, running ones finish (Ctrl-C again: at once), finished rows are kept, exit code 130; then \
    `--resume OUT` with the same flags runs only the missing cells.\n\n\
    Examples:\n  \
    springbench sweep                                  # the study, into out/\n  \
    springbench sweep --preset extended --out out/extended   # plus VBD, quasi-Newton, accelerations\n  \
    springbench sweep --preset damping --out out/damping     # damping measured against its target\n  \
    springbench sweep --methods xpbd,admm-pd --iterations xpbd=1,20,50 --dt 0.01,0.001 --stiffness 1e3\n  \
    springbench sweep --scenes cloth,cloth:nx=20,ny=20 --dt 0.01 --stiffness 1e3   # two cloths, a `scene` column\n  \
    springbench sweep --file my-sweep.toml --jobs 2 --out out/mine\n  \
    springbench sweep --file my-sweep.toml --resume out/mine     # after Ctrl-C: the missing cells only")]
pub struct Args {
    /// Sweep file: TOML with any of the grid's fields, methods, iterations (a table
    /// METHOD = [N, …]), time_steps, stiffnesses, nodes, scenes (a list of specs or scene
    /// files), horizon, rest_threshold, settle, reference_window, reference_agreement,
    /// static_bias, blow_up_factor, study_base (each as its flag here; docs/sweep.md). It
    /// applies to --preset, the flags apply to it, missing fields keep the preset's.
    #[arg(long, value_name = "FILE")]
    file: Option<PathBuf>,
    /// The grid to start from: `study` (the study's seven methods), `extended` (the study's
    /// rows, then fast-mass-spring+chebyshev/+anderson at 1,30,70 iterations,
    /// admm-pd+chebyshev/+anderson at 1,20,50, vbd and vbd+chebyshev at 1,20,50,
    /// quasi-newton at 1,10,30) or `damping` (every registered method, extended's counts, on
    /// the scenes rope, rope:damping_ratio=0.01 and rope:damping_ratio=0.1 — the study's rope
    /// undamped and with Rayleigh damping alpha = 2·zeta1·omega1 giving its lowest mode
    /// zeta1 = 1 % and 10 % at each k — reference window 30 s; see the damping_* columns and
    /// the damping-mode1-* charts); the file and the other flags apply on top.
    #[arg(long, default_value = "study", value_parser = clap::builder::PossibleValuesParser::new(springbench_core::sweep::PRESETS))]
    preset: String,
    /// Methods, comma separated [default: the preset's; `springbench methods` lists all]. A
    /// method with an acceleration option may be given as NAME+ACCELERATION, e.g.
    /// fast-mass-spring+anderson.
    #[arg(long, value_delimiter = ',')]
    methods: Option<Vec<String>>,
    /// Iteration counts of one method, METHOD=N,N,… (repeatable) [default: the study's].
    #[arg(long, value_name = "METHOD=N,N")]
    iterations: Vec<String>,
    /// Time steps (s: seconds, a fraction `1/60` or a frame rate `60fps`, e.g. `1/60,1/120`), comma separated [default: 0.1,0.01,0.001].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_parser = crate::scene_args::parse_dt)]
    dt: Option<Vec<f64>>,
    /// Stiffnesses (N/m), comma separated [default: 1e3,1e6].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    stiffness: Option<Vec<f64>>,
    /// Rope sizes (nodes), comma separated [default: 10]: the ropes `rope:nodes=N` (`rope`
    /// for 10) of the scenes axis.
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["scenes", "scene"])]
    nodes: Option<Vec<usize>>,
    /// Scenes axis: builder specs or scene files, comma separated (repeatable). A spec's
    /// own parameters are comma separated too: an item `KEY=VALUE` (an `=` and no `:`
    /// before it) continues the spec before it, so `cloth,cloth:nx=20,ny=20` is the two
    /// scenes `cloth` and `cloth:nx=20,ny=20`. Specs are rebuilt at each --stiffness
    /// (structural springs; shear and bend keep their ratios), files have every spring set
    /// to it. The `scene` column names each; with several, the charts and every section of
    /// the report come per scene, each from its rows only [default: the ropes of --nodes].
    #[arg(long, value_name = "SPEC,SPEC", conflicts_with = "scene")]
    scenes: Vec<String>,
    /// Simulated time limit per run (s) [default: 60].
    #[arg(long, allow_negative_numbers = true)]
    horizon: Option<f64>,
    /// Kinetic energy below which a run may be at rest (J), absolute; it wins over the scene's own [default: the scene's, min(1e-3 J × S/S_rope, 2 % of the energy its fall releases): exactly 1e-3 J on the study's rope, 1.74e-5 J on the default block; docs/rest-rule.md].
    #[arg(long, allow_negative_numbers = true)]
    rest_threshold: Option<f64>,
    /// How long Ek must stay below the threshold (s) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    settle: Option<f64>,
    /// Length of the reference trajectory (s); 0 skips it [default: 10].
    #[arg(long, allow_negative_numbers = true)]
    reference_window: Option<f64>,
    /// End the reference window where the reference stops being trustworthy: at the first
    /// sample where it and a looser twin (DOP853 rtol and atol × 100, or RK4 at twice its
    /// internal step) differ by more than M metres, so that the trajectory error is
    /// compared only where the reference's own error is ≈ M/99 (DOP853) or M/15 (RK4)
    /// or less — an undamped scene is chaotic, and a reference is predictable only for a
    /// while (docs/accuracy.md). The trajectory_error_window_s column says how long
    /// [default: none, the whole window].
    #[arg(long, value_name = "M")]
    pub reference_agreement: Option<f64>,
    /// Divergence bound F: a run diverges when its energy above the exact equilibrium
    /// exceeds F × (the energy available above it at the start + Σ m·|g|·(extent + 1 m)/10)
    /// [default: 10].
    #[arg(long, allow_negative_numbers = true)]
    blow_up_factor: Option<f64>,
    /// Skip the static-bias column (saves time on large grids).
    #[arg(long)]
    no_static_bias: bool,
    /// Skip the study's base solution (backward Euler, 5 iterations, dt = 0.001 s, run to
    /// rest) and its `error_vs_study_base_*` columns: the costliest part of a context on a
    /// large scene (116 of the 166 s of a sweep of the 10 × 10 and 20 × 20 cloths at
    /// dt = 0.01 s without static bias).
    #[arg(long)]
    no_study_base: bool,
    /// Sweep this one scene file or builder spec (e.g. `cloth:nx=20,ny=20`, see `run
    /// --help`) instead of ropes: the same as `--scenes` with one scene.
    #[arg(long, value_name = "FILE|SPEC")]
    scene: Option<PathBuf>,
    /// Worker threads, at most 256 [default: all cores]. Results do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Output folder for sweep.csv, sweep.json, sweep-cells.jsonl (the rows as they
    /// finish), the charts (PNG, SVG) and report.html/report.md [default: out]. A new
    /// grid first removes the files an earlier sweep wrote there (listed in
    /// .springbench-manifest.json); other files are never touched.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Resume the interrupted sweep in DIR (its output folder): the rows already in
    /// DIR/sweep-cells.jsonl are kept (each must verify against its checksum), only the
    /// other cells run. The grid (flags, file, scene) must be the one it was started with,
    /// or this is an error. `--out DIR --resume DIR` is the same.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Also print the rows as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Skip the charts; report.html and report.md then hold the conclusions and the table
    /// only.
    #[arg(long)]
    no_charts: bool,
    /// Stiffness of the dynamics charts' and the report player's runs (N/m) [default: 1e3
    /// if the grid has it, else its first stiffness].
    #[arg(long, allow_negative_numbers = true)]
    dynamics_stiffness: Option<f64>,
    /// Time step of the dynamics and rest-shape runs (s, or `1/60`, `60fps`) [default: 0.01
    /// if the grid has it, else its middle time step].
    #[arg(long, allow_hyphen_values = true, value_parser = crate::scene_args::parse_dt)]
    dynamics_dt: Option<f64>,
    /// Simulated time shown by the dynamics charts and the player (s) [default: 5].
    #[arg(long, allow_negative_numbers = true)]
    dynamics_seconds: Option<f64>,
    /// Refuse runs of more steps than this (horizon / dt) [default: 1e8].
    #[arg(long, allow_negative_numbers = true)]
    max_steps: Option<f64>,
    /// Refuse runs whose estimated memory exceeds this (GiB), sparse factors' fill-in and
    /// option-sized buffers included [default: 8].
    #[arg(long, allow_negative_numbers = true, value_name = "GiB")]
    max_memory: Option<f64>,
    /// Refuse runs of more work than this: iterations summed over all steps (XPBD's
    /// iterations x substeps, the reference's internal RK4 steps) [default: 1e10].
    #[arg(long, allow_negative_numbers = true)]
    max_work: Option<f64>,
    /// Refuse to start (exit code 2) when the estimate printed before the work (a short
    /// probe of every stage: equilibrium, reference, study base, fixed points, cells,
    /// charts) exceeds this wall time (s); the message names the costly stages and what to
    /// drop. See docs/estimate.md.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub budget: Option<f64>,
    #[arg(long, value_name = "cpu|wall", value_parser = crate::scene_args::parse_cost, help = crate::scene_args::COST_HELP)]
    cost: Option<springbench_core::CostMeasure>,
}

#[derive(Serialize)]
struct SweepJson<'a> {
    grid: &'a SweepGrid,
    scene_file: Option<String>,
    rows: &'a [SweepRow],
}

impl Args {
    /// The grid these flags describe: the study's preset, the sweep file on top, the flags
    /// on top of that — one rule for files, flags and Python ([`GridOverrides::apply`]).
    pub fn grid(&self) -> Result<SweepGrid, Failure> {
        let file = match &self.file {
            Some(path) => {
                let text = springbench_core::input::read_text(path, "sweep file")?;
                GridOverrides::from_toml_str(&text)
                    .map_err(|e| Failure::input(format!("sweep file {}: {e}", path.display())))?
            }
            None => GridOverrides::default(),
        };
        let mut iterations = std::collections::BTreeMap::new();
        for text in &self.iterations {
            let (method, counts) = text
                .split_once('=')
                .ok_or_else(|| Failure::input(format!("--iterations {text}: expected METHOD=N,N,…")))?;
            iterations.insert(method.trim().to_string(), super::parse_counts(text, counts)?);
        }
        // Every scene parsed once, here (a mesh's OBJ and a scene file read now).
        let mut scenes = Vec::new();
        for text in &self.scenes {
            for item in split_scene_list(text).map_err(|e| Failure::input(format!("--scenes {text}: {e}")))? {
                scenes.push(crate::scene_args::parse_spec(&item)?);
            }
        }
        if let Some(scene) = &self.scene {
            let item =
                scene.to_str().ok_or_else(|| Failure::input(format!("--scene {}: not UTF-8", scene.display())))?;
            scenes.push(crate::scene_args::parse_spec(item)?);
        }
        let flags = GridOverrides {
            scenes: (!scenes.is_empty()).then_some(scenes),
            methods: self.methods.clone(),
            iterations: (!iterations.is_empty()).then_some(iterations),
            time_steps: self.dt.clone(),
            stiffnesses: self.stiffness.clone(),
            nodes: self.nodes.clone(),
            horizon: self.horizon,
            rest_threshold: self.rest_threshold,
            settle: self.settle,
            reference_window: self.reference_window,
            reference_agreement: self.reference_agreement,
            static_bias: self.no_static_bias.then_some(false),
            blow_up_factor: self.blow_up_factor,
            study_base: self.no_study_base.then_some(false),
        };
        let mut grid = flags.apply(file.apply(SweepGrid::preset(&self.preset)?));
        grid.limits = crate::scene_args::limits_from(self.max_memory, self.max_steps, self.max_work)?;
        grid.validate(&springbench_core::Methods::builtin())?;
        springbench_core::Limits::check_jobs(self.jobs)?;
        Ok(grid)
    }
}

/// Set by Ctrl-C (SIGINT): no new cell starts.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Runs the plan's missing cells, streaming each row into the side file; the rows of every
/// cell in grid order, or the interruption as a failure that says how to resume.
fn run_streamed(
    args: &Args,
    plan: &SweepPlan,
    out: &OutputDir,
    progress: &(dyn Fn(usize, usize) + Sync),
    steps: std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> Result<Vec<SweepRow>, Failure> {
    let path = out.path(FILE_NAME);
    let (log, mut rows) = match &args.resume {
        Some(_) => CellLog::resume(out, plan)?,
        None => {
            // A new grid: no file of an earlier sweep may look current beside its rows.
            out.start_new_grid()?;
            (CellLog::create(out, plan)?, vec![None; plan.cells.len()])
        }
    };
    let kept = rows.iter().filter(|r| r.is_some()).count();
    if args.resume.is_some() {
        eprintln!("springbench: resuming: {kept} of {} rows already in {}", rows.len(), path.display());
    }
    // The first Ctrl-C stops scheduling; a second one exits at once (the side file is
    // written through line by line, so it still holds every finished row).
    ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\nspringbench: interrupted: letting the running cells finish (Ctrl-C again to stop now)");
    })
    .map_err(|e| Failure::io("cannot install the Ctrl-C handler", e))?;
    let write_error: Mutex<Option<Failure>> = Mutex::new(None);
    let on_row = |cell: &springbench_core::sweep::Cell, row: &SweepRow| {
        if let Err(e) = log.append(cell.index, row) {
            // A row that cannot be kept must not be computed in vain: stop like Ctrl-C.
            write_error.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(e);
            INTERRUPTED.store(true, Ordering::SeqCst);
        }
    };
    let done: Vec<bool> = rows.iter().map(Option::is_some).collect();
    let local = LocalRun {
        jobs: args.jobs,
        done: &done,
        cancel: Some(&INTERRUPTED),
        abort: springbench_core::Cancel::never().counting(steps),
        on_row: &on_row,
        progress,
    };
    let fresh = run_plan(plan, &local, &springbench_core::Methods::builtin())?;
    if let Some(e) = write_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    for (slot, row) in rows.iter_mut().zip(fresh) {
        if row.is_some() {
            *slot = row;
        }
    }
    let have = rows.iter().filter(|r| r.is_some()).count();
    if have < rows.len() {
        return Err(Failure::interrupted(format!(
            "interrupted: {have} of {} rows are in {}; run the same command with --resume {} to finish",
            rows.len(),
            log.path().display(),
            out.dir().display()
        )));
    }
    Ok(rows.into_iter().flatten().collect())
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    let rows = execute(&args, "sweep")?;
    // Last, after every file: a reader closing the pipe early loses nothing but stdout.
    if args.json {
        outln!("{}", serde_json::to_string(&rows).expect("JSON of plain data"));
    }
    Ok(())
}

/// The estimate of a plan: its contexts and cells ([`springbench_core::estimate::probe`])
/// and the charts' runs that the rows will not have recorded (each scene's dynamics traces
/// — the reference and every shown method at the dynamics step and stiffness — and its
/// rest shapes, the same methods' static fixed points): none when the grid has the
/// dynamics step and stiffness, its reference window covers the dynamics seconds and it
/// computes the static bias.
fn estimate(
    args: &Args,
    plan: &SweepPlan,
    options: Option<&crate::charts::ChartOptions>,
) -> Result<springbench_core::estimate::Estimate, Failure> {
    use springbench_core::estimate::{PlannedRun, StageKind, probe, probe_runs};
    let threads = args.jobs.unwrap_or_else(rayon::current_num_threads);
    let methods = springbench_core::Methods::builtin();
    let mut e = probe(plan, &methods, threads)?;
    let Some(options) = options else { return Ok(e) };
    let (k, dt) = (options.dynamics_stiffness, options.dynamics_dt);
    let steps = (options.dynamics_seconds / dt).floor().max(1.0);
    let shown = plan.shown_counts();
    let has_cell = |context: usize, m: &str, n: Option<usize>| {
        plan.cells.iter().any(|c| c.context == context && c.method == m && c.iterations == n && c.time_step == dt)
    };
    for spec in &plan.contexts {
        let recorded_reference =
            spec.settings.reference_window >= options.dynamics_seconds && spec.settings.time_steps.contains(&dt);
        let mut runs = Vec::new();
        if spec.stiffness == k && options.reference && !recorded_reference {
            runs.push(PlannedRun { method: "reference".into(), iterations: None, dt, steps: Some(steps) });
        }
        for (m, n) in &shown {
            let recorded = has_cell(spec.index, m, *n);
            if spec.stiffness == k && !recorded {
                runs.push(PlannedRun { method: m.clone(), iterations: *n, dt, steps: Some(steps) });
            }
            if !(recorded && spec.settings.static_bias) {
                runs.push(PlannedRun { method: m.clone(), iterations: *n, dt, steps: None });
            }
        }
        if !runs.is_empty() {
            let scene = springbench_core::AnyScene::from_toml_str(&spec.scene)?;
            probe_runs(&mut e, StageKind::Charts, &scene, &runs, &methods)?;
        }
    }
    Ok(e)
}

/// A sweep ready to run: its grid, plan, output folder and chart options, and its
/// estimate if one was made ([`prepare`]).
pub(crate) struct Job {
    /// The grid.
    pub grid: SweepGrid,
    /// Its plan.
    pub plan: SweepPlan,
    dir: PathBuf,
    /// The charts' options (advise sets the counts they show: the ones its climb recorded).
    pub options: crate::charts::ChartOptions,
    estimate: Option<springbench_core::estimate::Estimate>,
}

/// Everything before the rows: the grid, its plan and folder checked; with `estimated`,
/// the estimate printed and `--budget` applied (a job whose rows come from elsewhere, e.g.
/// advise's climb, skips the probe).
pub(crate) fn prepare(args: &Args, command: &str, estimated: bool) -> Result<Job, Failure> {
    let grid = args.grid()?;
    // Checked before the sweep runs, with the flag's name.
    for (name, v) in [
        ("--dynamics-stiffness", args.dynamics_stiffness),
        ("--dynamics-dt", args.dynamics_dt),
        ("--dynamics-seconds", args.dynamics_seconds),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v > 0.0)
        {
            return Err(Failure::input(format!("{name} {v}: must be finite and > 0")));
        }
    }
    let scenes = grid.scene_axis();
    let mut plan = SweepPlan::with_scenes(&grid, &scenes, &springbench_core::Methods::builtin())?;
    let dir = output_folder(args)?;
    // A resume needs the folder it was started in: none is created for it.
    if args.resume.is_some() && !dir.is_dir() {
        return Err(Failure::input(format!(
            "--resume {}: no such folder (was the sweep started there?)",
            dir.display()
        )));
    }
    // The charts and the report. Dynamics at the study's k = 1e3 and dt = 0.01 when the
    // grid has them, otherwise at its first stiffness and middle time step.
    let k = if grid.stiffnesses.contains(&1e3) { 1e3 } else { grid.stiffnesses[0] };
    let dt = if grid.time_steps.contains(&0.01) { 0.01 } else { grid.time_steps[grid.time_steps.len() / 2] };
    let options = crate::charts::ChartOptions {
        dynamics_stiffness: args.dynamics_stiffness.unwrap_or(k),
        dynamics_dt: args.dynamics_dt.unwrap_or(dt),
        dynamics_seconds: args.dynamics_seconds.unwrap_or(5.0),
        scene: None,
        scenes: scenes.clone(),
        limits: grid.limits,
        reference: grid.reference_window > 0.0,
        cost: args.cost.unwrap_or_default(),
        shown: plan.shown_counts(),
    };
    // The rows record what the charts, the report and its player draw, so that these
    // draw the sweep's own runs instead of making them again.
    if !args.no_charts {
        plan.record(springbench_core::recording::RecordingSpec {
            stiffness: options.dynamics_stiffness,
            time_step: options.dynamics_dt,
            seconds: options.dynamics_seconds,
            shown: options.shown.clone(),
            frames: true,
        })?;
    }
    // Before any work: the estimate, and --budget.
    let estimate = if estimated {
        let estimate = estimate(args, &plan, (!args.no_charts).then_some(&options))?;
        crate::estimate::print(command, &estimate);
        crate::estimate::check_budget(command, &estimate, args.budget)?;
        Some(estimate)
    } else {
        None
    };
    Ok(Job { grid, plan, dir, options, estimate })
}

/// The sweep of `args` with its charts and report (what `sweep` does but print JSON),
/// its estimate printed and `--budget` applied first; `command` names it in messages.
pub fn execute(args: &Args, command: &str) -> Result<Vec<SweepRow>, Failure> {
    let job = prepare(args, command, true)?;
    let (plan, dir) = (&job.plan, &job.dir);
    let estimate = job.estimate.clone().expect("estimated above");
    let out = OutputDir::open(dir, "sweep")?;
    let mut sweep_part = estimate.clone();
    sweep_part.stages.retain(|s| s.kind != StageKind::Charts);
    // Redrawn every 200 ms: a context (its reference, its study base) takes long and ticks
    // once at its end, so a bar drawn only on ticks sat at "1/38" for the whole of it.
    let contexts = plan.contexts.len();
    let bar = crate::output::progress_bar(&format!(
        "{{spinner}} {command} {{bar:30}} {{pos}}/{{len}} ({contexts} context{} then {} runs; est. {}), \
         {{elapsed}} elapsed{{msg}}",
        if contexts == 1 { "" } else { "s" },
        plan.cells.len(),
        crate::estimate::seconds(sweep_part.wall_s())
    ));
    if let Some(bar) = &bar {
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
    }
    // The steps every run has taken (the contexts' reference and study base included),
    // shown beside the bar: a long context is seen moving.
    let steps = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let follower = crate::estimate::follow_steps(bar.as_ref(), steps.clone(), None);
    let start = Instant::now();
    let progress = |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    };
    let rows = run_streamed(args, plan, &out, &progress, steps);
    drop(follower);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let rows = rows?;
    write_evidence(args, &job, &out, &rows, start.elapsed().as_secs_f64())?;
    Ok(rows)
}

/// Keeps rows that were computed elsewhere (advise's climb, in `job`'s grid order) as a
/// sweep of `job` would: the side file (so that `--resume` with the same flags finds
/// every cell done), then [`write_evidence`].
pub(crate) fn keep_rows(args: &Args, job: &Job, rows: &[SweepRow], seconds: f64) -> Result<(), Failure> {
    if rows.len() != job.plan.cells.len() {
        return Err(Failure::input(format!(
            "{} rows for a plan of {} cells (internal: advise's rows must be its sweep's)",
            rows.len(),
            job.plan.cells.len()
        )));
    }
    let out = OutputDir::open(&job.dir, "sweep")?;
    out.start_new_grid()?;
    let log = CellLog::create(&out, &job.plan)?;
    for (cell, row) in job.plan.cells.iter().zip(rows) {
        log.append(cell.index, row)?;
    }
    write_evidence(args, job, &out, rows, seconds)
}

/// The files of a sweep's rows (in grid order): sweep.csv, sweep.json, the charts and
/// the report; stale files of an earlier grid removed. `seconds`: how long the rows took.
fn write_evidence(args: &Args, job: &Job, out: &OutputDir, rows: &[SweepRow], seconds: f64) -> Result<(), Failure> {
    let (grid, mut options) = (&job.grid, job.options.clone());
    let rows = rows.to_vec();
    // A resumed sweep may hold rows of an older log without cpu_s.
    options.cost = springbench_core::CostMeasure::resolve(args.cost, &rows)?;
    let options = &options;
    out.write("sweep.csv", &csv_bytes(&rows)?)?;
    let json = SweepJson { grid, scene_file: args.scene.as_ref().map(|p| p.display().to_string()), rows: &rows };
    out.write("sweep.json", &json_bytes(&json))?;
    eprintln!(
        "springbench: {} runs in {seconds:.1} s; wrote {} and {}",
        rows.len(),
        out.path("sweep.csv").display(),
        out.path("sweep.json").display()
    );
    let charts = if args.no_charts {
        None
    } else {
        let spin = crate::estimate::spinner(
            "charts",
            job.estimate.as_ref().and_then(|e| e.stage(StageKind::Charts)).map(|s| s.seconds),
        );
        // The convergence studies once, by core, after the rows; the charts draw them.
        let charts = super::chart::convergence_studies(&rows, options)
            .and_then(|studies| crate::charts::render_all(&rows, &studies, out, options));
        if let Some(s) = &spin {
            s.finish_and_clear();
        }
        Some(charts?)
    };
    let source = out.path("sweep.csv").display().to_string();
    let dynamics = (!args.no_charts).then_some(options);
    super::report::write_report(&rows, charts.as_deref(), out, &source, None, dynamics, options.cost)?;
    eprintln!(
        "springbench: wrote {}report.html and report.md to {}",
        charts.as_ref().map_or(String::new(), |c| format!("{} charts (PNG and SVG), ", c.len())),
        out.dir().display()
    );
    out.remove_stale()?;
    Ok(())
}

/// The output folder: --resume's, or --out's (default `out`); both naming one folder
/// (`--out X --resume X`, what a user types) is fine, two different ones an error.
fn output_folder(args: &Args) -> Result<PathBuf, Failure> {
    let same = |a: &Path, b: &Path| {
        a == b || matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
    };
    match (&args.out, &args.resume) {
        (Some(out), Some(resume)) if !same(out, resume) => Err(Failure::input(format!(
            "--out {} and --resume {} name different folders: a sweep resumes in the folder it was started in \
             (give --resume DIR alone)",
            out.display(),
            resume.display()
        ))),
        (_, Some(resume)) => Ok(resume.clone()),
        (Some(out), None) => Ok(out.clone()),
        (None, None) => Ok(PathBuf::from("out")),
    }
}

#[cfg(test)]
mod tests {
    use clap::{CommandFactory, Parser};
    use springbench_core::sweep::{GridOverrides, SweepGrid};

    #[derive(Parser)]
    struct Sweep {
        #[command(flatten)]
        args: super::Args,
    }

    /// Flags that set one grid field, for every field of the grid.
    const ONE_FIELD: &[(&str, &[&str])] = &[
        ("methods", &["--methods", "xpbd"]),
        ("iterations", &["--iterations", "pbd=7"]),
        ("time_steps", &["--dt", "1/50"]),
        ("stiffnesses", &["--stiffness", "5e3"]),
        ("nodes", &["--nodes", "12"]),
        ("scenes", &["--scenes", "cloth:nx=3,ny=3"]),
        ("horizon", &["--horizon", "7"]),
        ("rest_threshold", &["--rest-threshold", "0.002"]),
        ("settle", &["--settle", "0.5"]),
        ("reference_window", &["--reference-window", "3"]),
        ("reference_agreement", &["--reference-agreement", "0.01"]),
        ("static_bias", &["--no-static-bias"]),
        ("blow_up_factor", &["--blow-up-factor", "20"]),
        ("study_base", &["--no-study-base"]),
    ];

    fn fields(grid: &SweepGrid) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(grid).unwrap() {
            serde_json::Value::Object(m) => m,
            other => panic!("{other}"),
        }
    }

    /// Every field of the grid has a flag that sets it, and the `--file` help names it.
    #[test]
    fn every_grid_field_has_a_flag() {
        let names: Vec<&str> = ONE_FIELD.iter().map(|(f, _)| *f).collect();
        assert_eq!(names, GridOverrides::FIELDS, "a grid field without a flag here");
        let base = fields(&SweepGrid::default());
        for (field, flags) in ONE_FIELD {
            let sweep = Sweep::try_parse_from(std::iter::once("sweep").chain(flags.iter().copied())).unwrap();
            let grid = fields(&sweep.args.grid().unwrap());
            assert_ne!(grid.get(*field), base.get(*field), "{flags:?} did not set {field}");
            let companions = GridOverrides::companions(field);
            for (name, value) in &base {
                if name != field && !companions.contains(&name.as_str()) {
                    assert_eq!(grid.get(name), Some(value), "{flags:?} changed {name}");
                }
            }
        }
        let command = Sweep::command();
        let help = command.get_arguments().find(|a| a.get_id() == "file").unwrap().get_help().unwrap().to_string();
        for field in GridOverrides::FIELDS {
            assert!(help.contains(field), "--file's help does not name {field}: {help}");
        }
    }
}
