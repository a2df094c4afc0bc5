//! `springbench report`: one self-contained `report.html` and a `report.md` with the
//! charts, the study's conclusions checked against the sweep, and the table.
//!
//! Here: the command, [`write_report`] and the pieces both formats share (the per-scene
//! split, the summary line, the table's columns, the verdicts' marks, the damping lines);
//! `markdown.rs` writes report.md, `html.rs` report.html (and the style sheet
//! stability.html reuses), `fastest.rs` the fastest-to-accuracy tables of both, and
//! `peers.rs` reads and marks the peer rows of a Python sweep's table.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use springbench_core::conclusions::{
    CLEAR_RATIO, Check, Conclusion, DAMPING_MARGIN, DYNAMICS_MARGIN, LITTLE_ERROR_M, REJECT_FRACTION, RESOLUTION_M,
    SUPPORT_FRACTION, StaticMeasure, Verdict, check_all_with, damping_targets, fmt_axis,
};
use springbench_core::sweep::SweepRow;
use springbench_core::{CostMeasure, OutcomeKind};

use super::chart::DynamicsArgs;
use crate::Failure;
use crate::charts::{Chart, read_sweep};

mod fastest;
mod html;
mod markdown;
mod peers;

pub use peers::Peers;

use fastest::fastest_section;
pub(crate) use html::CSS;
use html::html;
use markdown::markdown;

/// Write `report.html` (self-contained: charts embedded as base64 PNG) and `report.md`
/// (referencing the PNGs next to it) for a sweep table: the charts, the study's
/// conclusions (docs/STUDY.md §6) each marked supported / not supported / mixed with the
/// numbers that decide it, and the table. With several scenes (the `scene` column), the
/// conclusions, the fastest-to-accuracy table, the diverged runs and the table come per
/// scene, each computed from that scene's rows only. Peer rows (other projects' solvers
/// swept by the Python package, [`Peers`]) are marked "(peer)", their versions in the header.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench report out/sweep.csv --out out\n  \
    springbench report out/sweep.csv --out report --no-charts\n  \
    springbench report out/sweep.csv --stability out/stability/stability.csv --out out")]
pub struct Args {
    /// The sweep table (`sweep.csv` written by `springbench sweep`, or by `python -m
    /// springbench sweep`, whose peer rows, e.g. pypbd-xpbd, are marked "(peer)" with their
    /// package versions in the header: its `peer` and `precision` columns).
    #[arg(value_name = "SWEEP.csv")]
    pub csv: PathBuf,
    /// Output folder for the report and its charts.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Write the report without charts (conclusions and table only).
    #[arg(long)]
    pub no_charts: bool,
    /// Add a "Stability" section from this `stability.csv` (from `springbench stability`).
    #[arg(long, value_name = "STABILITY.csv")]
    pub stability: Option<PathBuf>,
    #[command(flatten)]
    pub dynamics: DynamicsArgs,
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    args.dynamics.options()?;
    let rows = read_sweep(&args.csv)?;
    let mut options = args.dynamics.options_for(&rows)?;
    let peers = Peers::read(&args.csv, &rows)?;
    // A peer may work outside the threads springbench measures (pyPBD in its own process):
    // its CPU time would be too small, so a table with peers ranks by wall time unless asked.
    if args.dynamics.cost.is_none() && !peers.0.is_empty() {
        options.cost = CostMeasure::Wall;
    }
    // The charts re-run methods by name, which the CLI cannot do for a peer: they draw ours.
    let ours = peers.ours(&rows);
    // Before any work: the estimate (of the charts: the rest is reading and writing), and
    // --budget.
    let e = if args.no_charts {
        let e = springbench_core::estimate::Estimate::new(1);
        crate::estimate::preflight("report", &e, args.dynamics.budget, &crate::estimate::default_remedy)?;
        e
    } else {
        super::chart::preflight("report", &ours, &options, args.dynamics.budget, Some("--no-charts"))?
    };
    let out = crate::output::OutputDir::open(&args.out, "report")?;
    let charts = if args.no_charts {
        None
    } else {
        Some(super::chart::render_with_progress("report", &ours, &out, &options, &e)?)
    };
    let stability = match &args.stability {
        Some(path) => {
            let rows = super::stability_report::read(path)?;
            let maps = if args.no_charts { Vec::new() } else { crate::charts::stability::render(&rows, &out)? };
            Some(super::stability_report::section(&rows, &maps, &args.out)?)
        }
        None => None,
    };
    let dynamics = (!args.no_charts).then_some(&options);
    let source = args.csv.display().to_string();
    let cost = options.cost;
    write_report_with(&rows, &peers, charts.as_deref(), &out, &source, stability.as_ref(), dynamics, cost)?;
    eprintln!(
        "springbench: wrote {} and {}{}",
        args.out.join("report.html").display(),
        args.out.join("report.md").display(),
        charts.map_or(String::new(), |c| format!(" with {} charts", c.len()))
    );
    out.remove_stale()?;
    Ok(())
}

/// Writes `report.md` and `report.html` into `out` (charts, if any, already there);
/// with `dynamics`, report.html gets the player of the dynamics runs.
pub fn write_report(
    rows: &[SweepRow],
    charts: Option<&[Chart]>,
    out: &crate::output::OutputDir,
    source: &str,
    stability: Option<&super::stability_report::Section>,
    dynamics: Option<&crate::charts::ChartOptions>,
    cost: CostMeasure,
) -> Result<(), Failure> {
    write_report_with(rows, &Peers::default(), charts, out, source, stability, dynamics, cost)
}

/// [`write_report`] for a table with peer rows: they are marked "(peer)" wherever a
/// method is named, and the peers' package versions go in the header. `cost` is the time
/// the fastest-to-accuracy tables rank and the table of runs shows.
#[allow(clippy::too_many_arguments)] // the report's independent inputs
pub fn write_report_with(
    rows: &[SweepRow],
    peers: &Peers,
    charts: Option<&[Chart]>,
    out: &crate::output::OutputDir,
    source: &str,
    stability: Option<&super::stability_report::Section>,
    dynamics: Option<&crate::charts::ChartOptions>,
    cost: CostMeasure,
) -> Result<(), Failure> {
    let fastest = fastest_section(rows, dynamics, peers, cost);
    let mut md = markdown(rows, charts, source, peers, cost);
    // The fastest-to-accuracy answer goes before the charts (after the conclusions).
    let at = md.find("## Charts").or_else(|| md.find("## Diverged runs")).unwrap_or(md.len());
    md.insert_str(at, &fastest.0);
    // The header line goes under the title.
    let title_end = md.find('\n').map_or(md.len(), |i| i + 1);
    md.insert_str(title_end, &format!("\n{}\n", crate::player::header_line()));
    let player = dynamics.map(|d| crate::player::player(&peers.ours(rows), d)).transpose()?;
    let mut html = html(rows, charts, out.dir(), source, player.as_deref(), stability.is_some(), peers, cost)?;
    let at = html.find("<h2 id=\"charts\">").or_else(|| html.find("<h2 id=\"diverged\">")).unwrap_or(html.len());
    html.insert_str(at, &fastest.1);
    if let Some(section) = stability {
        md += "\n";
        md += &section.markdown;
        let end = html.rfind("</body>").unwrap_or(html.len());
        html.insert_str(end, &format!("<div id=\"stability\">{}</div>", section.html));
    }
    out.write("report.md", md.as_bytes())?;
    out.write("report.html", html.as_bytes())?;
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Shared pieces (the Markdown and HTML parts both use them)

/// The rows of each scene ([`crate::charts::scene_label`]), scenes in first-appearance
/// order: with several, every section of the report is per scene, computed from that
/// scene's rows only (one scene's report is the same as before scenes existed).
fn by_scene(rows: &[SweepRow]) -> Vec<(String, Vec<SweepRow>)> {
    let mut out: Vec<(String, Vec<SweepRow>)> = Vec::new();
    for r in rows {
        let scene = crate::charts::scene_label(r);
        match out.iter_mut().find(|(s, _)| *s == scene) {
            Some((_, of)) => of.push(r.clone()),
            None => out.push((scene, vec![r.clone()])),
        }
    }
    out
}

/// A scene name as part of an HTML id: `cloth:nx=20,ny=20` → `cloth-nx20-ny20`.
fn slug(scene: &str) -> String {
    crate::charts::slug(scene)
}

/// What a report of several scenes says before its per-scene parts.
const PER_SCENE: &str = "Per scene: each scene's part is computed from that scene's rows only.";

fn verdict_mark(v: Verdict) -> &'static str {
    match v {
        Verdict::Supported => "SUPPORTED",
        Verdict::NotSupported => "NOT SUPPORTED",
        Verdict::Mixed => "MIXED",
        Verdict::Untested => "NOT TESTED",
    }
}

fn evidence_mark(a: Option<bool>) -> &'static str {
    match a {
        Some(true) => "✓",
        Some(false) => "✗",
        None => "–",
    }
}

fn summary(rows: &[SweepRow]) -> Vec<String> {
    let mut methods: Vec<&str> = Vec::new();
    let mut ks: Vec<f64> = Vec::new();
    let mut dts: Vec<f64> = Vec::new();
    let mut nodes: Vec<usize> = Vec::new();
    let mut scenes: Vec<String> = Vec::new();
    for r in rows {
        let scene = crate::charts::scene_label(r);
        if !scenes.contains(&scene) {
            scenes.push(scene);
        }
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
        if !ks.contains(&r.stiffness_n_per_m) {
            ks.push(r.stiffness_n_per_m);
        }
        if !dts.contains(&r.time_step_s) {
            dts.push(r.time_step_s);
        }
        if !nodes.contains(&r.nodes) {
            nodes.push(r.nodes);
        }
    }
    let f = |v: &[f64]| v.iter().map(|x| crate::charts::short(*x)).collect::<Vec<_>>().join(", ");
    let count = |o: OutcomeKind| rows.iter().filter(|r| r.outcome == o).count();
    vec![
        format!("{} runs: methods {}", rows.len(), methods.join(", ")),
        format!(
            "stiffness {} N/m; dt {} s; {} nodes; scene{} {}",
            f(&ks),
            f(&dts),
            nodes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", "),
            if scenes.len() > 1 { "s" } else { "" },
            scenes.join("; ")
        ),
        format!(
            "outcomes: {} at rest, {} at the horizon, {} diverged",
            count(OutcomeKind::Rest),
            count(OutcomeKind::Horizon),
            count(OutcomeKind::Diverged)
        ),
    ]
}

fn rules_text() -> String {
    format!(
        "Two errors differ clearly when the larger is at least {CLEAR_RATIO}× the smaller and more than {RESOLUTION_M:e} m \
         apart (dynamic errors: more than {DYNAMICS_MARGIN}; energy lost per oscillation: more than {DAMPING_MARGIN}); \
         a diverged run has infinite error; \"little error\" is within {LITTLE_ERROR_M:e} m of backward Euler. A claim \
         is supported when at least {:.0} % of its comparisons agree, not supported at {:.0} % or less, mixed in \
         between; a conclusion is supported (not supported) when all its claims are. The rules are code: \
         springbench_core::conclusions.",
        SUPPORT_FRACTION * 100.0,
        REJECT_FRACTION * 100.0
    )
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| if x == 0.0 { "0".into() } else { format!("{x:.3e}") })
}

/// The header of the table of runs; its last column is the cost's per simulated second
/// (`wall_per_simulated_s` or `cpu_per_simulated_s`).
fn table_header(cost: CostMeasure) -> [&'static str; 13] {
    let mut h = TABLE_HEADER;
    h[12] = cost.per_simulated_column();
    h
}

const TABLE_HEADER: [&str; 13] = [
    "method",
    "iterations",
    "time_step_s",
    "stiffness_n_per_m",
    "outcome",
    "error_max_m",
    "error_vs_study_base_max_m",
    "static_bias_max_m",
    "period_error",
    "ek_first_peak_error",
    "energy_loss_per_oscillation",
    "time_to_rest_s",
    "wall_per_simulated_s",
];

fn table_row(r: &SweepRow, peers: &Peers, cost: CostMeasure) -> [String; 13] {
    [
        peers.mark(&r.method, r.method.clone()),
        r.iterations.map_or(String::new(), |n| n.to_string()),
        crate::charts::short(r.time_step_s),
        crate::charts::short(r.stiffness_n_per_m),
        match r.diverged_at_s {
            Some(t) => format!("diverged at {t:.3} s"),
            None => r.outcome.to_string(),
        },
        opt(r.error_max_m),
        opt(r.error_vs_study_base_max_m),
        opt(r.static_bias_max_m),
        opt(r.period_error),
        opt(r.ek_first_peak_error),
        opt(r.energy_loss_per_oscillation),
        r.time_to_rest_s.map_or(String::new(), |t| format!("{t:.3}")),
        cost.per_simulated(r).map_or(String::new(), |c| format!("{c:.2e}")),
    ]
}

/// Up to `n` evidence lines of each kind, disagreements first.
fn sample(check: &Check, n: usize) -> (Vec<String>, usize) {
    let mut out = Vec::new();
    for want in [Some(false), Some(true), None] {
        out.extend(
            check
                .evidence
                .iter()
                .filter(|e| e.agrees == want)
                .take(n)
                .map(|e| format!("{} {}", evidence_mark(e.agrees), e.text)),
        );
    }
    let rest = check.evidence.len() - out.len();
    (out, rest)
}

fn robustness(rows: &[SweepRow]) -> Vec<(usize, Vec<Verdict>)> {
    let per: Vec<Vec<Conclusion>> =
        StaticMeasure::ALL.iter().map(|&m| check_all_with(rows, m, &springbench_core::Methods::builtin())).collect();
    (0..per[0].len()).map(|i| (per[0][i].number, per.iter().map(|c| c[i].verdict).collect())).collect()
}

/// How the damping verdict is decided (docs/modal-damping.md).
const DAMPING_RULE: &str = "Which methods give the lowest mode the damping ratio the scene asks for \
     (damping_ratio_target_mode1, linear modal theory), within 10 % of it (|ζ₁| ≤ 1e-3 for an undamped scene), at \
     which time steps: the measured damping_ratio_mode1 of each run (docs/modal-damping.md).";

/// One line per (scene, stiffness) of the damping-target verdict, the misses listed.
fn damping_lines(rows: &[SweepRow]) -> Vec<String> {
    let several = by_scene(rows).len() > 1;
    damping_targets(rows)
        .iter()
        .map(|t| {
            let misses: Vec<String> = t
                .rows
                .iter()
                .flat_map(|r| {
                    r.misses.iter().map(move |(dt, z)| format!("{} dt {} ζ₁ = {z:.3}", r.label, fmt_axis(*dt)))
                })
                .collect();
            format!(
                "{}k = {} N/m, {}.{}",
                if several { format!("`{}` ", t.scene) } else { String::new() },
                fmt_axis(t.stiffness),
                t.sentence(),
                if misses.is_empty() { String::new() } else { format!(" Misses: {}.", misses.join("; ")) }
            )
        })
        .collect()
}
