//! Damping against its target: the measured damping ratio ζ₁ of the lowest mode
//! (`damping_ratio_mode1`, docs/modal-damping.md) against the time step, one line per
//! (method, iterations), the scene's target ζ₁ as a horizontal line with the ±10 % band
//! of the report's verdict; one chart per stiffness (and, through the caller, per scene,
//! i.e. per damping setting).

use springbench_core::OutcomeKind;
use springbench_core::metrics::DecayWindow;
use springbench_core::sweep::SweepRow;

use super::{Built, Style, log_range, series_label, short, stiffnesses};
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel, RGBColor, Shape};

/// Measured ratios below this (and negative ones) are drawn on the floor line.
pub const FLOOR: f64 = 1e-4;

/// The damping charts of one scene's rows, one per stiffness.
pub(crate) fn charts(rows: &[SweepRow], style: &Style) -> Vec<Built> {
    let dts: Vec<f64> = rows.iter().map(|r| r.time_step_s).collect();
    let (_, xmin, xmax) = log_range(&dts, 0.0);
    stiffnesses(rows)
        .into_iter()
        .filter(|&k| rows.iter().any(|r| r.stiffness_n_per_m == k && r.damping_ratio_target_mode1.is_some()))
        .map(|k| chart(rows, style, k, (xmin, xmax)))
        .collect()
}

fn chart(rows: &[SweepRow], style: &Style, k: f64, x: (f64, f64)) -> Built {
    let at_k: Vec<&SweepRow> = rows.iter().filter(|r| r.stiffness_n_per_m == k).collect();
    let target = at_k.iter().find_map(|r| r.damping_ratio_target_mode1).unwrap_or(0.0);
    let mut values: Vec<f64> = at_k.iter().filter_map(|r| r.damping_ratio_mode1).collect();
    if target > 0.0 {
        values.extend([0.9 * target, 1.1 * target]);
    }
    let (floor, ymin, ymax) = log_range(&values, FLOOR);
    let clamp = |v: f64| floor.map_or(v, |f| v.max(f));
    let mut keys: Vec<(String, Option<usize>)> = Vec::new();
    for r in &at_k {
        let key = (r.method.clone(), r.iterations);
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let (mut lines, mut markers, mut legend) = (Vec::new(), Vec::new(), Vec::new());
    let (mut missing, mut full, mut below) = (Vec::new(), Vec::new(), Vec::new());
    for (method, iterations) in &keys {
        let mut series: Vec<&SweepRow> =
            at_k.iter().copied().filter(|r| &r.method == method && r.iterations == *iterations).collect();
        series.sort_by(|a, b| a.time_step_s.total_cmp(&b.time_step_s));
        let color = style.color(method);
        let mut counts: Vec<Option<usize>> = keys.iter().filter(|k| &k.0 == method).map(|k| k.1).collect();
        counts.sort();
        counts.dedup();
        let rank = counts.iter().position(|c| c == iterations).unwrap_or(0);
        let dash = [None, Some((9.0, 4.0)), Some((2.5, 3.0)), Some((16.0, 4.0))][rank % 4];
        let mut line = Vec::new();
        for r in &series {
            let label = format!("{} dt={}", series_label(method, *iterations), short(r.time_step_s));
            match r.damping_ratio_mode1 {
                Some(v) => {
                    if floor.is_some_and(|f| v < f) {
                        below.push(format!("{label} ({v:.1e})"));
                    }
                    if r.damping_window_mode1 == Some(DecayWindow::Full) {
                        full.push(label);
                    }
                    let p = (r.time_step_s, clamp(v));
                    // Hollow: fitted over the whole run (never small motion); filled: the
                    // small-motion window.
                    let filled = r.damping_window_mode1 != Some(DecayWindow::Full);
                    markers.push(Item::Markers {
                        points: vec![p],
                        marker: Marker { shape: style.shape(*iterations), color, filled, size: 5.0 },
                    });
                    line.push(p);
                }
                None => {
                    let why = match r.outcome {
                        OutcomeKind::Diverged => " (diverged)",
                        _ => " (fewer than 3 half-cycles: over-damped, or at rest too soon)",
                    };
                    missing.push(format!("{label}{why}"));
                    line.push((f64::NAN, f64::NAN));
                }
            }
        }
        lines.push(Item::Line { points: line, color, width: 2, dash });
        legend.push(LegendEntry::sample(
            series_label(method, *iterations),
            color,
            Some((2, dash)),
            Some(Marker { shape: style.shape(*iterations), color, filled: true, size: 5.0 }),
        ));
    }
    let grey = RGBColor(90, 90, 90);
    let mut items = Vec::new();
    let mut notes = vec![
        "Measured damping ratio ζ₁ of the lowest vibration mode: the run's motion about the exact equilibrium \
         projected on the mode, q₁ = φ₁ᵀM(x − x_eq), its half-cycle amplitudes fitted by an exponential decay \
         (docs/modal-damping.md). The dt axis is reversed so that more work is to the right."
            .to_string(),
    ];
    if target > 0.0 {
        items.push(Item::HLine {
            y: target,
            color: RGBColor(200, 0, 0),
            text: Some(format!("target ζ₁ = {target:.3}")),
        });
        items.push(Item::HLine { y: 0.9 * target, color: RGBColor(230, 150, 150), text: None });
        items.push(Item::HLine { y: 1.1 * target, color: RGBColor(230, 150, 150), text: None });
        legend.push(LegendEntry::heading("Target", RGBColor(30, 30, 30)));
        legend.push(LegendEntry::sample(
            format!("ζ₁ = {target:.3} (scene)"),
            RGBColor(200, 0, 0),
            Some((1, None)),
            None,
        ));
        legend.push(LegendEntry::sample("±10 %", RGBColor(230, 150, 150), Some((1, None)), None));
        notes.push(format!(
            "Red line: the target ζ₁ = {target:.4} the scene's damping gives the mode (linear modal theory); pale \
             lines: ±10 %, the report's verdict band. A point above the band is numerical damping added to the \
             physical one, below it damping lost."
        ));
    } else {
        notes.push(
            "The scene is undamped (target ζ₁ = 0): every point is the integrator's numerical damping.".to_string(),
        );
    }
    legend.push(LegendEntry::heading("Markers", RGBColor(30, 30, 30)));
    legend.push(LegendEntry::sample(
        "small-motion window",
        grey,
        None,
        Some(Marker { shape: Shape::Circle, color: grey, filled: true, size: 5.0 }),
    ));
    legend.push(LegendEntry::sample(
        "whole run (never small)",
        grey,
        None,
        Some(Marker { shape: Shape::Circle, color: grey, filled: false, size: 5.0 }),
    ));
    items.extend(lines);
    let drawn = markers.len();
    items.extend(markers);
    if let Some(f) = floor {
        items.push(Item::HLine { y: f, color: grey, text: None });
        legend.push(LegendEntry::sample(
            format!("floor: ≤ {f:.0e} (incl. ≤ 0)"),
            grey,
            Some((1, Some((6.0, 4.0)))),
            None,
        ));
        if !below.is_empty() {
            notes.push(format!("On the floor line (below {f:.0e}, or negative: energy gained): {}.", below.join("; ")));
        }
    }
    if !full.is_empty() {
        notes.push(format!(
            "Hollow markers, fitted over the whole run because the motion never decayed to 10 % of its first swing \
             (large, nonlinear motion included): {}.",
            full.join("; ")
        ));
    }
    if !missing.is_empty() {
        notes.push(format!("No value (not drawn): {}.", missing.join("; ")));
    }
    let panel = Panel {
        title: String::new(),
        x: Axis { reversed: true, ..Axis::log("time step dt (s)", x.0, x.1) },
        y: Axis::log("measured damping ratio ζ₁ of mode 1", ymin, ymax),
        items,
        corner: if drawn == 0 { vec!["no value to draw (see below)".to_string()] } else { Vec::new() },
        corner_at: Corner::TopRight,
    };
    let figure = Figure {
        title: format!("Damping ratio of mode 1 vs time step — k = {} N/m", short(k)),
        subtitle: vec![format!(
            "{} runs; {} of {} nodes",
            at_k.len(),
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
    Built { stem: format!("damping-mode1-k{}", super::file_short(k)), figure, diverged: Vec::new() }
}
