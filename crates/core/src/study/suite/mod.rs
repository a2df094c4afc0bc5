//! The canonical suite (`springbench suite`, Python `springbench.suite`): a fixed,
//! versioned set of scenes ([`suite_scenes`]), each method at a fixed set of iteration
//! budgets ([`suite_methods`]), measured by the sweep's exact metrics and nothing that
//! needs the reference trajectory:
//!
//! - **static error**: the method's quasi-static fixed point (its step repeated from the
//!   exact equilibrium with zero velocity, [`static_fixed_point`](crate::run::fixed_point::static_fixed_point), tolerance 1e-14 m,
//!   at most 100 000 steps: the sweep's `static_bias_max_m`) against the exact
//!   equilibrium, max over nodes (m);
//! - **numerical damping** of the lowest mode: the run's modal coordinate
//!   q₁(t) = φ₁ᵀM(x(t) − x_eq) fitted by [`modal_decay`](crate::run::metrics::modal_decay) (the sweep's
//!   `numerical_damping_mode1`: measured ζ₁ − the scene's target, 0 here), over a run of
//!   [`SuiteSettings::damping_periods`] linear periods from the initial state, on scenes
//!   of at most [`SuiteSettings::modal_max_dofs`] free coordinates;
//! - **critical time step**: [`critical_time_step`](crate::study::stability::critical_time_step) (bisection in log dt) from the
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
//!
//! The module by concern: this file holds what the suite is (its scenes, methods,
//! budgets, settings) and what it writes (the `suite.json` types); `measure.rs` runs it
//! ([`run_suite`]); `leaderboard.rs` writes `leaderboard.html` ([`leaderboard_html`]).
//! Every item is re-exported here, so the `suite::*` paths are unchanged.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::model::mesh::{Mesh, ObjMesh};
use crate::model::scene::AnyScene;
use crate::run::metrics::DecayWindow;
use crate::run::{Cancel, Limits, OutcomeKind};

mod leaderboard;
mod measure;

pub use leaderboard::leaderboard_html;
pub use measure::{cheapest_reaching, run_suite};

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
    /// [`Methods`](crate::Methods) (`iterations` then set as its option), or a custom method with a name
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
