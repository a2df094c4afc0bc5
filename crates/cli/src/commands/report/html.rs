//! `report.html`: the report as one self-contained page (charts embedded as base64 PNG,
//! the player and the table's script inline).

use std::fmt::Write as _;
use std::path::Path;

use springbench_core::conclusions::{StaticMeasure, Verdict, check_all, default_measure};
use springbench_core::sweep::SweepRow;
use springbench_core::{CostMeasure, OutcomeKind};

use super::{
    DAMPING_RULE, PER_SCENE, Peers, by_scene, damping_lines, evidence_mark, robustness, rules_text, slug, summary,
    table_header, table_row, verdict_mark,
};
use crate::Failure;
use crate::charts::Chart;
use crate::html::{base64, esc};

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
pub(super) fn html(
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
    let conclusions = check_all(rows, &springbench_core::Methods::builtin());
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
