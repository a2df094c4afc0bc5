//! `report.md`: the report as Markdown (the PNGs linked, not embedded).

use std::fmt::Write as _;

use springbench_core::conclusions::{StaticMeasure, check_all, default_measure};
use springbench_core::sweep::SweepRow;
use springbench_core::{CostMeasure, OutcomeKind};

use super::{
    DAMPING_RULE, PER_SCENE, Peers, TABLE_HEADER, by_scene, damping_lines, robustness, rules_text, sample, summary,
    table_header, table_row, verdict_mark,
};
use crate::charts::Chart;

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
    let conclusions = check_all(rows, &springbench_core::Methods::builtin());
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

pub(super) fn markdown(
    rows: &[SweepRow],
    charts: Option<&[Chart]>,
    source: &str,
    peers: &Peers,
    cost: CostMeasure,
) -> String {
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
