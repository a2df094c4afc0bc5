//! `leaderboard.html`: the suite's result as one static, sortable page
//! ([`leaderboard_html`]).

use std::fmt::Write as _;

use crate::run::metrics::DecayWindow;

use super::{Reach, SuiteResult};

fn esc(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn sci(v: Option<f64>) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.3e}"))
}

/// Sorting by a click on a column header (numbers as numbers, `–` and text after them).
const SORT_JS: &str = r#"document.querySelectorAll('table.sortable').forEach(function(table){
const body=table.tBodies[0];const heads=[...table.tHead.rows[0].cells];
const key=(row,c)=>{const t=row.cells[c].dataset.v??row.cells[c].textContent.trim();const v=parseFloat(t);return isNaN(v)?null:v;};
heads.forEach((th,c)=>th.addEventListener('click',()=>{
const dir=th.getAttribute('aria-sort')==='ascending'?-1:1;
heads.forEach(h=>h.removeAttribute('aria-sort'));th.setAttribute('aria-sort',dir>0?'ascending':'descending');
const rows=[...body.rows];
rows.sort((a,b)=>{const x=key(a,c),y=key(b,c);
if(x===null&&y===null)return a.cells[c].textContent.localeCompare(b.cells[c].textContent)*dir;
if(x===null)return 1;if(y===null)return -1;return (x-y)*dir;});
rows.forEach(r=>body.appendChild(r));}));});"#;

const CSS: &str = "body{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:90em}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em}\
table{border-collapse:collapse;font-size:.85em;margin:.4em 0}\
th,td{border:1px solid #ddd;padding:.2em .5em;text-align:right;white-space:nowrap}\
th{background:#f3f3f3;cursor:pointer}td:first-child,th:first-child{text-align:left}\
th[aria-sort=ascending]::after{content:' ▲'}th[aria-sort=descending]::after{content:' ▼'}\
tr.peer td{background:#fff7e0}.tag{font-size:.75em;background:#e9a400;color:#fff;border-radius:.3em;padding:0 .3em;margin-left:.3em}\
.small{font-size:.85em;color:#555}.na{color:#999}";

/// `leaderboard.html`: the machine, then per scene a table of every (method, budget) —
/// static error, numerical damping, critical dt, wall time per simulated second — and the
/// cost of reaching 1 mm and 0.1 mm per method; peers marked as peers. Static, no
/// external resources; a click on a header sorts by that column.
pub fn leaderboard_html(r: &SuiteResult) -> String {
    let m = &r.machine;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"generator\" content=\"springbench suite\"><title>springbench suite {v}</title>\
         <style>{CSS}</style></head><body>\n<h1>springbench suite {v}{quick}: leaderboard</h1>\n\
         <p class=\"small\" id=\"machine\">springbench {ver} (commit {commit}), {runner}; {cpu}, {cores} cores; load \
         at start {load}; {os}; started {started}; suite wall time {wall:.1} s{peers}.</p>\n\
         <p class=\"small\">Static error: the method's quasi-static fixed point against the exact equilibrium \
         (max over nodes). Damping: numerical damping ratio of the lowest mode (measured ζ₁ − 0; the scenes are \
         undamped). Critical dt: bisection from the initial state ({steps} steps a probe, {prec} relative precision, \
         up to {maxdt} s). Cost: wall time per simulated second at the scene's time step. Reach 1 mm / 0.1 mm: the \
         cheapest budget whose static error is within it (and whose timed run did not diverge). – : not defined or \
         not reached. Click a header to sort. Schema and definitions: docs/suite.md.</p>\n",
        v = esc(&r.suite_version),
        quick = if r.settings.quick { " (quick)" } else { "" },
        ver = esc(&m.springbench_version),
        commit = esc(&m.springbench_commit),
        runner = esc(&m.runner),
        cpu = esc(&m.cpu),
        cores = m.cores,
        load = if m.load_at_start.is_empty() {
            "unknown".to_string()
        } else {
            m.load_at_start.iter().map(|l| format!("{l:.2}")).collect::<Vec<_>>().join(", ")
        },
        os = esc(&m.os),
        started = esc(&m.started_utc),
        wall = r.wall_s,
        peers = if m.peers.is_empty() { String::new() } else { format!("; peers: {}", esc(&m.peers.join(", "))) },
        steps = r.settings.critical_steps,
        prec = r.settings.critical_precision,
        maxdt = r.settings.critical_max_dt,
    );
    h += "<ol>";
    for (i, s) in r.scenes.iter().enumerate() {
        let _ = write!(h, "<li><a href=\"#scene-{i}\">{}</a></li>", esc(&s.scene.name));
    }
    h += "</ol>\n";
    for (i, s) in r.scenes.iter().enumerate() {
        let _ = write!(
            h,
            "<h2 id=\"scene-{i}\">{name}</h2>\n<p class=\"small\"><code>{spec}</code> — {about}. {nodes} nodes, {springs} \
             springs, {dofs} free coordinates; dt = {dt:.4e} s; exact lowest y {low:.6} m; explicit limit 2/ω_max = \
             {lim:.3e} s; lowest-mode period {t1}; timed runs of {timed} s; damping {damp}.</p>\n",
            name = esc(&s.scene.name),
            spec = esc(&s.scene.spec),
            about = esc(&s.scene.about),
            nodes = s.nodes,
            springs = s.springs,
            dofs = s.free_dofs,
            dt = s.scene.time_step_s,
            low = s.exact_lowest_y_m,
            lim = s.explicit_limit_dt_s,
            t1 = s.mode1_period_s.map_or("–".to_string(), |t| format!("{t:.4} s")),
            timed = s.timed_run_s,
            damp = esc(s.damping_note.as_deref().unwrap_or("measured")),
        );
        h += "<table class=\"sortable\"><thead><tr><th>method</th><th>iterations</th><th>static error (m)</th>\
              <th>numerical damping ζ₁</th><th>critical dt (s)</th><th>cost (s/s)</th><th>timed run</th>\
              <th>reach 1 mm: cost (s/s)</th><th>reach 0.1 mm: cost (s/s)</th><th>notes</th></tr></thead><tbody>\n";
        for mr in &s.methods {
            let reach = |x: &Option<Reach>| match x {
                Some(x) => format!(
                    "<td data-v=\"{}\">{:.3e} @ {}</td>",
                    x.wall_per_simulated_s,
                    x.wall_per_simulated_s,
                    x.iterations.map_or("–".into(), |n| n.to_string())
                ),
                None => "<td class=\"na\">not reached</td>".to_string(),
            };
            for b in &mr.budgets {
                let name = match &mr.peer {
                    Some(p) => format!("{}<span class=\"tag\" title=\"{}\">peer</span>", esc(&mr.method), esc(p)),
                    None => esc(&mr.method),
                };
                let critical = match (b.critical.critical_dt_s, b.critical.stable_dt_s) {
                    (Some(c), _) => format!("<td data-v=\"{c}\">{c:.3e}</td>"),
                    (None, Some(st)) => format!("<td data-v=\"{st}\">&gt; {st}</td>"),
                    (None, None) => "<td class=\"na\">–</td>".to_string(),
                };
                let notes: Vec<&str> = [b.error.as_deref(), b.static_note.as_deref(), b.critical.note.as_deref()]
                    .into_iter()
                    .flatten()
                    .collect();
                let _ = writeln!(
                    h,
                    "<tr{cls}><td>{name}</td><td>{it}</td><td>{st}</td><td>{damp}</td>{critical}<td>{cost}</td>\
                     <td>{outcome}</td>{r1}{r2}<td class=\"small\" style=\"text-align:left;white-space:normal\">{notes}</td></tr>",
                    cls = if mr.peer.is_some() { " class=\"peer\"" } else { "" },
                    it = b.iterations.map_or("–".into(), |n| n.to_string()),
                    st = sci(b.static_bias_max_m),
                    damp = b.numerical_damping_mode1.map_or_else(
                        || "–".to_string(),
                        |d| format!(
                            "{d:.4}{}",
                            if b.damping_window_mode1 == Some(DecayWindow::Full) { " (full)" } else { "" }
                        )
                    ),
                    cost = sci(b.wall_per_simulated_s),
                    outcome = b.outcome.map_or("–", |o| o.label()),
                    r1 = reach(&mr.reach_1mm),
                    r2 = reach(&mr.reach_0_1mm),
                    notes = esc(&notes.join("; ")),
                );
            }
        }
        h += "</tbody></table>\n";
    }
    let _ = write!(h, "<script>{SORT_JS}</script>\n</body></html>\n");
    h
}
