//! Rest shapes: each method's own rest shape (its quasi-static fixed point) over the
//! exact equilibrium, deviations exaggerated by a stated factor, and the deviation of
//! every free node on a log axis.

use plotters::style::RGBColor;
use springbench_core::metrics::static_fixed_point;
use springbench_core::sweep::SweepRow;
use springbench_core::{AnyScene, Scene, build_integrator, equilibrium};

use super::dynamics::{options_for, rerun_methods, scene_at};
use super::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel};
use super::static_error::FLOOR_M;
use super::{Built, ChartOptions, Style, log_range, series_label, short, stiffnesses};
use crate::Failure;

struct Shape2 {
    label: String,
    method: String,
    iterations: Option<usize>,
    /// (x, y) of every node.
    nodes: Vec<(f64, f64)>,
}

struct Shapes {
    exact: Vec<(f64, f64)>,
    start: Vec<(f64, f64)>,
    pinned: Vec<bool>,
    methods: Vec<Shape2>,
    failed: Vec<String>,
}

fn xy<const D: usize>(p: &springbench_core::Vector<D>) -> (f64, f64) {
    (p[0], if D > 1 { p[1] } else { 0.0 })
}

fn shapes<const D: usize>(scene: &Scene<D>, methods: &[(String, Option<usize>)], dt: f64) -> Result<Shapes, Failure> {
    let exact = equilibrium(scene)?.positions;
    let mut out = Vec::new();
    let mut failed = Vec::new();
    for (m, it) in methods {
        let it = *it;
        let label = series_label(m, it);
        let result = build_integrator(m, scene, dt, &options_for(it))
            .and_then(|mut integrator| static_fixed_point(scene, integrator.as_mut(), &exact, 1e-14, 100_000));
        match result {
            Ok((x, _)) => {
                out.push(Shape2 { label, method: m.clone(), iterations: it, nodes: x.iter().map(xy).collect() })
            }
            Err(e) => failed.push(format!("{label}: {e}")),
        }
    }
    Ok(Shapes {
        exact: exact.iter().map(xy).collect(),
        start: scene.initial_positions().iter().map(xy).collect(),
        pinned: (0..scene.len()).map(|n| scene.is_pinned(n)).collect(),
        methods: out,
        failed,
    })
}

/// The largest 1, 2 or 5 × 10ⁿ not above `raw`, at least 1.
fn nice_factor(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 1.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    [5.0, 2.0, 1.0].iter().map(|m| m * mag).find(|v| *v <= raw).unwrap_or(mag).max(1.0)
}

fn distance(a: (f64, f64), b: (f64, f64)) -> f64 {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
}

pub(crate) fn charts(rows: &[SweepRow], style: &Style, options: &ChartOptions) -> Result<Vec<Built>, Failure> {
    let dt = options.dynamics_dt;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Failure::input(format!("rest-shape charts: dt {dt} must be finite and > 0")));
    }
    let methods = rerun_methods(rows, style);
    let mut out = Vec::new();
    for k in stiffnesses(rows) {
        let s = match scene_at(rows, options, k)? {
            AnyScene::Planar(s) => shapes(&s, &methods, dt)?,
            AnyScene::Spatial(s) => shapes(&s, &methods, dt)?,
        };
        out.push(chart(&s, style, k, dt));
    }
    Ok(out)
}

fn chart(s: &Shapes, style: &Style, k: f64, dt: f64) -> Built {
    let exact_color = RGBColor(185, 185, 185);
    let start_color = RGBColor(205, 205, 205);
    let deviation = |m: &Shape2| -> Vec<f64> { m.nodes.iter().zip(&s.exact).map(|(&a, &b)| distance(a, b)).collect() };
    let sag = s.exact.iter().zip(&s.start).map(|(&a, &b)| distance(a, b)).fold(0.0, f64::max);
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-6) * 0.08;
        (a - d, b + d)
    };
    // One panel per method, each with its own exaggeration so that its deviation shows
    // (one outlier would otherwise flatten every other method onto the exact shape).
    let mut panels = Vec::new();
    let mut scales = Vec::new();
    for m in &s.methods {
        let color = style.color(&m.method);
        let d = deviation(m).into_iter().fold(0.0, f64::max);
        let exact_here = d.is_nan() || d <= FLOOR_M;
        let scale = if exact_here || !d.is_finite() { 1.0 } else { nice_factor(0.25 * sag / d) };
        scales.push(format!("{} ×{}", m.label, fmt_factor(scale)));
        let shape: Vec<(f64, f64)> = m
            .nodes
            .iter()
            .zip(&s.exact)
            .map(|(&p, &e)| (e.0 + scale * (p.0 - e.0), e.1 + scale * (p.1 - e.1)))
            .collect();
        let mut all: Vec<(f64, f64)> = s.exact.clone();
        all.extend(s.start.iter().copied());
        all.extend(shape.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()));
        let (x0, x1) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (y0, y1) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let (xa, xb) = pad(x0, x1);
        let (ya, yb) = pad(y0, y1);
        // Room under the shape for the "max deviation" line.
        let ya = ya - 0.18 * (yb - ya);
        panels.push(Panel {
            title: if exact_here {
                format!("{} — on the exact shape", m.label)
            } else {
                format!("{} — deviation ×{}", m.label, fmt_factor(scale))
            },
            x: Axis::linear("x (m)", xa, xb),
            y: Axis::linear("y (m)", ya, yb),
            items: vec![
                Item::Line { points: s.start.clone(), color: start_color, width: 1, dash: Some((4.0, 4.0)) },
                Item::Line { points: s.exact.clone(), color: exact_color, width: 6, dash: None },
                Item::Line { points: shape.clone(), color, width: 2, dash: None },
                Item::Markers {
                    points: shape,
                    marker: Marker { shape: style.shape(m.iterations), color, filled: true, size: 3.5 },
                },
            ],
            corner: vec![if d == 0.0 { "max deviation 0".to_string() } else { format!("max deviation {d:.1e} m") }],
            corner_at: Corner::BottomCenter,
        });
    }
    // Last: the true deviation of every free node, log.
    let free: Vec<usize> = (0..s.exact.len()).filter(|&i| !s.pinned[i]).collect();
    let devs: Vec<Vec<f64>> = s.methods.iter().map(deviation).collect();
    let values: Vec<f64> = devs.iter().flat_map(|d| free.iter().map(|&i| d[i])).filter(|v| v.is_finite()).collect();
    let (floor, lo, hi) = log_range(&values, FLOOR_M);
    let clamp = |v: f64| floor.map_or(v, |f| v.max(f));
    let mut items = Vec::new();
    for (m, d) in s.methods.iter().zip(&devs) {
        let color = style.color(&m.method);
        let pts: Vec<(f64, f64)> = free.iter().map(|&i| (s.exact[i].0, clamp(d[i]))).collect();
        items.push(Item::Line { points: pts.clone(), color, width: 2, dash: None });
        items.push(Item::Markers {
            points: pts,
            marker: Marker { shape: style.shape(m.iterations), color, filled: true, size: 4.0 },
        });
    }
    if let Some(f) = floor {
        items.push(Item::HLine { y: f, color: RGBColor(90, 90, 90), text: None });
    }
    let (fx0, fx1) =
        free.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| (a.min(s.exact[i].0), b.max(s.exact[i].0)));
    let (rx0, rx1) = if fx0.is_finite() { pad(fx0, fx1) } else { (0.0, 1.0) };
    panels.push(Panel {
        title: "true deviation of every free node".into(),
        x: Axis::linear("node position x (m)", rx0, rx1),
        y: Axis::log("distance to the exact node (m)", lo, hi),
        items,
        corner: Vec::new(),
        corner_at: Corner::TopRight,
    });
    let mut legend = vec![
        LegendEntry::sample("exact equilibrium", exact_color, Some((6, None)), None),
        LegendEntry::sample("start (straight)", start_color, Some((1, Some((4.0, 4.0)))), None),
        LegendEntry::heading("Max deviation", RGBColor(30, 30, 30)),
    ];
    for (m, d) in s.methods.iter().zip(&devs) {
        let max = d.iter().copied().fold(0.0, f64::max);
        legend.push(LegendEntry::sample(
            format!("{}: {}", m.label, if max == 0.0 { "0".into() } else { format!("{max:.1e} m") }),
            style.color(&m.method),
            Some((2, None)),
            Some(Marker { shape: style.shape(m.iterations), color: style.color(&m.method), filled: true, size: 4.0 }),
        ));
    }
    if let Some(f) = floor {
        legend.push(LegendEntry::sample(
            format!("floor: ≤ {f:.0e} m (incl. 0)"),
            RGBColor(90, 90, 90),
            Some((1, Some((6.0, 4.0)))),
            None,
        ));
    }
    let mut notes = vec![
        format!(
            "Rest shape of each method = its quasi-static fixed point at dt = {} s: its step repeated from the exact \
             equilibrium with zero velocity until no node moves by more than 1e-14 m (iterations as in the dynamics \
             charts). Thick grey: the exact equilibrium (sag {:.3} m); coloured: the method's shape with its \
             deviation from the exact one multiplied by the factor in the panel title, chosen per method so that it \
             shows ({}). The axes are not to the same scale. Last panel: the true deviations on a log axis.",
            short(dt),
            sag,
            scales.join(", ")
        ),
        "The reference is not shown (its rest shape is exact by construction).".to_string(),
    ];
    if let Some(f) = floor {
        notes.push(super::floor_note("deviations", f, FLOOR_M, "m"));
    }
    if !s.failed.is_empty() {
        notes.push(format!("No fixed point: {}.", s.failed.join("; ")));
    }
    let figure = Figure {
        title: format!("Rest shapes vs the exact equilibrium — k = {} N/m, dt = {} s", short(k), short(dt)),
        subtitle: vec!["Each method's own rest shape over the exact one, deviations exaggerated per panel".into()],
        panels,
        columns: 4,
        panel_size: (310, 270),
        legend,
        legend_width: 250,
        notes,
    };
    Built { stem: format!("rest-shapes-k{}", short(k)), figure, diverged: Vec::new() }
}

/// 1, 20, 5000, 2e5.
fn fmt_factor(v: f64) -> String {
    if v < 1e5 { format!("{v}") } else { format!("{v:.0e}") }
}
