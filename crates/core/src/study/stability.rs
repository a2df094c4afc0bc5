//! Stability maps: where each method is stable and accurate, and where and how it fails,
//! over a wide grid of time steps, stiffnesses and iteration counts; and the critical
//! time step of a method found by bisection.
//!
//! Every cell is a sweep run (same run loop, same metrics) classified as
//! - `ok`: at rest, with the method's own rest shape (its static fixed point, the sweep's
//!   `static_bias_max_m`) within `tolerance` × the exact sag (the depth of the
//!   equilibrium's lowest point below the anchors) of the exact equilibrium — the rest
//!   shape, not the swing the Ek < threshold rule leaves (where the fixed point cannot be
//!   found, the final shape's error is used and the row says so);
//! - `inaccurate`: at rest, rest shape farther than that;
//! - `no-rest`: bounded but still moving at the horizon;
//! - `diverged`: non-finite state, energy above the blow-up bound, or a solver failure
//!   (the `divergence` column says which, `diverged_at_s` when).

use serde::{Deserialize, Serialize};

use crate::error::{Error, positive};
use crate::method::MethodOptions;
use crate::model::scene::{AnyScene, Scene};
use crate::physics::spectrum::max_angular_frequency;
use crate::run::custom::Methods;
use crate::run::{Divergence, Outcome, OutcomeKind, RunOptions, run};
use crate::study::sweep::{SweepGrid, SweepRow, SweepScene};

/// The grid of a stability map. Every field's doc gives its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilityGrid {
    /// Methods (default: all but `reference`, whose step follows ω_max and cannot fail).
    pub methods: Vec<String>,
    /// Iteration counts, for every method that has them (default 1, 5, 20, 100).
    pub iterations: Vec<usize>,
    /// Time steps (s; default 7 log-spaced from 1e-4 to 1e-1).
    pub time_steps: Vec<f64>,
    /// Stiffnesses (N/m; default 1e2, 1e3, …, 1e8).
    pub stiffnesses: Vec<f64>,
    /// Rope size (nodes, default 10), when no `scene` is given.
    pub nodes: usize,
    /// The scene, a spec parsed once (`cloth`, `block:n=4`, see [`crate::spec`]), built at
    /// each stiffness (default: none, the rope of `nodes`).
    pub scene: Option<crate::model::spec::SceneSpec>,
    /// A given scene (e.g. Python's `Scene`), every spring set to each stiffness, in place
    /// of `scene` and `nodes` (default: none). Not serialised: a map's file names a spec.
    #[serde(skip)]
    pub given: Option<AnyScene>,
    /// Simulated time limit per run (s, default 20).
    pub horizon: f64,
    /// Absolute rest threshold on Ek (J); `None` (the default): the scene's own
    /// ([`crate::run::scene_rest_threshold`], 1e-3 J on the study's rope).
    pub rest_threshold: Option<f64>,
    /// Settle window (s, default 1).
    pub settle: f64,
    /// `ok` needs max error ≤ tolerance × exact sag (default 0.05).
    pub tolerance: f64,
    /// Divergence bound F of [`crate::StepCheck`] (default 10, as [`crate::RunOptions`]).
    pub blow_up_factor: f64,
    /// Resource limits every run is checked against before the map starts.
    #[serde(skip)]
    pub limits: crate::Limits,
}

/// `count` values from `lo` to `hi`, evenly spaced in log scale.
pub fn log_space(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    if count == 1 {
        return vec![lo];
    }
    let (a, b) = (lo.log10(), hi.log10());
    // Rounded to 12 significant digits, so that decades come out as 1e6, not 999999.9999999994.
    (0..count).map(|i| round_significant(10f64.powf(a + (b - a) * i as f64 / (count - 1) as f64), 12)).collect()
}

fn round_significant(v: f64, digits: usize) -> f64 {
    format!("{v:.*e}", digits - 1).parse().unwrap_or(v)
}

impl Default for StabilityGrid {
    fn default() -> Self {
        Self {
            methods: crate::methods()
                .iter()
                .filter(|m| m.role == crate::method::Role::Integrator)
                .map(|m| m.name.to_string())
                .collect(),
            iterations: vec![1, 5, 20, 100],
            time_steps: log_space(1e-4, 1e-1, 7),
            stiffnesses: log_space(1e2, 1e8, 7),
            nodes: 10,
            scene: None,
            given: None,
            horizon: 20.0,
            rest_threshold: None,
            settle: 1.0,
            tolerance: 0.05,
            blow_up_factor: crate::RunOptions::default().blow_up_factor,
            limits: crate::Limits::default(),
        }
    }
}

impl StabilityGrid {
    /// The sweep that runs this map, its methods those of `methods` (the ones with
    /// iterations run at every count of the map).
    pub fn sweep_grid(&self, methods: &Methods) -> SweepGrid {
        let iterations = self
            .methods
            .iter()
            .filter(|m| methods.has_iterations(m))
            .map(|m| (m.clone(), self.iterations.clone()))
            .collect();
        SweepGrid {
            methods: self.methods.clone(),
            iterations,
            time_steps: self.time_steps.clone(),
            stiffnesses: self.stiffnesses.clone(),
            nodes: if self.scene.is_some() { Vec::new() } else { vec![self.nodes] },
            scenes: self.scene.iter().cloned().collect(),
            horizon: self.horizon,
            rest_threshold: self.rest_threshold,
            settle: self.settle,
            reference_window: 0.0,
            reference_agreement: None,
            // The classes read the method's own rest shape.
            static_bias: true,
            blow_up_factor: self.blow_up_factor,
            study_base: false,
            limits: self.limits,
        }
    }

    /// Checks every field before anything runs, the grid's methods those of `methods`.
    pub fn validate(&self, methods: &Methods) -> Result<(), Error> {
        positive("tolerance", self.tolerance)?;
        if let (Some(spec), Some(_)) = (&self.scene, &self.given) {
            return Err(Error::parameter("scene", spec.as_str(), "a spec and a given scene cannot both be set"));
        }
        if self.iterations.is_empty() || self.iterations.contains(&0) {
            return Err(Error::parameter("iterations", format!("{:?}", self.iterations), "counts must be >= 1"));
        }
        self.sweep_grid(methods).validate(methods)
    }
}

/// How a cell of the map ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    /// At rest, accurate.
    Ok,
    /// At rest, error above the tolerance.
    Inaccurate,
    /// Bounded, still moving at the horizon.
    NoRest,
    /// Blew up.
    Diverged,
}

impl Class {
    /// `ok`, `inaccurate`, `no-rest` or `diverged`.
    pub fn label(self) -> &'static str {
        match self {
            Class::Ok => "ok",
            Class::Inaccurate => "inaccurate",
            Class::NoRest => "no-rest",
            Class::Diverged => "diverged",
        }
    }
}

/// One row of `stability.csv` (column names as in `sweep.csv`, plus the class).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilityRow {
    /// Method name.
    pub method: String,
    /// Iterations per step (empty for methods without).
    pub iterations: Option<usize>,
    /// Time step (s).
    pub time_step_s: f64,
    /// Spring stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Nodes.
    pub nodes: usize,
    /// The scene (as in `sweep.csv`: `rope`, `rope:nodes=N` or the spec).
    pub scene: String,
    /// `ok`, `inaccurate`, `no-rest` or `diverged`.
    pub class: Class,
    /// `rest`, `horizon` or `diverged`.
    pub outcome: OutcomeKind,
    /// When the run diverged (s).
    pub diverged_at_s: Option<f64>,
    /// How: `non-finite state`, `kinetic energy above blow-up bound`, `extent above
    /// blow-up bound`, or the solver's error.
    pub divergence: Option<Divergence>,
    /// Start of the final below-threshold window (s).
    pub time_to_rest_s: Option<f64>,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Max error of the final shape against the exact equilibrium (m).
    pub error_max_m: Option<f64>,
    /// `error_max_m` / `sag_m`.
    pub relative_error: Option<f64>,
    /// Max distance of the method's own rest shape (static fixed point) to the exact
    /// equilibrium (m): what `ok`/`inaccurate` read.
    pub static_bias_max_m: Option<f64>,
    /// `static_bias_max_m` / `sag_m` (or `relative_error` where the fixed point was not found).
    pub relative_static_bias: Option<f64>,
    /// Depth of the exact equilibrium's lowest point below its highest node (m).
    pub sag_m: f64,
    /// The explicit stability limit 2/ω_max at the exact equilibrium (s).
    pub explicit_limit_dt_s: f64,
    /// Energy lost per Ek period (see `sweep.csv`).
    pub energy_loss_per_oscillation: Option<f64>,
    /// Mean iterations per step used.
    pub mean_iterations: f64,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

impl StabilityGrid {
    /// The map's scene at stiffness `k` (N/m): the `given` scene with every spring at `k`,
    /// the `scene` spec rebuilt at `k`, or the rope of `nodes`.
    pub fn scene_at(&self, k: f64) -> Result<AnyScene, Error> {
        match (&self.given, &self.scene) {
            (Some(scene), _) => SweepScene::Given { name: "custom".into(), scene: scene.clone() },
            (None, Some(spec)) => SweepScene::Spec(spec.clone()),
            (None, None) => SweepScene::Rope(self.nodes),
        }
        .at_stiffness(k, &self.limits)
    }
}

/// Per stiffness: the exact sag (along y, up) and the explicit limit.
fn scene_facts(grid: &StabilityGrid, k: f64) -> Result<(f64, f64), Error> {
    fn typed<const D: usize>(scene: &Scene<D>) -> Result<(f64, f64), Error> {
        let exact = crate::equilibrium(scene)?.positions;
        let top = exact.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        let bottom = exact.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        Ok((top - bottom, 2.0 / max_angular_frequency(scene, &exact)))
    }
    match grid.scene_at(k)? {
        AnyScene::Planar(s) => typed(&s),
        AnyScene::Spatial(s) => typed(&s),
    }
}

/// Classifies one sweep row given the exact sag (m): at rest, `ok` when the method's own
/// rest shape (`static_bias_max_m`, else the final shape's error) is within
/// `tolerance` × sag of the exact equilibrium.
pub fn classify(row: &SweepRow, sag: f64, tolerance: f64) -> Class {
    match row.outcome {
        OutcomeKind::Diverged => Class::Diverged,
        OutcomeKind::Horizon => Class::NoRest,
        OutcomeKind::Rest => match row.static_bias_max_m.or(row.error_max_m) {
            Some(e) if e <= tolerance * sag => Class::Ok,
            _ => Class::Inaccurate,
        },
    }
}

/// Runs the map with `jobs` threads, calling `progress(done, total)` after each run, the
/// grid's methods taken from `methods`.
pub fn stability_map(
    grid: &StabilityGrid,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    methods: &Methods,
) -> Result<Vec<StabilityRow>, Error> {
    stability_map_cancellable(grid, jobs, progress, methods, &crate::Cancel::never())
}

/// [`stability_map`], stopping every running cell once `abort` is set (it then
/// returns [`Error::Cancelled`]).
pub fn stability_map_cancellable(
    grid: &StabilityGrid,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    methods: &Methods,
    abort: &crate::Cancel,
) -> Result<Vec<StabilityRow>, Error> {
    grid.validate(methods)?;
    let rows = crate::study::sweep::sweep_cancellable(
        &grid.sweep_grid(methods),
        grid.given.as_ref(),
        jobs,
        progress,
        methods,
        abort,
    )?;
    classify_rows(grid, rows, methods)
}

/// Classifies the rows of `grid.sweep_grid(methods)`'s cells, however they were run (locally by
/// [`stability_map`], or by other processes from [`crate::study::sweep::SweepPlan`]), the
/// grid's methods those of `methods`.
pub fn classify_rows(grid: &StabilityGrid, rows: Vec<SweepRow>, methods: &Methods) -> Result<Vec<StabilityRow>, Error> {
    grid.validate(methods)?;
    let facts = grid.stiffnesses.iter().map(|&k| scene_facts(grid, k)).collect::<Result<Vec<_>, _>>()?;
    if let Some(r) = rows.iter().find(|r| !grid.stiffnesses.contains(&r.stiffness_n_per_m)) {
        return Err(Error::parameter("stiffness_n_per_m", r.stiffness_n_per_m, "not a stiffness of the grid"));
    }
    Ok(rows
        .into_iter()
        .map(|r| {
            let i = grid.stiffnesses.iter().position(|&k| k == r.stiffness_n_per_m).expect("stiffness of the grid");
            let (sag, limit) = facts[i];
            StabilityRow {
                class: classify(&r, sag, grid.tolerance),
                relative_error: r.error_max_m.map(|e| e / sag),
                static_bias_max_m: r.static_bias_max_m,
                relative_static_bias: r.static_bias_max_m.or(r.error_max_m).map(|e| e / sag),
                sag_m: sag,
                explicit_limit_dt_s: limit,
                method: r.method,
                iterations: r.iterations,
                time_step_s: r.time_step_s,
                stiffness_n_per_m: r.stiffness_n_per_m,
                nodes: r.nodes,
                scene: r.scene,
                outcome: r.outcome,
                diverged_at_s: r.diverged_at_s,
                divergence: r.divergence,
                time_to_rest_s: r.time_to_rest_s,
                simulated_s: r.simulated_s,
                error_max_m: r.error_max_m,
                energy_loss_per_oscillation: r.energy_loss_per_oscillation,
                mean_iterations: r.mean_iterations,
                wall_s: r.wall_s,
            }
        })
        .collect())
}

/// The result of a critical-time-step search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CriticalTimeStep {
    /// Largest time step found not to diverge (s).
    pub stable_s: f64,
    /// Smallest time step found to diverge (s); `None` if none in range did.
    pub diverged_s: Option<f64>,
    /// Runs made.
    pub runs: usize,
}

/// The run options of one critical-time-step probe: `steps` steps of `dt`, not stopped
/// at rest, no frames recorded (only the outcome is read).
pub fn critical_probe_options(dt: f64, steps: usize) -> RunOptions {
    RunOptions { horizon: dt * steps as f64, stop_at_rest: false, record_frames: false, ..RunOptions::default() }
}

/// Bisects (in log dt, to `relative_precision`) the largest time step in
/// [`lo`, `hi`] for which `method` does not diverge on `scene` within
/// `horizon_steps` steps of the run loop (from the scene's initial state), `method` one
/// of `methods`.
pub fn critical_time_step<const D: usize>(
    scene: &Scene<D>,
    method: &str,
    options: &MethodOptions,
    (lo, hi): (f64, f64),
    horizon_steps: usize,
    relative_precision: f64,
    methods: &Methods,
) -> Result<CriticalTimeStep, Error> {
    positive("lower time step", lo)?;
    positive("upper time step", hi)?;
    positive("relative precision", relative_precision)?;
    if lo >= hi {
        return Err(Error::parameter("time step range", format!("{lo}..{hi}"), "lower bound must be below upper"));
    }
    let mut runs = 0;
    let mut diverges = |dt: f64| -> Result<bool, Error> {
        runs += 1;
        let opts = critical_probe_options(dt, horizon_steps);
        // A probe's length is critical_steps steps, whatever its dt: named as such.
        opts.limits.check_steps_of(horizon_steps as f64, "critical_steps")?;
        if methods.is_custom(method) {
            methods.check_run(&opts, &crate::method::Footprint::new(scene), method, dt, options)?;
        } else {
            opts.check_method(scene, method, dt, options)?;
        }
        let mut it = methods.build(method, scene, dt, options)?;
        Ok(matches!(run(scene, it.as_mut(), None, &opts)?.outcome, Outcome::Diverged { .. }))
    };
    if diverges(lo)? {
        return Err(Error::parameter("lower time step", lo, format!("{method} already diverges there")));
    }
    if !diverges(hi)? {
        return Ok(CriticalTimeStep { stable_s: hi, diverged_s: None, runs: 2 });
    }
    let (mut a, mut b) = (lo, hi);
    let precision = relative_precision.max(4.0 * f64::EPSILON);
    while b / a > 1.0 + precision {
        let mid = (a * b).sqrt();
        if mid <= a || mid >= b {
            break; // adjacent floats
        }
        if diverges(mid)? { b = mid } else { a = mid }
    }
    Ok(CriticalTimeStep { stable_s: a, diverged_s: Some(b), runs })
}

/// One row of `critical_dt.csv`: the critical time step of a (method, stiffness,
/// iterations) from the scene's initial state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriticalRow {
    /// Method name.
    pub method: String,
    /// Iterations per step (empty for methods without).
    pub iterations: Option<usize>,
    /// Spring stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Geometric mean of the largest stable and the smallest diverging dt found (s);
    /// empty if nothing in range diverged.
    pub critical_dt_s: Option<f64>,
    /// Largest time step found stable (s).
    pub stable_dt_s: f64,
    /// The explicit limit 2/ω_max at the exact equilibrium (s).
    pub explicit_limit_dt_s: f64,
    /// `critical_dt_s` / `explicit_limit_dt_s`.
    pub ratio_to_explicit_limit: Option<f64>,
    /// Runs the bisection made.
    pub runs: usize,
}

/// The critical time step of every (method, stiffness, iterations) of `grid` by
/// bisection, each probe `steps` steps long, from 0.05 × the explicit limit up to 10 s
/// (implicit methods may never fail); the grid's methods are those of `methods`.
pub fn critical_time_steps(grid: &StabilityGrid, steps: usize, methods: &Methods) -> Result<Vec<CriticalRow>, Error> {
    grid.validate(methods)?;
    if steps == 0 {
        return Err(Error::parameter("critical_steps", 0, "must be at least 1"));
    }
    let mut rows = Vec::new();
    for &k in &grid.stiffnesses {
        match grid.scene_at(k)? {
            AnyScene::Planar(s) => critical_rows(grid, &s, k, steps, methods, &mut rows)?,
            AnyScene::Spatial(s) => critical_rows(grid, &s, k, steps, methods, &mut rows)?,
        }
    }
    Ok(rows)
}

fn critical_rows<const D: usize>(
    grid: &StabilityGrid,
    scene: &Scene<D>,
    k: f64,
    steps: usize,
    methods: &Methods,
    rows: &mut Vec<CriticalRow>,
) -> Result<(), Error> {
    {
        let exact = crate::equilibrium(scene)?.positions;
        let limit = 2.0 / max_angular_frequency(scene, &exact);
        for method in &grid.methods {
            methods.check(method)?;
            let counts: Vec<Option<usize>> = if methods.has_iterations(method) {
                grid.iterations.iter().map(|&n| Some(n)).collect()
            } else {
                vec![None]
            };
            for n in counts {
                let options = methods.iteration_options(method, n)?;
                let c = critical_time_step(scene, method, &options, (0.05 * limit, 10.0), steps, 1e-3, methods)?;
                let critical = c.diverged_s.map(|d| (d * c.stable_s).sqrt());
                rows.push(CriticalRow {
                    method: method.clone(),
                    iterations: n,
                    stiffness_n_per_m: k,
                    critical_dt_s: critical,
                    stable_dt_s: c.stable_s,
                    explicit_limit_dt_s: limit,
                    ratio_to_explicit_limit: critical.map(|d| d / limit),
                    runs: c.runs,
                });
            }
        }
    }
    Ok(())
}

/// Largest time step classified `ok` for (method, k) at `iterations` (rows without
/// iterations always count), `None` if none is.
pub fn largest_ok_dt(rows: &[StabilityRow], method: &str, k: f64, iterations: Option<usize>) -> Option<f64> {
    rows.iter()
        .filter(|r| r.method == method && r.stiffness_n_per_m == k && r.class == Class::Ok)
        .filter(|r| r.iterations.is_none() || r.iterations == iterations)
        .map(|r| r.time_step_s)
        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))))
}
