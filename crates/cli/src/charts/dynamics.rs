//! Dynamics: kinetic energy over the first seconds for each method with the reference
//! trajectory on the same axes, and the energy above the rest state over time. The
//! traces are the ones the sweep's rows recorded ([`springbench_core::recording`]); only a
//! table read back from disk (no recordings) has its runs made again through core.

use springbench_core::energy::{elastic_energy, gravity_energy};
use springbench_core::method::reference::{Scheme, scheme_in_effect};
use springbench_core::sweep::{SweepRow, SweepScene};
use springbench_core::{
    AnyScene, MethodOptions, OptionValue, Outcome, RunOptions, Scene, build_integrator, equilibrium, run,
};

use super::{Built, ChartOptions, Style, log_range, series_label, short};
use crate::Failure;
use springbench_render::plot::{Axis, Corner, Figure, Item, LegendEntry, Panel, RGBColor};

/// The registry options for `iterations` (none if the method has no such option).
pub(crate) fn options_for(iterations: Option<usize>) -> MethodOptions {
    let mut o = MethodOptions::new();
    if let Some(n) = iterations {
        o.insert("iterations".into(), OptionValue::Int(n as i64));
    }
    o
}

/// The scene the sweep ran at stiffness `k` (`rows` are of one scene), brought to `k` the
/// way `run` and `sweep` do ([`SweepScene::at_stiffness`]): the given scene (`--scene`),
/// else the scene of the rows' name among the parsed ones ([`ChartOptions::scenes`]), else
/// the rows' `scene` parsed (a spec rebuilt at `k` with its shear and bend ratios kept, a
/// scene file read with every spring set to `k`), else the default rope of the sweep's size.
pub(crate) fn scene_at(rows: &[SweepRow], options: &ChartOptions, k: f64) -> Result<AnyScene, Failure> {
    let name = rows[0].scene.as_str();
    let parsed;
    let scene = match options.scene.as_ref().or_else(|| options.scenes.iter().find(|s| s.name() == name)) {
        Some(s) => s,
        None => {
            parsed = match name {
                "" => SweepScene::Rope(rows.iter().find(|r| r.stiffness_n_per_m == k).unwrap_or(&rows[0]).nodes),
                name => crate::scene_args::resolve_scene(name)?,
            };
            &parsed
        }
    };
    Ok(scene.at_stiffness(k, &options.limits)?)
}

/// The methods re-run for the dynamics and rest-shape charts (the sweep's, minus the
/// reference, which is drawn on its own), with their iteration counts
/// ([`super::shown_iterations`]).
pub(crate) fn rerun_methods(rows: &[SweepRow], style: &Style, options: &ChartOptions) -> Vec<(String, Option<usize>)> {
    style
        .methods()
        .iter()
        .filter(|m| m.as_str() != "reference")
        .map(|m| (m.clone(), super::shown_iterations(rows, options, m)))
        .collect()
}

/// One recorded run.
pub(crate) struct Trace {
    pub method: String,
    pub iterations: Option<usize>,
    pub time: Vec<f64>,
    pub kinetic: Vec<f64>,
    /// Total energy minus the potential of the exact equilibrium (J).
    pub excess: Vec<f64>,
    pub diverged_at: Option<f64>,
}

fn trace<const D: usize>(
    scene: &Scene<D>,
    method: &str,
    iterations: Option<usize>,
    dt: f64,
    seconds: f64,
    rest_potential: f64,
) -> Result<Trace, String> {
    let mut integrator = build_integrator(method, scene, dt, &options_for(iterations)).map_err(|e| e.to_string())?;
    // Energies only: no frames kept.
    let opts = RunOptions { horizon: seconds, stop_at_rest: false, record_frames: false, ..RunOptions::default() };
    let r = run(scene, integrator.as_mut(), None, &opts).map_err(|e| e.to_string())?;
    Ok(Trace {
        method: method.to_string(),
        iterations,
        time: r.time.clone(),
        kinetic: r.energies.iter().map(|e| e.kinetic).collect(),
        excess: r.energies.iter().map(|e| e.total() - rest_potential).collect(),
        diverged_at: match r.outcome {
            Outcome::Diverged { time, .. } => Some(time),
            _ => None,
        },
    })
}

/// A row's recorded motion as a chart trace.
fn recorded_trace(method: &str, iterations: Option<usize>, t: &springbench_core::recording::Trace) -> Trace {
    Trace {
        method: method.to_string(),
        iterations,
        time: t.time_s.clone(),
        kinetic: t.kinetic_j.clone(),
        excess: t.excess_j.clone(),
        diverged_at: t.diverged_at_s,
    }
}

/// The motion `rows` recorded for (`method`, `iterations`) at the dynamics stiffness `k`
/// and step `dt`, if one did.
pub(crate) fn recorded_motion<'a>(
    rows: &'a [SweepRow],
    method: &str,
    iterations: Option<usize>,
    k: f64,
    dt: f64,
) -> Option<&'a springbench_core::recording::Trace> {
    rows.iter()
        .filter(|r| r.method == method && r.iterations == iterations)
        .filter(|r| r.stiffness_n_per_m == k && r.time_step_s == dt)
        .find_map(|r| r.recorded.motion())
}

/// The reference trajectory `rows` recorded at `k` and `dt`, if they did.
pub(crate) fn recorded_reference(rows: &[SweepRow], k: f64, dt: f64) -> Option<&springbench_core::recording::Trace> {
    rows.iter().filter(|r| r.stiffness_n_per_m == k && r.time_step_s == dt).find_map(|r| r.recorded.reference())
}

/// The traces of the dynamics charts and how many were made again.
struct Traces {
    reference: Option<Trace>,
    methods: Vec<Trace>,
    /// Methods that could not run: (label, reason).
    failed: Vec<(String, String)>,
    /// Runs made again because no row recorded them (the reference included).
    rerun: usize,
}

/// The reference (if `with_reference`: none is run otherwise) and each method's trace:
/// what `rows` recorded, else a run made now.
fn traces<const D: usize>(
    scene: &Scene<D>,
    rows: &[SweepRow],
    methods: &[(String, Option<usize>)],
    (k, dt, seconds): (f64, f64, f64),
    limits: &springbench_core::Limits,
    with_reference: bool,
) -> Result<Traces, Failure> {
    let reference_recorded = recorded_reference(rows, k, dt);
    let rerun_reference = with_reference && reference_recorded.is_none();
    let missing: Vec<&(String, Option<usize>)> =
        methods.iter().filter(|(m, it)| recorded_motion(rows, m, *it, k, dt).is_none()).collect();
    // Every run is checked against the limits before any starts: over a limit is an
    // error of the command, not a chart gap.
    let rest = if rerun_reference || !missing.is_empty() {
        let footprint = springbench_core::Footprint::new(scene);
        let opts = RunOptions { horizon: seconds, record_frames: false, limits: *limits, ..RunOptions::default() };
        springbench_core::simulation::check_equilibrium_memory(&footprint, limits)?;
        if rerun_reference {
            opts.check_method_on(&footprint, "reference", dt, &MethodOptions::new())?;
        }
        for (m, it) in &missing {
            opts.check_method_on(&footprint, m, dt, &options_for(*it))?;
        }
        let exact = equilibrium(scene)?.positions;
        elastic_energy(scene, &exact) + gravity_energy(scene, &exact)
    } else {
        0.0
    };
    let reference = match (with_reference, reference_recorded) {
        (false, _) => None,
        (true, Some(t)) => Some(recorded_trace("reference", None, t)),
        (true, None) => Some(trace(scene, "reference", None, dt, seconds, rest).map_err(Failure::input)?),
    };
    let mut out = Vec::new();
    let mut failed = Vec::new();
    for (m, it) in methods {
        let it = *it;
        if let Some(t) = recorded_motion(rows, m, it, k, dt) {
            out.push(recorded_trace(m, it, t));
            continue;
        }
        match trace(scene, m, it, dt, seconds, rest) {
            Ok(t) => out.push(t),
            Err(e) => failed.push((series_label(m, it), e)),
        }
    }
    Ok(Traces { reference, methods: out, failed, rerun: missing.len() + usize::from(rerun_reference) })
}

pub(crate) fn charts(rows: &[SweepRow], style: &Style, options: &ChartOptions) -> Result<Vec<Built>, Failure> {
    let k = options.dynamics_stiffness;
    let dt = options.dynamics_dt;
    let seconds = options.dynamics_seconds;
    if !(k.is_finite() && k > 0.0 && dt.is_finite() && dt > 0.0 && seconds.is_finite() && seconds > 0.0) {
        return Err(Failure::input(format!(
            "dynamics charts: stiffness {k}, dt {dt} and seconds {seconds} must be finite and > 0"
        )));
    }
    if seconds / dt > 2e6 {
        return Err(Failure::input(format!("dynamics charts: {seconds} s at dt {dt} s is more than 2e6 steps")));
    }
    let scene = scene_at(rows, options, k)?;
    let methods = rerun_methods(rows, style, options);
    let with_reference = options.reference;
    let window = (k, dt, seconds);
    let (nodes, scheme, made) = match &scene {
        AnyScene::Planar(s) => {
            (s.len(), reference_scheme(s, dt), traces(s, rows, &methods, window, &options.limits, with_reference)?)
        }
        AnyScene::Spatial(s) => {
            (s.len(), reference_scheme(s, dt), traces(s, rows, &methods, window, &options.limits, with_reference)?)
        }
    };
    let Traces { reference, methods: traces, failed, rerun } = made;
    let setting = format!("k = {} N/m, dt = {} s, {} nodes", short(k), short(dt), nodes);
    let about_reference = match (&reference, scheme) {
        (None, _) => "No reference curve: the sweep's reference window is 0 (no reference run).",
        (Some(_), Scheme::Dop853) => {
            "The reference is DOP853 with error control (rtol 1e-10, atol 1e-12) and dense output: the true motion, \
             sampled at the same dt."
        }
        (Some(_), _) => {
            "The reference is RK4 with its internal step from ω_max, checked by halving: the true motion, sampled at \
             the same dt."
        }
    };
    let source = if rerun == 0 {
        "Recorded by the sweep's own runs (none made again)".to_string()
    } else {
        format!("{rerun} of these runs made again for the charts (the table holds no recording of them)")
    };
    let mut common_notes = vec![format!(
        "{source}: {setting}, from the straight start, over {seconds} s; a run at rest before that goes on as one that \
         does not stop at rest. Iterations per step: each method's middle count in the table. {about_reference}"
    )];
    if let Some(r) = &reference
        && r.time.last().is_some_and(|&end| end < seconds * (1.0 - 1e-9))
    {
        common_notes.push(format!(
            "The reference is drawn over the sweep's reference window, {} s (where it is trusted).",
            short(r.time.last().copied().unwrap_or(0.0))
        ));
    }
    let diverged: Vec<String> = traces
        .iter()
        .filter_map(|t| {
            t.diverged_at.map(|at| format!("{} diverged at {at:.3} s", series_label(&t.method, t.iterations)))
        })
        .collect();
    if !diverged.is_empty() {
        common_notes.push(format!("Diverged: {} (drawn up to the last finite step).", diverged.join("; ")));
    }
    for (label, e) in &failed {
        common_notes.push(format!("{label} could not run: {e}."));
    }
    for group in coinciding(&traces) {
        common_notes.push(format!(
            "{} agree to 1 % of the largest Ek over the whole run: their curves lie on top of each other.",
            group.join(", ")
        ));
    }
    Ok(vec![
        ek_chart(reference.as_ref(), scheme, &traces, style, &setting, &common_notes, &diverged),
        energy_chart(reference.as_ref(), scheme, &traces, style, &setting, &common_notes, &diverged),
    ])
}

/// The time axis' end: the longest trace (a reference cut at its trusted window ends
/// before the methods' runs).
fn shown_seconds(reference: Option<&Trace>, traces: &[Trace]) -> f64 {
    reference.into_iter().chain(traces).filter_map(|t| t.time.last().copied()).fold(0.0, f64::max).max(1e-9)
}

/// The scheme the reference runs on `scene` at `dt` with its default options.
fn reference_scheme<const D: usize>(scene: &Scene<D>, dt: f64) -> Scheme {
    scheme_in_effect(scene, dt, &MethodOptions::new()).unwrap_or(Scheme::Rk4)
}

/// The legend's name of the reference curve.
fn reference_label(scheme: Scheme) -> &'static str {
    match scheme {
        Scheme::Dop853 => "reference (DOP853)",
        _ => "reference (RK4)",
    }
}

const REFERENCE_COLOR: RGBColor = RGBColor(185, 185, 185);

/// Groups of traces whose kinetic energies agree to 1 % of the largest value: they are
/// drawn over each other, and the caption says so.
fn coinciding(traces: &[Trace]) -> Vec<Vec<String>> {
    let scale = traces.iter().flat_map(|t| t.kinetic.iter().copied()).filter(|v| v.is_finite()).fold(0.0, f64::max);
    let same = |a: &Trace, b: &Trace| {
        a.kinetic.len() == b.kinetic.len()
            && a.kinetic.iter().zip(&b.kinetic).all(|(x, y)| (x - y).abs() <= 0.01 * scale)
    };
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for i in 0..traces.len() {
        match groups.iter_mut().find(|g| same(&traces[g[0]], &traces[i])) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    groups
        .into_iter()
        .filter(|g| g.len() > 1)
        .map(|g| g.iter().map(|&i| series_label(&traces[i].method, traces[i].iterations)).collect())
        .collect()
}

fn ek_chart(
    reference: Option<&Trace>,
    scheme: Scheme,
    traces: &[Trace],
    style: &Style,
    setting: &str,
    notes: &[String],
    diverged: &[String],
) -> Built {
    let seconds = shown_seconds(reference, traces);
    let ref_max = reference.map_or(0.0, |r| r.kinetic.iter().copied().fold(0.0, f64::max));
    let cap = if ref_max > 0.0 { 2.0 * ref_max } else { f64::INFINITY };
    let mut top = ref_max;
    for t in traces {
        top = top.max(t.kinetic.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max).min(cap));
    }
    let top = if top > 0.0 { top * 1.08 } else { 1.0 };
    let mut panels = Vec::new();
    for t in traces {
        let color = style.color(&t.method);
        let max = t.kinetic.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
        let mut corner = Vec::new();
        if let Some(at) = t.diverged_at {
            corner.push(format!("diverged at {at:.2} s"));
        }
        if max > top {
            corner.push(format!("clipped: peak {max:.2e} J"));
        }
        panels.push(Panel {
            title: series_label(&t.method, t.iterations),
            x: Axis::linear("time (s)", 0.0, seconds),
            y: Axis::linear("kinetic energy (J)", 0.0, top),
            items: reference
                .map(|r| Item::Line {
                    points: r.time.iter().copied().zip(r.kinetic.iter().copied()).collect(),
                    color: REFERENCE_COLOR,
                    width: 2,
                    dash: None,
                })
                .into_iter()
                .chain([Item::Line {
                    points: t.time.iter().copied().zip(t.kinetic.iter().copied()).collect(),
                    color,
                    width: 2,
                    dash: None,
                }])
                .collect(),
            corner,
            corner_at: Corner::TopRight,
        });
    }
    let mut legend: Vec<LegendEntry> = reference
        .map(|_| LegendEntry::sample(reference_label(scheme), REFERENCE_COLOR, Some((2, None)), None))
        .into_iter()
        .collect();
    for t in traces {
        legend.push(LegendEntry::sample(
            series_label(&t.method, t.iterations),
            style.color(&t.method),
            Some((2, None)),
            None,
        ));
    }
    let mut n = notes.to_vec();
    n.push(if reference.is_some() {
        "Each panel: one method (colour) over the reference (grey) on the same axes; the y range is shared and \
         capped at twice the reference's largest Ek."
            .to_string()
    } else {
        "Each panel: one method; the y range is shared.".to_string()
    });
    let title =
        if reference.is_some() { "Kinetic energy over time vs the reference" } else { "Kinetic energy over time" };
    Built {
        stem: "dynamics-ek".into(),
        figure: Figure {
            title: format!("{title} — {setting}"),
            subtitle: vec!["Ek peaks: oscillation; lower and fewer peaks than the reference: numerical damping".into()],
            panels,
            columns: 3,
            panel_size: (380, 280),
            legend,
            legend_width: 200,
            notes: n,
        },
        diverged: diverged.to_vec(),
    }
}

fn energy_chart(
    reference: Option<&Trace>,
    scheme: Scheme,
    traces: &[Trace],
    style: &Style,
    setting: &str,
    notes: &[String],
    diverged: &[String],
) -> Built {
    let first = reference.or(traces.first());
    let seconds = shown_seconds(reference, traces);
    let start = first.and_then(|r| r.excess.first().copied()).unwrap_or(1.0).abs().max(1e-300);
    let floor_limit = start * 1e-7;
    let cap = start * 100.0;
    let mut values: Vec<f64> = reference.map_or_else(Vec::new, |r| r.excess.clone());
    for t in traces {
        values.extend(t.excess.iter().copied().filter(|v| v.is_finite()).map(|v| v.min(cap)));
    }
    let (floor, ymin, ymax) = log_range(&values.iter().map(|v| v.max(0.0)).collect::<Vec<_>>(), floor_limit);
    let clamp = |v: f64| floor.map_or(v, |f| v.max(f));
    let mut items: Vec<Item> = reference
        .map(|r| Item::Line {
            points: r.time.iter().copied().zip(r.excess.iter().map(|&v| clamp(v))).collect(),
            color: REFERENCE_COLOR,
            width: 5,
            dash: None,
        })
        .into_iter()
        .collect();
    let mut legend: Vec<LegendEntry> = reference
        .map(|_| LegendEntry::sample(reference_label(scheme), REFERENCE_COLOR, Some((5, None)), None))
        .into_iter()
        .collect();
    for t in traces {
        let color = style.color(&t.method);
        items.push(Item::Line {
            points: t.time.iter().copied().zip(t.excess.iter().map(|&v| clamp(v))).collect(),
            color,
            width: 2,
            dash: None,
        });
        legend.push(LegendEntry::sample(series_label(&t.method, t.iterations), color, Some((2, None)), None));
    }
    let mut n = notes.to_vec();
    n.push(format!(
        "Energy above the exact rest state: kinetic + elastic + gravity energy minus the potential of the exact \
         equilibrium (J), log scale: an energy-conserving integrator stays flat (the reference), numerical damping \
         falls, and a method that rests off the exact shape levels out above zero.{}",
        floor.map_or(String::new(), |f| format!(" {}", super::floor_note("energies", f, floor_limit, "J")))
    ));
    if let Some(f) = floor {
        items.push(Item::HLine { y: f, color: RGBColor(90, 90, 90), text: Some(format!("≤ {f:.0e} J")) });
    }
    Built {
        stem: "dynamics-energy".into(),
        figure: Figure {
            title: format!("Energy above the rest state over time — {setting}"),
            subtitle: vec!["E(t) − V(x_eq): flat = energy conserved, falling = numerical damping".into()],
            panels: vec![Panel {
                title: String::new(),
                x: Axis::linear("time (s)", 0.0, seconds),
                y: Axis::log("E − V(x_eq) (J)", ymin, ymax),
                items,
                corner: Vec::new(),
                corner_at: Corner::TopRight,
            }],
            columns: 1,
            panel_size: (820, 480),
            legend,
            legend_width: 230,
            notes: n,
        },
        diverged: diverged.to_vec(),
    }
}
