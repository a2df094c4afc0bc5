//! `springbench advise`: which method for my scene? The sweep that answers it (every
//! method at a ladder of iteration budgets, the reference, the fixed points), run through
//! `sweep` itself, and its ranked answer ([`springbench_core::advise`], docs/advise.md).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::{Args as ClapArgs, Parser};
use serde::Serialize;
use springbench_core::advise::{
    AGREEMENT_OF_TARGET, Advice, Failure as Fails, LADDER, MethodClimb, Question, Stop, climb, methods, rank_by,
};
use springbench_core::sweep::SweepRow;

use crate::Failure;

/// Answer "which method for this scene, time step and stiffness, for the best accuracy per
/// millisecond?": climbs every method (the extended preset's: the study's, the accelerated
/// local/global variants, VBD, quasi-Newton) up the iteration budgets 1, 2, 5, 10, 20, 50,
/// 100 until more iterations cannot change its answer (every measure reached the target,
/// or every measure not reached stopped changing), with the reference and the static fixed
/// points, through the same code as `sweep` (the estimate of the whole ladder first,
/// `--budget` applied), and prints for each accuracy measure (static_bias_max_m,
/// error_max_m, trajectory_error_max_m) the cheapest method and iteration count that
/// reaches the target, its cost per step and per simulated second, its numerical damping,
/// and the methods that fail. The trajectory error is compared only while the reference is
/// trustworthy to the target (--reference-agreement of sweep, set to the target). The
/// evidence (sweep.csv, charts, report) goes to --out; the equivalent `springbench sweep`
/// command (the iteration counts actually run) is printed.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench advise --scene cloth:nx=15,ny=15 --dt 1/60 --stiffness 1e4\n  \
    springbench advise --scene rope --dt 0.01 --stiffness 1e3 --accuracy 1e-4 --json\n  \
    springbench advise --scene cloth:nx=30,ny=30 --dt 60fps --stiffness 1e4 --budget 900 --out out/cloth")]
pub struct Args {
    /// The scene: a builder spec (`cloth:nx=30,ny=30`, `rope`, `block:n=3`) or a scene file.
    #[arg(long, value_name = "FILE|SPEC")]
    scene: String,
    /// Time step: seconds (`0.01`), a fraction (`1/60`) or a frame rate (`60fps`).
    #[arg(long, value_parser = crate::scene_args::parse_dt)]
    dt: f64,
    /// Structural spring stiffness (N/m).
    #[arg(long)]
    stiffness: f64,
    /// Accuracy target (m) for every measure [default: 1e-3].
    #[arg(long, default_value_t = springbench_core::advise::DEFAULT_ACCURACY)]
    accuracy: f64,
    /// Refuse to start (exit code 2) when the estimate exceeds this wall time (s).
    #[arg(long, value_name = "SECONDS")]
    budget: Option<f64>,
    /// Length of the reference trajectory (s); 0 skips it [default: 10].
    #[arg(long)]
    reference_window: Option<f64>,
    /// Skip the charts (the report then holds the conclusions and the table only).
    #[arg(long)]
    no_charts: bool,
    /// Worker threads [default: all cores]. Results do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Output folder of the evidence: sweep.csv, sweep.json, charts, report [default:
    /// out/advise].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the answer as JSON on stdout (schema: docs/advise.md).
    #[arg(long)]
    json: bool,
    #[arg(long, value_name = "cpu|wall", value_parser = crate::scene_args::parse_cost, help = crate::scene_args::COST_HELP)]
    cost: Option<springbench_core::CostMeasure>,
}

/// The `springbench sweep` arguments that run the question (without the program name),
/// each iterative method at `counts` (its rungs run) or, if not listed, every rung of
/// the ladder.
fn sweep_arguments(
    args: &Args,
    q: &Question,
    out: &std::path::Path,
    counts: Option<&BTreeMap<String, Vec<usize>>>,
) -> Vec<String> {
    let list = methods();
    let mut v: Vec<String> = vec![
        "sweep".into(),
        "--scene".into(),
        q.scene.to_string(),
        "--dt".into(),
        springbench_core::units::fmt_time_step_arg(q.dt),
        "--stiffness".into(),
        format!("{:e}", q.stiffness),
        "--methods".into(),
        list.iter().map(|(m, _)| m.as_str()).collect::<Vec<_>>().join(","),
    ];
    let join = |c: &[usize]| c.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(",");
    for (m, ladder) in &list {
        if ladder.is_some() {
            let run = counts.and_then(|c| c.get(m)).map_or(LADDER, |c| c.as_slice());
            v.push("--iterations".into());
            v.push(format!("{m}={}", join(run)));
        }
    }
    // The study's base solution answers none of the measures: not computed.
    v.push("--no-study-base".into());
    if let Some(w) = args.reference_window {
        v.extend(["--reference-window".into(), format!("{w}")]);
    }
    // The trajectory error only where the reference is trustworthy to the target.
    if args.reference_window != Some(0.0) {
        v.extend(["--reference-agreement".into(), format!("{:e}", AGREEMENT_OF_TARGET * q.accuracy)]);
    }
    if args.no_charts {
        v.push("--no-charts".into());
    }
    if let Some(c) = args.cost {
        v.extend(["--cost".into(), c.key().into()]);
    }
    if let Some(j) = args.jobs {
        v.extend(["--jobs".into(), j.to_string()]);
    }
    v.extend(["--out".into(), out.display().to_string()]);
    v
}

/// A shell word: quoted when it holds anything but safe characters.
fn shell_word(w: &str) -> String {
    if !w.is_empty() && w.chars().all(|c| c.is_ascii_alphanumeric() || "-_.,:=/+".contains(c)) {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', "'\\''"))
    }
}

#[derive(Parser)]
struct SweepCommand {
    #[command(subcommand)]
    command: SweepOnly,
}

#[derive(clap::Subcommand)]
enum SweepOnly {
    Sweep(super::sweep::Args),
}

/// The `--json` document (docs/advise.md).
#[derive(Serialize)]
struct AdviseJson<'a> {
    question: &'a Question,
    /// The equivalent sweep, as arguments after `springbench`.
    sweep_arguments: &'a [String],
    /// The same as one shell line.
    sweep_command: &'a str,
    /// The evidence folder.
    out: String,
    /// Wall time of the whole advise (s).
    wall_s: f64,
    /// Each method's climb of the ladder: the counts run and why it stopped.
    ladder: &'a [MethodClimb],
    advice: &'a Advice,
}

fn ms(s: f64) -> String {
    let v = s * 1e3;
    if v < 0.01 {
        format!("{v:.1e} ms")
    } else if v < 10.0 {
        format!("{v:.3} ms")
    } else {
        format!("{v:.0} ms")
    }
}

fn label(method: &str, iterations: Option<usize>) -> String {
    match iterations {
        Some(n) => format!("{method} × {n} it"),
        None => method.to_string(),
    }
}

/// The answer as text lines.
fn answer_lines(q: &Question, advice: &Advice) -> Vec<String> {
    let mut out = vec![format!(
        "springbench advise: {}, dt {} s, k {:e} N/m, target {:e} m",
        q.scene,
        crate::charts::short(q.dt),
        q.stiffness,
        q.accuracy
    )];
    for a in &advice.answers {
        out.push(format!("{} ≤ {:e} m:", a.column, a.target_m));
        match a.ranked.first() {
            Some(c) => {
                let damping = match c.numerical_damping_mode1 {
                    Some(z) => format!("numerical damping of mode 1 {z:+.3}"),
                    None if advice.damping_measured => "numerical damping of mode 1 not fitted for this run".into(),
                    None => "numerical damping not measured (no modal analysis of this scene)".into(),
                };
                // The cost ranked, per simulated second, and the wall time per step beside it.
                let per_simulated = |c: &springbench_core::advise::Candidate| match advice.cost {
                    springbench_core::CostMeasure::Cpu => c.cpu_per_simulated_s.map_or("-".to_string(), ms),
                    springbench_core::CostMeasure::Wall => ms(c.wall_per_simulated_s),
                };
                out.push(format!(
                    "  answer: {} — {:.2e} m, {} per step (wall), {} per simulated second ({}), {}",
                    label(&c.method, c.iterations),
                    c.value_m,
                    ms(c.wall_per_step_s),
                    per_simulated(c),
                    advice.cost.seconds().trim_end_matches(" s"),
                    damping
                ));
                for c in a.ranked.iter().skip(1) {
                    out.push(format!(
                        "  then:   {} — {:.2e} m, {} per simulated second ({})",
                        label(&c.method, c.iterations),
                        c.value_m,
                        per_simulated(c),
                        advice.cost.seconds().trim_end_matches(" s")
                    ));
                }
            }
            None => out.push("  answer: no method reaches the target".into()),
        }
        for f in &a.failures {
            let why = match &f.failure {
                Fails::Diverges => "diverges at every iteration count".to_string(),
                Fails::NeverRests => "never comes to rest".to_string(),
                Fails::AboveTarget { best_m, iterations } => match iterations {
                    Some(n) => format!("stays above the target (best {best_m:.2e} m, at {n} it)"),
                    None => format!("stays above the target ({best_m:.2e} m)"),
                },
                Fails::Undefined => format!("no {} (e.g. its fixed point did not converge)", a.column),
            };
            out.push(format!("  fails:  {}: {why}", f.method));
        }
    }
    out
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    let start = Instant::now();
    let q = Question {
        scene: crate::scene_args::parse_spec(&args.scene)?,
        dt: args.dt,
        stiffness: args.stiffness,
        accuracy: args.accuracy,
    };
    if !(q.accuracy.is_finite() && q.accuracy > 0.0) {
        return Err(Failure::input(format!("--accuracy {}: must be finite and > 0 (m)", q.accuracy)));
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out/advise"));
    // The whole ladder: its estimate (an upper bound: the climb stops early) and --budget.
    let mut ladder = parse_sweep(&sweep_arguments(&args, &q, &out, None))?;
    ladder.budget = args.budget;
    eprintln!(
        "springbench: advise: estimate of the whole ladder (each method stops climbing where more iterations cannot change its answer):"
    );
    let job = super::sweep::prepare(&ladder, "advise", true)?;
    let climbing = Instant::now();
    let done = AtomicUsize::new(0);
    let bar = crate::output::progress_bar(&format!(
        "{{spinner}} advise: climbing the ladder ({} runs at most) {{msg}}, {{elapsed}} elapsed",
        job.plan.cells.len()
    ));
    if let Some(bar) = &bar {
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
    }
    let on_row = |_: &SweepRow| {
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(bar) = &bar {
            bar.set_message(format!("{n} runs done"));
        }
    };
    let climbed = climb(&job.plan, q.accuracy, args.jobs, &springbench_core::Cancel::never(), &on_row);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let climbed = climbed?;
    let counts = climbed.counts();
    // The sweep of the rungs run: its rows are the climb's, written as it writes them.
    let argv = sweep_arguments(&args, &q, &out, Some(&counts));
    let line = format!("springbench {}", argv.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" "));
    let sweep = parse_sweep(&argv)?;
    let mut reduced = super::sweep::prepare(&sweep, "advise", false)?;
    let rows = in_plan_order(&reduced.plan, climbed.rows)?;
    reduced.options.shown = shown_after_climb(&job.options.shown, &rows);
    super::sweep::keep_rows(&sweep, &reduced, &rows, climbing.elapsed().as_secs_f64())?;
    let advice = rank_by(&rows, q.accuracy, springbench_core::CostMeasure::resolve(args.cost, &rows)?);
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        let doc = AdviseJson {
            question: &q,
            sweep_arguments: &argv,
            sweep_command: &line,
            out: out.display().to_string(),
            wall_s,
            ladder: &climbed.climbs,
            advice: &advice,
        };
        outln!("{}", serde_json::to_string_pretty(&doc).expect("JSON of plain data"));
    } else {
        for l in answer_lines(&q, &advice) {
            outln!("{l}");
        }
        outln!("{}", ladder_line(&climbed.climbs, rows.len()));
        outln!("evidence: {} (sweep.csv, charts, report.html)", out.display());
        outln!("the same answer from: {line}");
        outln!("advise took {:.1} s", wall_s);
    }
    Ok(())
}

/// The counts the charts show: the ones the ladder recorded (its middle rung), where the
/// climb reached them; else the method's highest rung run (made again for the charts).
fn shown_after_climb(recorded: &[(String, Option<usize>)], rows: &[SweepRow]) -> Vec<(String, Option<usize>)> {
    recorded
        .iter()
        .map(|(m, n)| {
            let of = || rows.iter().filter(|r| r.method == *m);
            if of().any(|r| r.iterations == *n) {
                (m.clone(), *n)
            } else {
                (m.clone(), of().filter_map(|r| r.iterations).max().or(*n))
            }
        })
        .collect()
}

/// The `sweep` arguments parsed as `springbench sweep` parses them.
fn parse_sweep(argv: &[String]) -> Result<super::sweep::Args, Failure> {
    let parsed = SweepCommand::try_parse_from(std::iter::once("springbench".to_string()).chain(argv.iter().cloned()))
        .map_err(|e| Failure::input(format!("advise: {e}")))?;
    let SweepOnly::Sweep(sweep) = parsed.command;
    Ok(sweep)
}

/// The climb's rows in the order of `plan` (the sweep of the rungs run), matched by
/// (method, iterations, time step, stiffness, scene).
fn in_plan_order(plan: &springbench_core::sweep::SweepPlan, rows: Vec<SweepRow>) -> Result<Vec<SweepRow>, Failure> {
    let mut rows: Vec<Option<SweepRow>> = rows.into_iter().map(Some).collect();
    plan.cells
        .iter()
        .map(|c| {
            rows.iter_mut()
                .find(|r| {
                    r.as_ref().is_some_and(|r| {
                        r.method == c.method
                            && r.iterations == c.iterations
                            && r.time_step_s == c.time_step
                            && r.stiffness_n_per_m == c.stiffness
                            && r.scene == c.scene
                    })
                })
                .and_then(Option::take)
                .ok_or_else(|| {
                    Failure::input(format!(
                        "internal: no climbed row for {} at {:?} iterations (the printed sweep would not reproduce it)",
                        c.method, c.iterations
                    ))
                })
        })
        .collect()
}

/// One line on how far each method climbed.
fn ladder_line(climbs: &[MethodClimb], rows: usize) -> String {
    let top = LADDER.last().copied().unwrap_or(0);
    let parts: Vec<String> = climbs
        .iter()
        .filter_map(|c| {
            let last = *c.counts.last()?;
            let why = match c.stop {
                Stop::Reached => "every measure reached",
                Stop::Settled => "the rest settled",
                Stop::Top => "top",
            };
            Some(format!("{} to {last}{}", c.method, if last == top { String::new() } else { format!(" ({why})") }))
        })
        .collect();
    format!("ladder: {rows} runs; {}", parts.join(", "))
}
