//! The canonical suite (`springbench suite`, Python `springbench.suite`): a fixed,
//! versioned set of scenes ([`suite_scenes`]), each method at a fixed set of iteration
//! budgets ([`suite_methods`]), measured by the sweep's exact metrics and nothing that
//! needs the reference trajectory:
//!
//! - **static error**: the method's quasi-static fixed point (its step repeated from the
//!   exact equilibrium with zero velocity, [`static_fixed_point`], tolerance 1e-14 m,
//!   at most 100 000 steps: the sweep's `static_bias_max_m`) against the exact
//!   equilibrium, max over nodes (m);
//! - **numerical damping** of the lowest mode: the run's modal coordinate
//!   q₁(t) = φ₁ᵀM(x(t) − x_eq) fitted by [`modal_decay`] (the sweep's
//!   `numerical_damping_mode1`: measured ζ₁ − the scene's target, 0 here), over a run of
//!   [`SuiteSettings::damping_periods`] linear periods from the initial state, on scenes
//!   of at most [`SuiteSettings::modal_max_dofs`] free coordinates;
//! - **critical time step**: [`critical_time_step`] (bisection in log dt) from the
//!   scene's initial state, between 0.05 × the explicit limit 2/ω_max and
//!   [`SuiteSettings::critical_max_dt`];
//! - **cost to reach 1 mm and 0.1 mm** of the exact shape: among the budgets whose static
//!   error is within the target and whose timed run did not diverge, the one of least wall
//!   time per simulated second (at the scene's time step); `None`: not reached.
//!
//! Everything but the wall times is deterministic. The accuracy work (static fixed points,
//! critical-dt searches) runs in parallel; the timed runs then run one at a time, so no
//! timing is taken beside another run of the suite. The machine is the caller's to
//! describe ([`Machine`]): core reads no files.

use std::fmt::Write as _;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::mesh::{Mesh, ObjMesh};
use crate::model::scene::{AnyScene, Scene};
use crate::physics::modal::{Solver, modal_analysis};
use crate::physics::spectrum::max_angular_frequency;
use crate::run::custom::Methods;
use crate::run::fixed_point::static_fixed_point;
use crate::run::metrics::{DecayWindow, modal_decay, shape_error};
use crate::run::{Cancel, Limits, OutcomeKind, RunOptions, run, run_probed};
use crate::study::stability::critical_time_step;

/// The suite's version: its scenes, methods, budgets and settings. Changes whenever any of
/// them does, so that two `suite.json` of one version are comparable.
pub const SUITE_VERSION: &str = "1";

/// The `schema` field of `suite.json` (docs/suite.md, docs/suite.schema.json).
pub const SCHEMA: &str = "springbench-suite/1";

/// Where the bundled mesh lives in the repository (its licence beside it).
pub const ICOSPHERE_PATH: &str = "assets/meshes/icosphere.obj";

/// The bundled mesh (a geodesic ball made by `scripts/gen-icosphere.py`, CC0), compiled
/// in so that the suite runs from any folder.
pub const ICOSPHERE_OBJ: &str = include_str!("../../../../../assets/meshes/icosphere.obj");

/// The pins of the bundled mesh: the top cap (the top vertex and its five neighbours,
/// y ≥ 0.2 m of a 0.25 m ball), which leaves no rigid motion.
pub const ICOSPHERE_PINS: &str = "box:-1;0.2;-1;1;1;1";

/// The accuracy targets of the cost columns (m): 1 mm and 0.1 mm of the exact shape.
pub const ACCURACY_TARGETS_M: [f64; 2] = [1e-3, 1e-4];

/// One scene of the suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteScene {
    /// Short name (a table heading).
    pub name: String,
    /// The builder spec that makes it (`springbench run --scene SPEC` makes the same
    /// scene; the mesh's path is relative to the repository root).
    pub spec: String,
    /// Time step every measurement but the critical-dt search uses (s).
    pub time_step_s: f64,
    /// What it is, in a sentence.
    pub about: String,
}

impl SuiteScene {
    fn new(name: &str, spec: &str, time_step_s: f64, about: &str) -> Self {
        Self { name: name.into(), spec: spec.into(), time_step_s, about: about.into() }
    }

    /// Builds the scene (the bundled mesh from its compiled-in text).
    pub fn build(&self, limits: &Limits) -> Result<AnyScene, Error> {
        match self.spec.strip_prefix("mesh:") {
            Some(rest) if rest.starts_with(ICOSPHERE_PATH) => {
                let mesh = Mesh { pins: crate::model::spec::mesh_pins(ICOSPHERE_PINS)?, ..Mesh::default() };
                Ok(AnyScene::Spatial(mesh.build_within(&ObjMesh::parse(ICOSPHERE_OBJ, ICOSPHERE_PATH)?, limits)?))
            }
            _ => crate::model::spec::build_spec(&self.spec, None, limits),
        }
    }
}

/// The suite's scenes; `quick` keeps the small ones (the study's ropes, the block, the mesh).
pub fn suite_scenes(quick: bool) -> Vec<SuiteScene> {
    let all = vec![
        SuiteScene::new(
            "rope-k1e3",
            "rope",
            0.01,
            "the study's rope: 10 nodes, 1 m, 0.1 kg a node, k = 1e3 N/m, both ends pinned",
        ),
        SuiteScene::new("rope-k1e6", "rope:stiffness=1e6", 0.01, "the study's rope at k = 1e6 N/m"),
        SuiteScene::new(
            "rope-100",
            "rope:nodes=100,total_mass=1,axial_stiffness=111.1",
            0.01,
            "a physical rope of 100 nodes: 1 m, 1 kg in total, EA = 111.1 N (the study's k = 1e3 rope refined: \
             k = EA/l0 = 1.1e4 N/m a spring)",
        ),
        SuiteScene::new(
            "cloth-30",
            "cloth:nx=30,ny=30,stiffness=1e4",
            1.0 / 60.0,
            "a 30 x 30 cloth, 1 m x 1 m, 1 kg, structural and shear springs of k = 1e4 N/m, corners pinned, at 60 Hz",
        ),
        SuiteScene::new(
            "block",
            "block",
            0.01,
            "the default block: 5 x 5 x 5 nodes in a 0.5 m cube, 1 kg, k = 1e3 N/m, top face pinned",
        ),
        SuiteScene::new(
            "icosphere",
            &format!("mesh:{ICOSPHERE_PATH},pins={ICOSPHERE_PINS}"),
            0.01,
            "the bundled mesh: a geodesic ball (42 vertices, 80 triangles, 120 edge springs of k = 1e3 N/m), \
             0.25 m radius, 1 kg, its top cap of 6 vertices pinned",
        ),
    ];
    if quick { all.into_iter().filter(|s| !matches!(s.name.as_str(), "rope-100" | "cloth-30")).collect() } else { all }
}

/// One budget of a method: its iteration count and the method that runs it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// Iterations per step (`None`: the method has no iteration count).
    pub iterations: Option<usize>,
    /// The method to build: a registry name or label, or a method registered in the
    /// [`Methods`] (`iterations` then set as its option), or a custom method with a name
    /// only (built as it is: the iteration count is then only the label of what the
    /// custom method does).
    pub method: String,
}

/// One method of the suite and its budgets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteMethod {
    /// Its name in the tables.
    pub label: String,
    /// Its budgets, in table order.
    pub budgets: Vec<Budget>,
    /// For a peer's method (another implementation, e.g. `newton-xpbd`): the peer and its
    /// version (`newton 1.8.0`); `None` for springbench's own.
    pub peer: Option<String>,
}

impl SuiteMethod {
    /// A registry method (or label) at `counts` iterations (empty: no iteration count).
    pub fn registry(label: &str, counts: &[usize]) -> Self {
        let budgets = if counts.is_empty() {
            vec![Budget { iterations: None, method: label.into() }]
        } else {
            counts.iter().map(|&n| Budget { iterations: Some(n), method: label.into() }).collect()
        };
        Self { label: label.into(), budgets, peer: None }
    }
}

/// The suite's own methods and their budgets (iterations per step). The full suite: the
/// study's methods (backward Euler, symplectic Euler, PBD, XPBD, fast mass-spring, ADMM-PD)
/// and the extended ones that change the picture (implicit midpoint and BDF2, VBD with and
/// without Chebyshev, quasi-Newton, Chebyshev-accelerated fast mass-spring), with budgets
/// spanning one iteration to converged; `quick`: fewer methods and two budgets each.
pub fn suite_methods(quick: bool) -> Vec<SuiteMethod> {
    let list: &[(&str, &[usize])] = if quick {
        &[
            ("backward-euler", &[1, 5]),
            ("symplectic-euler", &[]),
            ("pbd", &[1, 20]),
            ("xpbd", &[1, 20]),
            ("fast-mass-spring", &[1, 30]),
            ("admm-pd", &[1, 20]),
            ("vbd", &[1, 20]),
            ("quasi-newton", &[10]),
        ]
    } else {
        &[
            ("backward-euler", &[1, 2, 5]),
            ("implicit-midpoint", &[1, 5]),
            ("bdf2", &[1, 5]),
            ("symplectic-euler", &[]),
            ("pbd", &[1, 5, 20, 50, 100]),
            ("xpbd", &[1, 5, 20, 50, 100]),
            ("fast-mass-spring", &[1, 10, 30, 70]),
            ("fast-mass-spring+chebyshev", &[1, 10, 30, 70]),
            ("admm-pd", &[1, 5, 20, 50]),
            ("vbd", &[1, 5, 20, 50]),
            ("vbd+chebyshev", &[1, 5, 20, 50]),
            ("quasi-newton", &[1, 3, 10, 30]),
        ]
    };
    list.iter().map(|(m, c)| SuiteMethod::registry(m, c)).collect()
}

/// How the suite measures (the same for every scene and method of a run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteSettings {
    /// The quick suite (fewer scenes, methods, budgets; a coarser critical-dt search).
    pub quick: bool,
    /// Steps of each critical-dt probe.
    pub critical_steps: usize,
    /// Relative precision of the critical-dt bisection.
    pub critical_precision: f64,
    /// Upper end of the critical-dt search (s): a method stable there is "stable up to" it.
    pub critical_max_dt: f64,
    /// Lower end of the search as a fraction of the explicit limit 2/ω_max.
    pub critical_min_fraction: f64,
    /// Length of the damping run in periods of the lowest mode (within
    /// `damping_min_s`..`damping_max_s`); also the timed run.
    pub damping_periods: f64,
    /// Shortest damping (and timed) run (s).
    pub damping_min_s: f64,
    /// Longest damping (and timed) run (s).
    pub damping_max_s: f64,
    /// Scenes of more free coordinates get no modal analysis and no damping measurement
    /// (their timed run is `timed_s` long).
    pub modal_max_dofs: usize,
    /// Length of the timed run of a scene without damping measurement (s).
    pub timed_s: f64,
    /// Tolerance of the static fixed point (m).
    pub static_tolerance: f64,
    /// Most steps of the static fixed point.
    pub static_max_steps: usize,
    /// A timed run shorter than this (s) is repeated until the repetitions total it (or 100
    /// runs): its time is the minimum.
    pub timing_budget_s: f64,
    /// Resource limits every run is checked against.
    #[serde(skip)]
    pub limits: Limits,
    /// Stops the suite once set (Ctrl-C); never serialised.
    #[serde(skip)]
    pub cancel: Cancel,
}

impl SuiteSettings {
    /// The full suite's settings.
    pub fn full() -> Self {
        Self {
            quick: false,
            critical_steps: 500,
            critical_precision: 0.02,
            critical_max_dt: 1.0,
            critical_min_fraction: 0.05,
            damping_periods: 20.0,
            damping_min_s: 2.0,
            damping_max_s: 10.0,
            modal_max_dofs: crate::physics::modal::DENSE_MAX_DOFS,
            timed_s: 1.0,
            static_tolerance: 1e-14,
            static_max_steps: 100_000,
            timing_budget_s: 0.01,
            limits: Limits::default(),
            cancel: Cancel::never(),
        }
    }

    /// The quick suite's settings: shorter critical-dt probes, a coarser bisection, shorter
    /// damping runs.
    pub fn quick() -> Self {
        Self {
            quick: true,
            critical_steps: 100,
            critical_precision: 0.1,
            damping_periods: 10.0,
            damping_min_s: 1.0,
            damping_max_s: 5.0,
            ..Self::full()
        }
    }
}

/// The machine and software the wall times were measured with (filled by the caller).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// CPU model.
    pub cpu: String,
    /// Cores available to the process.
    pub cores: usize,
    /// Load averages (1, 5, 15 min) when the suite started; empty where unknown.
    pub load_at_start: Vec<f64>,
    /// Operating system (kernel release, distribution where known).
    pub os: String,
    /// springbench's version.
    pub springbench_version: String,
    /// The git commit springbench was built from (`unknown` outside a checkout).
    pub springbench_commit: String,
    /// What ran the suite: `springbench CLI` or `Python 3.x (springbench wheel)`.
    pub runner: String,
    /// Versions of the peers in the suite (`newton 1.8.0`), empty without peers.
    pub peers: Vec<String>,
    /// When the suite started (UTC).
    pub started_utc: String,
}

/// The critical time step of one (method, budget).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Critical {
    /// Geometric mean of the largest stable and the smallest diverging dt found (s);
    /// `None` if nothing in range diverged or the search failed.
    pub critical_dt_s: Option<f64>,
    /// Largest dt found stable (s); `None` if even the lower end diverged.
    pub stable_dt_s: Option<f64>,
    /// Probes run.
    pub runs: usize,
    /// Why there is no critical dt (e.g. `stable up to 1 s`), if there is none.
    pub note: Option<String>,
}

/// One (scene, method, budget) of the suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BudgetResult {
    /// Iterations per step (`None`: no iteration count).
    pub iterations: Option<usize>,
    /// The method's static fixed point against the exact equilibrium, max over nodes (m);
    /// `None` if the fixed point was not found (see `static_note`).
    pub static_bias_max_m: Option<f64>,
    /// Steps the fixed point took.
    pub static_steps: Option<usize>,
    /// Wall time of the fixed-point search (s).
    pub static_wall_s: f64,
    /// Why there is no static error (the fixed point diverged or did not converge).
    pub static_note: Option<String>,
    /// Measured ζ₁ − target ζ₁ of the lowest mode (1); `None` if not measured or not
    /// fitted (fewer than 3 half-cycles: over-damped, diverged, under-resolved).
    pub numerical_damping_mode1: Option<f64>,
    /// Which cycles the damping fit used (`linear` or `full`, as the sweep's column).
    pub damping_window_mode1: Option<DecayWindow>,
    /// Outcome of the timed run: `horizon` (it ran its length), `rest` or `diverged`.
    pub outcome: Option<OutcomeKind>,
    /// Simulated time of the timed run (s).
    pub simulated_s: f64,
    /// Wall time per simulated second of the timed run (s/s), at the scene's time step.
    pub wall_per_simulated_s: Option<f64>,
    /// The critical time step.
    pub critical: Critical,
    /// Why this budget has no results at all (the method refused the scene, a limit).
    pub error: Option<String>,
}

/// The cheapest budget reaching an accuracy target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reach {
    /// Its iterations per step.
    pub iterations: Option<usize>,
    /// Its wall time per simulated second (s/s).
    pub wall_per_simulated_s: f64,
    /// Its static error (m).
    pub static_bias_max_m: f64,
}

/// One method on one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodResult {
    /// The method's name.
    pub method: String,
    /// The peer and its version, for a peer's method; `None` for springbench's own.
    pub peer: Option<String>,
    /// One result per budget, in order.
    pub budgets: Vec<BudgetResult>,
    /// The cheapest budget within 1 mm of the exact shape; `None`: not reached.
    pub reach_1mm: Option<Reach>,
    /// The cheapest budget within 0.1 mm; `None`: not reached.
    pub reach_0_1mm: Option<Reach>,
}

/// One scene of the suite, measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneResult {
    /// The scene.
    #[serde(flatten)]
    pub scene: SuiteScene,
    /// Spatial dimension (2 or 3).
    pub dimension: usize,
    /// Nodes.
    pub nodes: usize,
    /// Springs.
    pub springs: usize,
    /// Free coordinates (free nodes × dimension).
    pub free_dofs: usize,
    /// Lowest y of the exact equilibrium (m).
    pub exact_lowest_y_m: f64,
    /// The explicit limit 2/ω_max at the exact equilibrium (s).
    pub explicit_limit_dt_s: f64,
    /// Linear period of the lowest mode (s), if the modal analysis ran.
    pub mode1_period_s: Option<f64>,
    /// Length of the timed (and damping) runs (s).
    pub timed_run_s: f64,
    /// Why damping is not measured on this scene, if it is not.
    pub damping_note: Option<String>,
    /// Wall time of the scene's setup: exact equilibrium, modal analysis, ω_max (s).
    pub setup_wall_s: f64,
    /// One result per method.
    pub methods: Vec<MethodResult>,
}

/// The whole suite (`suite.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteResult {
    /// [`SCHEMA`].
    pub schema: String,
    /// [`SUITE_VERSION`].
    pub suite_version: String,
    /// The settings.
    pub settings: SuiteSettings,
    /// Where and with what it ran.
    pub machine: Machine,
    /// Wall time of the whole suite (s).
    pub wall_s: f64,
    /// The scenes, in order.
    pub scenes: Vec<SceneResult>,
}

/// A scene built and analysed once: what every (method, budget) on it reads.
struct Setup<const D: usize> {
    scene: Scene<D>,
    exact: Vec<crate::model::scene::Vector<D>>,
    mode1: Option<crate::physics::modal::Mode<D>>,
    explicit_limit: f64,
    timed_s: f64,
}

enum AnySetup {
    Planar(Setup<2>),
    Spatial(Setup<3>),
}

fn setup<const D: usize>(
    scene: Scene<D>,
    s: &SuiteScene,
    settings: &SuiteSettings,
) -> Result<(Setup<D>, SceneResult), Error> {
    let start = Instant::now();
    let exact = crate::equilibrium(&scene)?.positions;
    let free_dofs = scene.free_nodes().len() * D;
    let (mode1, damping_note) = if free_dofs > settings.modal_max_dofs {
        (
            None,
            Some(format!(
                "not measured: {free_dofs} free coordinates, above the suite's {} (its damping runs would dominate the \
                 suite's time)",
                settings.modal_max_dofs
            )),
        )
    } else {
        match modal_analysis(&scene, &exact, 1, Solver::Auto) {
            Ok(m) => (m.modes.into_iter().next(), None),
            Err(e) => (None, Some(format!("not measured: modal analysis refused the scene: {e}"))),
        }
    };
    let explicit_limit = 2.0 / max_angular_frequency(&scene, &exact);
    let dt = s.time_step_s;
    let timed = match &mode1 {
        Some(m) => (settings.damping_periods * m.period()).clamp(settings.damping_min_s, settings.damping_max_s),
        None => settings.timed_s,
    };
    // A whole number of steps (at least one), so that the run's length is exactly known.
    let timed_s = (timed / dt).round().max(1.0) * dt;
    let lowest = exact.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let result = SceneResult {
        scene: s.clone(),
        dimension: D,
        nodes: scene.len(),
        springs: scene.springs().len(),
        free_dofs,
        exact_lowest_y_m: lowest,
        explicit_limit_dt_s: explicit_limit,
        mode1_period_s: mode1.as_ref().map(|m| m.period()),
        timed_run_s: timed_s,
        damping_note,
        setup_wall_s: start.elapsed().as_secs_f64(),
        methods: Vec::new(),
    };
    Ok((Setup { scene, exact, mode1, explicit_limit, timed_s }, result))
}

fn options_of(methods: &Methods, b: &Budget) -> Result<MethodOptions, Error> {
    let mut o = MethodOptions::new();
    // Through the methods: a registered method with an `iterations` option takes the
    // budget's count as a built-in does (one with a name only has no count to take).
    let name_only = methods.custom(&b.method).is_some_and(|m| m.info().is_none());
    if let Some(n) = b.iterations.filter(|_| !name_only) {
        methods.set_iterations(&b.method, n, &mut o)?;
    }
    Ok(o)
}

/// The accuracy part of one budget: static error and critical time step.
fn accuracy<const D: usize>(
    st: &Setup<D>,
    b: &Budget,
    dt: f64,
    methods: &Methods,
    settings: &SuiteSettings,
) -> BudgetResult {
    let mut r = BudgetResult {
        iterations: b.iterations,
        static_bias_max_m: None,
        static_steps: None,
        static_wall_s: 0.0,
        static_note: None,
        numerical_damping_mode1: None,
        damping_window_mode1: None,
        outcome: None,
        simulated_s: 0.0,
        wall_per_simulated_s: None,
        critical: Critical { critical_dt_s: None, stable_dt_s: None, runs: 0, note: None },
        error: None,
    };
    let options = match options_of(methods, b) {
        Ok(o) => o,
        Err(e) => {
            r.error = Some(e.to_string());
            return r;
        }
    };
    let start = Instant::now();
    match methods.build(&b.method, &st.scene, dt, &options) {
        Err(e) => {
            r.error = Some(e.to_string());
            return r;
        }
        Ok(mut integrator) => {
            match static_fixed_point(
                &st.scene,
                integrator.as_mut(),
                &st.exact,
                settings.static_tolerance,
                settings.static_max_steps,
            ) {
                Ok((x, steps)) => {
                    r.static_bias_max_m = crate::run::metrics::finite(shape_error(&x, &st.exact).0);
                    r.static_steps = Some(steps);
                }
                Err(e) => r.static_note = Some(e.to_string()),
            }
        }
    }
    r.static_wall_s = start.elapsed().as_secs_f64();
    let range = (settings.critical_min_fraction * st.explicit_limit, settings.critical_max_dt);
    r.critical = match critical_time_step(
        &st.scene,
        &b.method,
        &options,
        range,
        settings.critical_steps,
        settings.critical_precision,
        methods,
    ) {
        Ok(c) => Critical {
            critical_dt_s: c.diverged_s.map(|d| (d * c.stable_s).sqrt()),
            stable_dt_s: Some(c.stable_s),
            runs: c.runs,
            note: c.diverged_s.is_none().then(|| format!("stable up to {} s", settings.critical_max_dt)),
        },
        Err(e) => Critical { critical_dt_s: None, stable_dt_s: None, runs: 0, note: Some(e.to_string()) },
    };
    r
}

/// The timed part of one budget: one run of `timed_s` from the initial state, recording
/// the lowest mode's coordinate; its damping fit and its wall time per simulated second.
fn timed<const D: usize>(
    st: &Setup<D>,
    b: &Budget,
    dt: f64,
    methods: &Methods,
    settings: &SuiteSettings,
    r: &mut BudgetResult,
) -> Result<(), Error> {
    if r.error.is_some() {
        return Ok(());
    }
    let options = options_of(methods, b)?;
    let run_options = RunOptions {
        horizon: st.timed_s,
        stop_at_rest: false,
        record_frames: false,
        limits: settings.limits,
        cancel: settings.cancel.clone(),
        ..RunOptions::default()
    };
    // Through the methods: a built-in's check is `RunOptions::check_method`'s, an added
    // method's uses its own estimate.
    methods.check_run(&run_options, &crate::method::Footprint::new(&st.scene), &b.method, dt, &options)?;
    let mut integrator = methods.build(&b.method, &st.scene, dt, &options)?;
    let mut q = Vec::new();
    let result = match &st.mode1 {
        Some(mode) => run_probed(&st.scene, integrator.as_mut(), None, &run_options, &mut |x| {
            q.push(mode.coordinate(&st.scene, x, &st.exact))
        })?,
        None => run(&st.scene, integrator.as_mut(), None, &run_options)?,
    };
    // Short runs are repeated (fresh integrator, same work: runs are deterministic) and
    // the minimum taken: interference only ever adds time.
    let mut wall = result.wall_s;
    let (mut total, mut runs) = (result.wall_s, 1);
    while total < settings.timing_budget_s && runs < 100 {
        let mut again = methods.build(&b.method, &st.scene, dt, &options)?;
        let w = run(&st.scene, again.as_mut(), None, &run_options)?.wall_s;
        wall = wall.min(w);
        total += w;
        runs += 1;
    }
    r.outcome = Some(result.outcome.kind());
    r.simulated_s = result.simulated;
    r.wall_per_simulated_s = (result.simulated > 0.0).then(|| wall / result.simulated);
    if let (true, Some(mode)) = (result.outcome.kind() != OutcomeKind::Diverged, &st.mode1) {
        // The scenes are undamped: the target ζ₁ is 0, so the measured ζ₁ is all numerical.
        let target = crate::physics::modal::target_damping_ratio(&st.scene, mode, &st.exact);
        if let Some(d) = modal_decay(&result.time, &q) {
            r.numerical_damping_mode1 = crate::run::metrics::finite(d.damping_ratio - target);
            r.damping_window_mode1 = Some(d.window);
        }
    }
    Ok(())
}

/// The cheapest budget whose static error is within `target` (m) and whose timed run did
/// not diverge.
pub fn cheapest_reaching(budgets: &[BudgetResult], target: f64) -> Option<Reach> {
    budgets
        .iter()
        .filter(|b| b.outcome.is_some_and(|o| o != OutcomeKind::Diverged))
        .filter_map(|b| {
            let e = b.static_bias_max_m.filter(|&e| e <= target)?;
            Some(Reach {
                iterations: b.iterations,
                wall_per_simulated_s: b.wall_per_simulated_s?,
                static_bias_max_m: e,
            })
        })
        .min_by(|a, b| a.wall_per_simulated_s.total_cmp(&b.wall_per_simulated_s))
}

/// Runs the suite: `scenes` × `methods` (their budgets), measured with `settings`, on
/// `jobs` threads (default all cores) for the accuracy work; `progress(done, total)` after
/// each (scene, method, budget) of each phase. `machine` is recorded as given.
pub fn run_suite(
    scenes: &[SuiteScene],
    suite_methods: &[SuiteMethod],
    method_set: &Methods,
    settings: &SuiteSettings,
    machine: Machine,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SuiteResult, Error> {
    Limits::check_jobs(jobs)?;
    if scenes.is_empty() {
        return Err(Error::parameter("scenes", "[]", "the suite needs at least one scene"));
    }
    if suite_methods.is_empty() {
        return Err(Error::parameter("methods", "[]", "the suite needs at least one method"));
    }
    for m in suite_methods {
        if m.budgets.is_empty() {
            return Err(Error::parameter(&format!("methods.{}", m.label), "[]", "at least one budget is needed"));
        }
        for b in &m.budgets {
            method_set.check(&b.method)?;
            if b.iterations == Some(0) {
                return Err(Error::parameter(&format!("methods.{}.iterations", m.label), 0, "must be >= 1"));
            }
        }
    }
    let start = Instant::now();
    let mut setups = Vec::new();
    let mut results = Vec::new();
    for s in scenes {
        settings.cancel.check("the suite")?;
        let (st, r) = match s.build(&settings.limits)? {
            AnyScene::Planar(sc) => {
                let (st, r) = setup(sc, s, settings)?;
                (AnySetup::Planar(st), r)
            }
            AnyScene::Spatial(sc) => {
                let (st, r) = setup(sc, s, settings)?;
                (AnySetup::Spatial(st), r)
            }
        };
        setups.push(st);
        results.push(r);
    }
    let tasks: Vec<(usize, usize, usize)> = (0..scenes.len())
        .flat_map(|s| {
            suite_methods
                .iter()
                .enumerate()
                .flat_map(move |(m, method)| (0..method.budgets.len()).map(move |b| (s, m, b)))
        })
        .collect();
    let total = 2 * tasks.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().map_err(|e| Error::parameter("jobs", jobs.unwrap_or(0), e.to_string()))?;
    let mut budgets: Vec<BudgetResult> = pool.install(|| {
        tasks
            .par_iter()
            .map(|&(s, m, b)| {
                settings.cancel.check("the suite")?;
                let budget = &suite_methods[m].budgets[b];
                let dt = scenes[s].time_step_s;
                let r = match &setups[s] {
                    AnySetup::Planar(st) => accuracy(st, budget, dt, method_set, settings),
                    AnySetup::Spatial(st) => accuracy(st, budget, dt, method_set, settings),
                };
                progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
                Ok(r)
            })
            .collect::<Result<Vec<_>, Error>>()
    })?;
    // The timed runs, one at a time.
    for (&(s, m, b), r) in tasks.iter().zip(budgets.iter_mut()) {
        let budget = &suite_methods[m].budgets[b];
        let dt = scenes[s].time_step_s;
        let outcome = match &setups[s] {
            AnySetup::Planar(st) => timed(st, budget, dt, method_set, settings, r),
            AnySetup::Spatial(st) => timed(st, budget, dt, method_set, settings, r),
        };
        match outcome {
            Err(e @ Error::Cancelled { .. }) => return Err(e),
            Err(e) => r.error = Some(e.to_string()),
            Ok(()) => {}
        }
        progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
    }
    let mut budgets = budgets.into_iter();
    for r in &mut results {
        for m in suite_methods {
            let bs: Vec<BudgetResult> = budgets.by_ref().take(m.budgets.len()).collect();
            r.methods.push(MethodResult {
                method: m.label.clone(),
                peer: m.peer.clone(),
                reach_1mm: cheapest_reaching(&bs, ACCURACY_TARGETS_M[0]),
                reach_0_1mm: cheapest_reaching(&bs, ACCURACY_TARGETS_M[1]),
                budgets: bs,
            });
        }
    }
    Ok(SuiteResult {
        schema: SCHEMA.into(),
        suite_version: SUITE_VERSION.into(),
        settings: settings.clone(),
        machine,
        wall_s: start.elapsed().as_secs_f64(),
        scenes: results,
    })
}

fn esc(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn sci(v: Option<f64>) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.3e}"))
}

/// Sorting by a click on a column header (numbers as numbers, `–` and text after them).
const SORT_JS: &str = r#"document.querySelectorAll('table.sortable').forEach(function(table){
const body=table.tBodies[0];const heads=[...table.tHead.rows[0].cells];
const key=(row,c)=>{const t=row.cells[c].dataset.v??row.cells[c].textContent.trim();const v=parseFloat(t);return isNaN(v)?null:v;};
heads.forEach((th,c)=>th.addEventListener('click',()=>{
const dir=th.getAttribute('aria-sort')==='ascending'?-1:1;
heads.forEach(h=>h.removeAttribute('aria-sort'));th.setAttribute('aria-sort',dir>0?'ascending':'descending');
const rows=[...body.rows];
rows.sort((a,b)=>{const x=key(a,c),y=key(b,c);
if(x===null&&y===null)return a.cells[c].textContent.localeCompare(b.cells[c].textContent)*dir;
if(x===null)return 1;if(y===null)return -1;return (x-y)*dir;});
rows.forEach(r=>body.appendChild(r));}));});"#;

const CSS: &str = "body{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:90em}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em}\
table{border-collapse:collapse;font-size:.85em;margin:.4em 0}\
th,td{border:1px solid #ddd;padding:.2em .5em;text-align:right;white-space:nowrap}\
th{background:#f3f3f3;cursor:pointer}td:first-child,th:first-child{text-align:left}\
th[aria-sort=ascending]::after{content:' ▲'}th[aria-sort=descending]::after{content:' ▼'}\
tr.peer td{background:#fff7e0}.tag{font-size:.75em;background:#e9a400;color:#fff;border-radius:.3em;padding:0 .3em;margin-left:.3em}\
.small{font-size:.85em;color:#555}.na{color:#999}";

/// `leaderboard.html`: the machine, then per scene a table of every (method, budget) —
/// static error, numerical damping, critical dt, wall time per simulated second — and the
/// cost of reaching 1 mm and 0.1 mm per method; peers marked as peers. Static, no
/// external resources; a click on a header sorts by that column.
pub fn leaderboard_html(r: &SuiteResult) -> String {
    let m = &r.machine;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"generator\" content=\"springbench suite\"><title>springbench suite {v}</title>\
         <style>{CSS}</style></head><body>\n<h1>springbench suite {v}{quick}: leaderboard</h1>\n\
         <p class=\"small\" id=\"machine\">springbench {ver} (commit {commit}), {runner}; {cpu}, {cores} cores; load \
         at start {load}; {os}; started {started}; suite wall time {wall:.1} s{peers}.</p>\n\
         <p class=\"small\">Static error: the method's quasi-static fixed point against the exact equilibrium \
         (max over nodes). Damping: numerical damping ratio of the lowest mode (measured ζ₁ − 0; the scenes are \
         undamped). Critical dt: bisection from the initial state ({steps} steps a probe, {prec} relative precision, \
         up to {maxdt} s). Cost: wall time per simulated second at the scene's time step. Reach 1 mm / 0.1 mm: the \
         cheapest budget whose static error is within it (and whose timed run did not diverge). – : not defined or \
         not reached. Click a header to sort. Schema and definitions: docs/suite.md.</p>\n",
        v = esc(&r.suite_version),
        quick = if r.settings.quick { " (quick)" } else { "" },
        ver = esc(&m.springbench_version),
        commit = esc(&m.springbench_commit),
        runner = esc(&m.runner),
        cpu = esc(&m.cpu),
        cores = m.cores,
        load = if m.load_at_start.is_empty() {
            "unknown".to_string()
        } else {
            m.load_at_start.iter().map(|l| format!("{l:.2}")).collect::<Vec<_>>().join(", ")
        },
        os = esc(&m.os),
        started = esc(&m.started_utc),
        wall = r.wall_s,
        peers = if m.peers.is_empty() { String::new() } else { format!("; peers: {}", esc(&m.peers.join(", "))) },
        steps = r.settings.critical_steps,
        prec = r.settings.critical_precision,
        maxdt = r.settings.critical_max_dt,
    );
    h += "<ol>";
    for (i, s) in r.scenes.iter().enumerate() {
        let _ = write!(h, "<li><a href=\"#scene-{i}\">{}</a></li>", esc(&s.scene.name));
    }
    h += "</ol>\n";
    for (i, s) in r.scenes.iter().enumerate() {
        let _ = write!(
            h,
            "<h2 id=\"scene-{i}\">{name}</h2>\n<p class=\"small\"><code>{spec}</code> — {about}. {nodes} nodes, {springs} \
             springs, {dofs} free coordinates; dt = {dt:.4e} s; exact lowest y {low:.6} m; explicit limit 2/ω_max = \
             {lim:.3e} s; lowest-mode period {t1}; timed runs of {timed} s; damping {damp}.</p>\n",
            name = esc(&s.scene.name),
            spec = esc(&s.scene.spec),
            about = esc(&s.scene.about),
            nodes = s.nodes,
            springs = s.springs,
            dofs = s.free_dofs,
            dt = s.scene.time_step_s,
            low = s.exact_lowest_y_m,
            lim = s.explicit_limit_dt_s,
            t1 = s.mode1_period_s.map_or("–".to_string(), |t| format!("{t:.4} s")),
            timed = s.timed_run_s,
            damp = esc(s.damping_note.as_deref().unwrap_or("measured")),
        );
        h += "<table class=\"sortable\"><thead><tr><th>method</th><th>iterations</th><th>static error (m)</th>\
              <th>numerical damping ζ₁</th><th>critical dt (s)</th><th>cost (s/s)</th><th>timed run</th>\
              <th>reach 1 mm: cost (s/s)</th><th>reach 0.1 mm: cost (s/s)</th><th>notes</th></tr></thead><tbody>\n";
        for mr in &s.methods {
            let reach = |x: &Option<Reach>| match x {
                Some(x) => format!(
                    "<td data-v=\"{}\">{:.3e} @ {}</td>",
                    x.wall_per_simulated_s,
                    x.wall_per_simulated_s,
                    x.iterations.map_or("–".into(), |n| n.to_string())
                ),
                None => "<td class=\"na\">not reached</td>".to_string(),
            };
            for b in &mr.budgets {
                let name = match &mr.peer {
                    Some(p) => format!("{}<span class=\"tag\" title=\"{}\">peer</span>", esc(&mr.method), esc(p)),
                    None => esc(&mr.method),
                };
                let critical = match (b.critical.critical_dt_s, b.critical.stable_dt_s) {
                    (Some(c), _) => format!("<td data-v=\"{c}\">{c:.3e}</td>"),
                    (None, Some(st)) => format!("<td data-v=\"{st}\">&gt; {st}</td>"),
                    (None, None) => "<td class=\"na\">–</td>".to_string(),
                };
                let notes: Vec<&str> = [b.error.as_deref(), b.static_note.as_deref(), b.critical.note.as_deref()]
                    .into_iter()
                    .flatten()
                    .collect();
                let _ = writeln!(
                    h,
                    "<tr{cls}><td>{name}</td><td>{it}</td><td>{st}</td><td>{damp}</td>{critical}<td>{cost}</td>\
                     <td>{outcome}</td>{r1}{r2}<td class=\"small\" style=\"text-align:left;white-space:normal\">{notes}</td></tr>",
                    cls = if mr.peer.is_some() { " class=\"peer\"" } else { "" },
                    it = b.iterations.map_or("–".into(), |n| n.to_string()),
                    st = sci(b.static_bias_max_m),
                    damp = b.numerical_damping_mode1.map_or_else(
                        || "–".to_string(),
                        |d| format!(
                            "{d:.4}{}",
                            if b.damping_window_mode1 == Some(DecayWindow::Full) { " (full)" } else { "" }
                        )
                    ),
                    cost = sci(b.wall_per_simulated_s),
                    outcome = b.outcome.map_or("–", |o| o.label()),
                    r1 = reach(&mr.reach_1mm),
                    r2 = reach(&mr.reach_0_1mm),
                    notes = esc(&notes.join("; ")),
                );
            }
        }
        h += "</tbody></table>\n";
    }
    let _ = write!(h, "<script>{SORT_JS}</script>\n</body></html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    use crate::run::custom::{CustomMethod, Method};

    /// XPBD under another name, registered as an outside method with its `iterations` option.
    static REGISTERED: crate::MethodInfo = crate::MethodInfo { name: "registered-xpbd", ..crate::method::xpbd::INFO };

    fn build<const D: usize>(
        scene: &crate::Scene<D>,
        dt: f64,
        options: &MethodOptions,
    ) -> Result<Box<dyn crate::Integrator<D>>, Error> {
        crate::build_integrator("xpbd", scene, dt, options)
    }

    /// A budget's count is set as the option of a built-in and of a registered method, and
    /// left out for a custom method with a name only (it labels what that method does).
    #[test]
    fn a_budgets_count_reaches_built_in_and_registered_methods() {
        let methods = Methods::builtin()
            .register(Method { info: &REGISTERED, build_2d: build::<2>, build_3d: build::<3>, resources: None })
            .unwrap();
        let budget = |method: &str| Budget { iterations: Some(7), method: method.into() };
        let count = |o: MethodOptions| o.get("iterations").cloned();
        let seven = Some(crate::OptionValue::Int(7));
        assert_eq!(count(options_of(&methods, &budget("xpbd")).unwrap()), seven);
        assert_eq!(count(options_of(&methods, &budget("registered-xpbd")).unwrap()), seven);
        let factory2: Arc<crate::run::custom::Factory<2>> =
            Arc::new(|s: &crate::Scene<2>, dt| crate::build_integrator("xpbd", s, dt, &MethodOptions::new()));
        let factory3: Arc<crate::run::custom::Factory<3>> =
            Arc::new(|s: &crate::Scene<3>, dt| crate::build_integrator("xpbd", s, dt, &MethodOptions::new()));
        let named = methods.with(CustomMethod::new("named-only", true, factory2, factory3)).unwrap();
        assert_eq!(count(options_of(&named, &budget("named-only")).unwrap()), None);
    }

    /// The whole suite runs a registered method at each budget's count, as the built-in it
    /// wraps: the same static errors and timed-run outcomes, budget by budget, and the
    /// counts make a difference (they reached the method).
    #[test]
    fn a_registered_method_runs_at_its_budgets_counts() {
        let methods = Methods::builtin()
            .register(Method { info: &REGISTERED, build_2d: build::<2>, build_3d: build::<3>, resources: None })
            .unwrap();
        let scenes: Vec<SuiteScene> = suite_scenes(true).into_iter().filter(|s| s.name == "rope-k1e3").collect();
        let list = [SuiteMethod::registry("xpbd", &[1, 20]), SuiteMethod::registry("registered-xpbd", &[1, 20])];
        let settings = SuiteSettings { timing_budget_s: 0.0, ..SuiteSettings::quick() };
        let r = run_suite(&scenes, &list, &methods, &settings, Machine::default(), Some(2), &|_, _| {}).unwrap();
        let [builtin, registered] = &r.scenes[0].methods[..] else { panic!("two methods: {:?}", r.scenes[0].methods) };
        let bias = |m: &MethodResult| m.budgets.iter().map(|b| b.static_bias_max_m).collect::<Vec<_>>();
        let outcome = |m: &MethodResult| m.budgets.iter().map(|b| (b.iterations, b.outcome)).collect::<Vec<_>>();
        assert!(registered.budgets.iter().all(|b| b.error.is_none()), "{registered:?}");
        assert_eq!(bias(registered), bias(builtin));
        assert_eq!(outcome(registered), outcome(builtin));
        let b = bias(registered);
        assert!(b[0].is_some() && b[0] != b[1], "1 and 20 iterations gave the same static error: {b:?}");
    }
}
