//! Rest shapes: each method's own rest shape (its quasi-static fixed point) over the
//! exact equilibrium, deviations exaggerated by a stated factor, and the deviation of
//! every free node on a log axis. 3-D scenes (cloth, block) get two orthographic views
//! (side x–y, front z–y) and a top-view (x–z) colour map of each node's deviation.

use springbench_core::fixed_point::{FixedPointOptions, solve};
use springbench_core::sweep::SweepRow;
use springbench_core::{AnyScene, Scene, build_integrator, equilibrium};

use super::dynamics::{options_for, rerun_methods, scene_at};
use super::static_error::FLOOR_M;
use super::{Built, ChartOptions, Style, log_range, series_label, short, stiffnesses};
use crate::Failure;
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel, RGBColor, Shape};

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

/// Every rest-shape run (the fixed point of up to [`FIXED_POINT_STEPS`] steps) and the
/// exact equilibrium checked against `limits` before any starts.
fn check_fixed_points<const D: usize>(
    scene: &Scene<D>,
    methods: &[(String, Option<usize>)],
    dt: f64,
    limits: &springbench_core::Limits,
) -> Result<(), Failure> {
    let footprint = springbench_core::Footprint::new(scene);
    springbench_core::simulation::check_equilibrium_memory(&footprint, limits)?;
    let opts = springbench_core::RunOptions {
        horizon: dt * FIXED_POINT_STEPS as f64,
        record_frames: false,
        limits: *limits,
        ..Default::default()
    };
    for (m, it) in methods {
        opts.check_method_on(&footprint, m, dt, &options_for(*it))?;
    }
    Ok(())
}

/// Steps the rest-shape runs take at most.
const FIXED_POINT_STEPS: usize = 100_000;

/// The method's rest shape: its static fixed point from the exact equilibrium, solved as
/// the sweep's `static_bias_max_m` is ([`solve`], tolerance 1e-14 m, at most
/// [`FIXED_POINT_STEPS`] applications); an error with the solver's reason (diverged, or not
/// converged with its residual) when it is not found.
fn rest_shape<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn springbench_core::Integrator<D>,
    exact: &[springbench_core::Vector<D>],
) -> Result<Vec<springbench_core::Vector<D>>, String> {
    let options = FixedPointOptions { tolerance: 1e-14, max_applications: FIXED_POINT_STEPS, ..Default::default() };
    let fp = solve(scene, integrator, exact, &options).map_err(|e| e.to_string())?;
    if fp.status.converged() {
        Ok(fp.positions)
    } else {
        Err(format!("{} ({})", fp.status.label(), fp.failure.unwrap_or_default()))
    }
}

fn xy<const D: usize>(p: &springbench_core::Vector<D>) -> (f64, f64) {
    (p[0], if D > 1 { p[1] } else { 0.0 })
}

/// The row of (`method`, `iterations`) at `k` and `dt` that recorded its rest shape
/// question (a shape, or a solve that did not converge), if one did.
fn recorded_row<'a>(
    rows: &'a [SweepRow],
    method: &str,
    iterations: Option<usize>,
    k: f64,
    dt: f64,
) -> Option<&'a SweepRow> {
    rows.iter().find(|r| {
        r.method == method
            && r.iterations == iterations
            && r.stiffness_n_per_m == k
            && r.time_step_s == dt
            && r.recorded.get().is_some()
            && r.static_status.is_some()
    })
}

/// The exact equilibrium and every method's rest shape: the one its row recorded (the
/// sweep's own fixed point), else solved now; methods without one as "label: reason".
#[allow(clippy::type_complexity)]
fn rest_shapes<const D: usize>(
    scene: &Scene<D>,
    rows: &[SweepRow],
    methods: &[(String, Option<usize>)],
    (k, dt): (f64, f64),
    limits: &springbench_core::Limits,
) -> Result<
    (Vec<springbench_core::Vector<D>>, Vec<(String, Option<usize>, Vec<springbench_core::Vector<D>>)>, Vec<String>),
    Failure,
> {
    let missing: Vec<(String, Option<usize>)> =
        methods.iter().filter(|(m, it)| recorded_row(rows, m, *it, k, dt).is_none()).cloned().collect();
    check_fixed_points(scene, &missing, dt, limits)?;
    let exact = equilibrium(scene)?.positions;
    let mut out = Vec::new();
    let mut failed = Vec::new();
    for (m, it) in methods {
        let it = *it;
        let result = match recorded_row(rows, m, it, k, dt) {
            Some(r) => match r.recorded.rest_shape() {
                Some(x) if x.len() == scene.len() * D => Ok(springbench_core::recording::unflatten::<D>(x)),
                Some(x) => Err(format!("recorded rest shape of {} numbers, not {}", x.len(), scene.len() * D)),
                None => Err(match r.static_status {
                    Some(springbench_core::fixed_point::FixedPointStatus::Diverged) => {
                        format!("diverged (application {})", r.static_applications.unwrap_or(0))
                    }
                    status => format!(
                        "{} (residual {} m after {} applications)",
                        status.map_or("-", |s| s.label()),
                        r.static_residual_m.map_or("-".to_string(), |v| format!("{v:.2e}")),
                        r.static_applications.unwrap_or(0)
                    ),
                }),
            },
            None => build_integrator(m, scene, dt, &options_for(it))
                .map_err(|e| e.to_string())
                .and_then(|mut integrator| rest_shape(scene, integrator.as_mut(), &exact)),
        };
        match result {
            Ok(x) => out.push((m.clone(), it, x)),
            Err(e) => failed.push(format!("{}: {e}", series_label(m, it))),
        }
    }
    Ok((exact, out, failed))
}

fn shapes<const D: usize>(
    scene: &Scene<D>,
    rows: &[SweepRow],
    methods: &[(String, Option<usize>)],
    at: (f64, f64),
    limits: &springbench_core::Limits,
) -> Result<Shapes, Failure> {
    let (exact, found, failed) = rest_shapes(scene, rows, methods, at, limits)?;
    let out = found
        .into_iter()
        .map(|(m, it, x)| Shape2 {
            label: series_label(&m, it),
            method: m,
            iterations: it,
            nodes: x.iter().map(xy).collect(),
        })
        .collect();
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
    let methods = rerun_methods(rows, style, options);
    let mut out = Vec::new();
    for k in stiffnesses(rows) {
        match scene_at(rows, options, k)? {
            AnyScene::Planar(s) => {
                out.push(chart(&shapes(&s, rows, &methods, (k, dt), &options.limits)?, style, k, dt))
            }
            AnyScene::Spatial(s) => {
                out.push(chart3(&shapes3(&s, rows, &methods, (k, dt), &options.limits)?, style, k, dt))
            }
        }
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
             equilibrium with zero velocity until no node moves by more than 1e-14 m, Anderson-accelerated when that \
             is slow (docs/fixed-points.md; iterations as in the dynamics charts). Thick grey: the exact equilibrium (sag {:.3} m); coloured: the method's shape with its \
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
    Built { stem: format!("rest-shapes-k{}", super::file_short(k)), figure, diverged: Vec::new() }
}

/// 1, 20, 5000, 2e5.
fn fmt_factor(v: f64) -> String {
    if v < 1e5 { format!("{v}") } else { format!("{v:.0e}") }
}

/// One method's 3-D rest shape: (label, method, iterations, node positions).
type Method3 = (String, String, Option<usize>, Vec<[f64; 3]>);

/// A 3-D scene's rest shapes: node positions (x, y, z) of the exact equilibrium, the start
/// and each method's fixed point.
struct Shapes3 {
    exact: Vec<[f64; 3]>,
    start: Vec<[f64; 3]>,
    pinned: Vec<bool>,
    methods: Vec<Method3>,
    failed: Vec<String>,
}

fn xyz(p: &springbench_core::Vector<3>) -> [f64; 3] {
    [p[0], p[1], p[2]]
}

fn shapes3(
    scene: &Scene<3>,
    rows: &[SweepRow],
    methods: &[(String, Option<usize>)],
    at: (f64, f64),
    limits: &springbench_core::Limits,
) -> Result<Shapes3, Failure> {
    let (exact, found, failed) = rest_shapes(scene, rows, methods, at, limits)?;
    let out = found.into_iter().map(|(m, it, x)| (series_label(&m, it), m, it, x.iter().map(xyz).collect())).collect();
    Ok(Shapes3 {
        exact: exact.iter().map(xyz).collect(),
        start: scene.initial_positions().iter().map(xyz).collect(),
        pinned: (0..scene.len()).map(|n| scene.is_pinned(n)).collect(),
        methods: out,
        failed,
    })
}

fn distance3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Viridis-like colour at `t` in [0, 1] (dark blue → yellow), readable in grey scale too.
fn colormap(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 1.0 };
    let i = STOPS.iter().rposition(|(s, _)| *s <= t).unwrap_or(0).min(STOPS.len() - 2);
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let f = (t - a.0) / (b.0 - a.0);
    let c = |k: usize| (a.1[k] + f * (b.1[k] - a.1[k])).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

/// The median distance of a node to its nearest neighbour in the x–z plane (the size of
/// a node's cell in the top view).
fn spacing_xz(points: &[[f64; 3]]) -> f64 {
    let mut nearest: Vec<f64> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            points
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, q)| ((p[0] - q[0]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
                .filter(|d| *d > 1e-12)
                .fold(f64::INFINITY, f64::min)
        })
        .filter(|d| d.is_finite())
        .collect();
    nearest.sort_by(f64::total_cmp);
    nearest.get(nearest.len() / 2).copied().unwrap_or(0.1)
}

/// The nodes grouped by (x, z) column of their start positions: nodes closer than
/// `tolerance` in x and z (a block's layers) share a column, which the top view draws as one
/// cell. Columns in order of their first node.
fn columns_xz(points: &[[f64; 3]], tolerance: f64) -> Vec<Vec<usize>> {
    let mut index: std::collections::HashMap<(i64, i64), usize> = std::collections::HashMap::new();
    let mut columns: Vec<Vec<usize>> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let key = ((p[0] / tolerance).round() as i64, (p[2] / tolerance).round() as i64);
        let c = *index.entry(key).or_insert_with(|| {
            columns.push(Vec::new());
            columns.len() - 1
        });
        columns[c].push(i);
    }
    columns
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (a, b) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !a.is_finite() {
        return (0.0, 1.0);
    }
    let d = (b - a).abs().max(1e-6) * 0.08;
    (a - d, b + d)
}

fn chart3(s: &Shapes3, style: &Style, k: f64, dt: f64) -> Built {
    let exact_color = RGBColor(175, 175, 175);
    let pinned_color = RGBColor(120, 120, 120);
    let n = s.exact.len();
    // Point sizes that stay readable from a 10×10 to a 50×50 cloth.
    let dot = if n > 900 {
        1.4
    } else if n > 200 {
        2.2
    } else {
        3.2
    };
    let sag = s.exact.iter().zip(&s.start).map(|(&a, &b)| distance3(a, b)).fold(0.0, f64::max);
    // Deviations are exaggerated to a quarter of the sag, or of 5 % of the scene's size
    // when it sags less than that (a stiff block sags 0.3 mm: ×1 would show nothing).
    let extent = (0..3)
        .map(|c| {
            let (lo, hi) =
                s.start.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[c]), b.max(p[c])));
            if hi >= lo { (hi - lo).powi(2) } else { 0.0 }
        })
        .sum::<f64>()
        .sqrt();
    let visible = sag.max(0.05 * extent);
    let free: Vec<usize> = (0..n).filter(|&i| !s.pinned[i]).collect();
    let devs: Vec<Vec<f64>> =
        s.methods.iter().map(|m| m.3.iter().zip(&s.exact).map(|(&a, &b)| distance3(a, b)).collect()).collect();
    let values: Vec<f64> = devs.iter().flat_map(|d| free.iter().map(|&i| d[i])).filter(|v| v.is_finite()).collect();
    let (floor, lo, hi) = log_range(&values, FLOOR_M);
    let (llo, lhi) = (lo.log10(), hi.log10());
    let t_of = |v: f64| {
        let v = floor.map_or(v, |f| v.max(f));
        if v > 0.0 { (v.log10() - llo) / (lhi - llo) } else { 0.0 }
    };
    let cell = 0.5 * spacing_xz(&s.start);
    // A block has several nodes above each (x, z): the top view shows each column's
    // largest deviation, or it would only show the top layer (the block's pinned face).
    let columns = columns_xz(&s.start, 0.5 * cell);
    let layered = columns.iter().any(|c| c.len() > 1);
    let (tx0, tx1) = range(s.start.iter().map(|p| p[0]));
    let (tz0, tz1) = range(s.start.iter().map(|p| p[2]));
    let (tx0, tx1, tz0, tz1) = (tx0 - cell, tx1 + cell, tz0 - cell, tz1 + cell);
    let mut panels = Vec::new();
    let mut scales = Vec::new();
    for (m, d) in s.methods.iter().zip(&devs) {
        let (label, method, iterations, x) = m;
        let color = style.color(method);
        let dmax = d.iter().copied().fold(0.0, f64::max);
        let exact_here = dmax.is_nan() || dmax <= FLOOR_M;
        let scale = if exact_here || !dmax.is_finite() { 1.0 } else { nice_factor(0.25 * visible / dmax) };
        scales.push(format!("{label} ×{}", fmt_factor(scale)));
        let shape: Vec<[f64; 3]> = x
            .iter()
            .zip(&s.exact)
            .map(|(p, e)| [e[0] + scale * (p[0] - e[0]), e[1] + scale * (p[1] - e[1]), e[2] + scale * (p[2] - e[2])])
            .collect();
        let what = if exact_here { "on the exact".to_string() } else { format!("×{}", fmt_factor(scale)) };
        for (view, h, hname) in [("side", 0usize, "x (m)"), ("front", 2usize, "z (m)")] {
            let pts = |v: &[[f64; 3]]| -> Vec<(f64, f64)> { v.iter().map(|p| (p[h], p[1])).collect() };
            let all = s.exact.iter().chain(&s.start).chain(shape.iter());
            let (xa, xb) = range(all.clone().map(|p| p[h]));
            let (ya, yb) = range(all.map(|p| p[1]));
            panels.push(Panel {
                title: format!("{label} — {view} {}–y, {what}", &hname[..1]),
                x: Axis::linear(hname, xa, xb),
                y: Axis::linear("y (m)", ya, yb),
                items: vec![
                    Item::Markers {
                        points: pts(&s.exact),
                        marker: Marker { shape: Shape::Circle, color: exact_color, filled: true, size: dot + 1.6 },
                    },
                    Item::Markers {
                        points: pts(&shape),
                        marker: Marker { shape: style.shape(*iterations), color, filled: true, size: dot },
                    },
                ],
                corner: Vec::new(),
                corner_at: Corner::TopRight,
            });
        }
        // Top view: each column's true deviation (not exaggerated) as a coloured cell at its
        // start position: the largest over the column's free nodes (one node for a cloth),
        // grey when every node of the column is pinned.
        let items = columns
            .iter()
            .map(|column| {
                let p = s.start[column[0]];
                let mut free = column.iter().filter(|&&i| !s.pinned[i]).map(|&i| d[i]).peekable();
                let fill = if free.peek().is_none() { pinned_color } else { colormap(t_of(free.fold(0.0, f64::max))) };
                Item::Cell { x: (p[0] - cell, p[0] + cell), y: (p[2] - cell, p[2] + cell), color: fill }
            })
            .collect();
        panels.push(Panel {
            title: format!("{label} — top x–z, {}", if layered { "max deviation over y" } else { "deviation" }),
            x: Axis::linear("x (m)", tx0, tx1),
            y: Axis::linear("z (m)", tz0, tz1),
            items,
            corner: Vec::new(),
            corner_at: Corner::TopRight,
        });
    }
    let mut legend = vec![
        LegendEntry::sample(
            "exact equilibrium",
            exact_color,
            None,
            Some(Marker { shape: Shape::Circle, color: exact_color, filled: true, size: 4.5 }),
        ),
        LegendEntry::heading("Max deviation", RGBColor(30, 30, 30)),
    ];
    for ((label, method, iterations, _), d) in s.methods.iter().zip(&devs) {
        let max = d.iter().copied().fold(0.0, f64::max);
        legend.push(LegendEntry::sample(
            format!("{label}: {}", if max == 0.0 { "0".into() } else { format!("{max:.1e} m") }),
            style.color(method),
            None,
            Some(Marker { shape: style.shape(*iterations), color: style.color(method), filled: true, size: 4.0 }),
        ));
    }
    legend.push(LegendEntry::heading(
        if layered { "Top view: max deviation over y (m)" } else { "Top view: deviation (m)" },
        RGBColor(30, 30, 30),
    ));
    let decades = (lhi - llo).round().max(1.0) as i32;
    for e in (0..=decades).rev() {
        let v = 10f64.powf(llo.ceil() + e as f64);
        if v > hi {
            continue;
        }
        let text = match floor {
            Some(f) if (v / f - 1.0).abs() < 1e-9 => format!("≤ {v:.0e} m (floor, incl. 0)"),
            _ => format!("{v:.0e} m"),
        };
        legend.push(LegendEntry::sample(
            text,
            colormap(t_of(v)),
            None,
            Some(Marker { shape: Shape::Square, color: colormap(t_of(v)), filled: true, size: 6.0 }),
        ));
    }
    legend.push(LegendEntry::sample(
        "pinned node",
        pinned_color,
        None,
        Some(Marker { shape: Shape::Square, color: pinned_color, filled: true, size: 6.0 }),
    ));
    let mut notes = vec![format!(
        "Rest shape of each method = its quasi-static fixed point at dt = {} s (see the rope's rest-shape chart). \
         Per method: a side view (x–y) and a front view (z–y), orthographic, of its shape (coloured) over the \
         exact equilibrium (grey, largest displacement from the start {} m), its deviation multiplied by the \
         factor in the panel title ({}); then a top view (x–z, nodes at their start positions) coloured by \
         each node's true distance to its exact position, on one log colour scale for every method (legend, m).",
        short(dt),
        if sag >= 0.01 { format!("{sag:.3}") } else { format!("{sag:.2e}") },
        scales.join(", ")
    )];
    if layered {
        notes.push(
            "Several nodes share each (x, z) of the top view (the layers of a block): a cell shows the largest \
             deviation among the free nodes of its column, grey only when all of them are pinned (a block's pinned \
             top face would otherwise cover every layer below it)."
                .to_string(),
        );
    }
    if let Some(f) = floor {
        notes.push(format!(
            "A log colour scale cannot show zero: deviations of at most {f:.0e} m (round-off, or exactly 0) have \
             the floor's colour."
        ));
    }
    if !s.failed.is_empty() {
        notes.push(format!("No fixed point: {}.", s.failed.join("; ")));
    }
    let figure = Figure {
        title: format!("Rest shapes vs the exact equilibrium — k = {} N/m, dt = {} s", short(k), short(dt)),
        subtitle: vec![format!(
            "{n} nodes; per method: side and front views (deviation exaggerated ×factor), top view coloured by deviation"
        )],
        panels,
        columns: 3,
        panel_size: (330, 290),
        legend,
        legend_width: 260,
        notes,
    };
    Built { stem: format!("rest-shapes-k{}", super::file_short(k)), figure, diverged: Vec::new() }
}

#[cfg(test)]
mod tests {
    use super::columns_xz;

    #[test]
    fn a_blocks_layers_share_their_top_view_column_and_a_cloths_nodes_do_not() {
        // A 3 × 3 × 3 lattice, spacing 0.25 m, slightly perturbed (round-off).
        let mut block = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    block.push([0.25 * i as f64 + 1e-12 * k as f64, 0.25 * j as f64, 0.25 * k as f64]);
                }
            }
        }
        let columns = columns_xz(&block, 0.25 * 0.25);
        assert_eq!(columns.len(), 9);
        let same = |a: [f64; 3], b: [f64; 3]| (a[0] - b[0]).abs() < 1e-9 && (a[2] - b[2]).abs() < 1e-9;
        assert!(columns.iter().all(|c| c.len() == 3 && c.iter().all(|&n| same(block[n], block[c[0]]))));
        // Each column holds one node of each layer (y level).
        for c in &columns {
            let mut ys: Vec<f64> = c.iter().map(|&n| block[n][1]).collect();
            ys.sort_by(f64::total_cmp);
            assert_eq!(ys, vec![0.0, 0.25, 0.5]);
        }
        let cloth: Vec<[f64; 3]> = (0..16).map(|n| [0.1 * (n % 4) as f64, 0.0, 0.1 * (n / 4) as f64]).collect();
        assert!(columns_xz(&cloth, 0.025).iter().all(|c| c.len() == 1));
    }
}
