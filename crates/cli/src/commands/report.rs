//! `springbench report`: one self-contained `report.html` and a `report.md` with the
//! charts, the study's conclusions checked against the sweep, and the table.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args as ClapArgs;
use springbench_core::conclusions::{
    CLEAR_RATIO, Check, Conclusion, DAMPING_MARGIN, DYNAMICS_MARGIN, LITTLE_ERROR_M, REJECT_FRACTION, RESOLUTION_M,
    SUPPORT_FRACTION, StaticMeasure, Verdict, check_all, check_all_with, damping_targets, default_measure, fmt_axis,
};
use springbench_core::sweep::SweepRow;
use springbench_core::{AccuracyMeasure, CostMeasure, Methods, OutcomeKind};

use super::chart::DynamicsArgs;
use crate::Failure;
use crate::charts::{Chart, read_sweep};
use crate::html::{base64, esc};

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
// Shared pieces

/// The accuracies the report asks for: an absolute one and a fraction of the sag.
const TARGET_ABSOLUTE_M: f64 = 1e-3;
const TARGET_SAG_FRACTION: f64 = 0.01;

/// "Which method reaches a given accuracy in the least wall time?", once per accuracy
/// measure ([`AccuracyMeasure::ALL`]), each table reading its measure only: per stiffness
/// and time step, among the runs the measure ranks ([`AccuracyMeasure::ranks`]), the
/// cheapest whose error under the measure is within 1 mm, and within 1 % of the sag (the
/// exact equilibrium's largest vertical displacement from the initial shape). Markdown
/// and HTML.
fn fastest_section(
    rows: &[SweepRow],
    options: Option<&crate::charts::ChartOptions>,
    peers: &Peers,
    cost: CostMeasure,
) -> (String, String) {
    let mut md = String::from(
        "## Fastest to a given accuracy\n\nOne table per accuracy measure, each reading that measure only. Per \
         stiffness and time step: of the runs the measure ranks, the cheapest whose error under that measure is within \
         the target.\n\n",
    );
    let mut html = String::from(
        "<h2 id=\"fastest\">Fastest to a given accuracy</h2>\n<p class=\"small\">One table per accuracy measure, each \
         reading that measure only. Per stiffness and time step: of the runs the measure ranks, the cheapest whose error \
         under that measure is within the target.</p>\n",
    );
    let scenes = by_scene(rows);
    if scenes.len() == 1 {
        let (m, h) = fastest_table(rows, options, peers, cost);
        md += &m;
        html += &h;
    } else {
        for (scene, of_scene) in &scenes {
            let (m, h) = fastest_table(of_scene, options, peers, cost);
            let _ = write!(md, "### Scene `{scene}`\n\n{m}");
            let _ =
                write!(html, "<h3 id=\"fastest-{}\">Scene <code>{}</code></h3>\n{h}", esc(&slug(scene)), esc(scene));
        }
    }
    (md, html)
}

/// Which runs a measure's table ranks and what it costs them, in one sentence, and the
/// cost column's header and value.
fn fastest_rule(measure: AccuracyMeasure, cost: CostMeasure) -> (String, String) {
    let (time, total, per_simulated) = match cost {
        CostMeasure::Wall => ("wall time", "wall_s", "wall_per_simulated_s"),
        CostMeasure::Cpu => ("CPU time", "cpu_s", "cpu_per_simulated_s"),
    };
    let word = cost.seconds().trim_end_matches(" s");
    match measure {
        AccuracyMeasure::Static => (
            format!(
                "the runs that did not diverge, by their {time} to rest or to the horizon (`{total}`, this machine, \
                 this sweep)"
            ),
            format!("{word} (s)"),
        ),
        AccuracyMeasure::Final => (
            format!("the runs that came to rest, by their {time} (`{total}`, this machine, this sweep)"),
            format!("{word} (s)"),
        ),
        AccuracyMeasure::Trajectory => (
            format!(
                "the runs that did not diverge, the reference itself left out (0 by construction), by their {time} \
                 per simulated second (`{per_simulated}`: the error is over the same window for all, so the cost \
                 of simulating it, not of reaching rest)"
            ),
            format!("{word} per simulated s (s/s)"),
        ),
    }
}

/// The cost [`fastest_rule`] ranks by (s or s/s; NaN when the row has none).
fn fastest_cost(measure: AccuracyMeasure, cost: CostMeasure, r: &SweepRow) -> f64 {
    match measure {
        AccuracyMeasure::Static | AccuracyMeasure::Final => cost.total(r),
        AccuracyMeasure::Trajectory => cost.per_simulated(r),
    }
    .unwrap_or(f64::NAN)
}

/// The tables of [`fastest_section`] for the rows of one scene (its sag is that scene's),
/// one per accuracy measure.
fn fastest_table(
    rows: &[SweepRow],
    options: Option<&crate::charts::ChartOptions>,
    peers: &Peers,
    cost: CostMeasure,
) -> (String, String) {
    let (mut md, mut html) = (String::new(), String::new());
    for measure in AccuracyMeasure::ALL {
        let (rule, _) = fastest_rule(measure, cost);
        let name = measure.name();
        let _ = write!(md, "**By {name}** (`{}`): {}; of {rule}.\n\n", measure.column(), measure.explain());
        let _ = writeln!(
            html,
            "<p><b>By {}</b> (<code>{}</code>): {}; of {}.</p>",
            esc(name),
            measure.column(),
            esc(measure.explain()),
            esc(&rule)
        );
        let (m, h) = fastest_measure_table(rows, options, measure, peers, cost);
        md += &m;
        html += &h;
    }
    (md, html)
}

/// One measure's table of [`fastest_table`].
fn fastest_measure_table(
    rows: &[SweepRow],
    options: Option<&crate::charts::ChartOptions>,
    measure: AccuracyMeasure,
    peers: &Peers,
    cost_measure: CostMeasure,
) -> (String, String) {
    use springbench_core::analysis::fastest_within;
    let (_, cost_header) = fastest_rule(measure, cost_measure);
    let cost = |r: &SweepRow| fastest_cost(measure, cost_measure, r);
    let default = crate::charts::ChartOptions::default();
    let options = options.unwrap_or(&default);
    let mut dts: Vec<f64> = rows.iter().map(|r| r.time_step_s).collect();
    dts.sort_by(|a, b| b.total_cmp(a));
    dts.dedup();
    let mut md = format!(
        "| k (N/m) | dt (s) | target (m) | fastest | {} (m) | {cost_header} | runs within |\n|---|---|---|---|---|---|---|\n",
        measure.name()
    );
    let mut html = format!(
        "<table><tr><th>k (N/m)</th><th>dt (s)</th><th>target (m)</th><th>fastest</th><th>{} (m)</th><th>{}</th>\
         <th>runs within</th></tr>\n",
        esc(measure.name()),
        esc(&cost_header)
    );
    for k in crate::charts::stiffnesses(rows) {
        let sag = crate::charts::dynamics::scene_at(rows, options, k).ok().and_then(|scene| match scene {
            springbench_core::AnyScene::Planar(s) => sag_of(&s),
            springbench_core::AnyScene::Spatial(s) => sag_of(&s),
        });
        let mut targets = vec![(TARGET_ABSOLUTE_M, "1 mm".to_string())];
        if let Some(sag) = sag {
            targets.push((TARGET_SAG_FRACTION * sag, format!("1 % of the sag {sag:.4} m")));
        }
        for &dt in &dts {
            let candidates: Vec<&SweepRow> =
                rows.iter().filter(|r| r.stiffness_n_per_m == k && r.time_step_s == dt && measure.ranks(r)).collect();
            for (tolerance, what) in &targets {
                let within = candidates.iter().filter(|r| measure.value(r).is_some_and(|e| e <= *tolerance)).count();
                let cells = match fastest_within(&candidates, measure, *tolerance, cost) {
                    Some(i) => {
                        let r = candidates[i];
                        [
                            peers.mark(&r.method, crate::charts::series_label(&r.method, r.iterations)),
                            format!("{:.2e}", measure.value(r).unwrap_or(f64::NAN)),
                            format!("{:.2e}", cost(r)),
                        ]
                    }
                    None => ["none".to_string(), "-".to_string(), "-".to_string()],
                };
                let row = [
                    crate::charts::short(k),
                    crate::charts::short(dt),
                    format!("{tolerance:.2e} ({what})"),
                    cells[0].clone(),
                    cells[1].clone(),
                    cells[2].clone(),
                    format!("{within} of {}", candidates.len()),
                ];
                let _ = writeln!(md, "| {} |", row.join(" | "));
                let _ = writeln!(
                    html,
                    "<tr>{}</tr>",
                    row.iter().map(|c| format!("<td>{}</td>", esc(c))).collect::<String>()
                );
            }
        }
    }
    md.push('\n');
    html.push_str("</table>\n");
    (md, html)
}

/// The exact equilibrium's largest vertical drop from the initial shape (m).
fn sag_of<const D: usize>(scene: &springbench_core::Scene<D>) -> Option<f64> {
    let exact = springbench_core::equilibrium(scene).ok()?;
    let initial = scene.initial_positions();
    let sag = exact.positions.iter().zip(&initial).map(|(p, q)| q[1] - p[1]).fold(0.0, f64::max);
    (sag > 0.0).then_some(sag)
}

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
        StaticMeasure::ALL.iter().map(|&m| check_all_with(rows, m, &Methods::builtin())).collect();
    (0..per[0].len()).map(|i| (per[0][i].number, per.iter().map(|c| c[i].verdict).collect())).collect()
}

// ---------------------------------------------------------------------------------------
// Markdown

/// The conclusions section of the report, as Markdown.
///
/// With several scenes, a part per scene (a `###` heading each), its conclusions checked
/// on its rows only.
pub fn conclusions_markdown(rows: &[SweepRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## The study's conclusions, checked\n");
    let scenes = by_scene(rows);
    if scenes.len() == 1 {
        s += &conclusions_markdown_of(rows, "###");
    } else {
        let _ = writeln!(s, "{PER_SCENE}\n");
        for (i, (scene, of_scene)) in scenes.iter().enumerate() {
            if i > 0 {
                s.push('\n');
            }
            let _ = writeln!(s, "### Scene `{scene}`\n");
            s += &conclusions_markdown_of(of_scene, "####");
        }
    }
    s
}

/// The conclusions of `rows` (one scene), each under a heading of level `heading`.
fn conclusions_markdown_of(rows: &[SweepRow], heading: &str) -> String {
    let measure = default_measure(rows);
    let conclusions = check_all(rows, &Methods::builtin());
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Static accuracy is read from `{}` ({}): {}. {}\n",
        measure.column(),
        measure.describe(),
        measure.explain(),
        rules_text()
    );
    for c in &conclusions {
        let _ = writeln!(s, "{heading} {}. {} — “{}”\n", c.number, verdict_mark(c.verdict), c.study);
        let _ = writeln!(s, "{}\n", c.why);
        for check in &c.checks {
            let _ = writeln!(
                s,
                "- **{}: {}** ({} comparisons agree{}) — {}.",
                check.claim,
                check.verdict.label(),
                check.tally(),
                if check.excluded > 0 { format!(", {} not counted", check.excluded) } else { String::new() },
                check.rule
            );
            let (lines, rest) = sample(check, 3);
            for l in lines {
                let _ = writeln!(s, "  - {l}");
            }
            if rest > 0 {
                let _ = writeln!(s, "  - … {rest} more (all in report.html)");
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "Verdicts with each static measure (the checks that read one):\n");
    let _ = writeln!(s, "| conclusion | {} |", StaticMeasure::ALL.map(|m| format!("`{}`", m.column())).join(" | "));
    let _ = writeln!(s, "|---|---|---|---|");
    for (n, v) in robustness(rows) {
        let _ = writeln!(s, "| {n} | {} |", v.iter().map(|v| v.label()).collect::<Vec<_>>().join(" | "));
    }
    s
}

fn markdown(rows: &[SweepRow], charts: Option<&[Chart]>, source: &str, peers: &Peers, cost: CostMeasure) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# springbench report\n");
    let _ = writeln!(s, "From `{source}`. {}\n", summary(rows).join("; "));
    if let Some(line) = peers.header() {
        let _ = writeln!(s, "{line}\n");
    }
    s += &conclusions_markdown(rows);
    let _ = writeln!(s);
    s += &damping_markdown(rows);
    if let Some(charts) = charts {
        let _ = writeln!(s, "## Charts\n");
        for c in charts {
            let _ = writeln!(s, "### {}\n", c.title);
            let _ = writeln!(s, "![{}]({}.png)\n", c.title, c.stem);
            let _ = writeln!(s, "{} (SVG: `{}.svg`)\n", c.caption, c.stem);
        }
    }
    let scenes = by_scene(rows);
    let _ = writeln!(s, "## Diverged runs\n");
    if scenes.len() == 1 {
        s += &diverged_markdown(rows, peers);
    } else {
        for (scene, of_scene) in &scenes {
            let _ = writeln!(s, "### Scene `{scene}`\n");
            s += &diverged_markdown(of_scene, peers);
        }
    }
    let _ = writeln!(s, "## Table\n");
    let _ = writeln!(s, "Selected columns; every column is in `sweep.csv`.\n");
    if scenes.len() == 1 {
        s += &table_markdown(rows, peers, cost);
    } else {
        for (i, (scene, of_scene)) in scenes.iter().enumerate() {
            if i > 0 {
                s.push('\n');
            }
            let _ = writeln!(s, "### Scene `{scene}`\n");
            s += &table_markdown(of_scene, peers, cost);
        }
    }
    s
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

/// The damping-target section of report.md (empty for a table without the modal columns).
fn damping_markdown(rows: &[SweepRow]) -> String {
    let lines = damping_lines(rows);
    if lines.is_empty() {
        return String::new();
    }
    let mut s = String::new();
    let _ = writeln!(s, "## Damping against its target\n\n{DAMPING_RULE}\n");
    for l in lines {
        let _ = writeln!(s, "- {l}");
    }
    let _ = writeln!(s);
    s
}

/// The diverged runs of `rows` (one scene), a Markdown list.
fn diverged_markdown(rows: &[SweepRow], peers: &Peers) -> String {
    let mut s = String::new();
    let diverged: Vec<&SweepRow> = rows.iter().filter(|r| r.outcome == OutcomeKind::Diverged).collect();
    if diverged.is_empty() {
        let _ = writeln!(s, "None.\n");
    } else {
        for r in diverged {
            let _ = writeln!(
                s,
                "- {}: {}",
                peers.mark(&r.method, crate::charts::diverged_label(r)),
                r.divergence.as_ref().map_or("diverged".to_string(), |d| d.to_string())
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// The table of `rows` (one scene), Markdown.
fn table_markdown(rows: &[SweepRow], peers: &Peers, cost: CostMeasure) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| {} |", table_header(cost).join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(TABLE_HEADER.len()));
    for r in rows {
        let _ = writeln!(s, "| {} |", table_row(r, peers, cost).join(" | "));
    }
    s
}

// ---------------------------------------------------------------------------------------
// HTML

/// The report's style sheet (stability.html uses it too, so the pages look alike).
pub(crate) const CSS: &str = "body{font-family:system-ui,-apple-system,'DejaVu Sans',sans-serif;max-width:1400px;margin:2em auto;\
padding:0 1em;color:#222;line-height:1.45}h1,h2{border-bottom:1px solid #ddd;padding-bottom:.2em}\
.v{font-weight:bold;padding:.1em .45em;border-radius:4px;color:#fff;font-size:.85em}\
.supported{background:#1b7f3b}.not-supported{background:#b3261e}.mixed{background:#b36b00}.untested{background:#777}\
.why{font-size:1.05em}details{margin:.2em 0 .6em 1.2em}summary{cursor:pointer;color:#333}\
li.ev{font-family:ui-monospace,monospace;font-size:.85em;list-style:none}table{border-collapse:collapse;font-size:.8em}\
td,th{border:1px solid #ddd;padding:.2em .45em;text-align:right}td:first-child,th{text-align:left}\
th{background:#f4f4f4;position:sticky;top:0}tr.diverged td{background:#fdecea}\
figure{margin:1.5em 0}figure img{max-width:100%;border:1px solid #eee}figcaption{color:#555;font-size:.9em}\
.small{color:#555;font-size:.9em}";

fn verdict_class(v: Verdict) -> &'static str {
    match v {
        Verdict::Supported => "supported",
        Verdict::NotSupported => "not-supported",
        Verdict::Mixed => "mixed",
        Verdict::Untested => "untested",
    }
}

fn badge(v: Verdict) -> String {
    format!("<span class=\"v {}\">{}</span>", verdict_class(v), esc(verdict_mark(v)))
}

#[allow(clippy::too_many_arguments)] // the report's independent inputs, as write_report_with
fn html(
    rows: &[SweepRow],
    charts: Option<&[Chart]>,
    dir: &Path,
    source: &str,
    player: Option<&str>,
    stability: bool,
    peers: &Peers,
    cost: CostMeasure,
) -> Result<String, Failure> {
    let scenes = by_scene(rows);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>springbench report</title>\
         <style>{CSS}{}</style></head><body>\n<h1>springbench report</h1>\n<p class=\"small\" id=\"run-info\">{}</p>\n\
         <p class=\"small\">From <code>{}</code>. {}</p>",
        crate::player::CSS,
        esc(&crate::player::header_line()),
        esc(source),
        esc(&summary(rows).join("; "))
    );
    if let Some(line) = peers.header() {
        let _ = writeln!(s, "<p class=\"small\" id=\"peers\">{}</p>", esc(&line));
    }
    // The table of contents: every section has an anchor.
    let mut toc = vec![("conclusions", "The study's conclusions, checked")];
    if player.is_some() {
        toc.push(("dynamics", "Dynamics (player)"));
    }
    if charts.is_some() {
        toc.push(("charts", "Charts"));
    }
    toc.insert(1, ("fastest", "Fastest to a given accuracy"));
    toc.extend([("diverged", "Diverged runs"), ("table", "Table")]);
    if stability {
        toc.push(("stability", "Stability"));
    }
    let _ = writeln!(
        s,
        "<nav id=\"toc\"><b>Contents</b><ol>{}</ol></nav>",
        toc.iter().map(|(id, t)| format!("<li><a href=\"#{id}\">{}</a></li>", esc(t))).collect::<String>()
    );
    let _ = writeln!(s, "<h2 id=\"conclusions\">The study's conclusions, checked</h2>");
    if scenes.len() == 1 {
        s += &conclusions_html(rows, "h3");
    } else {
        let _ = writeln!(s, "<p>{}</p>", esc(PER_SCENE));
        for (scene, of_scene) in &scenes {
            let _ = writeln!(s, "<h3 id=\"conclusions-{}\">Scene <code>{}</code></h3>", esc(&slug(scene)), esc(scene));
            s += &conclusions_html(of_scene, "h4");
        }
    }
    let damping = damping_lines(rows);
    if !damping.is_empty() {
        let _ = writeln!(s, "<h2 id=\"damping\">Damping against its target</h2>\n<p>{}</p>\n<ul>", esc(DAMPING_RULE));
        for line in damping {
            let _ = writeln!(s, "<li>{}</li>", esc(&line));
        }
        let _ = writeln!(s, "</ul>");
    }
    if let Some(player) = player {
        s += player;
    }
    if let Some(charts) = charts {
        let _ = writeln!(s, "<h2 id=\"charts\">Charts</h2>");
        for c in charts {
            let path = c.png(dir);
            let bytes =
                std::fs::read(&path).map_err(|e| Failure::io(&format!("cannot read chart {}", path.display()), e))?;
            // No caption under the image: every chart draws its notes itself.
            let _ = writeln!(
                s,
                "<figure id=\"{}\"><img alt=\"{}\" src=\"data:image/png;base64,{}\"></figure>",
                esc(&c.stem),
                esc(&c.title),
                base64(&bytes)
            );
        }
    }
    let _ = writeln!(s, "<h2 id=\"diverged\">Diverged runs</h2>");
    if scenes.len() == 1 {
        s += &diverged_html(rows, peers);
    } else {
        for (scene, of_scene) in &scenes {
            let _ = writeln!(s, "<h3 id=\"diverged-{}\">Scene <code>{}</code></h3>", esc(&slug(scene)), esc(scene));
            s += &diverged_html(of_scene, peers);
        }
    }
    let _ = write!(
        s,
        "<h2 id=\"table\">Table</h2>\n<p class=\"small\">Selected columns; every column is in <code>sweep.csv</code>. \
         Click a column's header to sort by it (again to reverse); type to keep the rows that contain every word.</p>\n"
    );
    if scenes.len() == 1 {
        s += &table_html(rows, "", peers, cost);
    } else {
        for (scene, of_scene) in &scenes {
            let id = slug(scene);
            let _ = writeln!(s, "<h3 id=\"table-{}\">Scene <code>{}</code></h3>", esc(&id), esc(scene));
            s += &table_html(of_scene, &format!("-{id}"), peers, cost);
        }
    }
    let _ = writeln!(s, "</body></html>");
    Ok(s)
}

/// The conclusions of `rows` (one scene) as HTML, each under a heading `heading` (`h3`).
fn conclusions_html(rows: &[SweepRow], heading: &str) -> String {
    let measure = default_measure(rows);
    let conclusions = check_all(rows, &Methods::builtin());
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<p class=\"small\">Static accuracy is read from <code>{}</code> ({}): {}. {}</p>",
        measure.column(),
        esc(measure.describe()),
        esc(measure.explain()),
        esc(&rules_text())
    );
    for c in &conclusions {
        let _ = writeln!(
            s,
            "<{heading}>{}. {} “{}”</{heading}>\n<p class=\"why\">{}</p>\n<ul>",
            c.number,
            badge(c.verdict),
            esc(c.study),
            esc(&c.why)
        );
        for check in &c.checks {
            let _ = writeln!(
                s,
                "<li>{} <b>{}</b> ({} comparisons agree{}) — <span class=\"small\">{}</span>\n<details><summary>{} comparisons</summary><ul>",
                badge(check.verdict),
                esc(&check.claim),
                esc(&check.tally()),
                if check.excluded > 0 { format!(", {} not counted", check.excluded) } else { String::new() },
                esc(&check.rule),
                check.evidence.len()
            );
            for e in &check.evidence {
                let _ = writeln!(s, "<li class=\"ev\">{} {}</li>", evidence_mark(e.agrees), esc(&e.text));
            }
            let _ = writeln!(s, "</ul></details></li>");
        }
        let _ = writeln!(s, "</ul>");
    }
    let _ = write!(
        s,
        "<p>Verdicts with each static measure (the checks that read one):</p>\n<table><tr><th>conclusion</th>"
    );
    for m in StaticMeasure::ALL {
        let _ = write!(s, "<th><code>{}</code></th>", m.column());
    }
    let _ = writeln!(s, "</tr>");
    for (n, v) in robustness(rows) {
        let _ = writeln!(
            s,
            "<tr><td>{n}</td>{}</tr>",
            v.iter().map(|v| format!("<td>{}</td>", badge(*v))).collect::<String>()
        );
    }
    let _ = writeln!(s, "</table>");
    s
}

/// The diverged runs of `rows` (one scene) as HTML.
fn diverged_html(rows: &[SweepRow], peers: &Peers) -> String {
    let mut s = String::new();
    let diverged: Vec<&SweepRow> = rows.iter().filter(|r| r.outcome == OutcomeKind::Diverged).collect();
    if diverged.is_empty() {
        let _ = writeln!(s, "<p>None.</p>");
    } else {
        let _ = writeln!(s, "<ul>");
        for r in diverged {
            let _ = writeln!(
                s,
                "<li>{}: {}</li>",
                esc(&peers.mark(&r.method, crate::charts::diverged_label(r))),
                esc(&r.divergence.as_ref().map_or("diverged".to_string(), |d| d.to_string()))
            );
        }
        let _ = writeln!(s, "</ul>");
    }
    s
}

/// The sortable, filterable table of `rows` (one scene) with its filter box and script;
/// `suffix` keeps the element ids of several tables apart (empty for one).
fn table_html(rows: &[SweepRow], suffix: &str, peers: &Peers, cost: CostMeasure) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<p><input id=\"table-filter{suffix}\" type=\"search\" placeholder=\"filter rows, e.g. xpbd diverged\" size=\"40\"></p>\n\
         <div class=\"scroll\"><table id=\"sweep-table{suffix}\" class=\"sortable\"><thead><tr>"
    );
    for h in table_header(cost) {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    let _ = writeln!(s, "</tr></thead><tbody>");
    for r in rows {
        let class = match (r.outcome == OutcomeKind::Diverged, peers.is_peer(&r.method)) {
            (true, true) => " class=\"diverged peer\"",
            (true, false) => " class=\"diverged\"",
            (false, true) => " class=\"peer\"",
            (false, false) => "",
        };
        let _ = writeln!(
            s,
            "<tr{class}>{}</tr>",
            table_row(r, peers, cost).iter().map(|c| format!("<td>{}</td>", esc(c))).collect::<String>()
        );
    }
    // The script finds its table and filter box by id: each table gets its own copy.
    let script = crate::player::TABLE_JS
        .replace("'sweep-table'", &format!("'sweep-table{suffix}'"))
        .replace("'table-filter'", &format!("'table-filter{suffix}'"));
    let _ = writeln!(s, "</tbody></table></div>\n<script>{script}</script>");
    s
}

// ---------------------------------------------------------------------------------------
// Peers

/// One peer method of a sweep table: another project's solver run by the Python
/// package's `springbench.peers` (e.g. `pypbd-xpbd`, `newton-vbd`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Peer {
    /// The method name its rows carry.
    pub method: String,
    /// Its package versions, as the `peer` column has them (`pyPBD 2.2.2`).
    pub versions: String,
    /// The precision it runs in (`precision` column: `float64`, `float32`), empty if absent.
    pub precision: String,
}

/// The peer methods of a sweep table, in first-appearance order. A table written by
/// `python -m springbench sweep` (or `springbench.sweep`) with peers has a `peer` column
/// (the peer's package versions, empty on our rows) and a `precision` column, which
/// [`SweepRow`] does not hold (the CLI's own sweep.csv has neither): the report reads them
/// here, marks each peer's rows "(peer)" and names the versions in its header.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Peers(pub Vec<Peer>);

impl Peers {
    /// The peers of the table at `path` (already read into `rows`, row for row).
    pub fn read(path: &Path, rows: &[SweepRow]) -> Result<Self, Failure> {
        let text = springbench_core::input::read_text(path, "sweep table")?;
        Self::from_csv(&text, rows).map_err(|e| Failure::input(format!("sweep table {}: {e}", path.display())))
    }

    /// The peers of a sweep table's CSV text, whose rows are `rows`. A table without a
    /// `peer` column has none. A method must be a peer on all its rows (with one version
    /// string) or on none: the error names the row, the method and both values.
    pub fn from_csv(text: &str, rows: &[SweepRow]) -> Result<Self, String> {
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let header = reader.headers().map_err(|e| e.to_string())?.clone();
        let column = |name: &str| header.iter().position(|h| h == name);
        let Some(peer_column) = column("peer") else {
            return Ok(Self::default());
        };
        let precision_column = column("precision");
        // Every method's value, by the first row that named it: (method, versions, precision, row).
        let mut seen: Vec<(String, String, String, usize)> = Vec::new();
        for (i, record) in reader.records().enumerate() {
            let record = record.map_err(|e| e.to_string())?;
            let Some(row) = rows.get(i) else {
                return Err(format!("row {} has no sweep row (the table changed while read)", i + 1));
            };
            let versions = record.get(peer_column).unwrap_or_default().trim().to_string();
            let precision = precision_column.and_then(|c| record.get(c)).unwrap_or_default().trim().to_string();
            match seen.iter().find(|(m, ..)| *m == row.method) {
                Some((m, v, _, first)) if *v != versions => {
                    return Err(format!(
                        "row {}: method `{m}` has peer = {versions:?}, but row {} has peer = {v:?} (one method, one \
                         peer version)",
                        i + 1,
                        first + 1
                    ));
                }
                Some(_) => {}
                None => seen.push((row.method.clone(), versions, precision, i)),
            }
        }
        Ok(Self(
            seen.into_iter()
                .filter(|(_, v, ..)| !v.is_empty())
                .map(|(method, versions, precision, _)| Peer { method, versions, precision })
                .collect(),
        ))
    }

    /// The rows of `rows` that are not a peer's (what the charts and the player re-run).
    pub fn ours(&self, rows: &[SweepRow]) -> Vec<SweepRow> {
        rows.iter().filter(|r| !self.is_peer(&r.method)).cloned().collect()
    }

    /// Whether `method` is one of the peers.
    pub fn is_peer(&self, method: &str) -> bool {
        self.0.iter().any(|p| p.method == method)
    }

    /// `label` (naming `method`'s run) with " (peer)" appended when `method` is a peer.
    fn mark(&self, method: &str, label: String) -> String {
        if self.is_peer(method) { format!("{label} (peer)") } else { label }
    }

    /// The header line naming each peer's versions and precision; `None` without peers.
    fn header(&self) -> Option<String> {
        if self.0.is_empty() {
            return None;
        }
        let list: Vec<String> = self
            .0
            .iter()
            .map(|p| {
                if p.precision.is_empty() {
                    format!("{}: {}", p.method, p.versions)
                } else {
                    format!("{}: {}, {}", p.method, p.versions, p.precision)
                }
            })
            .collect();
        Some(format!(
            "Peers (other projects' solvers run by springbench.peers in our run loop, marked \"(peer)\"): {}.",
            list.join("; ")
        ))
    }
}
