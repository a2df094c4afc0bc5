//! The grid of a sweep ([`SweepGrid`], its presets and [`GridOverrides`]), the cells it
//! expands to ([`Cell`]), the settings they share ([`CellSettings`]) and the scenes axis
//! ([`SweepScene`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, positive};
use crate::method::study_methods;
use crate::model::scene::{AnyScene, Rope};
use crate::model::spec::SceneSpec;
use crate::run::custom::Methods;
use crate::run::{Limits, RunOptions};
use crate::study::sweep::recording::RecordingSpec;

/// Declares the grid's fields once. From the one list come [`SweepGrid`] (every field),
/// [`GridOverrides`] (every field optional), [`GridOverrides::apply`] (each field's merge
/// rule, in list order) and [`GridOverrides::FIELDS`] (the names, against which the CLI's
/// and Python's tests check that each front end sets every field). A field's rule:
/// `replace` (given: it replaces the grid's), `option` (an optional field: given, it
/// replaces the grid's; its override is the field's own `Option`), `methods` (replaces,
/// and drops the iteration counts of methods no longer listed), `extend` (the counts of
/// the methods it names replace theirs, the others' stay) or `axis(other)` (replaces, and
/// clears `other` unless `other` is given too: `nodes` and `scenes` are one axis).
macro_rules! grid_fields {
    ($(
        $(#[$attr:meta])*
        $field:ident: $ty:ty => $rule:ident $(($other:ident))?;
    )*) => {
        /// The grid of a sweep. `Default` is the study's preset (docs/STUDY.md §5).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct SweepGrid {
            $($(#[$attr])* pub $field: $ty,)*
            /// Resource limits every run is checked against before the sweep starts.
            #[serde(skip)]
            pub limits: Limits,
        }

        /// A partial grid: what a sweep file, the CLI's flags or Python's arguments set,
        /// each field as in [`SweepGrid`], `None` where not given. Every source goes
        /// through [`GridOverrides::apply`], the one merge rule, so the same request gives
        /// the same grid whichever way it is made (flags over a file are the flags applied
        /// to the file applied to the preset): a field given replaces the grid's;
        /// `methods` drops the iteration counts of methods no longer listed; `iterations`
        /// replaces the counts of the methods it names and leaves the others' (the
        /// preset's, or the method's default); `nodes` and `scenes` are one axis: the one
        /// given replaces it (both given is an error of [`SweepGrid::validate`]).
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct GridOverrides {
            $(
                $(#[$attr])*
                ///
                /// In an override: `None` (not given) keeps the base grid's value; given, the
                /// field's merge rule applies (the struct's doc).
                pub $field: grid_override!($rule, $ty),
            )*
        }

        impl GridOverrides {
            /// The grid's fields, in declaration order: a sweep file's keys, and what the
            /// CLI's flags and Python's `sweep` arguments must each be able to set.
            pub const FIELDS: &'static [&'static str] = &[$(stringify!($field)),*];

            /// The other fields that setting `field` may change by its merge rule: `methods`
            /// drops `iterations` counts, and one axis clears the other (empty for the
            /// rest, and for a name that is no field).
            pub fn companions(field: &str) -> &'static [&'static str] {
                match field {
                    $(stringify!($field) => grid_companions!($rule $(, $other)?),)*
                    _ => &[],
                }
            }

            /// The grid `base` with these overrides applied (the one rule above).
            pub fn apply(&self, mut base: SweepGrid) -> SweepGrid {
                $(grid_merge!($rule, self, base, $field $(, $other)?);)*
                base
            }
        }
    };
}

/// The override type of a field with rule `$rule`.
macro_rules! grid_override {
    (option, $ty:ty) => { $ty };
    ($rule:ident, $ty:ty) => { Option<$ty> };
}

/// The fields a merge rule also changes (see [`GridOverrides::companions`]).
macro_rules! grid_companions {
    (methods) => {
        &["iterations"]
    };
    (axis, $other:ident) => {
        &[stringify!($other)]
    };
    ($rule:ident) => {
        &[]
    };
}

/// One field's merge rule (see [`grid_fields`]).
macro_rules! grid_merge {
    (replace, $o:ident, $b:ident, $f:ident) => {
        if let Some(v) = &$o.$f {
            $b.$f = v.clone();
        }
    };
    (option, $o:ident, $b:ident, $f:ident) => {
        if $o.$f.is_some() {
            $b.$f = $o.$f.clone();
        }
    };
    (methods, $o:ident, $b:ident, $f:ident) => {
        if let Some(m) = &$o.$f {
            $b.$f = m.iter().map(|s| s.trim().to_string()).collect();
            let kept = $b.$f.clone();
            $b.iterations.retain(|k, _| kept.contains(k));
        }
    };
    (extend, $o:ident, $b:ident, $f:ident) => {
        if let Some(i) = &$o.$f {
            $b.$f.extend(i.iter().map(|(k, v)| (k.trim().to_string(), v.clone())));
        }
    };
    (axis, $o:ident, $b:ident, $f:ident, $other:ident) => {
        if let Some(v) = &$o.$f {
            $b.$f = v.clone();
            if $o.$other.is_none() {
                $b.$other = Default::default();
            }
        }
    };
}

grid_fields! {
    /// Methods, in row order.
    methods: Vec<String> => methods;
    /// Iteration counts per method (methods with an `iterations` option only); a
    /// method not listed uses its default count.
    iterations: BTreeMap<String, Vec<usize>> => extend;
    /// Time steps (s).
    time_steps: Vec<f64> => replace;
    /// Spring stiffnesses (N/m), applied to every spring.
    stiffnesses: Vec<f64> => replace;
    /// Rope sizes (nodes): the scenes axis when `scenes` is empty (each rope named by its
    /// shortest spec in the `scene` column: `rope` for 10 nodes, else `rope:nodes=N`).
    nodes: Vec<usize> => axis(scenes);
    /// Scenes axis: specs parsed once (`cloth`, `cloth:nx=20,ny=20`, `block:n=4`, a scene
    /// file; see [`crate::spec`]; written as text in files), each built at every stiffness
    /// (its structural stiffness; shear and bend keep their ratios; a file's every spring).
    /// Empty: the ropes of `nodes`. Not both.
    scenes: Vec<SceneSpec> => axis(nodes);
    /// Simulated time limit of each run (s).
    horizon: f64 => replace;
    /// Rest threshold on the kinetic energy (J); `None` (the default): each scene's own,
    /// [`crate::run::scene_rest_threshold`] (1e-3 J on the study's rope).
    rest_threshold: Option<f64> => option;
    /// How long Ek must stay below the threshold (s).
    settle: f64 => replace;
    /// Length of the reference trajectory the dynamic metrics compare with (s); 0
    /// skips the reference (its columns are then empty).
    reference_window: f64 => replace;
    /// Ends the reference window where the reference stops being trustworthy (m): at the
    /// last sample before the reference and a looser twin of it (DOP853: rtol and atol ×
    /// 100; RK4: its accuracy × 2) differ at some node by more than this. The reference's
    /// own error is then ≈ 1/99 (DOP853) or 1/15 (RK4) of it over the window
    /// (docs/accuracy.md, "Where the reference is trustworthy"). `None` (the default):
    /// the whole `reference_window`, no twin run.
    #[serde(skip_serializing_if = "Option::is_none")]
    reference_agreement: Option<f64> => option;
    /// Compute each row's static bias (its quasi-static fixed point).
    static_bias: bool => replace;
    /// Divergence bound F of [`crate::StepCheck`] (see [`RunOptions::blow_up_factor`]).
    blow_up_factor: f64 => replace;
    /// Compute the study's base solution and the `error_vs_study_base_*` columns.
    study_base: bool => replace;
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

/// The registry name of the reference method.
pub(super) const REFERENCE: &str = "reference";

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
        grid.scenes = DAMPING_SCENES.iter().map(|s| SceneSpec::parse(s).expect("the preset's specs parse")).collect();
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

impl GridOverrides {
    /// Parses a sweep file (TOML with the fields of [`SweepGrid`], all optional).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        toml::from_str(text).map_err(|e| Error::parameter("sweep file", "", e.to_string().trim_end()))
    }
}

/// One cell of the grid: what varies between rows. Plain data, so that it can be sent
/// to another thread, process or machine and run there against its context
/// ([`run_cell`](super::run_cell)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    /// Position in grid order: the row's index in `sweep.csv`.
    pub index: usize,
    /// Index of the context the row is compared with ([`SweepPlan::contexts`](super::SweepPlan::contexts)).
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

pub(super) fn default_max_work() -> f64 {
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

    /// Checks every axis before anything runs, the grid's methods those of `methods`.
    pub fn validate(&self, methods: &Methods) -> Result<(), Error> {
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
                format!("{:?}", self.scenes.iter().map(SceneSpec::as_str).collect::<Vec<_>>()),
                format!("cannot be combined with nodes = {:?} (give ropes as specs, e.g. rope:nodes=20)", self.nodes),
            ));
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

    /// The scenes axis: `scenes`, or the ropes of `nodes`.
    pub fn scene_axis(&self) -> Vec<SweepScene> {
        if self.scenes.is_empty() {
            self.nodes.iter().map(|&n| SweepScene::Rope(n)).collect()
        } else {
            self.scenes.iter().cloned().map(SweepScene::Spec).collect()
        }
    }

    /// The cells in row order: stiffness, scene, method, iterations, time step, on
    /// `scenes` given as (name, nodes). Their contexts are the (stiffness, scene) pairs in
    /// the same order. A method without counts in the grid runs at its default count, as
    /// its entry in `methods` declares it.
    pub fn cells(&self, scenes: &[(String, usize)], methods: &Methods) -> Vec<Cell> {
        let mut cells = Vec::new();
        for (si, &stiffness) in self.stiffnesses.iter().enumerate() {
            for (ni, (name, n)) in scenes.iter().enumerate() {
                let (context, n) = (si * scenes.len() + ni, *n);
                for method in &self.methods {
                    let counts: Vec<Option<usize>> = match self.iterations.get(method) {
                        Some(c) => c.iter().map(|&c| Some(c)).collect(),
                        None => vec![methods.info(method).and_then(|m| m.default_iterations())],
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

/// One scene of a sweep's scenes axis.
#[derive(Debug, Clone)]
pub enum SweepScene {
    /// A rope of this many nodes (the `nodes` axis), its springs at each stiffness.
    Rope(usize),
    /// A spec, built at each stiffness (a builder's structural stiffness set, its shear
    /// and bend springs keeping their ratios to it; a scene file's every spring set).
    Spec(SceneSpec),
    /// A given scene (e.g. Python's `Scene`) under a name, every spring set to each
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
            SweepScene::Spec(s) => s.to_string(),
            SweepScene::Given { name, .. } => name.clone(),
        }
    }

    /// The scene at `stiffness` (N/m), checked against `limits`.
    pub fn at_stiffness(&self, stiffness: f64, limits: &Limits) -> Result<AnyScene, Error> {
        Ok(match self {
            SweepScene::Rope(n) => AnyScene::Planar(Rope { stiffness, ..Rope::with_nodes(*n) }.build()?),
            SweepScene::Spec(s) => s.build(Some(stiffness), limits)?,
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

// Which cells a recording keeps is asked of the recording but depends on the cell: the
// impl lives beside `Cell` so that recording.rs needs nothing of the sweep (no
// sweep <-> recording cycle).
impl RecordingSpec {
    /// Whether `cell` keeps its rest shape.
    pub fn keeps_shape(&self, cell: &Cell) -> bool {
        cell.time_step == self.time_step
    }

    /// Whether `cell` keeps its motion over the window.
    pub fn keeps_motion(&self, cell: &Cell) -> bool {
        self.keeps_shape(cell)
            && cell.stiffness == self.stiffness
            && self.shown.iter().any(|(m, n)| *m == cell.method && *n == cell.iterations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sweep file setting one field, for every field: the list must name every field.
    const ONE_FIELD: &[(&str, &str)] = &[
        ("methods", "methods = ['xpbd']"),
        ("iterations", "iterations = { pbd = [7] }"),
        ("time_steps", "time_steps = [0.02]"),
        ("stiffnesses", "stiffnesses = [5e3]"),
        ("nodes", "nodes = [12]"),
        ("scenes", "scenes = ['cloth:nx=3,ny=3']"),
        ("horizon", "horizon = 7.0"),
        ("rest_threshold", "rest_threshold = 0.002"),
        ("settle", "settle = 0.5"),
        ("reference_window", "reference_window = 3.0"),
        ("reference_agreement", "reference_agreement = 0.01"),
        ("static_bias", "static_bias = false"),
        ("blow_up_factor", "blow_up_factor = 20.0"),
        ("study_base", "study_base = false"),
    ];

    fn fields(grid: &SweepGrid) -> toml::Table {
        toml::Table::try_from(grid).unwrap()
    }

    #[test]
    fn every_field_is_declared_once_and_merges_by_its_rule() {
        let names: Vec<&str> = ONE_FIELD.iter().map(|(f, _)| *f).collect();
        assert_eq!(names, GridOverrides::FIELDS, "a field without a test line, or out of order");
        // The companions derived from the rules, as the rules say.
        assert_eq!(GridOverrides::companions("methods"), ["iterations"]);
        assert_eq!(
            (GridOverrides::companions("nodes"), GridOverrides::companions("scenes")),
            (&["scenes"][..], &["nodes"][..])
        );
        assert!(GridOverrides::companions("horizon").is_empty() && GridOverrides::companions("nope").is_empty());
        let base = fields(&SweepGrid::default());
        for (field, text) in ONE_FIELD {
            let overrides = GridOverrides::from_toml_str(text).unwrap();
            let grid = fields(&overrides.apply(SweepGrid::default()));
            // The field given changed; every other field kept the preset's value, but for
            // the rule's own companions (methods drop counts, one axis clears the other).
            let companions = GridOverrides::companions(field);
            assert_ne!(grid.get(*field), base.get(*field), "{text}");
            for (name, value) in &base {
                if name != field && !companions.contains(&name.as_str()) {
                    assert_eq!(grid.get(name), Some(value), "{text} changed {name}");
                }
            }
            // The override round-trips through its own serde form (a sweep file's).
            let back = toml::to_string(&overrides).unwrap();
            assert_eq!(GridOverrides::from_toml_str(&back).unwrap(), overrides, "{back}");
        }
    }

    #[test]
    fn one_merge_rule_the_axis_given_last_replaces_the_other() {
        let file = GridOverrides::from_toml_str("scenes = ['cloth:nx=3,ny=3', 'block:n=2']").unwrap();
        let specs: Vec<&str> = file.scenes.as_ref().unwrap().iter().map(SceneSpec::as_str).collect();
        assert_eq!(specs, ["cloth:nx=3,ny=3", "block:n=2"]);
        let ropes = GridOverrides { nodes: Some(vec![12]), ..GridOverrides::default() };
        // Flags over a file: the flags applied to the file applied to the preset.
        let grid = ropes.apply(file.apply(SweepGrid::preset("damping").unwrap()));
        assert_eq!((grid.nodes.clone(), grid.scenes.len()), (vec![12], 0));
        grid.validate(&Methods::builtin()).unwrap();
        let back = file.apply(ropes.apply(SweepGrid::default()));
        assert_eq!((back.nodes.len(), back.scenes.len()), (0, 2));
        // The rest of the rule: methods drop the counts of methods no longer listed,
        // iterations replace the counts of the methods they name.
        let methods = GridOverrides { methods: Some(vec!["pbd".into(), "xpbd".into()]), ..GridOverrides::default() };
        let counts = GridOverrides {
            iterations: Some(BTreeMap::from([("xpbd".to_string(), vec![3])])),
            ..GridOverrides::default()
        };
        let grid = counts.apply(methods.apply(SweepGrid::default()));
        assert_eq!(grid.iterations, BTreeMap::from([("pbd".into(), vec![1, 20, 50]), ("xpbd".into(), vec![3])]));
        let e = GridOverrides::from_toml_str("scenes = ['clth:nx=3']").unwrap_err().to_string();
        assert!(e.contains("clth") && e.contains("unknown scene builder"), "{e}");
    }
}
