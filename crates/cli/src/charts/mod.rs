//! Charts of a sweep: the study's static-error figures, accuracy against cost, dynamics
//! against the reference trajectory, and rest shapes. Each chart is written as PNG and
//! SVG. Colours are fixed per method and markers per iteration count across every chart.
//! What each chart shows is decided here; springbench-render's `plot` draws and encodes it.

pub(crate) mod convergence;
mod cost;
mod damping;
pub(crate) mod dynamics;
mod shapes;
pub mod stability;
mod static_error;

use rayon::prelude::*;
use std::path::{Path, PathBuf};

use springbench_core::sweep::SweepRow;
use springbench_core::{AnyScene, OutcomeKind};
use springbench_render::plot::{self, Figure, Marker, RGBColor, Shape, rgb};

use crate::Failure;

/// Writes `figure` as `stem.png` and `stem.svg` into `out` (the extensions appended, so
/// that a stem with a dot, as in `cost-accuracy-k2.5e3`, keeps its name), each through a
/// temporary file and listed in the folder's manifest.
pub fn save(figure: &Figure, out: &crate::output::OutputDir, stem: &str) -> Result<(), Failure> {
    let png = format!("{stem}.png");
    let svg = format!("{stem}.svg");
    let fail = |file: &str, e: &dyn std::fmt::Display| Failure::io(&format!("cannot draw chart {file}"), e);
    out.write(&png, &figure.to_png().map_err(|e| fail(&png, &e))?)?;
    out.write(&svg, figure.to_svg().map_err(|e| fail(&svg, &e))?.as_bytes())?;
    Ok(())
}

/// The name prefixes of the charts, by kind: the sweep's charts (`render_all`) and the
/// stability maps (`stability::render`).
const CHART_KINDS: [(&str, &[&str]); 2] = [
    (
        "sweep",
        &["static-error-", "static-bias-", "cost-accuracy-", "rest-shapes-", "dynamics-", "convergence-", "damping-"],
    ),
    ("stability", &["stability-"]),
];

/// The kind of chart (`"sweep"` or `"stability"`) a file named `name` is, if it is named
/// like a chart springbench writes (one of its stems, `.png` or `.svg`); `None` for
/// anything else (`sweep.csv`, `report.html`, `stability.md`, `notes.png`).
pub fn chart_kind(name: &str) -> Option<&'static str> {
    let stem = name.strip_suffix(".png").or_else(|| name.strip_suffix(".svg"))?;
    CHART_KINDS.iter().find_map(|(kind, prefixes)| {
        prefixes.iter().any(|p| stem.len() > p.len() && stem.starts_with(p)).then_some(*kind)
    })
}

/// Reads `sweep.csv` (empty cells are `None`), through the one input reader (a regular
/// file of at most [`springbench_core::input::MAX_INPUT_BYTES`]).
pub fn read_sweep(path: &Path) -> Result<Vec<SweepRow>, Failure> {
    let text = springbench_core::input::read_text(path, "sweep table")?;
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let rows: Vec<SweepRow> = reader
        .deserialize()
        .collect::<Result<_, _>>()
        .map_err(|e| Failure::input(format!("sweep table {}: {e}", path.display())))?;
    if rows.is_empty() {
        return Err(Failure::input(format!("sweep table {}: no rows", path.display())));
    }
    Ok(rows)
}

/// What the dynamics and rest-shape charts re-run.
#[derive(Debug, Clone)]
pub struct ChartOptions {
    /// Stiffness of the dynamics runs (N/m).
    pub dynamics_stiffness: f64,
    /// Time step of the dynamics and rest-shape runs (s).
    pub dynamics_dt: f64,
    /// Simulated time shown by the dynamics charts (s).
    pub dynamics_seconds: f64,
    /// The scene of every row (`chart --scene`), in place of the rows' own.
    pub scene: Option<springbench_core::sweep::SweepScene>,
    /// The rows' scenes by name, parsed once (by the sweep, or from a table's `scene`
    /// column), each built at every stiffness like the sweep's scenes; a scene not among
    /// them is parsed from its name (or is the rope of the rows' size).
    pub scenes: Vec<springbench_core::sweep::SweepScene>,
    /// Resource limits of every scene rebuilt and every run re-made (as `run`'s).
    pub limits: springbench_core::Limits,
    /// Re-run the reference for the dynamics charts' curve and the player's ghost (false
    /// after a sweep with reference window 0: no reference work at all).
    pub reference: bool,
    /// The time the cost–accuracy charts draw and their fronts rank (`--cost`, CPU by
    /// default).
    pub cost: springbench_core::CostMeasure,
    /// The iteration count the dynamics charts, rest shapes and player show per method
    /// (the ones the sweep recorded); a method not listed shows its middle count
    /// ([`dynamics_iterations`]).
    pub shown: Vec<(String, Option<usize>)>,
}

impl Default for ChartOptions {
    fn default() -> Self {
        Self {
            dynamics_stiffness: 1e3,
            dynamics_dt: 0.01,
            dynamics_seconds: 5.0,
            scene: None,
            scenes: Vec::new(),
            limits: springbench_core::Limits::default(),
            reference: true,
            cost: springbench_core::CostMeasure::default(),
            shown: Vec::new(),
        }
    }
}

/// One written chart.
#[derive(Debug, Clone)]
pub struct Chart {
    /// File name without extension (`.png` and `.svg` exist).
    pub stem: String,
    /// Title.
    pub title: String,
    /// What it shows, how to read it, and what it could not draw.
    pub caption: String,
    /// Runs drawn as diverged (× markers), "pbd 1 it k=1e6 dt=0.1 (at 0.5 s)".
    pub diverged: Vec<String>,
}

impl Chart {
    /// Path of the PNG in `dir`.
    pub fn png(&self, dir: &Path) -> PathBuf {
        dir.join(format!("{}.png", self.stem))
    }
}

/// A chart before it is written.
pub(crate) struct Built {
    pub stem: String,
    pub figure: Figure,
    pub diverged: Vec<String>,
}

impl Built {
    fn chart(&self) -> Chart {
        Chart {
            stem: self.stem.clone(),
            title: self.figure.title.clone(),
            caption: self.figure.notes.join(" "),
            diverged: self.diverged.clone(),
        }
    }
}

/// The iteration count of the dynamics and rest-shape runs: the middle of the counts the
/// sweep ran `method` with (so a sweep over 3 and 7 shows 7, not the study's 20), else the
/// study's middle count from the registry (xpbd 20, fast mass-spring 30, ADMM 20, PBD 20,
/// backward Euler 5) or the method's default; `None` for methods without iterations.
pub fn dynamics_iterations(rows: &[SweepRow], method: &str) -> Option<usize> {
    // The rule the sweep's recordings were made with (SweepPlan::shown_counts).
    springbench_core::recording::middle_iterations(
        method,
        rows.iter().filter(|r| r.method == method).filter_map(|r| r.iterations),
    )
}

/// The iteration count the dynamics charts, rest shapes and player show for `method`:
/// the one `options` names, else its middle count among `rows`.
pub fn shown_iterations(rows: &[SweepRow], options: &ChartOptions, method: &str) -> Option<usize> {
    match options.shown.iter().find(|(m, _)| m == method) {
        Some((_, n)) => *n,
        None => dynamics_iterations(rows, method),
    }
}

/// Colours and markers shared by every chart of one sweep.
#[derive(Debug, Clone)]
pub struct Style {
    methods: Vec<String>,
    counts: Vec<usize>,
}

const COUNT_SHAPES: [Shape; 6] =
    [Shape::Square, Shape::TriangleUp, Shape::Diamond, Shape::TriangleDown, Shape::Star, Shape::TriangleRight];

impl Style {
    /// The style of a sweep: its methods in order, its iteration counts plus those of the
    /// dynamics runs.
    pub fn new(rows: &[SweepRow]) -> Self {
        let mut methods: Vec<String> = Vec::new();
        let mut counts: Vec<usize> = Vec::new();
        for r in rows {
            if !methods.contains(&r.method) {
                methods.push(r.method.clone());
            }
        }
        for r in rows {
            if let Some(n) = r.iterations {
                counts.push(n);
            }
        }
        for m in &methods {
            counts.extend(dynamics_iterations(rows, m));
        }
        counts.sort_unstable();
        counts.dedup();
        Self { methods, counts }
    }

    /// The methods of the sweep, in row order.
    pub fn methods(&self) -> &[String] {
        &self.methods
    }

    /// The colour of a method label: the catalogue's
    /// ([`springbench_core::method::catalogue::color`]), the same in every chart and animation.
    pub fn color(&self, method: &str) -> RGBColor {
        rgb(springbench_core::method::catalogue::color(method, &self.methods))
    }

    /// The marker shape of an iteration count (a circle for methods without).
    pub fn shape(&self, iterations: Option<usize>) -> Shape {
        match iterations {
            None => Shape::Circle,
            Some(n) => {
                let i = self.counts.iter().position(|&c| c == n).unwrap_or(0);
                COUNT_SHAPES[i % COUNT_SHAPES.len()]
            }
        }
    }

    /// The marker of a run: filled when it came to rest, hollow when it reached the
    /// horizon still moving, a cross when it diverged.
    pub fn marker(&self, method: &str, iterations: Option<usize>, outcome: OutcomeKind, size: f64) -> Marker {
        let color = self.color(method);
        match outcome {
            OutcomeKind::Diverged => Marker { shape: Shape::Cross, color, filled: true, size },
            OutcomeKind::Horizon => Marker { shape: self.shape(iterations), color, filled: false, size },
            OutcomeKind::Rest => Marker { shape: self.shape(iterations), color, filled: true, size },
        }
    }
}

/// "xpbd 20 it" / "symplectic-euler".
pub fn series_label(method: &str, iterations: Option<usize>) -> String {
    match iterations {
        Some(n) => format!("{method} {n} it"),
        None => method.to_string(),
    }
}

/// A stiffness or time step as written in titles, captions and messages: 1e3, 0.01, 1/60,
/// 0.0167 ([`springbench_core::units::fmt_short`]).
pub fn short(v: f64) -> String {
    springbench_core::units::fmt_short(v)
}

/// A stiffness or time step as written in file names: 1e3, 0.01, 1-60, never shared by two
/// values ([`springbench_core::units::fmt_file`]).
pub fn file_short(v: f64) -> String {
    springbench_core::units::fmt_file(v)
}

/// The distinct stiffnesses of a sweep, in row order.
pub fn stiffnesses(rows: &[SweepRow]) -> Vec<f64> {
    let mut v: Vec<f64> = Vec::new();
    for r in rows {
        if !v.contains(&r.stiffness_n_per_m) {
            v.push(r.stiffness_n_per_m);
        }
    }
    v
}

/// Rows that diverged, for captions: "pbd 1 it k=1e6 dt=0.1 (at 0.5 s)".
pub fn diverged_label(r: &SweepRow) -> String {
    format!(
        "{} k={} dt={}{}",
        series_label(&r.method, r.iterations),
        short(r.stiffness_n_per_m),
        short(r.time_step_s),
        r.diverged_at_s.map_or(String::new(), |t| format!(" (at {t:.3} s)"))
    )
}

/// A log range of whole decades around positive `values`, with `floor` as the lowest
/// value drawn: values below it (including zeros) are drawn on it. Returns
/// (floor if used, min, max) of the axis, padded so that markers clear the frame.
pub fn log_range(values: &[f64], floor_limit: f64) -> (Option<f64>, f64, f64) {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite() && *v >= 0.0).collect();
    let positive: Vec<f64> = finite.iter().copied().filter(|v| *v > 0.0).collect();
    let (mut lo, hi) =
        match (positive.iter().copied().fold(f64::INFINITY, f64::min), positive.iter().copied().fold(0.0, f64::max)) {
            (lo, hi) if lo.is_finite() && hi > 0.0 => (lo, hi),
            _ => (floor_limit.max(1e-300), floor_limit.max(1e-300) * 10.0),
        };
    let needs_floor = finite.iter().any(|v| *v < floor_limit.max(f64::MIN_POSITIVE)) || lo < floor_limit;
    let floor = if needs_floor {
        let f = if lo < floor_limit { floor_limit } else { 10f64.powf(lo.log10().floor() - 1.0) };
        lo = f;
        Some(f)
    } else {
        None
    };
    let mut min = 10f64.powf(lo.log10().floor());
    let mut max = 10f64.powf(hi.log10().ceil());
    if max <= min {
        max = min * 10.0;
    }
    min /= 10f64.powf(0.25);
    max *= 10f64.powf(0.25);
    (floor, min, max)
}

/// The caption sentence for a log axis floor `floor` (values below it drawn on it) when
/// the lowest meaningful value is `limit`: [`log_range`] puts the floor at `limit` when
/// some values are round-off below it, and a decade under the smallest value otherwise
/// (then only exact zeros sit on it).
pub fn floor_note(what: &str, floor: f64, limit: f64, unit: &str) -> String {
    if (floor / limit - 1.0).abs() > 1e-6 {
        format!(
            "Log axes cannot show zero: {what} that are exactly 0 are drawn on the dashed floor line at {floor:.0e} {unit}."
        )
    } else {
        format!(
            "Log axes cannot show zero: {what} below {floor:.0e} {unit} (round-off) or exactly 0 are drawn on the \
             dashed floor line."
        )
    }
}

/// Draws the dashed floor line of a log axis at `floor` (m) and names it in the legend
/// and the notes (`what`: the values that sit on it).
pub(crate) fn mark_floor(
    items: &mut Vec<plot::Item>,
    legend: &mut Vec<plot::LegendEntry>,
    notes: &mut Vec<String>,
    floor: f64,
    what: &str,
) {
    let grey = RGBColor(90, 90, 90);
    items.push(plot::Item::HLine { y: floor, color: grey, text: None });
    legend.push(plot::LegendEntry::sample(
        format!("floor: ≤ {floor:.0e} m (incl. 0)"),
        grey,
        Some((1, Some((6.0, 4.0)))),
        None,
    ));
    notes.push(floor_note(what, floor, static_error::FLOOR_M, "m"));
}

/// What a sweep's convergence studies ([`springbench_core::convergence::sweep_studies`])
/// are made of for `rows`: per scene (in row order, named as the charts name it,
/// [`scene_label`]) and per stiffness of its rows, the scene rebuilt there as the dynamics
/// charts rebuild it, with every time step of that scene's rows. The studies themselves
/// are core's, made once by the command and handed to [`render_all`].
pub fn convergence_subjects(
    rows: &[SweepRow],
    options: &ChartOptions,
) -> Result<Vec<springbench_core::convergence::StudySubject>, Failure> {
    let mut subjects = Vec::new();
    for scene in scene_labels(rows) {
        let of_scene: Vec<SweepRow> = rows.iter().filter(|r| scene_label(r) == scene).cloned().collect();
        let time_steps: Vec<f64> = of_scene.iter().map(|r| r.time_step_s).collect();
        for k in stiffnesses(&of_scene) {
            subjects.push(springbench_core::convergence::StudySubject {
                scene: scene.clone(),
                stiffness: k,
                at: dynamics::scene_at(&of_scene, options, k)?,
                time_steps: time_steps.clone(),
            });
        }
    }
    Ok(subjects)
}

/// The scenes of `rows` as the charts name them ([`scene_label`]), in row order.
fn scene_labels(rows: &[SweepRow]) -> Vec<String> {
    let mut scenes: Vec<String> = Vec::new();
    for r in rows {
        let s = scene_label(r);
        if !scenes.contains(&s) {
            scenes.push(s);
        }
    }
    scenes
}

/// The scene of a row as the charts and the report name it: its `scene` column, or for a
/// table written before that column existed, the rope of its size.
pub fn scene_label(r: &SweepRow) -> String {
    match r.scene.as_str() {
        "" if r.nodes == 10 => "rope".to_string(),
        "" => format!("rope:nodes={}", r.nodes),
        s => s.to_string(),
    }
}

/// A scene name as part of a file name: `cloth:nx=20,ny=20` → `cloth-nx20-ny20`.
pub(crate) fn slug(scene: &str) -> String {
    let mut out = String::new();
    for c in scene.chars() {
        match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '.' => out.push(c),
            '=' => {}
            _ if !out.ends_with('-') => out.push('-'),
            _ => {}
        }
    }
    out.trim_matches('-').to_string()
}

/// Renders every chart of `rows` into `out` (PNG and SVG) and describes them; the
/// convergence charts and `convergence.csv` draw and list `studies` (the sweep's, made
/// once by core's [`springbench_core::convergence::sweep_studies`] from
/// [`convergence_subjects`]), each under the scene it names.
pub fn render_all(
    rows: &[SweepRow],
    studies: &[springbench_core::convergence::SceneStudy],
    out: &crate::output::OutputDir,
    options: &ChartOptions,
) -> Result<Vec<Chart>, Failure> {
    if rows.is_empty() {
        return Err(Failure::input("no sweep rows to chart"));
    }
    let style = Style::new(rows);
    let scenes = scene_labels(rows);
    let mut built: Vec<Built> = Vec::new();
    // One set of charts per scene; titled with the scene unless it is the study's rope,
    // file names suffixed with it when there are several.
    for scene in &scenes {
        let of_scene: Vec<SweepRow> = rows.iter().filter(|r| &scene_label(r) == scene).cloned().collect();
        let mut set: Vec<Built> = Vec::new();
        set.extend(static_error::charts(&of_scene, &style));
        set.extend(cost::charts(&of_scene, &style, options.cost));
        set.extend(damping::charts(&of_scene, &style));
        set.extend(dynamics::charts(&of_scene, &style, options)?);
        set.extend(shapes::charts(&of_scene, &style, options)?);
        set.extend(studies.iter().filter(|s| &s.scene == scene).map(convergence::chart));
        for b in &mut set {
            // The convergence charts name their scene already.
            if (scene != "rope" || scenes.len() > 1) && !b.figure.title.contains(&format!("— {scene},")) {
                b.figure.title = format!("{} — {scene}", b.figure.title);
            }
            if scenes.len() > 1 {
                b.stem = format!("{}-{}", b.stem, slug(scene));
            }
        }
        built.extend(set);
    }
    out.write("convergence.csv", &convergence::csv(studies)?)?;
    // Drawing and encoding are independent per chart (no timing happens here): both cores.
    built
        .par_iter()
        .map(|b| {
            save(&b.figure, out, &b.stem)?;
            Ok(b.chart())
        })
        .collect()
}

/// Adds to `e` what [`render_all`] will run for `rows`, probed on this machine
/// ([`springbench_core::estimate`]): per scene, the dynamics traces (the reference, unless
/// `options.reference` is off, and every re-run method at the dynamics step and stiffness
/// for the dynamics seconds) and the rest shapes (the same methods' static fixed points at
/// every stiffness of the rows) as `charts`; the convergence studies (mid-fall, every
/// default label up to 300 iterations, per stiffness and time step) as `convergence`.
pub fn estimate(
    rows: &[SweepRow],
    options: &ChartOptions,
    e: &mut springbench_core::estimate::Estimate,
) -> Result<(), Failure> {
    use springbench_core::convergence::{SWEEP_ITERATIONS, StartState, accepted_labels, default_labels};
    use springbench_core::estimate::{PlannedRun, StageKind, probe_convergence, probe_runs};
    if rows.is_empty() {
        return Ok(());
    }
    let style = Style::new(rows);
    let registry = springbench_core::Methods::builtin();
    let labels: Vec<String> = default_labels();
    for scene in &scene_labels(rows) {
        let of_scene: Vec<SweepRow> = rows.iter().filter(|r| &scene_label(r) == scene).cloned().collect();
        let methods = dynamics::rerun_methods(&of_scene, &style, options);
        let dt = options.dynamics_dt;
        let steps = (options.dynamics_seconds / dt).floor().max(1.0);
        let mut traces = Vec::new();
        if options.reference {
            traces.push(PlannedRun { method: "reference".into(), iterations: None, dt, steps: Some(steps) });
        }
        for (m, it) in &methods {
            traces.push(PlannedRun { method: m.clone(), iterations: *it, dt, steps: Some(steps) });
        }
        let at = dynamics::scene_at(&of_scene, options, options.dynamics_stiffness)?;
        probe_runs(e, StageKind::Charts, &at, &traces, &registry)?;
        let mut dts: Vec<f64> = of_scene.iter().map(|r| r.time_step_s).collect();
        dts.sort_by(|a, b| b.total_cmp(a));
        dts.dedup();
        let shapes: Vec<PlannedRun> =
            methods.iter().map(|(m, it)| PlannedRun { method: m.clone(), iterations: *it, dt, steps: None }).collect();
        for k in stiffnesses(&of_scene) {
            let at = dynamics::scene_at(&of_scene, options, k)?;
            probe_runs(e, StageKind::Charts, &at, &shapes, &registry)?;
            for &dt in &dts {
                // The sweep's convergence chart at this time step, either dimension.
                fn probe<const D: usize>(
                    e: &mut springbench_core::estimate::Estimate,
                    s: &springbench_core::Scene<D>,
                    dt: f64,
                    labels: &[String],
                    limits: &springbench_core::Limits,
                ) -> Result<(), springbench_core::Error> {
                    let labels = accepted_labels(labels, s, dt);
                    probe_convergence(
                        e,
                        StageKind::Convergence,
                        s,
                        dt,
                        StartState::MidFall,
                        &labels,
                        SWEEP_ITERATIONS,
                        limits,
                    )
                }
                match &at {
                    AnyScene::Planar(s) => probe(e, s, dt, &labels, &options.limits)?,
                    AnyScene::Spatial(s) => probe(e, s, dt, &labels, &options.limits)?,
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{chart_kind, log_range};

    #[test]
    fn chart_names_are_recognised_by_kind_and_nothing_else() {
        assert_eq!(chart_kind("static-bias-k1e9.png"), Some("sweep"));
        assert_eq!(chart_kind("static-error-study-base-k1e3.svg"), Some("sweep"));
        assert_eq!(chart_kind("cost-accuracy-k2.5e3.png"), Some("sweep"));
        assert_eq!(chart_kind("dynamics-ek.svg"), Some("sweep"));
        assert_eq!(chart_kind("stability-xpbd.png"), Some("stability"));
        for other in [
            "sweep.csv",
            "report.html",
            "stability.md",
            "stability-.png",
            "notes.png",
            "dynamics-ek.csv",
            "rest-shapes-k1e3",
        ] {
            assert_eq!(chart_kind(other), None, "{other}");
        }
    }

    #[test]
    fn log_ranges_are_decades_with_a_floor_for_zeros() {
        let (floor, lo, hi) = log_range(&[2e-3, 5e-1], 1e-12);
        assert_eq!(floor, None);
        assert!(lo < 1e-3 && lo > 1e-4 && hi > 1.0 && hi < 10.0, "{lo} {hi}");
        // Zeros: a floor one decade under the smallest value.
        let (floor, lo, _) = log_range(&[0.0, 2e-3, 5e-1], 1e-12);
        assert_eq!(floor, Some(1e-4));
        assert!(lo < 1e-4);
        // Round-off below the limit sits on the limit.
        let (floor, _, _) = log_range(&[1e-16, 2e-3], 1e-12);
        assert_eq!(floor, Some(1e-12));
    }
}
