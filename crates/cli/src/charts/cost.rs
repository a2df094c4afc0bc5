//! Accuracy against cost: error against CPU or wall time per simulated second
//! ([`CostMeasure`], `--cost`; CPU by default), log-log, three
//! charts per stiffness — one per [`AccuracyMeasure`] (static bias, final error,
//! trajectory error), each titled with its measure and never mixing them — every
//! (method, iterations, dt) a point, the measure's Pareto front drawn and its points
//! labelled.

use springbench_core::analysis::accuracy_front;
use springbench_core::sweep::SweepRow;
use springbench_core::{AccuracyMeasure, CostMeasure};

use super::static_error::FLOOR_M;
use super::{Built, Style, diverged_label, log_range, series_label, short, stiffnesses};
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel, RGBColor, Shape};

fn dt_sizes(rows: &[SweepRow]) -> Vec<(f64, f64)> {
    let mut dts: Vec<f64> = rows.iter().map(|r| r.time_step_s).collect();
    dts.sort_by(|a, b| b.total_cmp(a));
    dts.dedup();
    let n = dts.len();
    dts.iter()
        .enumerate()
        .map(|(i, &dt)| (dt, if n <= 1 { 5.0 } else { 3.5 + 3.0 * i as f64 / (n - 1) as f64 }))
        .collect()
}

/// A row's cost per simulated second under `cost`, if it has a positive one.
fn cost_of(cost: CostMeasure, r: &SweepRow) -> Option<f64> {
    cost.per_simulated(r).filter(|c| c.is_finite() && *c > 0.0)
}

/// The three charts of every stiffness, measure by measure ([`AccuracyMeasure::ALL`]),
/// against `cost`.
pub(crate) fn charts(rows: &[SweepRow], style: &Style, cost: CostMeasure) -> Vec<Built> {
    let sizes = dt_sizes(rows);
    let mut out = Vec::new();
    for k in stiffnesses(rows) {
        for measure in AccuracyMeasure::ALL {
            let usable = |r: &&SweepRow| {
                r.stiffness_n_per_m == k && measure.value(r).is_some_and(f64::is_finite) && cost_of(cost, r).is_some()
            };
            let errors: Vec<f64> = rows.iter().filter(usable).filter_map(|r| measure.value(r)).collect();
            let costs: Vec<f64> = rows.iter().filter(usable).filter_map(|r| cost_of(cost, r)).collect();
            let (floor, ymin, ymax) = log_range(&errors, FLOOR_M);
            let (_, xmin, xmax) = log_range(&costs, 0.0);
            out.push(chart(rows, style, measure, cost, k, floor, (xmin, xmax), (ymin, ymax), &sizes));
        }
    }
    out
}

/// What the front admits under `measure`, for the chart's note.
fn front_rule(measure: AccuracyMeasure) -> &'static str {
    match measure {
        AccuracyMeasure::Final => {
            "runs that came to rest (a run still moving at the horizon, hollow, has no final shape; a diverged \
             run, ×, only its last finite state)"
        }
        AccuracyMeasure::Static => {
            "runs that did not diverge (the bias is the method's at that dt whatever the run did; a run that blew \
             up, ×, is no answer)"
        }
        AccuracyMeasure::Trajectory => {
            "runs that did not diverge, compared over the whole window (a diverged run, ×, only until it blew up), \
             at rest or still moving, but the reference itself (0 by construction: it is what the others are \
             compared with)"
        }
    }
}

/// What a point's error is, for the chart's note.
fn error_note(measure: AccuracyMeasure, at_k: &[&SweepRow]) -> String {
    match measure {
        AccuracyMeasure::Final => "Final error (error_max_m): max distance of the shape at the end of the run (at \
             rest, or at the horizon or divergence) to the exact equilibrium; numerical damping helps it."
            .to_string(),
        AccuracyMeasure::Static => "Static bias (static_bias_max_m): max distance of the method's own rest shape — \
             its step repeated with zero velocity until nothing moves — to the exact equilibrium."
            .to_string(),
        AccuracyMeasure::Trajectory => {
            let mut windows: Vec<f64> = at_k
                .iter()
                .filter(|r| r.outcome != springbench_core::OutcomeKind::Diverged)
                .filter_map(|r| r.trajectory_error_window_s)
                .collect();
            windows.sort_by(f64::total_cmp);
            windows.dedup();
            let over = match windows.as_slice() {
                [w] => format!("the first {} s", short(*w)),
                [] => "the reference window".to_string(),
                _ => format!("{} s to {} s", short(windows[0]), short(windows[windows.len() - 1])),
            };
            format!(
                "Trajectory error (trajectory_error_max_m): max over every step of {over} and every node of the \
                 distance to the reference trajectory at the same time; runs at rest earlier keep stepping to the \
                 window's end for it; numerical damping counts against it (docs/accuracy.md)."
            )
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn chart(
    rows: &[SweepRow],
    style: &Style,
    measure: AccuracyMeasure,
    cost: CostMeasure,
    k: f64,
    floor: Option<f64>,
    x: (f64, f64),
    y: (f64, f64),
    sizes: &[(f64, f64)],
) -> Built {
    let at_k: Vec<&SweepRow> = rows.iter().filter(|r| r.stiffness_n_per_m == k).collect();
    let clamp = |v: f64| floor.map_or(v, |f| v.max(f));
    let size_of = |dt: f64| sizes.iter().find(|s| s.0 == dt).map_or(5.5, |s| s.1);
    let mut items = Vec::new();
    let mut diverged = Vec::new();
    let mut undrawn = Vec::new();
    let mut clamped = false;
    for r in &at_k {
        if r.outcome == springbench_core::OutcomeKind::Diverged {
            diverged.push(diverged_label(r));
        }
        let (Some(e), Some(c)) = (measure.value(r).filter(|e| e.is_finite()), cost_of(cost, r)) else {
            undrawn.push(format!("{} dt={}", series_label(&r.method, r.iterations), short(r.time_step_s)));
            continue;
        };
        if floor.is_some_and(|f| e < f) {
            clamped = true;
        }
        let p = (c, clamp(e));
        items.push(Item::Markers {
            points: vec![p],
            marker: style.marker(&r.method, r.iterations, r.outcome, size_of(r.time_step_s)),
        });
    }
    let point = |r: &SweepRow| (cost_of(cost, r).unwrap_or(f64::INFINITY), measure.value(r).unwrap_or(f64::INFINITY));
    let front = accuracy_front(&at_k, measure, |r| cost_of(cost, r).unwrap_or(f64::NAN));
    let front_color = RGBColor(60, 60, 60);
    if !front.is_empty() {
        let mut stairs = Vec::new();
        for (j, &i) in front.iter().enumerate() {
            let (c, e) = point(at_k[i]);
            if j > 0 {
                stairs.push((c, clamp(point(at_k[front[j - 1]]).1)));
            }
            stairs.push((c, clamp(e)));
        }
        if let Some(&last) = front.last() {
            stairs.push((x.1 * 10.0, clamp(point(at_k[last]).1)));
        }
        items.insert(0, Item::Line { points: stairs, color: front_color, width: 2, dash: Some((7.0, 4.0)) });
        for &i in &front {
            let r = at_k[i];
            let (c, e) = point(r);
            items.push(Item::Label {
                at: (c, clamp(e)),
                text: format!("{}, dt {}", series_label(&r.method, r.iterations), short(r.time_step_s)),
                color: style.color(&r.method),
            });
        }
    }
    // Legend: methods, iteration counts, time steps, states.
    let grey = RGBColor(90, 90, 90);
    let mut legend = vec![LegendEntry::heading("Method (colour)", RGBColor(30, 30, 30))];
    for m in style.methods() {
        if at_k.iter().any(|r| &r.method == m) {
            legend.push(LegendEntry::sample(
                m.clone(),
                style.color(m),
                None,
                Some(Marker { shape: Shape::Circle, color: style.color(m), filled: true, size: 5.0 }),
            ));
        }
    }
    legend.push(LegendEntry::heading("Iterations (shape)", RGBColor(30, 30, 30)));
    let mut counts: Vec<Option<usize>> = at_k.iter().map(|r| r.iterations).collect();
    counts.sort();
    counts.dedup();
    for n in counts {
        legend.push(LegendEntry::sample(
            n.map_or("no iterations".to_string(), |n| format!("{n} it")),
            grey,
            None,
            Some(Marker { shape: style.shape(n), color: grey, filled: true, size: 5.0 }),
        ));
    }
    legend.push(LegendEntry::heading("Time step (size)", RGBColor(30, 30, 30)));
    for (dt, s) in sizes {
        legend.push(LegendEntry::sample(
            format!("dt = {} s", short(*dt)),
            grey,
            None,
            Some(Marker { shape: Shape::Circle, color: grey, filled: true, size: *s }),
        ));
    }
    legend.push(LegendEntry::heading("Outcome", RGBColor(30, 30, 30)));
    legend.push(LegendEntry::sample(
        "hollow: still moving at horizon",
        grey,
        None,
        Some(Marker { shape: Shape::Circle, color: grey, filled: false, size: 5.0 }),
    ));
    legend.push(LegendEntry::sample(
        "×: diverged",
        grey,
        None,
        Some(Marker { shape: Shape::Cross, color: grey, filled: true, size: 5.0 }),
    ));
    legend.push(LegendEntry::sample("Pareto front", front_color, Some((2, Some((7.0, 4.0)))), None));
    let cost_note = match cost {
        CostMeasure::Cpu => {
            "CPU seconds per simulated second (cpu_per_simulated_s: the CPU time of the threads that ran the run, \
             which load inflates far less than wall time; --cost wall for wall time), measured during this sweep on \
             this machine (it differs between reruns)"
        }
        CostMeasure::Wall => {
            "wall-clock seconds per simulated second (wall_per_simulated_s: load on the machine inflates it; --cost \
             cpu for CPU time), measured during this sweep on this machine (it differs between reruns)"
        }
    };
    let mut notes = vec![
        format!("{} Cost: {cost_note}.", error_note(measure, &at_k)),
        format!(
            "Pareto front of the {} (dashed, labelled): of the {}, those no other beats on both {} and cost — {} of \
             {} runs here. The others are drawn but cannot be on it.",
            measure.name(),
            front_rule(measure),
            measure.name(),
            front.len(),
            at_k.len()
        ),
    ];
    if let (true, Some(f)) = (clamped, floor) {
        super::mark_floor(&mut items, &mut legend, &mut notes, f, "errors");
    }
    if !diverged.is_empty() {
        notes.push(format!("Diverged: {}.", diverged.join("; ")));
    }
    if undrawn.len() == at_k.len() {
        notes.push(format!(
            "No run has a {}: the column {} is empty ({}).",
            measure.name(),
            measure.column(),
            match measure {
                AccuracyMeasure::Static => "the sweep ran with --no-static-bias",
                AccuracyMeasure::Trajectory => "the sweep ran with --reference-window 0, or before the column existed",
                AccuracyMeasure::Final => "no run has a finite final shape",
            }
        ));
    } else if !undrawn.is_empty() {
        notes.push(format!("Not drawn (no {} or no cost): {}.", measure.name(), undrawn.join("; ")));
    }
    let panel = Panel {
        title: String::new(),
        x: Axis::log(
            format!("cost: {} per simulated second ({})", cost.seconds(), cost.per_simulated_column()),
            x.0,
            x.1,
        ),
        y: Axis::log(format!("{}: {} (m)", measure.name(), measure.column()), y.0, y.1),
        items,
        corner: vec!["better ↙".to_string()],
        corner_at: Corner::TopRight,
    };
    let figure = Figure {
        title: format!("Accuracy vs cost ({}), {} — k = {} N/m", cost.seconds(), measure.name(), short(k)),
        subtitle: vec![format!(
            "{} run{}; each point one (method, iterations, dt)",
            at_k.len(),
            if at_k.len() == 1 { "" } else { "s" }
        )],
        panels: vec![panel],
        columns: 1,
        panel_size: (820, 540),
        legend,
        legend_width: 250,
        notes,
    };
    Built { stem: format!("cost-accuracy-{}-k{}", measure.key(), super::file_short(k)), figure, diverged }
}
