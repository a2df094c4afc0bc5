//! `springbench advise`: which method for my scene? The sweep that answers it (every
//! method at a ladder of iteration budgets, the reference, the fixed points), run through
//! `sweep` itself, and its ranked answer ([`springbench_core::advise`], docs/advise.md).

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args as ClapArgs, Parser};
use serde::Serialize;
use springbench_core::advise::{Advice, Failure as Fails, LADDER, Question, methods, rank};

use crate::Failure;

/// Answer "which method for this scene, time step and stiffness, for the best accuracy per
/// millisecond?": runs every method (the extended preset's: the study's, the accelerated
/// local/global variants, VBD, quasi-Newton) at the iteration budgets 1, 2, 5, 10, 20, 50,
/// 100, with the reference and the static fixed points, through the same code as `sweep`
/// (its estimate first, `--budget` applied), and prints for each accuracy measure
/// (static_bias_max_m, error_max_m) the cheapest method and iteration count that reaches
/// the target, its cost per step and per simulated second, its numerical damping, and the
/// methods that fail. The evidence (sweep.csv, charts, report) goes to --out; the equivalent
/// `springbench sweep` command is printed.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench advise --scene cloth:nx=15,ny=15 --dt 1/60 --stiffness 1e4\n  \
    springbench advise --scene rope --dt 0.01 --stiffness 1e3 --accuracy 1e-4 --json\n  \
    springbench advise --scene cloth:nx=30,ny=30 --dt 60fps --stiffness 1e4 --budget 180 --out out/cloth")]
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
}

/// The `springbench sweep` arguments that run the question (without the program name).
fn sweep_arguments(args: &Args, q: &Question, out: &std::path::Path) -> Vec<String> {
    let list = methods();
    let mut v: Vec<String> = vec![
        "sweep".into(),
        "--scene".into(),
        q.scene.clone(),
        "--dt".into(),
        format!("{}", q.dt),
        "--stiffness".into(),
        format!("{:e}", q.stiffness),
        "--methods".into(),
        list.iter().map(|(m, _)| m.as_str()).collect::<Vec<_>>().join(","),
    ];
    let ladder = LADDER.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(",");
    for (m, counts) in &list {
        if counts.is_some() {
            v.push("--iterations".into());
            v.push(format!("{m}={ladder}"));
        }
    }
    // The study's base solution answers none of the measures: not computed.
    v.push("--no-study-base".into());
    if let Some(w) = args.reference_window {
        v.extend(["--reference-window".into(), format!("{w}")]);
    }
    if args.no_charts {
        v.push("--no-charts".into());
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
                out.push(format!(
                    "  answer: {} — {:.2e} m, {} per step, {} per simulated second (wall), {}",
                    label(&c.method, c.iterations),
                    c.value_m,
                    ms(c.wall_per_step_s),
                    ms(c.wall_per_simulated_s),
                    damping
                ));
                for c in a.ranked.iter().skip(1) {
                    out.push(format!(
                        "  then:   {} — {:.2e} m, {} per simulated second",
                        label(&c.method, c.iterations),
                        c.value_m,
                        ms(c.wall_per_simulated_s)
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
    let q = Question { scene: args.scene.clone(), dt: args.dt, stiffness: args.stiffness, accuracy: args.accuracy };
    if !(q.accuracy.is_finite() && q.accuracy > 0.0) {
        return Err(Failure::input(format!("--accuracy {}: must be finite and > 0 (m)", q.accuracy)));
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out/advise"));
    let argv = sweep_arguments(&args, &q, &out);
    let line = format!("springbench {}", argv.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" "));
    let parsed = SweepCommand::try_parse_from(std::iter::once("springbench".to_string()).chain(argv.iter().cloned()))
        .map_err(|e| Failure::input(format!("advise: {e}")))?;
    let SweepOnly::Sweep(mut sweep) = parsed.command;
    sweep.budget = args.budget;
    eprintln!("springbench: advise runs: {line}");
    let rows = super::sweep::execute(&sweep, "advise")?;
    let advice = rank(&rows, q.accuracy);
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        let doc = AdviseJson {
            question: &q,
            sweep_arguments: &argv,
            sweep_command: &line,
            out: out.display().to_string(),
            wall_s,
            advice: &advice,
        };
        outln!("{}", serde_json::to_string_pretty(&doc).expect("JSON of plain data"));
    } else {
        for l in answer_lines(&q, &advice) {
            outln!("{l}");
        }
        outln!("evidence: {} (sweep.csv, charts, report.html)", out.display());
        outln!("the same answer from: {line}");
        outln!("advise took {:.1} s", wall_s);
    }
    Ok(())
}
