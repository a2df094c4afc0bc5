//! The study's figures: static error against the time step, log-log, one chart per
//! stiffness, one line per (method, iterations), for three measures of static error.

use springbench_core::conclusions::StaticMeasure;
use springbench_core::sweep::SweepRow;

use super::{Built, Style, diverged_label, log_range, series_label, short, stiffnesses};
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel, RGBColor, Shape};

/// Values below this are round-off (m) and are drawn on the floor line.
pub const FLOOR_M: f64 = 1e-12;

fn raw(measure: StaticMeasure, r: &SweepRow) -> Option<f64> {
    match measure {
        StaticMeasure::StaticBias => r.static_bias_max_m,
        StaticMeasure::ErrorVsExact => r.error_max_m,
        StaticMeasure::ErrorVsStudyBase => r.error_vs_study_base_max_m,
    }
    .filter(|v| v.is_finite())
}

fn stem(measure: StaticMeasure) -> &'static str {
    match measure {
        StaticMeasure::ErrorVsStudyBase => "static-error-study-base",
        StaticMeasure::ErrorVsExact => "static-error-exact",
        StaticMeasure::StaticBias => "static-bias",
    }
}

fn y_label(measure: StaticMeasure) -> &'static str {
    match measure {
        StaticMeasure::ErrorVsStudyBase => "max distance to the study's base solution (m)",
        StaticMeasure::ErrorVsExact => "max distance to the exact equilibrium (m)",
        StaticMeasure::StaticBias => "static bias: max distance to the exact equilibrium (m)",
    }
}

fn title(measure: StaticMeasure) -> &'static str {
    match measure {
        StaticMeasure::ErrorVsStudyBase => "Static error vs time step (the study's metric)",
        StaticMeasure::ErrorVsExact => "Static error vs time step, against the exact equilibrium",
        StaticMeasure::StaticBias => "Static bias vs time step",
    }
}

fn explanation(measure: StaticMeasure, rows: &[SweepRow]) -> String {
    match measure {
        StaticMeasure::ErrorVsStudyBase => {
            let base = rows
                .iter()
                .filter(|r| r.method == "backward-euler" && r.iterations == Some(5) && r.time_step_s == 0.001)
                .filter_map(|r| Some(format!("{:.1e} m at k={}", r.error_max_m?, short(r.stiffness_n_per_m))))
                .collect::<Vec<_>>();
            format!(
                "Shape at the end of each run against the study's base solution (backward Euler, 5 iterations, \
                 dt = 0.001 s, run to rest), as in the study{}.",
                if base.is_empty() {
                    String::new()
                } else {
                    format!("; that base is itself {} from the exact equilibrium", base.join(", "))
                }
            )
        }
        StaticMeasure::ErrorVsExact => "Shape at the end of each run (at rest, or at the horizon or divergence) \
             against the exact equilibrium (the energy minimum, no integrator). The study's rest rule (Ek < 1e-3 J) \
             still allows millimetres of swing at k = 1e3, which this measure includes."
            .to_string(),
        StaticMeasure::StaticBias => "The method's own rest shape — its step repeated from the exact equilibrium \
             with zero velocity until nothing moves — against the exact equilibrium: the bias without leftover motion."
            .to_string(),
    }
}

/// The three figures for every stiffness of the sweep.
pub(crate) fn charts(rows: &[SweepRow], style: &Style) -> Vec<Built> {
    let mut out = Vec::new();
    for measure in [StaticMeasure::ErrorVsStudyBase, StaticMeasure::ErrorVsExact, StaticMeasure::StaticBias] {
        let dts: Vec<f64> = rows.iter().map(|r| r.time_step_s).collect();
        let (_, xmin, xmax) = log_range(&dts, 0.0);
        for k in stiffnesses(rows) {
            // Each stiffness gets its own error range, as in the study.
            let values: Vec<f64> =
                rows.iter().filter(|r| r.stiffness_n_per_m == k).filter_map(|r| raw(measure, r)).collect();
            let (floor, ymin, ymax) = log_range(&values, FLOOR_M);
            out.push(chart(rows, style, measure, k, floor, (xmin, xmax), (ymin, ymax)));
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn chart(
    rows: &[SweepRow],
    style: &Style,
    measure: StaticMeasure,
    k: f64,
    floor: Option<f64>,
    x: (f64, f64),
    y: (f64, f64),
) -> Built {
    let several_sizes = rows.iter().any(|r| r.nodes != rows[0].nodes);
    let at_k: Vec<&SweepRow> = rows.iter().filter(|r| r.stiffness_n_per_m == k).collect();
    // Series in row order: (method, iterations, nodes).
    let mut keys: Vec<(String, Option<usize>, usize)> = Vec::new();
    for r in &at_k {
        let key = (r.method.clone(), r.iterations, r.nodes);
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let clamp = |v: f64| floor.map_or(v, |f| v.max(f));
    let mut lines = Vec::new();
    let mut markers = Vec::new();
    let mut legend = Vec::new();
    let mut diverged = Vec::new();
    let mut missing = Vec::new();
    let mut clamped = false;
    for (method, iterations, nodes) in &keys {
        let mut series: Vec<&SweepRow> = at_k
            .iter()
            .copied()
            .filter(|r| &r.method == method && r.iterations == *iterations && r.nodes == *nodes)
            .collect();
        series.sort_by(|a, b| a.time_step_s.total_cmp(&b.time_step_s));
        let color = style.color(method);
        // Dash by the count's rank within the method: solid, dashed, dotted, long dashes.
        let mut counts: Vec<Option<usize>> = keys.iter().filter(|k| &k.0 == method).map(|k| k.1).collect();
        counts.sort();
        counts.dedup();
        let rank = counts.iter().position(|c| c == iterations).unwrap_or(0);
        let dash = [None, Some((9.0, 4.0)), Some((2.5, 3.0)), Some((16.0, 4.0))][rank % 4];
        let mut line = Vec::new();
        for r in &series {
            let v = raw(measure, r);
            if r.outcome == springbench_core::OutcomeKind::Diverged {
                diverged.push(diverged_label(r));
            }
            match v {
                Some(v) => {
                    if floor.is_some_and(|f| v < f) {
                        clamped = true;
                    }
                    let p = (r.time_step_s, clamp(v));
                    markers.push(Item::Markers {
                        points: vec![p],
                        marker: style.marker(method, *iterations, r.outcome, 5.0),
                    });
                    line.push(if r.outcome == springbench_core::OutcomeKind::Diverged {
                        (f64::NAN, f64::NAN)
                    } else {
                        p
                    });
                }
                None => {
                    missing.push(format!(
                        "{} dt={}{}",
                        series_label(method, *iterations),
                        short(r.time_step_s),
                        if r.outcome == springbench_core::OutcomeKind::Diverged { " (diverged)" } else { "" }
                    ));
                    line.push((f64::NAN, f64::NAN));
                }
            }
        }
        lines.push(Item::Line { points: line, color, width: 2, dash });
        let mut text = series_label(method, *iterations);
        if several_sizes {
            text += &format!(" n={nodes}");
        }
        legend.push(LegendEntry::sample(
            text,
            color,
            Some((2, dash)),
            Some(Marker { shape: style.shape(*iterations), color, filled: true, size: 5.0 }),
        ));
    }
    let grey = RGBColor(90, 90, 90);
    legend.push(LegendEntry::heading("Markers", RGBColor(30, 30, 30)));
    legend.push(LegendEntry::sample(
        "came to rest",
        grey,
        None,
        Some(Marker { shape: Shape::Circle, color: grey, filled: true, size: 5.0 }),
    ));
    legend.push(LegendEntry::sample(
        "still moving at the horizon",
        grey,
        None,
        Some(Marker { shape: Shape::Circle, color: grey, filled: false, size: 5.0 }),
    ));
    legend.push(LegendEntry::sample(
        if measure == StaticMeasure::StaticBias { "run diverged (its bias)" } else { "diverged (last finite state)" },
        grey,
        None,
        Some(Marker { shape: Shape::Cross, color: grey, filled: true, size: 5.0 }),
    ));
    // Series with the same values at every dt are drawn over each other: say so.
    let values_of = |key: &(String, Option<usize>, usize)| -> Vec<(f64, Option<f64>)> {
        let mut v: Vec<(f64, Option<f64>)> = at_k
            .iter()
            .filter(|r| r.method == key.0 && r.iterations == key.1 && r.nodes == key.2)
            .map(|r| (r.time_step_s, raw(measure, r).map(&clamp)))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let same = |a: &[(f64, Option<f64>)], b: &[(f64, Option<f64>)]| {
        a.len() == b.len()
            && a.iter().zip(b).all(|(p, q)| {
                p.0 == q.0
                    && match (p.1, q.1) {
                        (Some(x), Some(y)) => (x - y).abs() <= 0.01 * x.abs().max(y.abs()),
                        (None, None) => true,
                        _ => false,
                    }
            })
    };
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for i in 0..keys.len() {
        let vi = values_of(&keys[i]);
        match groups.iter_mut().find(|g| same(&values_of(&keys[g[0]]), &vi)) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    let overlaps: Vec<String> = groups
        .iter()
        .filter(|g| g.len() > 1)
        .map(|g| g.iter().map(|&i| series_label(&keys[i].0, keys[i].1)).collect::<Vec<_>>().join(" = "))
        .collect();
    let drawn = markers.len();
    let mut items = lines;
    items.extend(markers);
    let mut notes = vec![explanation(measure, rows)];
    notes.push(
        "One point per run, one line per (method, iterations); the dt axis is reversed so that more work is to the \
         right."
            .to_string(),
    );
    if let (true, Some(f)) = (clamped, floor) {
        super::mark_floor(&mut items, &mut legend, &mut notes, f, "values");
    }
    if !overlaps.is_empty() {
        notes.push(format!("Drawn over each other (equal to 1 % at every dt): {}.", overlaps.join("; ")));
    }
    if !diverged.is_empty() {
        notes.push(if measure == StaticMeasure::StaticBias {
            format!("Diverged runs (× at their bias, which does not need the run): {}.", diverged.join("; "))
        } else {
            format!("Diverged (× at the error of the last finite state): {}.", diverged.join("; "))
        });
    }
    if !missing.is_empty() {
        notes.push(format!("No value (not drawn): {}.", missing.join("; ")));
    }
    let panel = Panel {
        title: String::new(),
        x: Axis { reversed: true, ..Axis::log("time step dt (s)", x.0, x.1) },
        y: Axis::log(y_label(measure), y.0, y.1),
        items,
        corner: if drawn == 0 { vec!["no value to draw (see below)".to_string()] } else { Vec::new() },
        corner_at: Corner::TopRight,
    };
    let figure = Figure {
        title: format!("{} — k = {} N/m", title(measure), short(k)),
        subtitle: vec![format!(
            "{} run{}; {} of {} nodes",
            at_k.len(),
            if at_k.len() == 1 { "" } else { "s" },
            at_k.first().map_or_else(|| "rope".to_string(), |r| super::scene_label(r)),
            at_k.first().map_or(0, |r| r.nodes)
        )],
        panels: vec![panel],
        columns: 1,
        panel_size: (780, 500),
        legend,
        legend_width: 260,
        notes,
    };
    Built { stem: format!("{}-k{}", stem(measure), super::file_short(k)), figure, diverged }
}
