//! Stability maps: one heat map per method, time step × stiffness, one panel per
//! iteration count, one colour per class, with the explicit limit dt = 2/ω_max drawn.

use springbench_core::stability::{Class, StabilityRow};

use super::{Chart, short};
use crate::Failure;
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Panel, RGBColor};

/// Class colours (Okabe–Ito): ok green, inaccurate yellow, no-rest blue, diverged vermillion.
pub fn class_color(class: Class) -> RGBColor {
    match class {
        Class::Ok => RGBColor(0, 158, 115),
        Class::Inaccurate => RGBColor(240, 228, 66),
        Class::NoRest => RGBColor(86, 180, 233),
        Class::Diverged => RGBColor(213, 94, 0),
    }
}

/// Sorted distinct values.
fn axis_values(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Cell edges half-way (in log scale) between neighbouring grid values.
fn edges(values: &[f64]) -> Vec<(f64, f64)> {
    let n = values.len();
    (0..n)
        .map(|i| {
            let step = |a: f64, b: f64| (b / a).sqrt();
            let lo = if i > 0 {
                values[i] / step(values[i - 1], values[i])
            } else if n > 1 {
                values[0] / step(values[0], values[1])
            } else {
                values[0] / 2.0
            };
            let hi = if i + 1 < n {
                values[i] * step(values[i], values[i + 1])
            } else if n > 1 {
                values[i] * step(values[i - 1], values[i])
            } else {
                values[0] * 2.0
            };
            (lo, hi)
        })
        .collect()
}

/// Renders one map per method into `out` (PNG and SVG).
pub fn render(rows: &[StabilityRow], out: &crate::output::OutputDir) -> Result<Vec<Chart>, Failure> {
    let mut methods: Vec<&str> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    let dts = axis_values(rows.iter().map(|r| r.time_step_s));
    let ks = axis_values(rows.iter().map(|r| r.stiffness_n_per_m));
    let (dt_edges, k_edges) = (edges(&dts), edges(&ks));
    // The explicit limit per stiffness (it depends on k only).
    let mut limit: Vec<(f64, f64)> = ks
        .iter()
        .filter_map(|&k| rows.iter().find(|r| r.stiffness_n_per_m == k).map(|r| (r.explicit_limit_dt_s, k)))
        .collect();
    limit.sort_by(|a, b| a.1.total_cmp(&b.1));
    let x_range = (dt_edges[0].0, dt_edges[dts.len() - 1].1);
    // (the limit line may run past these; the panel clips it)
    let y_range = (k_edges[0].0, k_edges[ks.len() - 1].1);
    let mut charts = Vec::new();
    for method in methods {
        let of_method: Vec<&StabilityRow> = rows.iter().filter(|r| r.method == method).collect();
        let mut counts: Vec<Option<usize>> = Vec::new();
        for r in &of_method {
            if !counts.contains(&r.iterations) {
                counts.push(r.iterations);
            }
        }
        counts.sort();
        let mut panels = Vec::new();
        let mut tally = [0usize; 4];
        for &n in &counts {
            let mut items = Vec::new();
            for r in of_method.iter().filter(|r| r.iterations == n) {
                let i = dts.iter().position(|&d| d == r.time_step_s).expect("dt on the axis");
                let j = ks.iter().position(|&k| k == r.stiffness_n_per_m).expect("k on the axis");
                items.push(Item::Cell { x: dt_edges[i], y: k_edges[j], color: class_color(r.class) });
                tally[r.class as usize] += 1;
            }
            // The line is clipped to the panel, so points outside the dt range still count.
            if limit.len() >= 2 {
                items.push(Item::Line {
                    points: limit.clone(),
                    color: RGBColor(20, 20, 20),
                    width: 2,
                    dash: Some((7.0, 4.0)),
                });
            }
            panels.push(Panel {
                title: match n {
                    Some(n) => format!("{n} iteration{}", if n == 1 { "" } else { "s" }),
                    None => "no iterations".to_string(),
                },
                x: Axis::log("time step dt (s)", x_range.0, x_range.1),
                y: Axis::log("stiffness k (N/m)", y_range.0, y_range.1),
                items,
                corner: Vec::new(),
                corner_at: Corner::TopRight,
            });
        }
        let mut legend = vec![LegendEntry::heading("Class", RGBColor(30, 30, 30))];
        for class in [Class::Ok, Class::Inaccurate, Class::NoRest, Class::Diverged] {
            legend.push(LegendEntry::sample(
                format!("{} ({})", class.label(), tally[class as usize]),
                class_color(class),
                Some((10, None)),
                None,
            ));
        }
        legend.push(LegendEntry::sample("dt = 2/ω_max", RGBColor(20, 20, 20), Some((2, Some((7.0, 4.0)))), None));
        let diverged: Vec<String> = of_method
            .iter()
            .filter(|r| r.class == Class::Diverged)
            .map(|r| {
                format!(
                    "{} k={} dt={} ({} at {} s)",
                    r.iterations.map_or(String::new(), |n| format!("{n} it")),
                    short(r.stiffness_n_per_m),
                    short(r.time_step_s),
                    r.divergence.as_ref().map_or("diverged".to_string(), |d| d.to_string()),
                    r.diverged_at_s.map_or("?".into(), |t| format!("{t:.3}"))
                )
            })
            .collect();
        let notes = vec![
            "ok: came to rest with max error ≤ tolerance × the exact sag; inaccurate: at rest, error above it; \
             no-rest: bounded but still moving at the horizon; diverged: non-finite state or energy above the \
             blow-up bound. Dashed: the explicit stability limit dt = 2/ω_max at the exact equilibrium."
                .to_string(),
        ];
        let columns = counts.len().clamp(1, 2);
        let figure = Figure {
            title: format!("Stability map — {method} — {}", of_method.first().map_or("rope", |r| r.scene.as_str())),
            subtitle: vec![format!(
                "{} runs, {} nodes; time step × stiffness, one panel per iteration count",
                of_method.len(),
                of_method.first().map_or(0, |r| r.nodes)
            )],
            panels,
            columns,
            panel_size: (520, 400),
            legend,
            legend_width: 220,
            notes,
        };
        let stem = format!("stability-{method}");
        super::save(&figure, out, &stem)?;
        charts.push(Chart { stem, title: figure.title.clone(), caption: figure.notes.join(" "), diverged });
    }
    Ok(charts)
}
