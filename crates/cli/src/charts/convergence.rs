//! Convergence within one step (core's [`springbench_core::convergence`]): the iterate's
//! error against the converged backward-Euler step versus iterations and versus wall time,
//! and the relative incremental-potential gap versus iterations, log scales, one chart
//! per (scene, k, dt, start state). Colour per method, line style per acceleration.

use springbench_core::convergence::{ConvergenceStudy, SceneStudy, Within, within};
use springbench_core::method::{Line, MethodLabel, catalogue};

use super::{Built, short};
use crate::Failure;
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Marker, Panel, RGBColor, Shape, rgb};

/// Errors below this are drawn on it (m): round-off of a 1 m scene.
pub const FLOOR_M: f64 = 1e-15;
/// Potential gaps below this are drawn on it.
const GAP_FLOOR: f64 = 1e-16;
/// The accuracy the summary asks for (m).
pub const TARGET_M: f64 = 1e-6;

/// Colour and dash of a label: the catalogue's colour (a variant shades its base method's)
/// and line family (solid plain, dashed Chebyshev, dotted Anderson).
fn line_style(label: &str, labels: &[String]) -> (RGBColor, Option<(f64, f64)>) {
    let dash = match MethodLabel::parse(label).map(|l| l.line()) {
        Ok(Line::Dashed) => Some((8.0, 4.0)),
        Ok(Line::Dotted) => Some((2.0, 3.0)),
        Ok(Line::Solid) | Err(_) => None,
    };
    (rgb(catalogue::color(label, labels)), dash)
}

fn labels(study: &ConvergenceStudy) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in &study.points {
        if !out.contains(&p.method) {
            out.push(p.method.clone());
        }
    }
    out
}

fn decades(values: impl Iterator<Item = f64>, floor: f64) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v.max(floor)), b.max(v)));
    if !(lo.is_finite() && hi > 0.0) {
        return (floor, 1.0);
    }
    (10f64.powf(lo.log10().floor()), 10f64.powf(hi.max(lo * 10.0).log10().ceil()))
}

/// The chart of one of a sweep's studies, its scene named in the title.
pub(crate) fn chart(of: &SceneStudy) -> Built {
    let (study, scene, k) = (&of.study, of.scene.as_str(), of.stiffness);
    let names = labels(study);
    let max_iterations = study.points.iter().map(|p| p.iterations).max().unwrap_or(1) as f64;
    let (emin, emax) = decades(study.points.iter().map(|p| p.error_m), FLOOR_M);
    let (gmin, gmax) = decades(study.points.iter().map(|p| p.potential_gap.abs()), GAP_FLOOR);
    let (wmin, wmax) = decades(study.points.iter().map(|p| p.wall_s), 1e-9);
    let series = |x: &dyn Fn(&springbench_core::convergence::ConvergencePoint) -> f64,
                  y: &dyn Fn(&springbench_core::convergence::ConvergencePoint) -> f64| {
        let mut items = Vec::new();
        for name in &names {
            let (color, dash) = line_style(name, &names);
            let points: Vec<(f64, f64)> =
                study.points.iter().filter(|p| &p.method == name).map(|p| (x(p), y(p))).collect();
            items.push(Item::Line { points: points.clone(), color, width: 2, dash });
            items.push(Item::Markers {
                points,
                marker: Marker { shape: Shape::Circle, color, filled: true, size: 2.5 },
            });
        }
        items.push(Item::Line {
            points: vec![(1e-12, TARGET_M), (1e12, TARGET_M)],
            color: RGBColor(150, 150, 150),
            width: 1,
            dash: Some((4.0, 4.0)),
        });
        items
    };
    let error = |p: &springbench_core::convergence::ConvergencePoint| p.error_m.max(FLOOR_M);
    let mut gap_items = series(&|p| p.iterations as f64, &|p| p.potential_gap.abs().max(GAP_FLOOR));
    gap_items.pop();
    let panels = vec![
        Panel {
            title: "error vs iterations".into(),
            x: Axis::log("iterations in the step", 1.0, max_iterations.max(10.0)),
            y: Axis::log("max distance to the backward-Euler step (m)", emin, emax),
            items: series(&|p| p.iterations as f64, &error),
            corner: vec!["better ↙".into()],
            corner_at: Corner::TopRight,
        },
        Panel {
            title: "error vs wall time".into(),
            x: Axis::log("wall time of the step (s)", wmin, wmax),
            y: Axis::log("max distance to the backward-Euler step (m)", emin, emax),
            items: series(&|p| p.wall_s, &error),
            corner: vec!["better ↙".into()],
            corner_at: Corner::TopRight,
        },
        Panel {
            title: "incremental-potential gap vs iterations".into(),
            x: Axis::log("iterations in the step", 1.0, max_iterations.max(10.0)),
            y: Axis::log("|Φ(x) − Φ(x*)| / |Φ(x*)|", gmin, gmax),
            items: gap_items,
            corner: vec![],
            corner_at: Corner::TopRight,
        },
    ];
    let mut legend = vec![LegendEntry::heading("Method (colour, line)", RGBColor(30, 30, 30))];
    for name in &names {
        let (color, dash) = line_style(name, &names);
        legend.push(LegendEntry::sample(name.clone(), color, Some((2, dash)), None));
    }
    legend.push(LegendEntry::sample(
        format!("target {} m", short(TARGET_M)),
        RGBColor(150, 150, 150),
        Some((1, Some((4.0, 4.0)))),
        None,
    ));
    let reached: Vec<String> = names
        .iter()
        .map(|n| match within(study, n, TARGET_M) {
            Within::Stays(p) => format!("{n} from {} it / {:.2e} s", p.iterations, p.wall_s),
            Within::Never => format!("{n} not within {} iterations", max_iterations),
            w => format!("{n} {}", w.describe()),
        })
        .collect();
    let notes = vec![
        format!(
            "One step of dt = {} s from the {} state; x* is the converged backward-Euler step (100 Newton \
             iterations, force residual {:.1e} N). Each point is one step with that many iterations; wall time \
             is the minimum of repeated timings of the step (construction, e.g. factorisation and the Chebyshev \
             ρ estimate, excluded). Errors below {} m and gaps below {} are drawn on those floors.",
            short(study.time_step_s),
            study.state.name(),
            study.exact_residual_n,
            short(FLOOR_M),
            short(GAP_FLOOR)
        ),
        format!("Stays within {} m (to the last rung): {}.", short(TARGET_M), reached.join("; ")),
    ];
    let stem = format!(
        "convergence-k{}-dt{}-{}",
        super::file_short(k),
        super::file_short(study.time_step_s),
        study.state.name()
    );
    let figure = Figure {
        title: format!(
            "Convergence within one step — {scene}, k = {} N/m, dt = {} s",
            short(k),
            short(study.time_step_s)
        ),
        subtitle: vec![format!(
            "from the {} state; solid: plain, dashed: Chebyshev, dotted: Anderson",
            study.state.name()
        )],
        panels,
        columns: 3,
        panel_size: (520, 420),
        legend,
        legend_width: 240,
        notes,
    };
    Built { stem, figure, diverged: Vec::new() }
}

/// One row of `convergence.csv`.
#[derive(serde::Serialize)]
struct CsvRow<'a> {
    scene: &'a str,
    stiffness_n_per_m: f64,
    time_step_s: f64,
    state: &'a str,
    method: &'a str,
    iterations: usize,
    error_m: f64,
    potential_gap: f64,
    wall_s: f64,
}

/// `convergence.csv` (one row per point of every study).
pub(crate) fn csv(studies: &[SceneStudy]) -> Result<Vec<u8>, Failure> {
    let fail = |e: &dyn std::fmt::Display| Failure::input(format!("cannot write convergence.csv: {e}"));
    let mut w = csv::Writer::from_writer(Vec::new());
    for SceneStudy { scene, stiffness, study } in studies {
        for p in &study.points {
            w.serialize(CsvRow {
                scene,
                stiffness_n_per_m: *stiffness,
                time_step_s: study.time_step_s,
                state: study.state.name(),
                method: &p.method,
                iterations: p.iterations,
                error_m: p.error_m,
                potential_gap: p.potential_gap,
                wall_s: p.wall_s,
            })
            .map_err(|e| fail(&e))?;
        }
    }
    w.into_inner().map_err(|e| fail(&e))
}
