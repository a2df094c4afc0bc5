//! Sweeps: a grid of methods × iterations × time steps × stiffnesses × scenes (builder
//! specs such as `cloth:nx=20,ny=20`, or rope sizes), run in parallel, rows in a deterministic order that does not depend on the thread count.
//!
//! A grid expands to a [`SweepPlan`]: independent [`Cell`]s (one row each) and the
//! [`ContextSpec`]s they are compared with, one per (stiffness, scene): the exact
//! equilibrium, the study's base solution (backward Euler, 5 iterations, dt = 0.001 s,
//! run to rest) and a `reference` trajectory over `reference_window`. Contexts and cells
//! are plain serialisable data, and a row depends only on its cell and its computed
//! [`SweepContext`], so whoever runs them (the rayon pool of [`run_plan`], a CLI that
//! resumes, Dask workers) gets the same rows.

pub mod recording;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use serde::{Deserialize, Serialize};

use crate::error::{Error, positive};
use crate::method::{MethodOptions, build_integrator, method_info, study_methods};
use crate::model::scene::{AnyScene, Rope, Scene, State, Vector};
use crate::physics::energy::{elastic_energy, gravity_energy};
use crate::physics::modal::{Mode, Solver, modal_analysis};
use crate::run::custom::MethodSet;
use crate::run::fixed_point::{self, FixedPointOptions, FixedPointStatus};
use crate::run::metrics::{
    DecayWindow, Peak, TrajectoryError, energy_loss_per_oscillation, finite, mean_period, modal_decay, peaks,
    shape_error,
};
use crate::run::{
    Divergence, Limits, Outcome, OutcomeKind, RestClock, RunOptions, RunResult, run, run_probed, run_probed_until,
};
use crate::study::sweep::recording::{Recorded, Recording, RecordingSpec, Trace, flatten};

/// The grid of a sweep. `Default` is the study's preset (docs/STUDY.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepGrid {
    /// Methods, in row order.
    pub methods: Vec<String>,
    /// Iteration counts per method (methods with an `iterations` option only); a
    /// method not listed uses its default count.
    pub iterations: BTreeMap<String, Vec<usize>>,
    /// Time steps (s).
    pub time_steps: Vec<f64>,
    /// Spring stiffnesses (N/m), applied to every spring.
    pub stiffnesses: Vec<f64>,
    /// Rope sizes (nodes): the scenes axis when `scenes` is empty (each rope named by its
    /// shortest spec in the `scene` column: `rope` for 10 nodes, else `rope:nodes=N`).
    pub nodes: Vec<usize>,
    /// Scenes axis: builder specs (`cloth`, `cloth:nx=20,ny=20`, `block:n=4`, see
    /// [`crate::spec`]), each rebuilt at every stiffness (its structural stiffness; shear
    /// and bend keep their ratios). Empty: the ropes of `nodes`. Not both.
    pub scenes: Vec<String>,
    /// Simulated time limit of each run (s).
    pub horizon: f64,
    /// Rest threshold on the kinetic energy (J); `None` (the default): each scene's own,
    /// [`crate::run::scene_rest_threshold`] (1e-3 J on the study's rope).
    pub rest_threshold: Option<f64>,
    /// How long Ek must stay below the threshold (s).
    pub settle: f64,
    /// Length of the reference trajectory the dynamic metrics compare with (s); 0
    /// skips the reference (its columns are then empty).
    pub reference_window: f64,
    /// Ends the reference window where the reference stops being trustworthy (m): at the
    /// last sample before the reference and a looser twin of it (DOP853: rtol and atol ×
    /// 100; RK4: its accuracy × 2) differ at some node by more than this. The reference's
    /// own error is then ≈ 1/99 (DOP853) or 1/15 (RK4) of it over the window
    /// (docs/accuracy.md, "Where the reference is trustworthy"). `None` (the default):
    /// the whole `reference_window`, no twin run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_agreement: Option<f64>,
    /// Compute each row's static bias (its quasi-static fixed point).
    pub static_bias: bool,
    /// Divergence bound F of [`crate::StepCheck`] (see [`RunOptions::blow_up_factor`]).
    pub blow_up_factor: f64,
    /// Compute the study's base solution and the `error_vs_study_base_*` columns.
    pub study_base: bool,
    /// Resource limits every run is checked against before the sweep starts.
    #[serde(skip)]
    pub limits: Limits,
}

impl Default for SweepGrid {
    /// The study's preset, read from the registry ([`crate::MethodInfo::study`]).
    fn default() -> Self {
        let study: Vec<&crate::MethodInfo> = study_methods().collect();
        Self {
            methods: study.iter().map(|m| m.name.to_string()).collect(),
            iterations: study
                .iter()
                .filter_map(|m| m.study.filter(|c| !c.is_empty()).map(|c| (m.name.to_string(), c.to_vec())))
                .collect(),
            time_steps: vec![0.1, 0.01, 0.001],
            stiffnesses: vec![1e3, 1e6],
            nodes: vec![10],
            scenes: Vec::new(),
            horizon: 60.0,
            rest_threshold: None,
            settle: 1.0,
            reference_window: 10.0,
            reference_agreement: None,
            static_bias: true,
            blow_up_factor: RunOptions::default().blow_up_factor,
            study_base: true,
            limits: Limits::default(),
        }
    }
}

/// The names of the presets [`SweepGrid::preset`] knows.
pub const PRESETS: &[&str] = &["study", "extended", "damping"];

/// The scenes of the `damping` preset: the study's rope undamped, and with mass-proportional
/// Rayleigh damping giving its lowest mode ζ₁ = 1 % and 10 % at each stiffness.
pub const DAMPING_SCENES: [&str; 3] = ["rope", "rope:damping_ratio=0.01", "rope:damping_ratio=0.1"];

/// The reference window of the `damping` preset (s): long enough for the ζ₁ = 1 % rope at
/// k = 1e3 (ω₁ = 14.5 rad/s, amplitude e^(−ζ₁ω₁t)) to decay to the small-motion window of
/// the damping fit (10 % of its first swing after ln 10/(ζ₁ω₁) ≈ 16 s).
pub const DAMPING_REFERENCE_WINDOW: f64 = 30.0;

impl SweepGrid {
    /// The extended preset: the study's grid (its rows unchanged, in the same order) followed
    /// by the catalogue's additions ([`crate::method::catalogue::extended_additions`]): the
    /// accelerated local/global methods at their plain versions' study counts, VBD
    /// (+Chebyshev) at the counts of the study's other iterative solvers (1, 20, 50) and
    /// quasi-Newton around its default of 10.
    pub fn extended() -> Self {
        let mut grid = Self::default();
        for (label, counts) in crate::method::catalogue::extended_additions() {
            grid.methods.push(label.to_string());
            grid.iterations.insert(label.to_string(), counts.to_vec());
        }
        grid
    }

    /// The damping preset: every registered method (the extended preset's, in its order,
    /// with its iteration counts, then any other registered method at its default count),
    /// at the study's time steps and stiffnesses, on [`DAMPING_SCENES`], with the reference
    /// over [`DAMPING_REFERENCE_WINDOW`].
    pub fn damping() -> Self {
        let mut grid = Self::extended();
        for m in crate::methods() {
            if !grid.methods.iter().any(|n| n == m.name) {
                grid.methods.push(m.name.to_string());
            }
        }
        grid.nodes = Vec::new();
        grid.scenes = DAMPING_SCENES.iter().map(|s| s.to_string()).collect();
        grid.reference_window = DAMPING_REFERENCE_WINDOW;
        grid
    }

    /// A preset by name: `study` (the default), `extended` or `damping`.
    pub fn preset(name: &str) -> Result<Self, Error> {
        match name {
            "study" => Ok(Self::default()),
            "extended" => Ok(Self::extended()),
            "damping" => Ok(Self::damping()),
            other => Err(Error::parameter("preset", other, format!("expected one of {}", PRESETS.join(", ")))),
        }
    }
}

/// A partial grid: what a sweep file, the CLI's flags or Python's arguments set. Every
/// source goes through [`GridOverrides::apply`], so the same request gives the same grid
/// whichever way it is made: a field given replaces the preset's; `methods` drops the
/// iteration counts of methods no longer listed; `iterations` replaces the counts of the
/// methods it names and leaves the others' (the preset's, or the method's default);
/// `nodes` and `scenes` are one axis: the one given replaces it (both given is an error
/// of [`SweepGrid::validate`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridOverrides {
    /// Methods, in row order.
    pub methods: Option<Vec<String>>,
    /// Iteration counts per method.
    pub iterations: Option<BTreeMap<String, Vec<usize>>>,
    /// Time steps (s).
    pub time_steps: Option<Vec<f64>>,
    /// Stiffnesses (N/m).
    pub stiffnesses: Option<Vec<f64>>,
    /// Rope sizes (nodes); replaces the scenes axis by these ropes.
    pub nodes: Option<Vec<usize>>,
    /// Scenes (builder specs); replaces the rope sizes by these scenes.
    pub scenes: Option<Vec<String>>,
    /// Simulated time limit of each run (s).
    pub horizon: Option<f64>,
    /// Absolute rest threshold on Ek (J); unset: each scene's own.
    pub rest_threshold: Option<f64>,
    /// Settle window (s).
    pub settle: Option<f64>,
    /// Reference window (s).
    pub reference_window: Option<f64>,
    /// Agreement of the reference with its looser twin (m) that ends the window.
    pub reference_agreement: Option<f64>,
    /// Compute the static bias.
    pub static_bias: Option<bool>,
    /// Divergence bound F of [`crate::StepCheck`] (default 10).
    pub blow_up_factor: Option<f64>,
    /// Compute the study's base solution.
    pub study_base: Option<bool>,
}

impl GridOverrides {
    /// Parses a sweep file (TOML with the fields of [`SweepGrid`], all optional).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        toml::from_str(text).map_err(|e| Error::parameter("sweep file", "", e.to_string().trim_end()))
    }

    /// `self` with every field that `other` sets replaced by `other`'s (flags over a file),
    /// iteration counts merged per method.
    pub fn then(mut self, other: GridOverrides) -> Self {
        macro_rules! take {
            ($($f:ident),*) => { $(if other.$f.is_some() { self.$f = other.$f; })* };
        }
        if let Some(m) = other.methods {
            if let Some(i) = &mut self.iterations {
                i.retain(|k, _| m.contains(k));
            }
            self.methods = Some(m);
        }
        if let Some(i) = other.iterations {
            self.iterations.get_or_insert_with(BTreeMap::new).extend(i);
        }
        // One axis: the later source's rope sizes or scenes replace the earlier's.
        if other.nodes.is_some() && other.scenes.is_none() {
            self.scenes = None;
        }
        if other.scenes.is_some() && other.nodes.is_none() {
            self.nodes = None;
        }
        take!(
            time_steps,
            stiffnesses,
            nodes,
            scenes,
            horizon,
            rest_threshold,
            settle,
            reference_window,
            reference_agreement,
            static_bias,
            blow_up_factor,
            study_base
        );
        self
    }

    /// The grid `base` with these overrides applied (the one rule above).
    pub fn apply(&self, mut base: SweepGrid) -> SweepGrid {
        if let Some(m) = &self.methods {
            base.methods = m.iter().map(|s| s.trim().to_string()).collect();
            base.iterations.retain(|k, _| base.methods.contains(k));
        }
        if let Some(i) = &self.iterations {
            base.iterations.extend(i.iter().map(|(k, v)| (k.trim().to_string(), v.clone())));
        }
        macro_rules! set {
            ($($f:ident),*) => { $(if let Some(v) = &self.$f { base.$f = v.clone(); })* };
        }
        if self.scenes.is_some() && self.nodes.is_none() {
            base.nodes = Vec::new();
        }
        if self.rest_threshold.is_some() {
            base.rest_threshold = self.rest_threshold;
        }
        if self.reference_agreement.is_some() {
            base.reference_agreement = self.reference_agreement;
        }
        set!(
            time_steps,
            stiffnesses,
            nodes,
            scenes,
            horizon,
            settle,
            reference_window,
            static_bias,
            blow_up_factor,
            study_base
        );
        base
    }
}

/// One cell of the grid: what varies between rows. Plain data, so that it can be sent
/// to another thread, process or machine and run there against its context
/// ([`run_cell`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    /// Position in grid order: the row's index in `sweep.csv`.
    pub index: usize,
    /// Index of the context the row is compared with ([`SweepPlan::contexts`]).
    pub context: usize,
    /// Method name.
    pub method: String,
    /// Iteration count, for methods that have one.
    pub iterations: Option<usize>,
    /// Time step (s).
    pub time_step: f64,
    /// Stiffness (N/m).
    pub stiffness: f64,
    /// Nodes of the scene.
    pub nodes: usize,
    /// The scene's name (its spec; the `scene` column).
    pub scene: String,
}

/// The settings of a grid that its contexts and cells read (everything but the axes),
/// carried by every context so that a context and a cell are all a remote run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSettings {
    /// Simulated time limit of each run (s).
    pub horizon: f64,
    /// Absolute rest threshold on Ek (J); `None`: the scene's own
    /// ([`crate::run::scene_rest_threshold`]).
    #[serde(default)]
    pub rest_threshold: Option<f64>,
    /// Settle window (s).
    pub settle: f64,
    /// Divergence bound F of [`crate::StepCheck`] (default 10).
    pub blow_up_factor: f64,
    /// Reference window (s); 0: no reference.
    pub reference_window: f64,
    /// [`SweepGrid::reference_agreement`] (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_agreement: Option<f64>,
    /// Compute the static bias.
    pub static_bias: bool,
    /// Compute the study's base solution.
    pub study_base: bool,
    /// The grid's time steps, at which the reference is sampled.
    pub time_steps: Vec<f64>,
    /// The grid has `reference` rows: the context computes them from its reference
    /// trajectory (over the reference window) instead of a run of their own.
    #[serde(default)]
    pub reference_rows: bool,
    /// [`Limits::max_steps`].
    pub max_steps: f64,
    /// [`Limits::max_memory`] (bytes).
    pub max_memory: f64,
    /// [`Limits::max_work`] (iterations per run; default the limit's default, for
    /// settings written before it existed).
    #[serde(default = "default_max_work")]
    pub max_work: f64,
    /// What the rows keep for the charts ([`crate::recording`]); `None`: nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingSpec>,
    /// Stops every run of a context or cell once set (e.g. Python's Ctrl-C); not
    /// serialised, never part of what a cell computes.
    #[serde(skip)]
    pub cancel: crate::Cancel,
}

fn default_max_work() -> f64 {
    Limits::default().max_work
}

impl CellSettings {
    /// The run options every cell uses.
    pub fn run_options(&self) -> RunOptions {
        RunOptions {
            horizon: self.horizon,
            rest_threshold: self.rest_threshold,
            settle: self.settle,
            blow_up_factor: self.blow_up_factor,
            // Rows read the final state and the energies only.
            record_frames: false,
            limits: Limits { max_steps: self.max_steps, max_memory: self.max_memory, max_work: self.max_work },
            cancel: self.cancel.clone(),
            ..RunOptions::default()
        }
    }
}

impl SweepGrid {
    /// Parses a sweep file (TOML, the fields of [`SweepGrid`]; missing ones take the
    /// study's values, by the rule of [`GridOverrides::apply`]).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        Ok(GridOverrides::from_toml_str(text)?.apply(Self::default()))
    }

    /// Checks every axis before anything runs (registry methods only).
    pub fn validate(&self) -> Result<(), Error> {
        self.validate_with(&MethodSet::registry())
    }

    /// Checks every axis before anything runs, `methods` naming registry or custom methods.
    pub fn validate_with(&self, methods: &MethodSet) -> Result<(), Error> {
        if self.methods.is_empty() {
            return Err(Error::parameter("methods", "[]", "at least one method is needed"));
        }
        let scenes = self.scenes.len() + self.nodes.len();
        for (name, count) in [
            ("methods", self.methods.len()),
            ("time_steps", self.time_steps.len()),
            ("stiffnesses", self.stiffnesses.len()),
            ("scenes", scenes),
        ] {
            Limits::check_axis(name, count as f64)?;
        }
        let mut per_scene = 0.0;
        for m in &self.methods {
            let counts = self.iterations.get(m).map_or(1, |c| c.len());
            Limits::check_axis(&format!("iterations.{m}"), counts as f64)?;
            per_scene += counts as f64;
        }
        Limits::check_cells(
            per_scene * (self.time_steps.len() * self.stiffnesses.len() * scenes.max(1)) as f64,
            "method iteration counts x time_steps x stiffnesses x scenes",
        )?;
        for m in &self.methods {
            methods.check(m)?;
        }
        for (m, counts) in &self.iterations {
            methods.check(m)?;
            if !self.methods.contains(m) {
                return Err(Error::parameter(
                    &format!("iterations.{m}"),
                    format!("{counts:?}"),
                    "method is not in the sweep",
                ));
            }
            if !methods.has_iterations(m) {
                return Err(Error::parameter(
                    &format!("iterations.{m}"),
                    format!("{counts:?}"),
                    "method has no iterations",
                ));
            }
            if counts.is_empty() || counts.contains(&0) {
                return Err(Error::parameter(&format!("iterations.{m}"), format!("{counts:?}"), "counts must be >= 1"));
            }
        }
        if self.time_steps.is_empty() {
            return Err(Error::parameter("time_steps", "[]", "at least one time step is needed"));
        }
        for &dt in &self.time_steps {
            positive("time_step", dt)?;
        }
        if self.stiffnesses.is_empty() {
            return Err(Error::parameter("stiffnesses", "[]", "at least one stiffness is needed"));
        }
        for &k in &self.stiffnesses {
            positive("stiffness", k)?;
        }
        if !self.scenes.is_empty() && !self.nodes.is_empty() {
            return Err(Error::parameter(
                "scenes",
                format!("{:?}", self.scenes),
                format!("cannot be combined with nodes = {:?} (give ropes as specs, e.g. rope:nodes=20)", self.nodes),
            ));
        }
        for s in &self.scenes {
            if s.trim().is_empty() {
                return Err(Error::parameter("scenes", format!("{:?}", self.scenes), "a scene spec is empty"));
            }
        }
        if self.nodes.is_empty() && self.scenes.is_empty() {
            return Err(Error::parameter("nodes", "[]", "at least one rope size (or a scene) is needed"));
        }
        for &n in &self.nodes {
            if n < 3 {
                return Err(Error::parameter("nodes", n, "a rope with both ends pinned needs at least 3 nodes"));
            }
        }
        if !(self.reference_window.is_finite() && self.reference_window >= 0.0) {
            return Err(Error::parameter("reference_window", self.reference_window, "must be finite and >= 0"));
        }
        if let Some(m) = self.reference_agreement {
            if !(m.is_finite() && m > 0.0) {
                return Err(Error::parameter("reference_agreement", m, "must be finite and > 0 (m)"));
            }
            if self.reference_window == 0.0 {
                return Err(Error::parameter(
                    "reference_agreement",
                    m,
                    "ends the reference window early, but reference_window is 0 (no reference): leave it out",
                ));
            }
        }
        // Window 0 means no reference work at all: the `reference` rows are that trajectory,
        // so a grid listing them is refused rather than run to the horizon in their place.
        if self.reference_window == 0.0 && self.methods.iter().any(|m| m == REFERENCE) {
            return Err(Error::parameter(
                "reference_window",
                0,
                "0 means no reference run, but the methods list `reference` (its rows are the reference \
                 trajectory over the window): give a window > 0, or leave `reference` out of the methods",
            ));
        }
        let options = self.run_options();
        options.validate()?;
        // Every run is checked before any starts: the smallest dt and the largest rope.
        // (Scenes are checked against the limits when they are built.)
        if let Some(&largest) = self.nodes.iter().max() {
            self.limits.check_memory(
                "largest rope",
                Limits::integrator_bytes(largest, largest - 1, 2) + self.time_steps.len() as f64,
            )?;
        }
        for &dt in &self.time_steps {
            self.limits.check_steps(options.max_steps(dt), self.horizon, dt)?;
        }
        Ok(())
    }

    /// The run options every cell uses.
    pub fn run_options(&self) -> RunOptions {
        self.settings().run_options()
    }

    /// The settings contexts and cells read.
    pub fn settings(&self) -> CellSettings {
        CellSettings {
            horizon: self.horizon,
            rest_threshold: self.rest_threshold,
            settle: self.settle,
            blow_up_factor: self.blow_up_factor,
            reference_window: self.reference_window,
            reference_agreement: self.reference_agreement,
            static_bias: self.static_bias,
            study_base: self.study_base,
            time_steps: self.time_steps.clone(),
            reference_rows: self.methods.iter().any(|m| m == REFERENCE),
            max_steps: self.limits.max_steps,
            max_memory: self.limits.max_memory,
            max_work: self.limits.max_work,
            recording: None,
            cancel: crate::Cancel::never(),
        }
    }

    /// The scenes axis: `scenes` as builder specs, or the ropes of `nodes`.
    pub fn scene_axis(&self) -> Vec<SweepScene> {
        if self.scenes.is_empty() {
            self.nodes.iter().map(|&n| SweepScene::Rope(n)).collect()
        } else {
            self.scenes.iter().map(|s| SweepScene::Spec(s.trim().to_string())).collect()
        }
    }

    /// The cells in row order: stiffness, scene, method, iterations, time step, on
    /// `scenes` given as (name, nodes). Their contexts are the (stiffness, scene) pairs in
    /// the same order.
    pub fn cells(&self, scenes: &[(String, usize)]) -> Vec<Cell> {
        let mut cells = Vec::new();
        for (si, &stiffness) in self.stiffnesses.iter().enumerate() {
            for (ni, (name, n)) in scenes.iter().enumerate() {
                let (context, n) = (si * scenes.len() + ni, *n);
                for method in &self.methods {
                    let counts: Vec<Option<usize>> = match self.iterations.get(method) {
                        Some(c) => c.iter().map(|&c| Some(c)).collect(),
                        None => vec![method_info(method).ok().and_then(|m| m.default_iterations())],
                    };
                    for &iterations in &counts {
                        for &time_step in &self.time_steps {
                            cells.push(Cell {
                                index: cells.len(),
                                context,
                                method: method.clone(),
                                iterations,
                                time_step,
                                stiffness,
                                nodes: n,
                                scene: name.clone(),
                            });
                        }
                    }
                }
            }
        }
        cells
    }
}

/// One row of `sweep.csv`. Units are in the column names; empty cells mean "not
/// defined" (e.g. no Ek peak), never NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Method name.
    pub method: String,
    /// Iterations per step (empty for methods without).
    pub iterations: Option<usize>,
    /// Time step (s).
    pub time_step_s: f64,
    /// Spring stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Nodes in the scene.
    pub nodes: usize,
    /// The scene: its builder spec as given (`cloth:nx=20,ny=20`), `rope` /
    /// `rope:nodes=N` for the ropes of the `nodes` axis, a file's path, or `custom`.
    /// Empty in tables written before the column existed (a rope of `nodes`).
    #[serde(default)]
    pub scene: String,
    /// `rest`, `horizon` or `diverged`.
    pub outcome: OutcomeKind,
    /// When the run diverged (s).
    pub diverged_at_s: Option<f64>,
    /// How it diverged.
    pub divergence: Option<Divergence>,
    /// Start of the final below-threshold window (s).
    pub time_to_rest_s: Option<f64>,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Steps taken.
    pub steps: usize,
    /// Max distance of the final shape to the exact equilibrium (m). At rest, or at the
    /// horizon / divergence (see `outcome`).
    pub error_max_m: Option<f64>,
    /// RMS distance of the final shape to the exact equilibrium (m).
    pub error_rms_m: Option<f64>,
    /// Max distance to the study's base solution (BE, 5 iterations, dt 0.001) (m).
    pub error_vs_study_base_max_m: Option<f64>,
    /// RMS distance to the study's base solution (m).
    pub error_vs_study_base_rms_m: Option<f64>,
    /// Max distance of the method's quasi-static fixed point to the exact equilibrium (m);
    /// empty when the fixed point was not found (see `static_status`).
    pub static_bias_max_m: Option<f64>,
    /// How the fixed point solve ended ([`crate::run::fixed_point::FixedPointStatus`]): `plain` or
    /// `anderson` (converged by that solver), `floor` (accepted at the step's round-off
    /// floor, its estimated error ≤ 1e-6 of the bias; docs/fixed-points.md), `not-converged`
    /// (not within the budget, or stagnated above that) or `diverged` (the repeated step ran
    /// away); empty without static bias.
    #[serde(default)]
    pub static_status: Option<FixedPointStatus>,
    /// Its residual max over nodes |Φ(x) − x| (m): ≤ 1e-14 when `plain`, ≤ 1e-14 or within
    /// the relative tolerance when `anderson`, the floor's when `floor`, the best reached
    /// when not converged; empty without static bias or when the first application diverged.
    #[serde(default)]
    pub static_residual_m: Option<f64>,
    /// Applications of the method's step the fixed point took.
    #[serde(default)]
    pub static_applications: Option<usize>,
    /// Height of the first Ek maximum (J).
    pub ek_first_peak_j: Option<f64>,
    /// Time of the first Ek maximum (s).
    pub ek_first_peak_time_s: Option<f64>,
    /// Second Ek maximum (J).
    pub ek_peak_2_j: Option<f64>,
    /// Time of the second Ek maximum (s).
    pub ek_peak_2_time_s: Option<f64>,
    /// Third Ek maximum (J).
    pub ek_peak_3_j: Option<f64>,
    /// Time of the third Ek maximum (s).
    pub ek_peak_3_time_s: Option<f64>,
    /// Ek maxima before rest (prominence ≥ 5 % of the largest).
    pub ek_peak_count: usize,
    /// Mean spacing of the Ek maxima before rest, the study's "Ek period" (s).
    pub ek_period_s: Option<f64>,
    /// The same, over the reference window, for this row (s); compared with the
    /// reference trajectory sampled at the same time step.
    pub ek_period_window_s: Option<f64>,
    /// The reference trajectory's Ek period over the window (s).
    pub ek_period_reference_s: Option<f64>,
    /// (window period − reference period)/reference period.
    pub period_error: Option<f64>,
    /// The reference's first Ek maximum (J).
    pub ek_first_peak_reference_j: Option<f64>,
    /// (first peak − reference first peak)/reference first peak.
    pub ek_first_peak_error: Option<f64>,
    /// Fraction of the energy above equilibrium lost per Ek period (first ≤ 10 periods).
    pub energy_loss_per_oscillation: Option<f64>,
    /// The same for the reference trajectory (≈ 0).
    pub energy_loss_per_oscillation_reference: Option<f64>,
    /// Mean iterations per step actually used.
    pub mean_iterations: f64,
    /// Wall time of the run (s); for runs under 10 ms the minimum of repeated timings
    /// (see `timed_wall` and `retime_short_rows` in the sweep module). Differs between
    /// reruns.
    pub wall_s: f64,
    /// Wall time per step (s). Differs between reruns.
    pub wall_per_step_s: f64,
    /// Wall time per simulated second (s/s). Differs between reruns.
    pub wall_per_simulated_s: f64,
    /// CPU time of the run (s): of the thread that ran its step loop and of its parallel
    /// loops' tasks on other threads, over the window of `wall_s` ([`crate::cpu`]); the
    /// minimum over the same repeated timings as `wall_s`. Does not grow with the
    /// machine's load as wall time does. Differs between reruns. Empty in tables written
    /// before the column existed.
    #[serde(default)]
    pub cpu_s: Option<f64>,
    /// CPU time per simulated second (s/s): `cpu_s / simulated_s` (0 without simulated
    /// time, as `wall_per_simulated_s`). Differs between reruns; empty in older tables.
    #[serde(default)]
    pub cpu_per_simulated_s: Option<f64>,
    /// Measured damping ratio ζ of the lowest mode (1): the run's modal coordinate
    /// q₁(t) = φ₁ᵀM(x(t) − x_eq) fitted as a damped oscillation ([`modal_decay`], window in
    /// `damping_window_mode1`). Empty: fewer than 3 half-cycles (over-damped, diverged).
    #[serde(default)]
    pub damping_ratio_mode1: Option<f64>,
    /// The damping ratio the scene's damping gives the lowest mode (1), linear modal
    /// theory ([`crate::physics::modal::damping_ratio`]); 0 for an undamped scene.
    #[serde(default)]
    pub damping_ratio_target_mode1: Option<f64>,
    /// `damping_ratio_mode1 − damping_ratio_target_mode1` (1): the damping the integrator adds
    /// (negative: it removes some of the physical damping, or adds energy).
    #[serde(default)]
    pub numerical_damping_mode1: Option<f64>,
    /// Measured damped period of the lowest mode over the same window (s).
    #[serde(default)]
    pub period_mode1_s: Option<f64>,
    /// (period_mode1_s − 2π/ω₁)/(2π/ω₁): against the linear modal period at the exact
    /// equilibrium (for a damped mode the damped period is longer by 1/√(1 − ζ²)).
    #[serde(default)]
    pub period_error_mode1: Option<f64>,
    /// Which cycles the damping fit used: `linear` (amplitudes ≤ 10 % of the first swing's,
    /// small motion about the equilibrium) or `full` (the motion never became that small, so
    /// the fit includes the large-amplitude fall); empty when there is no fit.
    #[serde(default)]
    pub damping_window_mode1: Option<DecayWindow>,
    /// Trajectory error (m): max over the compared samples t_k = k·dt (0 < t_k ≤
    /// `trajectory_error_window_s`) and over the nodes of |x_i(t_k) − x_ref,i(t_k)|, the
    /// reference trajectory sampled at the row's time step ([`TrajectoryError`],
    /// docs/accuracy.md). A run that comes to rest before the end of the reference window
    /// keeps stepping, for this comparison only, to the end of it (its other columns are
    /// those of the run to rest). Empty without a reference (window 0) or when not one
    /// step was compared.
    #[serde(default)]
    pub trajectory_error_max_m: Option<f64>,
    /// RMS trajectory error (m): √(Σ_k Σ_{i free} |x_i(t_k) − x_ref,i(t_k)|² / (K·n_free))
    /// over the same K samples and the free nodes.
    #[serde(default)]
    pub trajectory_error_rms_m: Option<f64>,
    /// The simulated time compared (s): K·dt = min(reference window, the horizon, where
    /// the run diverged, where the reference stopped). Shorter than the reference window
    /// only for a run that diverged (or a horizon shorter than the window): its trajectory
    /// error is then over this shorter time and not comparable with full-window rows.
    #[serde(default)]
    pub trajectory_error_window_s: Option<f64>,
    /// What the row's runs recorded for the charts ([`crate::recording`]): not a column,
    /// and not part of the row's value (rows compare equal whatever they carry).
    #[serde(skip)]
    pub recorded: Recorded,
}

/// What one context is computed from: a scene and the grid's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextSpec {
    /// Position among the plan's contexts ([`Cell::context`]).
    pub index: usize,
    /// The stiffness applied to every spring (N/m).
    pub stiffness: f64,
    /// Nodes of the scene.
    pub nodes: usize,
    /// The scene's name (the `scene` column).
    pub name: String,
    /// The scene as a scene file (TOML, which reads back bit for bit), stiffness applied.
    pub scene: String,
    /// The grid's settings.
    pub settings: CellSettings,
}

/// The reference trajectory's metrics at one time step (sampled at that step, so that
/// sampling errors cancel in the comparison).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceData {
    /// The time step the reference is sampled at (s).
    pub time_step: f64,
    /// Its first Ek maximum.
    pub first_peak: Option<Peak>,
    /// Its Ek period over the window (s).
    pub period: Option<f64>,
    /// Its energy loss per oscillation.
    pub loss: Option<f64>,
    /// Its positions at every sample t_k = k·dt over the window (k = 0..=K), flattened
    /// sample by sample, node by node, coordinate by coordinate (m): what the rows'
    /// `trajectory_error_*` columns compare with, on the fly, as each cell runs. Stored
    /// once per context and time step: (K + 1) × nodes × dimension numbers, checked against
    /// [`Limits::max_memory`] before the sweep starts. Empty in contexts written before it
    /// existed (their trajectory columns are then empty).
    #[serde(default)]
    pub positions: Vec<f64>,
    /// Its kinetic energy at every sample (J), kept only at the time step and stiffness
    /// of [`CellSettings::recording`] (the dynamics charts' reference curve); else empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kinetic_j: Vec<f64>,
    /// Its total energy minus the exact equilibrium's potential at every sample (J), kept
    /// as [`ReferenceData::kinetic_j`] is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub excess_j: Vec<f64>,
}

/// A computed context: what every row of one (stiffness, scene) is compared with.
/// Serialisable, so that it is computed once and sent to whoever runs the cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepContext {
    /// What it was computed from.
    pub spec: ContextSpec,
    /// The exact equilibrium, node by node (m).
    pub exact: Vec<Vec<f64>>,
    /// The potential energy of the exact equilibrium (J).
    pub exact_potential: f64,
    /// The study's base solution, when asked for and at rest (m).
    pub base: Option<Vec<Vec<f64>>>,
    /// The reference's metrics at each of the grid's time steps.
    pub references: Vec<ReferenceData>,
    /// The `reference` rows, one per time step, when the grid has them
    /// ([`CellSettings::reference_rows`]): the reference trajectory sampled at that step
    /// over the reference window.
    #[serde(default)]
    pub reference_rows: Vec<SweepRow>,
    /// The lowest vibration mode about the exact equilibrium, if the modal analysis has one
    /// (it refuses scenes without pins or with an unstable equilibrium: the modal columns are
    /// then empty).
    #[serde(default)]
    pub mode1: Option<ModalData>,
}

/// The lowest mode of a context ([`crate::modal`]), as plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModalData {
    /// Angular frequency ω₁ (rad/s).
    pub omega: f64,
    /// Mass-normalised shape φ₁, node by node (m/√kg).
    pub shape: Vec<Vec<f64>>,
    /// Target damping ratio of the mode (1).
    pub target_damping_ratio: f64,
}

/// A [`SweepContext`] made ready to run cells: scene parsed, positions as vectors.
pub struct PreparedContext(Prepared);

enum Prepared {
    Planar(Context<2>),
    Spatial(Context<3>),
}

struct Context<const D: usize> {
    index: usize,
    settings: CellSettings,
    scene: Scene<D>,
    exact: Vec<Vector<D>>,
    exact_potential: f64,
    base: Option<Vec<Vector<D>>>,
    references: Vec<ReferenceData>,
    reference_rows: Vec<SweepRow>,
    /// The lowest mode and its target damping ratio.
    mode1: Option<(Mode<D>, f64)>,
    /// The reference trajectory recorded for the charts ([`CellSettings::recording`]),
    /// shared by the rows that record their motion.
    reference_trace: Option<Arc<Trace>>,
}

impl<const D: usize> Context<D> {
    /// The row of `cell` computed with the context (a `reference` row), if any.
    fn precomputed(&self, cell: &Cell) -> Option<&SweepRow> {
        if cell.method != REFERENCE {
            return None;
        }
        self.reference_rows.iter().find(|r| r.time_step_s == cell.time_step)
    }
}

impl PreparedContext {
    fn has_precomputed(&self, cell: &Cell) -> bool {
        match &self.0 {
            Prepared::Planar(c) => c.precomputed(cell).is_some(),
            Prepared::Spatial(c) => c.precomputed(cell).is_some(),
        }
    }
}

fn to_lists<const D: usize>(x: &[Vector<D>]) -> Vec<Vec<f64>> {
    x.iter().map(|p| p.iter().copied().collect()).collect()
}

fn to_vectors<const D: usize>(field: &str, x: &[Vec<f64>], nodes: usize) -> Result<Vec<Vector<D>>, Error> {
    if x.len() != nodes || x.iter().any(|p| p.len() != D) {
        return Err(Error::parameter(
            field,
            format!("{} positions", x.len()),
            format!("expected {nodes} of {D} coordinates"),
        ));
    }
    Ok(x.iter().map(|p| Vector::<D>::from_column_slice(p)).collect())
}

/// The reference trajectory of `references` recorded for the charts: at the recording's
/// time step, in a context at its stiffness, over its window, with frames every ~10 ms of
/// simulated time (as `run` records them); `None` when the context records none.
fn reference_trace<const D: usize>(
    spec: &ContextSpec,
    references: &[ReferenceData],
    nodes: usize,
) -> Option<Arc<Trace>> {
    let rec = spec.settings.recording.as_ref()?;
    if spec.stiffness != rec.stiffness {
        return None;
    }
    let data = references.iter().find(|r| r.time_step == rec.time_step && !r.kinetic_j.is_empty())?;
    let dt = data.time_step;
    let per_sample = nodes * D;
    let end = rec.seconds * (1.0 + 1e-12);
    let every = ((0.01 / dt).round() as usize).max(1);
    let mut trace = Trace::new(D);
    for (k, (kinetic, excess)) in data.kinetic_j.iter().zip(&data.excess_j).enumerate() {
        let time = k as f64 * dt;
        if time > end {
            break;
        }
        trace.time_s.push(time);
        trace.kinetic_j.push(*kinetic);
        trace.excess_j.push(*excess);
        if k % every == 0
            && let Some(x) = data.positions.get(k * per_sample..(k + 1) * per_sample)
        {
            trace.frame_time_s.push(time);
            trace.frames.push(x.to_vec());
        }
    }
    Some(Arc::new(trace))
}

impl SweepContext {
    /// Parses the scene and checks the positions against it.
    pub fn prepare(&self) -> Result<PreparedContext, Error> {
        fn typed<const D: usize>(c: &SweepContext, scene: Scene<D>) -> Result<Context<D>, Error> {
            let n = scene.len();
            Ok(Context {
                index: c.spec.index,
                settings: c.spec.settings.clone(),
                exact: to_vectors("context.exact", &c.exact, n)?,
                base: c.base.as_ref().map(|b| to_vectors("context.base", b, n)).transpose()?,
                exact_potential: c.exact_potential,
                references: c.references.clone(),
                reference_rows: c.reference_rows.clone(),
                reference_trace: reference_trace::<D>(&c.spec, &c.references, n),
                mode1: c
                    .mode1
                    .as_ref()
                    .map(|m| -> Result<_, Error> {
                        let shape = to_vectors("context.mode1.shape", &m.shape, n)?;
                        Ok((Mode { omega: m.omega, shape }, m.target_damping_ratio))
                    })
                    .transpose()?,
                scene,
            })
        }
        Ok(PreparedContext(match AnyScene::from_toml_str(&self.spec.scene)? {
            AnyScene::Planar(s) => Prepared::Planar(typed(self, s)?),
            AnyScene::Spatial(s) => Prepared::Spatial(typed(self, s)?),
        }))
    }
}

/// A sweep expanded: its contexts and its cells in grid order. Equal plans give equal rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepPlan {
    /// One per (stiffness, scene), in grid order.
    pub contexts: Vec<ContextSpec>,
    /// One per row, in grid order (`cells[i].index == i`).
    pub cells: Vec<Cell>,
}

impl SweepPlan {
    /// Validates the grid and expands it, on its scenes axis ([`SweepGrid::scene_axis`])
    /// or, if given, on `scene` alone (named `custom`, every spring set to each stiffness).
    pub fn new(grid: &SweepGrid, scene: Option<&AnyScene>) -> Result<Self, Error> {
        Self::new_with(grid, scene, &MethodSet::registry())
    }

    /// [`SweepPlan::new`] for a grid whose methods may be custom ones of `methods`.
    pub fn new_with(grid: &SweepGrid, scene: Option<&AnyScene>, methods: &MethodSet) -> Result<Self, Error> {
        match scene {
            Some(s) => {
                Self::with_scenes_with(grid, &[SweepScene::Given { name: "custom".into(), scene: s.clone() }], methods)
            }
            None => Self::with_scenes_with(grid, &grid.scene_axis(), methods),
        }
    }

    /// Validates the grid and expands it on `scenes` (in place of its scenes axis).
    pub fn with_scenes(grid: &SweepGrid, scenes: &[SweepScene]) -> Result<Self, Error> {
        Self::with_scenes_with(grid, scenes, &MethodSet::registry())
    }

    /// [`SweepPlan::with_scenes`] for a grid whose methods may be custom ones of `methods`.
    pub fn with_scenes_with(grid: &SweepGrid, scenes: &[SweepScene], methods: &MethodSet) -> Result<Self, Error> {
        grid.validate_with(methods)?;
        if scenes.is_empty() {
            return Err(Error::parameter("scenes", "[]", "at least one scene is needed"));
        }
        let settings = grid.settings();
        let mut contexts = Vec::new();
        let mut axis = Vec::new();
        for &stiffness in &grid.stiffnesses {
            for s in scenes {
                let scene = s.at_stiffness(stiffness, &grid.limits)?;
                let nodes = match &scene {
                    AnyScene::Planar(s) => s.len(),
                    AnyScene::Spatial(s) => s.len(),
                };
                if axis.len() < scenes.len() {
                    axis.push((s.name(), nodes));
                }
                match &scene {
                    AnyScene::Planar(sc) => check_scene_runs(grid, methods, sc)?,
                    AnyScene::Spatial(sc) => check_scene_runs(grid, methods, sc)?,
                }
                contexts.push(ContextSpec {
                    index: contexts.len(),
                    stiffness,
                    nodes,
                    name: s.name(),
                    scene: scene.to_toml_string(),
                    settings: settings.clone(),
                });
            }
        }
        Ok(Self { contexts, cells: grid.cells(&axis) })
    }

    /// Makes the rows record what `spec` asks for the charts (in every context's settings;
    /// [`crate::recording`]). Recording changes no row's numbers.
    pub fn record(&mut self, spec: RecordingSpec) -> Result<(), Error> {
        spec.validate()?;
        let mut spec = spec;
        // The player's positions only where they fit in a quarter of the memory limit (3
        // coordinates taken for every node); otherwise the player makes its runs (each
        // checked against the limit on its own).
        let frames = (spec.seconds / spec.time_step.max(0.01)).floor() + 2.0;
        let bytes: f64 = self
            .contexts
            .iter()
            .filter(|c| c.stiffness == spec.stiffness)
            .map(|c| spec.shown.len() as f64 * frames * (c.nodes * 3 * 8) as f64)
            .sum();
        let limit = self.contexts.first().map_or(f64::INFINITY, |c| c.settings.max_memory);
        spec.frames = spec.frames && bytes <= limit / 4.0;
        for c in &mut self.contexts {
            c.settings.recording = Some(spec.clone());
        }
        Ok(())
    }

    /// The (method, iterations) pairs the dynamics charts and the player show for this
    /// plan's cells: every method but the reference, in grid order, at its middle count
    /// ([`crate::study::sweep::recording::middle_iterations`]).
    pub fn shown_counts(&self) -> Vec<(String, Option<usize>)> {
        let mut out: Vec<(String, Option<usize>)> = Vec::new();
        for c in &self.cells {
            if c.method == REFERENCE || out.iter().any(|(m, _)| *m == c.method) {
                continue;
            }
            let counts = self.cells.iter().filter(|d| d.method == c.method).filter_map(|d| d.iterations);
            out.push((c.method.clone(), crate::study::sweep::recording::middle_iterations(&c.method, counts)));
        }
        out
    }

    /// Cell indices costliest first (a rough estimate, [`expected_cost`]): started first,
    /// no worker is left with a long run at the end.
    pub fn cost_order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.cells.len()).collect();
        order.sort_by(|&a, &b| expected_cost(&self.cells[b]).total_cmp(&expected_cost(&self.cells[a])));
        order
    }
}

/// Checks every run a sweep makes on `scene` (one stiffness of one scene) against the
/// grid's limits before any starts: each (method, iterations, time step) cell (memory
/// with the factors' fill-in and option-sized buffers, work), the context's exact
/// equilibrium, study base run and reference trajectory.
fn check_scene_runs<const D: usize>(grid: &SweepGrid, methods: &MethodSet, scene: &Scene<D>) -> Result<(), Error> {
    let footprint = crate::method::Footprint::new(scene);
    let options = grid.run_options();
    crate::run::simulation::check_equilibrium_memory(&footprint, &grid.limits)?;
    for cell in grid.cells(&[(String::new(), scene.len())]) {
        if cell.stiffness != grid.stiffnesses[0] {
            break; // the same checks at every stiffness but the reference's (below)
        }
        let method_options = options_for(&cell.method, cell.iterations)?;
        methods.check_run(&options, &footprint, &cell.method, cell.time_step, &method_options)?;
    }
    if grid.study_base {
        options.check_method_on(&footprint, "backward-euler", 0.001, &options_for("backward-euler", Some(5))?)?;
    }
    if grid.reference_window > 0.0 {
        let window = RunOptions { horizon: grid.reference_window, stop_at_rest: false, ..grid.run_options() };
        let finest = grid.time_steps.iter().copied().fold(f64::INFINITY, f64::min);
        window.check_method_on(&footprint, REFERENCE, finest, &MethodOptions::new())?;
        grid.limits.check_memory(
            &format!(
                "reference trajectory kept for trajectory_error_* (reference_window {} s at time steps {:?} s; \
                 shorten --reference-window)",
                grid.reference_window, grid.time_steps
            ),
            reference_positions_bytes(scene, grid.reference_window, &grid.time_steps),
        )?;
    }
    Ok(())
}

/// Bytes of the reference positions a context keeps ([`ReferenceData::positions`]): every
/// sample of the window at every time step, nodes × dimension doubles each (m).
pub fn reference_positions_bytes<const D: usize>(scene: &Scene<D>, window: f64, time_steps: &[f64]) -> f64 {
    let options = RunOptions { horizon: window, ..RunOptions::default() };
    let samples: f64 = time_steps.iter().map(|&dt| options.max_steps(dt) + 1.0).sum();
    samples * (scene.len() * D * 8) as f64
}

/// One scene of a sweep's scenes axis.
#[derive(Debug, Clone)]
pub enum SweepScene {
    /// A rope of this many nodes (the `nodes` axis), its springs at each stiffness.
    Rope(usize),
    /// A builder spec, rebuilt at each stiffness (structural stiffness set; shear and
    /// bend springs keep their ratios to it).
    Spec(String),
    /// A given scene (e.g. read from a file) under a name, every spring set to each
    /// stiffness.
    Given {
        /// Its name in the `scene` column.
        name: String,
        /// The scene.
        scene: AnyScene,
    },
}

impl SweepScene {
    /// The name of the `scene` column: the spec as given; `rope` for a 10-node rope of the
    /// `nodes` axis (what the spec `rope` builds), `rope:nodes=N` for other sizes.
    pub fn name(&self) -> String {
        match self {
            SweepScene::Rope(n) if *n == Rope::default().nodes => "rope".to_string(),
            SweepScene::Rope(n) => format!("rope:nodes={n}"),
            SweepScene::Spec(s) => s.clone(),
            SweepScene::Given { name, .. } => name.clone(),
        }
    }

    /// The scene at `stiffness` (N/m), checked against `limits`.
    pub fn at_stiffness(&self, stiffness: f64, limits: &Limits) -> Result<AnyScene, Error> {
        Ok(match self {
            SweepScene::Rope(n) => AnyScene::Planar(Rope { stiffness, ..Rope::with_nodes(*n) }.build()?),
            SweepScene::Spec(s) => crate::model::spec::build_spec(s, Some(stiffness), limits)?,
            SweepScene::Given { scene: AnyScene::Planar(s), .. } => AnyScene::Planar(s.with_stiffness(stiffness)?),
            SweepScene::Given { scene: AnyScene::Spatial(s), .. } => AnyScene::Spatial(s.with_stiffness(stiffness)?),
        })
    }
}

/// Splits a comma-separated list of scenes into its items. A spec's own parameters are
/// comma separated too, so an item of the form `KEY=VALUE` (an `=` with no `:` before it)
/// continues the spec before it: `cloth,cloth:nx=20,ny=20,block:n=4` is `cloth`,
/// `cloth:nx=20,ny=20` and `block:n=4`. Any other item starts a new scene (a builder
/// name, `builder:params`, or a scene file's path).
pub fn split_scene_list(text: &str) -> Result<Vec<String>, Error> {
    let mut items: Vec<String> = Vec::new();
    for piece in text.split(',') {
        let piece = piece.trim();
        if piece.is_empty() {
            return Err(Error::parameter("scenes", text, "an item of the list is empty"));
        }
        let continues = piece.split_once('=').is_some_and(|(key, _)| !key.contains(':') && !key.contains('/'));
        match items.last_mut() {
            Some(last) if continues => {
                last.push(',');
                last.push_str(piece);
            }
            _ if continues => {
                return Err(Error::parameter("scenes", text, format!("`{piece}` continues no scene spec")));
            }
            _ => items.push(piece.to_string()),
        }
    }
    Ok(items)
}

/// Kinetic-energy maxima have at least this fraction of the largest as prominence.
pub const PEAK_PROMINENCE: f64 = 0.05;
/// Periods used by the energy-loss measure.
pub const LOSS_PERIODS: usize = 10;

/// Ek maxima of the first `samples` samples of a run (the prominence threshold depends on
/// the largest Ek among them, so a window must be cut before, not after, finding peaks).
fn ek_peaks<const D: usize>(r: &RunResult<D>, samples: usize) -> Vec<Peak> {
    let ek: Vec<f64> = r.energies[..samples].iter().map(|e| e.kinetic).collect();
    peaks(&r.time[..samples], &ek, PEAK_PROMINENCE)
}

fn loss<const D: usize>(r: &RunResult<D>, exact_potential: f64, p: &[Peak]) -> Option<f64> {
    let total: Vec<f64> = r.energies.iter().map(|e| e.total()).collect();
    energy_loss_per_oscillation(&r.time, &total, exact_potential, p, LOSS_PERIODS).and_then(finite)
}

fn options_for(method: &str, iterations: Option<usize>) -> Result<MethodOptions, Error> {
    let mut o = MethodOptions::new();
    if let Some(n) = iterations {
        crate::method::set_iterations(method, n, &mut o)?;
    }
    Ok(o)
}

/// The registry name of the reference method.
const REFERENCE: &str = "reference";

/// The reference trajectory over the reference window, sampled at each of the grid's
/// time steps (in their order). One run serves every time step that is a whole multiple
/// of the smallest (and whose window is a whole number of its steps): the trajectory at
/// the smallest step with the internal RK4 step that divides it, every m-th sample taken
/// for a step m times larger — one trajectory per (scene, stiffness) instead of one per
/// time step, and the same trajectory behind every time step's metrics. Other steps get
/// runs of their own. The shared run's wall time is given to each sampling. Each comes
/// with its modal coordinate and its positions (flattened, [`ReferenceData::positions`])
/// at every sample.
fn reference_runs<const D: usize>(
    scene: &Scene<D>,
    settings: &CellSettings,
    modal: Option<(&Mode<D>, &[Vector<D>])>,
) -> Result<Vec<ReferenceRun<D>>, Error> {
    let opts = RunOptions { horizon: settings.reference_window, stop_at_rest: false, ..settings.run_options() };
    let run_at = |dt: f64| -> Result<ReferenceRun<D>, Error> {
        let mut it = build_integrator(REFERENCE, scene, dt, &MethodOptions::new())?;
        let mut positions = Vec::new();
        // With `reference_agreement`, a looser twin steps beside the reference and the
        // run ends at the first sample where the two differ by more than it.
        let mut twin = match settings.reference_agreement {
            Some(m) => {
                let (options, _) = crate::method::reference::looser_twin(scene, dt, &MethodOptions::new())?;
                let initial = State::initial(scene);
                Some((m, build_integrator(REFERENCE, scene, dt, &options)?, initial.clone(), initial))
            }
            None => None,
        };
        let (r, q) = run_recording(scene, it.as_mut(), &opts, modal, &mut |k, x| {
            positions.extend(x.iter().flat_map(|p| p.iter().copied()));
            match &mut twin {
                Some((limit, twin, now, next)) if k > 0 => {
                    // A twin that fails (its step control gives up) no longer vouches for
                    // the reference: the window ends.
                    if twin.step(now, next).is_err() {
                        return false;
                    }
                    std::mem::swap(now, next);
                    let d = x.iter().zip(&now.positions).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
                    d <= *limit
                }
                _ => true,
            }
        })?;
        Ok((r, q, positions))
    };
    let finest = settings.time_steps.iter().copied().fold(f64::INFINITY, f64::min);
    let fine_steps = opts.max_steps(finest) as usize;
    // The sampling stride of `dt` on the finest run, if it has one.
    let stride = |dt: f64| -> Option<usize> {
        let m = (dt / finest).round();
        let whole = m >= 1.0 && (dt - m * finest).abs() <= 1e-9 * dt;
        (whole && opts.max_steps(dt) as usize * m as usize == fine_steps).then_some(m as usize)
    };
    let shared = if settings.time_steps.iter().filter(|&&dt| stride(dt).is_some()).count() > 1 {
        Some(run_at(finest)?)
    } else {
        None
    };
    let initial = State::initial(scene);
    settings
        .time_steps
        .iter()
        .map(|&dt| match (&shared, stride(dt)) {
            // A run that stopped early (diverged) is sampled only where it stopped on this
            // step's grid; otherwise the step gets a run of its own.
            (Some((fine, q, x)), Some(m)) if fine.steps.is_multiple_of(m) => {
                let per_sample = scene.len() * D;
                Ok((
                    sampled(scene, &initial, fine, dt, m, &opts),
                    q.iter().step_by(m).copied().collect(),
                    x.chunks(per_sample).step_by(m).flatten().copied().collect(),
                ))
            }
            _ => run_at(dt),
        })
        .collect()
}

/// A reference run, its modal coordinate and its flattened positions at every sample.
type ReferenceRun<const D: usize> = (RunResult<D>, Vec<f64>, Vec<f64>);

/// A run of `integrator` from the scene's initial state, with the modal coordinate
/// q(t) = φᵀM(x(t) − x_eq) of `modal`'s mode about its equilibrium at every sample
/// (empty without a mode), and `probe(k, x)` called with every sample k's positions;
/// the run ends after a sample whose probe returns false.
fn run_recording<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn crate::Integrator<D>,
    options: &RunOptions,
    modal: Option<(&Mode<D>, &[Vector<D>])>,
    probe: &mut dyn FnMut(usize, &[Vector<D>]) -> bool,
) -> Result<(RunResult<D>, Vec<f64>), Error> {
    let mut q = Vec::new();
    let mut k = 0;
    let r = run_probed_until(scene, integrator, None, options, &mut |x| {
        if let Some((mode, x_eq)) = modal {
            q.push(mode.coordinate(scene, x, x_eq));
        }
        let go_on = probe(k, x);
        k += 1;
        go_on
    })?;
    Ok((r, q))
}

/// The lowest mode of `scene` about `exact` and its target damping ratio, `None` if the
/// modal analysis refuses the scene (no pins, or K not positive definite there).
fn lowest_mode<const D: usize>(scene: &Scene<D>, exact: &[Vector<D>]) -> Option<(Mode<D>, f64)> {
    let mode = modal_analysis(scene, exact, 1, Solver::Auto).ok()?.modes.into_iter().next()?;
    let target = crate::physics::modal::target_damping_ratio(scene, &mode, exact);
    Some((mode, target))
}

/// `fine` seen every `m`-th step: the run at step `dt` = m × fine's step would have taken
/// the same states (the same internal RK4 steps), so its samples are these; times are
/// recomputed as `step × dt`, as a run at `dt` computes them, and the rest rule is
/// applied to the samples as a run at `dt` applies it.
fn sampled<const D: usize>(
    scene: &Scene<D>,
    initial: &State<D>,
    fine: &RunResult<D>,
    dt: f64,
    m: usize,
    options: &RunOptions,
) -> RunResult<D> {
    let steps = fine.steps / m;
    let time: Vec<f64> = (0..=steps).map(|k| k as f64 * dt).collect();
    let energies: Vec<_> = (0..=steps).map(|k| fine.energies[k * m]).collect();
    let mut rest = RestClock::new(scene, initial, options, None);
    let mut time_to_rest = None;
    for (t, e) in time.iter().zip(&energies).skip(1) {
        time_to_rest = rest.sample(*t, e.kinetic, dt);
    }
    // As `run` ends: a run that reached its horizon is at rest if its samples say so.
    let outcome = match &fine.outcome {
        Outcome::Horizon | Outcome::Rest if time_to_rest.is_some() => Outcome::Rest,
        Outcome::Horizon | Outcome::Rest => Outcome::Horizon,
        other => other.clone(),
    };
    RunResult {
        method: fine.method.clone(),
        time_step: dt,
        outcome,
        time_to_rest,
        rest_threshold_j: rest.threshold,
        steps,
        simulated: steps as f64 * dt,
        final_state: fine.final_state.clone(),
        frame_time: vec![0.0, steps as f64 * dt],
        frames: vec![initial.positions.clone(), fine.final_state.positions.clone()],
        total_iterations: fine.total_iterations,
        max_residual: fine.max_residual,
        max_violation_m: fine.max_violation_m,
        wall_s: fine.wall_s,
        cpu_s: fine.cpu_s,
        time,
        energies,
    }
}

/// Computes a context: the exact equilibrium, the study's base solution and the
/// reference metrics. Deterministic: the same spec gives the same context anywhere.
pub fn compute_context(spec: &ContextSpec) -> Result<SweepContext, Error> {
    fn typed<const D: usize>(spec: &ContextSpec, scene: &Scene<D>) -> Result<SweepContext, Error> {
        let settings = &spec.settings;
        let exact = crate::equilibrium(scene)?.positions;
        let exact_potential = elastic_energy(scene, &exact) + gravity_energy(scene, &exact);
        let mode1 = lowest_mode(scene, &exact);
        let base = if !settings.study_base {
            None
        } else {
            let mut be = build_integrator("backward-euler", scene, 0.001, &options_for("backward-euler", Some(5))?)?;
            let r = run(scene, be.as_mut(), None, &settings.run_options())?;
            (r.outcome == crate::Outcome::Rest).then(|| to_lists(&r.final_state.positions))
        };
        let mut references = Vec::new();
        let mut reference_rows = Vec::new();
        if settings.reference_window > 0.0 {
            let runs = reference_runs(scene, settings, mode1.as_ref().map(|(m, _)| (m, &exact[..])))?;
            for (&dt, (r, _, x)) in settings.time_steps.iter().zip(&runs) {
                let p = ek_peaks(r, r.time.len());
                // The dynamics charts' reference curve, where the rows record their motion.
                let kept =
                    settings.recording.as_ref().is_some_and(|s| s.stiffness == spec.stiffness && s.time_step == dt);
                let energies = |f: &dyn Fn(&crate::physics::energy::Energies) -> f64| -> Vec<f64> {
                    if kept { r.energies.iter().map(f).collect() } else { Vec::new() }
                };
                references.push(ReferenceData {
                    time_step: dt,
                    first_peak: p.first().copied(),
                    period: mean_period(&p),
                    loss: loss(r, exact_potential, &p),
                    positions: x.clone(),
                    kinetic_j: energies(&|e| e.kinetic),
                    excess_j: energies(&|e| e.total() - exact_potential),
                });
            }
            if settings.reference_rows {
                let ctx = Context {
                    index: spec.index,
                    settings: settings.clone(),
                    scene: scene.clone(),
                    exact: exact.clone(),
                    exact_potential,
                    base: base.as_ref().map(|b| to_vectors("context.base", b, scene.len())).transpose()?,
                    references: references.clone(),
                    reference_rows: Vec::new(),
                    mode1: mode1.clone(),
                    reference_trace: None,
                };
                let registry = MethodSet::registry();
                for (&dt, (r, q, _)) in settings.time_steps.iter().zip(&runs) {
                    let cell = Cell {
                        index: 0,
                        context: spec.index,
                        method: REFERENCE.to_string(),
                        iterations: None,
                        time_step: dt,
                        stiffness: spec.stiffness,
                        nodes: spec.nodes,
                        scene: spec.name.clone(),
                    };
                    // Compared with itself: zero by construction, over all of its samples.
                    let trajectory = (r.steps > 0).then_some((0.0, 0.0, r.simulated));
                    reference_rows.push(row_from_run(
                        &ctx,
                        &cell,
                        &registry,
                        &MethodOptions::new(),
                        r,
                        q,
                        Timing { wall_s: r.wall_s, cpu_s: r.cpu_s },
                        trajectory,
                    )?);
                }
            }
        }
        Ok(SweepContext {
            spec: spec.clone(),
            exact: to_lists(&exact),
            exact_potential,
            base,
            references,
            reference_rows,
            mode1: mode1.map(|(m, target)| ModalData {
                omega: m.omega,
                shape: to_lists(&m.shape),
                target_damping_ratio: target,
            }),
        })
    }
    match AnyScene::from_toml_str(&spec.scene)? {
        AnyScene::Planar(s) => typed(spec, &s),
        AnyScene::Spatial(s) => typed(spec, &s),
    }
}

/// Runs one cell against its (prepared) context: the cell's row.
pub fn run_cell(ctx: &PreparedContext, cell: &Cell) -> Result<SweepRow, Error> {
    run_cell_with(ctx, cell, &MethodSet::registry())
}

/// [`run_cell`] for a cell whose method may be a custom one of `methods`.
pub fn run_cell_with(ctx: &PreparedContext, cell: &Cell, methods: &MethodSet) -> Result<SweepRow, Error> {
    run_cell_timed(ctx, cell, methods, true)
}

/// [`run_cell_with`], timing a short run repeatedly ([`timed_wall`]) only if `repeat`
/// (a local plan times its short rows afterwards instead, in [`retime_short_rows`]).
pub(crate) fn run_cell_timed(
    ctx: &PreparedContext,
    cell: &Cell,
    methods: &MethodSet,
    repeat: bool,
) -> Result<SweepRow, Error> {
    match &ctx.0 {
        Prepared::Planar(c) => row(c, cell, methods, repeat),
        Prepared::Spatial(c) => row(c, cell, methods, repeat),
    }
}

/// The wall and CPU time of one run (s).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Timing {
    wall_s: f64,
    cpu_s: f64,
}

impl Timing {
    /// Each time the smaller of the two (interference only ever adds time, to each).
    fn min(self, other: Timing) -> Timing {
        Timing { wall_s: self.wall_s.min(other.wall_s), cpu_s: self.cpu_s.min(other.cpu_s) }
    }
}

/// The times of one fresh run of `cell` on its context, construction excluded.
fn one_timing(ctx: &PreparedContext, cell: &Cell, methods: &MethodSet) -> Result<Timing, Error> {
    fn typed<const D: usize>(ctx: &Context<D>, cell: &Cell, methods: &MethodSet) -> Result<Timing, Error> {
        let options = options_for(&cell.method, cell.iterations)?;
        time_once(&ctx.scene, cell, &options, &ctx.settings, methods)
    }
    match &ctx.0 {
        Prepared::Planar(c) => typed(c, cell, methods),
        Prepared::Spatial(c) => typed(c, cell, methods),
    }
}

/// The times of one run of `cell` with a fresh integrator, construction excluded.
fn time_once<const D: usize>(
    scene: &Scene<D>,
    cell: &Cell,
    options: &MethodOptions,
    settings: &CellSettings,
    methods: &MethodSet,
) -> Result<Timing, Error> {
    let mut integrator = methods.build(&cell.method, scene, cell.time_step, options)?;
    let r = run(scene, integrator.as_mut(), None, &settings.run_options())?;
    Ok(Timing { wall_s: r.wall_s, cpu_s: r.cpu_s })
}

fn row<const D: usize>(ctx: &Context<D>, cell: &Cell, methods: &MethodSet, repeat: bool) -> Result<SweepRow, Error> {
    if cell.context != ctx.index {
        return Err(Error::parameter(
            "cell.context",
            cell.context,
            format!("cell {} was given context {} instead", cell.index, ctx.index),
        ));
    }
    if let Some(row) = ctx.precomputed(cell) {
        return Ok(row.clone());
    }
    let settings = &ctx.settings;
    let scene = &ctx.scene;
    let options = options_for(&cell.method, cell.iterations)?;
    let mut integrator = methods.build(&cell.method, scene, cell.time_step, &options)?;
    let modal = ctx.mode1.as_ref().map(|(m, _)| (m, &ctx.exact[..]));
    let reference = ctx.references.iter().find(|x| x.time_step == cell.time_step).map(|x| &x.positions[..]);
    let mut compare = TrajectoryError::new(reference.unwrap_or(&[]), scene.len(), D, scene.free_nodes());
    let recording = settings.recording.as_ref();
    let keeps_motion = recording.is_some_and(|s| s.keeps_motion(cell));
    // The shown rows' positions for the player, every ~10 ms of the window as `run` records
    // frames, copied in the probe: outside the run's timing, bounded by the window (not the
    // horizon), and changing no number.
    let dt = cell.time_step;
    let frame_every = ((0.01 / dt).round() as usize).max(1);
    let frame_until = recording
        .filter(|s| keeps_motion && s.frames)
        .map_or(0, |s| (s.seconds / dt * (1.0 + 1e-12)).floor() as usize + 1);
    let mut frames: Vec<(f64, Vec<f64>)> = Vec::new();
    let keep = |k: usize, x: &[Vector<D>], frames: &mut Vec<(f64, Vec<f64>)>| {
        if k < frame_until && k.is_multiple_of(frame_every) {
            frames.push((k as f64 * dt, flatten(x)));
        }
    };
    let run_options = settings.run_options();
    let (r, q) = run_recording(scene, integrator.as_mut(), &run_options, modal, &mut |k, x| {
        compare.sample(k, x);
        keep(k, x, &mut frames);
        true
    })?;
    // Within the window: a divergence after it is not part of the recorded motion.
    let window_end = recording.map_or(0.0, |s| s.seconds) * (1.0 + 1e-12);
    let mut motion = keeps_motion.then(|| {
        let mut t = Trace::new(D);
        t.extend(&r, 0.0, ctx.exact_potential, window_end);
        t.diverged_at_s = r.outcome.divergence().0.filter(|&at| at <= window_end);
        t
    });
    // A run at rest before the end of the reference window keeps stepping, for the
    // trajectory error only: holding its last state would compare a frozen shape with a
    // reference that may still move, and its own leftover motion is part of its error.
    // The same integrator continues from its final state (what it would have done had
    // the rest rule not stopped it); the row's other columns are the run's to rest.
    // The recorded motion continues the same way, to the end of the charts' window.
    let compared_until = compare.reference_samples().saturating_sub(1);
    let recorded_until = match (recording, &motion) {
        (Some(s), Some(_)) => (s.seconds / cell.time_step * (1.0 + 1e-12)).floor() as usize,
        _ => 0,
    };
    let until = compared_until.max(recorded_until);
    if r.outcome == Outcome::Rest && r.steps < until {
        let more =
            RunOptions { horizon: (until - r.steps) as f64 * cell.time_step, stop_at_rest: false, ..run_options };
        // The continuation's sample j is the run's sample steps + j; j = 0, the run's last
        // state, is already compared.
        let mut k = r.steps;
        let more = run_probed(scene, integrator.as_mut(), Some(&r.final_state), &more, &mut |x| {
            if k > r.steps {
                compare.sample(k, x);
                keep(k, x, &mut frames);
            }
            k += 1;
        })?;
        if let (Some(t), Some(s)) = (&mut motion, recording) {
            t.extend(&more, r.simulated, ctx.exact_potential, s.seconds);
            t.diverged_at_s = more.outcome.divergence().0.map(|at| at + r.simulated).filter(|&at| at <= window_end);
        }
    }
    let trajectory = compare.finish(cell.time_step);
    let first = Timing { wall_s: r.wall_s, cpu_s: r.cpu_s };
    let timing = if repeat { timed_wall(scene, cell, &options, settings, methods, first)? } else { first };
    let mut row = row_from_run(ctx, cell, methods, &options, &r, &q, timing, trajectory)?;
    if let Some(mut motion) = motion {
        (motion.frame_time_s, motion.frames) = frames.into_iter().unzip();
        let reference = ctx.reference_trace.clone().filter(|t| t.dimension == D);
        let mut recording = row.recorded.0.take().map(|r| (*r).clone()).unwrap_or_default();
        recording.motion = Some(motion);
        recording.reference = reference;
        row.recorded = Recorded(Some(Arc::new(recording)));
    }
    Ok(row)
}

/// The row of `cell` from its run `r` (its wall and CPU time `timing`), its lowest mode's
/// coordinate `q` at every sample (empty without a mode) and its trajectory error
/// (max, rms, window) if one was compared: the metrics, and the static bias from a fresh
/// integrator.
#[allow(clippy::too_many_arguments)] // the pieces of one run, each computed elsewhere
fn row_from_run<const D: usize>(
    ctx: &Context<D>,
    cell: &Cell,
    methods: &MethodSet,
    options: &MethodOptions,
    r: &RunResult<D>,
    q: &[f64],
    timing: Timing,
    trajectory: Option<(f64, f64, f64)>,
) -> Result<SweepRow, Error> {
    let settings = &ctx.settings;
    let scene = &ctx.scene;
    let last = &r.final_state.positions;
    let (error_max, error_rms) = shape_error(last, &ctx.exact);
    let base_error = ctx.base.as_ref().map(|b| shape_error(last, b));
    // DOP853's fixed point is the exact equilibrium to its tolerance, and iterating its
    // error-controlled step to one would cost thousands of samples on a large scene: the
    // column is left empty for it (the RK4 reference, on the study's rope, keeps it).
    let dop853_reference = cell.method == REFERENCE
        && matches!(
            crate::method::reference::scheme_in_effect(scene, cell.time_step, options),
            Ok(crate::method::reference::Scheme::Dop853)
        );
    let fixed_point = if settings.static_bias && !dop853_reference {
        let mut fresh = methods.build(&cell.method, scene, cell.time_step, options)?;
        Some(fixed_point::solve(scene, fresh.as_mut(), &ctx.exact, &FixedPointOptions::default())?)
    } else {
        None
    };
    let static_bias =
        fixed_point.as_ref().filter(|f| f.status.converged()).map(|f| shape_error(&f.positions, &ctx.exact).0);
    // The rest-shape charts draw this fixed point instead of solving it again (a recording
    // without a shape: the solve did not converge, as `static_status` says).
    let keeps_shape = fixed_point.is_some() && settings.recording.as_ref().is_some_and(|s| s.keeps_shape(cell));
    let rest_shape = fixed_point.as_ref().filter(|f| f.status.converged()).map(|f| flatten(&f.positions));
    let all = ek_peaks(r, r.time.len());
    let before_rest: Vec<Peak> = match r.time_to_rest {
        Some(t) => all.iter().copied().filter(|p| p.time <= t).collect(),
        None => all.clone(),
    };
    // The row's own trajectory cut to the reference window, its peaks found as the reference's.
    let in_window = ek_peaks(r, r.time.partition_point(|&t| t <= settings.reference_window * (1.0 + 1e-12)));
    let peak = |k: usize| before_rest.get(k).copied();
    let window_period = mean_period(&in_window);
    let reference = ctx.references.iter().find(|x| x.time_step == cell.time_step);
    let reference_period = reference.and_then(|x| x.period);
    let reference_first = reference.and_then(|x| x.first_peak);
    let (diverged_at_s, divergence) = r.outcome.divergence();
    let steps = r.steps.max(1) as f64;
    // A diverged run's last samples are the blow-up, not a free vibration: no fit.
    let decay = if r.outcome.kind() == OutcomeKind::Diverged { None } else { modal_decay(&r.time, q) };
    let target = ctx.mode1.as_ref().map(|(_, t)| *t);
    let linear_period = ctx.mode1.as_ref().map(|(m, _)| m.period());
    let mut row = SweepRow {
        method: cell.method.clone(),
        iterations: cell.iterations,
        time_step_s: cell.time_step,
        stiffness_n_per_m: cell.stiffness,
        nodes: scene.len(),
        scene: cell.scene.clone(),
        outcome: r.outcome.kind(),
        diverged_at_s,
        divergence,
        time_to_rest_s: r.time_to_rest,
        simulated_s: r.simulated,
        steps: r.steps,
        error_max_m: finite(error_max),
        error_rms_m: finite(error_rms),
        error_vs_study_base_max_m: base_error.and_then(|e| finite(e.0)),
        error_vs_study_base_rms_m: base_error.and_then(|e| finite(e.1)),
        static_bias_max_m: static_bias.and_then(finite),
        static_status: fixed_point.as_ref().map(|f| f.status),
        static_residual_m: fixed_point.as_ref().and_then(|f| finite(f.residual_m)),
        static_applications: fixed_point.as_ref().map(|f| f.applications),
        ek_first_peak_j: peak(0).and_then(|p| finite(p.value)),
        ek_first_peak_time_s: peak(0).map(|p| p.time),
        ek_peak_2_j: peak(1).and_then(|p| finite(p.value)),
        ek_peak_2_time_s: peak(1).map(|p| p.time),
        ek_peak_3_j: peak(2).and_then(|p| finite(p.value)),
        ek_peak_3_time_s: peak(2).map(|p| p.time),
        ek_peak_count: before_rest.len(),
        ek_period_s: mean_period(&before_rest),
        ek_period_window_s: window_period,
        ek_period_reference_s: reference_period,
        period_error: window_period.zip(reference_period).and_then(|(p, q)| finite((p - q) / q)),
        ek_first_peak_reference_j: reference_first.map(|p| p.value),
        ek_first_peak_error: all.first().zip(reference_first).and_then(|(p, q)| finite((p.value - q.value) / q.value)),
        energy_loss_per_oscillation: loss(r, ctx.exact_potential, &all),
        energy_loss_per_oscillation_reference: reference.and_then(|x| x.loss),
        mean_iterations: r.total_iterations as f64 / steps,
        wall_s: 0.0,
        wall_per_step_s: 0.0,
        wall_per_simulated_s: 0.0,
        cpu_s: None,
        cpu_per_simulated_s: None,
        damping_ratio_mode1: decay.and_then(|d| finite(d.damping_ratio)),
        damping_ratio_target_mode1: target,
        numerical_damping_mode1: decay.zip(target).and_then(|(d, t)| finite(d.damping_ratio - t)),
        period_mode1_s: decay.and_then(|d| finite(d.period)),
        period_error_mode1: decay.zip(linear_period).and_then(|(d, p)| finite((d.period - p) / p)),
        damping_window_mode1: decay.map(|d| d.window),
        trajectory_error_max_m: trajectory.and_then(|t| finite(t.0)),
        trajectory_error_rms_m: trajectory.and_then(|t| finite(t.1)),
        trajectory_error_window_s: trajectory.map(|t| t.2),
        recorded: Recorded(keeps_shape.then(|| Arc::new(Recording { rest_shape, ..Recording::default() }))),
    };
    row.set_timing(timing);
    Ok(row)
}

impl SweepRow {
    /// Sets the row's wall and CPU time and the costs derived from them.
    fn set_timing(&mut self, timing: Timing) {
        let Timing { wall_s, cpu_s } = timing;
        let per_simulated = |t: f64| if self.simulated_s > 0.0 { t / self.simulated_s } else { 0.0 };
        (self.wall_per_simulated_s, self.cpu_per_simulated_s) = (per_simulated(wall_s), Some(per_simulated(cpu_s)));
        self.wall_s = wall_s;
        self.wall_per_step_s = wall_s / self.steps.max(1) as f64;
        self.cpu_s = Some(cpu_s);
    }

    /// The row's wall and CPU time (a row without `cpu_s`, from an older table, counts
    /// its wall time as CPU time: it is only re-timed where it was made).
    fn timing(&self) -> Timing {
        Timing { wall_s: self.wall_s, cpu_s: self.cpu_s.unwrap_or(self.wall_s) }
    }
}

/// Rounds of `retime_short_rows`: each short row's repetitions are spread over this
/// many passes through all of them.
pub const TIMING_ROUNDS: usize = 8;

/// Times the short rows of a local plan again, after every cell has run: serially (no
/// other row running beside them, so no row is timed while sharing the machine with a
/// heavy one) and interleaved — [`TIMING_ROUNDS`] passes over all short rows, each row
/// run a share of its repetitions per pass ([`TIMING_BUDGET_S`] in all, at most
/// [`TIMING_MAX_RUNS`]) — so a slow spell of the machine falls on every row alike rather
/// than on whichever row was being timed; each row keeps its minimum (interference only
/// ever adds time), of its wall and of its CPU time each. Returns the indices of the rows
/// whose times changed.
pub(crate) fn retime_short_rows(
    plan: &SweepPlan,
    contexts: &[Option<PreparedContext>],
    rows: &mut [Option<SweepRow>],
    methods: &MethodSet,
    cancelled: &dyn Fn() -> bool,
) -> Result<Vec<usize>, Error> {
    // (cell, runs per round, best so far)
    let mut short: Vec<(usize, usize, Timing)> = rows
        .iter()
        .enumerate()
        .filter_map(|(c, r)| r.as_ref().map(|r| (c, r.timing())))
        .filter(|&(c, t)| {
            let cell = &plan.cells[c];
            t.wall_s < TIMING_BUDGET_S && contexts[cell.context].as_ref().is_some_and(|x| !x.has_precomputed(cell))
        })
        .map(|(c, t)| {
            let runs = ((TIMING_BUDGET_S / t.wall_s.max(1e-9)).ceil() as usize).clamp(1, TIMING_MAX_RUNS);
            (c, runs.div_ceil(TIMING_ROUNDS), t)
        })
        .collect();
    for _ in 0..TIMING_ROUNDS {
        if cancelled() {
            break;
        }
        for (c, runs, best) in &mut short {
            let cell = &plan.cells[*c];
            let ctx = contexts[cell.context].as_ref().expect("filtered above");
            for _ in 0..*runs {
                *best = best.min(one_timing(ctx, cell, methods)?);
            }
        }
    }
    let mut changed = Vec::new();
    for (c, _, best) in short {
        let row = rows[c].as_mut().expect("filtered above");
        if best != row.timing() {
            row.set_timing(best);
            changed.push(c);
        }
    }
    Ok(changed)
}

/// A sweep row whose run is shorter than this is timed again (s), the minimum kept.
pub const TIMING_BUDGET_S: f64 = 0.01;
/// At most this many timings of one run.
pub const TIMING_MAX_RUNS: usize = 1000;

/// The wall and CPU time of a row's run when the cell runs alone ([`run_cell`], e.g. on a
/// distributed worker): `first`, the times of the run that made the row, if its wall time
/// is at least [`TIMING_BUDGET_S`]; otherwise the minimum (of each) over repeated runs of the same cell
/// (a fresh integrator each, built outside the timing as in [`run`]), repeated until
/// they total [`TIMING_BUDGET_S`] or number [`TIMING_MAX_RUNS`]. Runs are deterministic,
/// so every repetition does the same work, and interference only ever adds time. A local
/// plan ([`run_plan`]) times its short rows after all cells instead, serially and
/// interleaved ([`retime_short_rows`]), so that the cost-accuracy front stays the same on
/// a rerun (tests/cost_front.rs). Longer runs are timed once: their noise is a small
/// fraction of them.
fn timed_wall<const D: usize>(
    scene: &Scene<D>,
    cell: &Cell,
    options: &MethodOptions,
    settings: &CellSettings,
    methods: &MethodSet,
    first: Timing,
) -> Result<Timing, Error> {
    let (mut best, mut total, mut runs) = (first, first.wall_s, 1);
    while total < TIMING_BUDGET_S && runs < TIMING_MAX_RUNS {
        let t = time_once(scene, cell, options, settings, methods)?;
        best = best.min(t);
        total += t.wall_s;
        runs += 1;
    }
    Ok(best)
}

/// How [`run_plan`] runs a plan on this machine.
pub struct LocalRun<'a> {
    /// Worker threads (all cores if `None`).
    pub jobs: Option<usize>,
    /// Cells already done (e.g. a resumed sweep's), by grid index: not run again; an
    /// empty slice means none.
    pub done: &'a [bool],
    /// Once set (e.g. by Ctrl-C), no new context or cell starts; running ones finish.
    pub cancel: Option<&'a AtomicBool>,
    /// Once set, running contexts and cells stop too (within a few steps) and the plan
    /// returns [`Error::Cancelled`] (Python's Ctrl-C); [`crate::Cancel::never`] for none.
    pub abort: crate::Cancel,
    /// Called with each row as its cell finishes, in completion order; a short row
    /// ([`TIMING_BUDGET_S`]) again once every cell has run, re-timed (only its wall
    /// columns differ), so that the last call for a cell carries its final row.
    pub on_row: &'a (dyn Fn(&Cell, &SweepRow) + Sync),
    /// Called with (done, total) after each context and cell.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
}

/// A cell's index and how its run ended (`None`: not run).
type CellOutcome = (usize, Result<Option<SweepRow>, Error>);

/// Runs a plan's cells (but those done) in a rayon pool: each needed context, and a
/// context's cells (costliest first) as soon as it is ready, so that cheap contexts' cells
/// run while a costly context is computed; then the short rows are timed again
/// (`retime_short_rows`). Returns the rows in grid order, `None` for a cell skipped
/// (done, or not started before `cancel`). A context's error wins (the first in context
/// order), then the first cell error in grid order.
pub fn run_plan(plan: &SweepPlan, local: &LocalRun) -> Result<Vec<Option<SweepRow>>, Error> {
    run_plan_with(plan, local, &MethodSet::registry())
}

/// [`run_plan`] for a plan whose methods may be custom ones of `methods` (built for each
/// cell on the pool's threads, like the registry's).
pub fn run_plan_with(plan: &SweepPlan, local: &LocalRun, methods: &MethodSet) -> Result<Vec<Option<SweepRow>>, Error> {
    Limits::check_jobs(local.jobs)?;
    if !local.done.is_empty() && local.done.len() != plan.cells.len() {
        return Err(Error::parameter("done", local.done.len(), format!("expected {} cells", plan.cells.len())));
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = local.jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().map_err(|e| Error::parameter("jobs", local.jobs.unwrap_or(0), e.to_string()))?;
    let is_done = |c: usize| local.done.get(c).copied().unwrap_or(false);
    let failed = AtomicBool::new(false);
    let cancelled = || {
        failed.load(Ordering::SeqCst)
            || local.cancel.is_some_and(|c| c.load(Ordering::SeqCst))
            || local.abort.is_cancelled()
    };
    let todo: Vec<usize> = plan.cost_order().into_iter().filter(|&c| !is_done(c)).collect();
    let mut needed = vec![false; plan.contexts.len()];
    for &c in &todo {
        needed[plan.cells[c].context] = true;
    }
    let total = todo.len() + needed.iter().filter(|&&n| n).count();
    let count = AtomicUsize::new(0);
    let tick = || (local.progress)(count.fetch_add(1, Ordering::Relaxed) + 1, total);
    // Cells of each context, costliest first; contexts, likely costliest first (the
    // reference trajectory's cost grows with √k and the scene's size).
    let mut cells_of: Vec<Vec<usize>> = vec![Vec::new(); plan.contexts.len()];
    for &c in &todo {
        cells_of[plan.cells[c].context].push(c);
    }
    let mut context_order: Vec<usize> = (0..plan.contexts.len()).filter(|&i| needed[i]).collect();
    context_order.sort_by(|&a, &b| {
        let (a, b) = (&plan.contexts[a], &plan.contexts[b]);
        (b.stiffness * b.nodes as f64).total_cmp(&(a.stiffness * a.nodes as f64))
    });
    pool.install(|| {
        let contexts: Vec<OnceLock<PreparedContext>> = plan.contexts.iter().map(|_| OnceLock::new()).collect();
        let context_errors: Mutex<Vec<(usize, Error)>> = Mutex::new(Vec::new());
        let finished: Mutex<Vec<CellOutcome>> = Mutex::new(Vec::new());
        // One job per context and per cell, a context's cells spawned once it is ready:
        // the cells of a cheap context run while a costly one (a stiff reference) is
        // still being computed. Run times differ by orders of magnitude, so every cell is
        // its own job; FIFO keeps the costliest first.
        rayon::scope_fifo(|s| {
            for &i in &context_order {
                let (contexts, context_errors, finished, cells_of) = (&contexts, &context_errors, &finished, &cells_of);
                let (cancelled, tick, failed) = (&cancelled, &tick, &failed);
                s.spawn_fifo(move |s| {
                    if cancelled() {
                        return;
                    }
                    let mut spec = plan.contexts[i].clone();
                    spec.settings.cancel = local.abort.clone();
                    match compute_context(&spec).and_then(|c| c.prepare()) {
                        Ok(c) => {
                            let _ = contexts[i].set(c);
                            tick();
                        }
                        Err(e) => {
                            // No new context or cell starts: the sweep fails with this error.
                            failed.store(true, Ordering::SeqCst);
                            context_errors.lock().expect("no panics while held").push((i, e));
                            return;
                        }
                    }
                    for &c in &cells_of[i] {
                        s.spawn_fifo(move |_| {
                            if cancelled() {
                                return;
                            }
                            let cell = &plan.cells[c];
                            let ctx = contexts[i].get().expect("set before its cells are spawned");
                            let r = run_cell_timed(ctx, cell, methods, false);
                            if let Ok(row) = &r {
                                (local.on_row)(cell, row);
                            }
                            tick();
                            finished.lock().expect("no panics while held").push((c, r.map(Some)));
                        });
                    }
                });
            }
        });
        let mut context_errors = context_errors.into_inner().expect("no panics while held");
        context_errors.sort_by_key(|(i, _)| *i);
        if let Some((_, e)) = context_errors.into_iter().next() {
            return Err(e);
        }
        let contexts: Vec<Option<PreparedContext>> = contexts.into_iter().map(OnceLock::into_inner).collect();
        let mut rows = finished.into_inner().expect("no panics while held");
        rows.sort_by_key(|(c, _)| *c);
        let mut out: Vec<Option<SweepRow>> = vec![None; plan.cells.len()];
        for (c, r) in rows {
            out[c] = r?;
        }
        local.abort.check("sweep")?;
        // The re-timed rows are streamed again: a resumed sweep keeps a cell's last line.
        for c in retime_short_rows(plan, &contexts, &mut out, methods, &cancelled)? {
            (local.on_row)(&plan.cells[c], out[c].as_ref().expect("re-timed rows exist"));
        }
        Ok(out)
    })
}

/// Runs the sweep on ropes (the grid's `nodes` axis) or on a given scene, with `jobs`
/// threads (all cores if `None`), calling `progress(done, total)` after each context
/// and row: [`SweepPlan::new`] then [`run_plan`].
pub fn sweep(
    grid: &SweepGrid,
    scene: Option<&AnyScene>,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SweepRow>, Error> {
    sweep_with(grid, scene, jobs, progress, &MethodSet::registry())
}

/// [`sweep`] with the grid's methods taken from `methods` (registry or custom).
pub fn sweep_with(
    grid: &SweepGrid,
    scene: Option<&AnyScene>,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    methods: &MethodSet,
) -> Result<Vec<SweepRow>, Error> {
    sweep_cancellable(grid, scene, jobs, progress, methods, &crate::Cancel::never())
}

/// [`sweep_with`], stopping every running context and cell once `abort` is set (it then
/// returns [`Error::Cancelled`]).
pub fn sweep_cancellable(
    grid: &SweepGrid,
    scene: Option<&AnyScene>,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    methods: &MethodSet,
    abort: &crate::Cancel,
) -> Result<Vec<SweepRow>, Error> {
    let plan = SweepPlan::new_with(grid, scene, methods)?;
    let local = LocalRun { jobs, done: &[], cancel: None, abort: abort.clone(), on_row: &|_, _| {}, progress };
    let rows = run_plan_with(&plan, &local, methods)?;
    Ok(rows.into_iter().map(|r| r.expect("every cell runs without cancel")).collect())
}

/// A rough relative cost of a cell, for scheduling only: steps × iterations, and for the
/// reference its internal RK4 steps (dt·ω̂/accuracy per step).
pub fn expected_cost(cell: &Cell) -> f64 {
    let steps = 1.0 / cell.time_step;
    if cell.method == "reference" {
        // ω̂ ≈ 2√(k/m) for a chain of 0.1 kg nodes; accuracy 0.02 (the default).
        steps * (cell.time_step * 2.0 * (cell.stiffness / 0.1).sqrt() / 0.02).max(1.0) * 4.0
    } else {
        steps * cell.iterations.unwrap_or(1) as f64
    }
}
