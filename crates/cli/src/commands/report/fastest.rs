//! The report's "fastest to a given accuracy" tables, one per accuracy measure, per scene.

use std::fmt::Write as _;

use springbench_core::sweep::SweepRow;
use springbench_core::{AccuracyMeasure, CostMeasure};

use super::{Peers, by_scene, slug};
use crate::html::esc;

/// The accuracies the report asks for: an absolute one and a fraction of the sag.
const TARGET_ABSOLUTE_M: f64 = 1e-3;
const TARGET_SAG_FRACTION: f64 = 0.01;

/// "Which method reaches a given accuracy in the least wall time?", once per accuracy
/// measure ([`AccuracyMeasure::ALL`]), each table reading its measure only: per stiffness
/// and time step, among the runs the measure ranks ([`AccuracyMeasure::ranks`]), the
/// cheapest whose error under the measure is within 1 mm, and within 1 % of the sag (the
/// exact equilibrium's largest vertical displacement from the initial shape). Markdown
/// and HTML.
pub(super) fn fastest_section(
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
