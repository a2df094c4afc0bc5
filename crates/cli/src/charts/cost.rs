//! Accuracy against cost: error against wall time per simulated second, log-log, one
//! chart per stiffness, every (method, iterations, dt) a point, the Pareto front drawn
//! and its points labelled.

use plotters::style::RGBColor;
use springbench_core::analysis::pareto_front;
use springbench_core::sweep::SweepRow;

use super::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel, Shape};
use super::static_error::FLOOR_M;
use super::{Built, Style, diverged_label, log_range, series_label, short, stiffnesses};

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

pub(crate) fn charts(rows: &[SweepRow], style: &Style) -> Vec<Built> {
    let sizes = dt_sizes(rows);
    stiffnesses(rows)
        .into_iter()
        .map(|k| {
            let usable = |r: &&SweepRow| {
                r.stiffness_n_per_m == k && r.error_max_m.is_some_and(f64::is_finite) && r.wall_per_simulated_s > 0.0
            };
            let errors: Vec<f64> = rows.iter().filter(usable).filter_map(|r| r.error_max_m).collect();
            let costs: Vec<f64> = rows.iter().filter(usable).map(|r| r.wall_per_simulated_s).collect();
            let (floor, ymin, ymax) = log_range(&errors, FLOOR_M);
            let (_, xmin, xmax) = log_range(&costs, 0.0);
            chart(rows, style, k, floor, (xmin, xmax), (ymin, ymax), &sizes)
        })
        .collect()
}

fn chart(
    rows: &[SweepRow],
    style: &Style,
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
    let mut candidates: Vec<(f64, f64)> = Vec::new();
    let mut candidate_rows: Vec<&SweepRow> = Vec::new();
    for r in &at_k {
        if r.outcome == springbench_core::OutcomeKind::Diverged {
            diverged.push(diverged_label(r));
        }
        let (Some(e), true) = (r.error_max_m.filter(|e| e.is_finite()), r.wall_per_simulated_s > 0.0) else {
            undrawn.push(format!("{} dt={}", series_label(&r.method, r.iterations), short(r.time_step_s)));
            continue;
        };
        if floor.is_some_and(|f| e < f) {
            clamped = true;
        }
        let p = (r.wall_per_simulated_s, clamp(e));
        items.push(Item::Markers {
            points: vec![p],
            marker: style.marker(&r.method, r.iterations, r.outcome, size_of(r.time_step_s)),
        });
        if r.outcome == springbench_core::OutcomeKind::Rest {
            candidates.push((r.wall_per_simulated_s, e));
            candidate_rows.push(r);
        }
    }
    let front = pareto_front(&candidates);
    let front_color = RGBColor(60, 60, 60);
    if !front.is_empty() {
        let mut stairs = Vec::new();
        for (j, &i) in front.iter().enumerate() {
            let (c, e) = (candidates[i].0, clamp(candidates[i].1));
            if j > 0 {
                stairs.push((c, clamp(candidates[front[j - 1]].1)));
            }
            stairs.push((c, e));
        }
        if let Some(&last) = front.last() {
            stairs.push((x.1 * 10.0, clamp(candidates[last].1)));
        }
        items.insert(0, Item::Line { points: stairs, color: front_color, width: 2, dash: Some((7.0, 4.0)) });
        for &i in &front {
            let r = candidate_rows[i];
            items.push(Item::Label {
                at: (candidates[i].0, clamp(candidates[i].1)),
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
    let mut notes = vec![
        "Error: max distance of the final shape to the exact equilibrium. Cost: wall-clock seconds per simulated \
         second, measured during this sweep on this machine (it differs between reruns)."
            .to_string(),
        format!(
            "Pareto front (dashed, labelled): runs that came to rest and that no other such run beats on both error \
             and cost — {} of {} runs here. Runs still moving at the horizon (hollow) and diverged runs (×, at the \
             error of their last finite state) are drawn but cannot be on the front.",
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
    if !undrawn.is_empty() {
        notes.push(format!("Not drawn (no error or no cost): {}.", undrawn.join("; ")));
    }
    let panel = Panel {
        title: String::new(),
        x: Axis::log("cost: wall time per simulated second (s/s)", x.0, x.1),
        y: Axis::log("error: max distance to the exact equilibrium (m)", y.0, y.1),
        items,
        corner: vec!["better ↙".to_string()],
        corner_at: Corner::TopRight,
    };
    let figure = Figure {
        title: format!("Accuracy vs cost — k = {} N/m", short(k)),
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
    Built { stem: format!("cost-accuracy-k{}", super::file_short(k)), figure, diverged }
}
