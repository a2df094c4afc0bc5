//! The run layer, and in this file the run loop: it owns time, recording, rest
//! detection, divergence detection and timing. Integrators only step; metrics
//! ([`metrics`]) read the recorded [`RunResult`].
//!
//! The layer runs one method on one scene: the loop, [`simulation`] (a run and its
//! summary), [`custom`] (methods supplied by the caller), [`metrics`] (pure functions of
//! a run) and [`fixed_point`] (the static bias of a method, measured by running it). It
//! uses the method, physics and model layers and the base modules; the studies use it.

pub mod custom;
pub mod fixed_point;
pub mod metrics;
pub mod simulation;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::cpu::CpuMeter;
use crate::error::{Error, positive};
use crate::method::{Integrator, StepReport};
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::{Energies, NodeSums};

// Limits moved to the model layer (the scene builders check against them); kept here so
// `run::Limits` and the other old paths still resolve.
// Cancel moved to the base module `cancel` (the equilibrium solver and the reference
// method poll it too); the old path still resolves.
pub use crate::cancel::Cancel;
pub use crate::model::limits::{Limits, MAX_AXIS, MAX_CELLS, MAX_JOBS, format_bytes};

/// Options of a run. Every field's doc gives its default and unit.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Simulated time limit (s, default 60).
    pub horizon: f64,
    /// Kinetic energy below which the scene may be at rest (J): `None` (the default) is
    /// the scene's own threshold, [`scene_rest_threshold`] (min(1e-3 J × S/S_rope, 2 % of
    /// the energy released by the fall), exactly the study's 1e-3 J on its rope); a value
    /// is an absolute threshold and wins. docs/rest-rule.md.
    pub rest_threshold: Option<f64>,
    /// How long Ek must stay below the threshold, after having exceeded it once, for the
    /// run to count as at rest (s, default 1, > 0): a rope at a turning point is not at
    /// rest. A scene that starts in static equilibrium (zero velocity, no net force on a
    /// free node beyond round-off) is at rest from t = 0 once it has stayed still for
    /// this long. Under the scene's threshold a run whose Ek never reaches it (a heavily
    /// damped method that jumps or creeps to its rest shape) counts from its first Ek
    /// peak; under an absolute threshold a scene that moves without ever reaching it is
    /// not at rest (the threshold knows nothing of the scene's motion).
    pub settle: f64,
    /// Record node positions every this many steps (default: `None`, every 10 ms of
    /// simulated time, i.e. max(1, round(0.01/dt)) steps). Energies are recorded every step.
    pub record_every: Option<usize>,
    /// Keep position frames at all (default true). Sweeps and stability maps turn it off:
    /// their rows read only the final state and the energies.
    pub record_frames: bool,
    /// Stop when the scene comes to rest (default true); otherwise run to the horizon.
    pub stop_at_rest: bool,
    /// Divergence bound on energy, F (default 10): a run whose energy above the exact
    /// equilibrium exceeds F × (the energy available above it at the start + a floor of
    /// Σ m·|g|·(extent + 1 m)/10) has diverged. The rule, its variants (methods that
    /// ignore k, nothing pinned) and the choice of 10 are in [`StepCheck`]'s docs.
    pub blow_up_factor: f64,
    /// Divergence bound on size: a run whose bounding-box diagonal exceeds this many times
    /// (initial extent + 1 m) has diverged (default 100).
    pub blow_up_extent: f64,
    /// Resource limits checked before the run starts (see [`Limits`]).
    pub limits: Limits,
    /// Set from another thread to stop the run (polled every [`CANCEL_POLL_STEPS`] steps;
    /// the run then returns [`Error::Cancelled`]). Default: never.
    pub cancel: Cancel,
}

/// The run loop polls [`RunOptions::cancel`] every this many steps (and after any step
/// that did at least this many iterations): one relaxed atomic load, so the loop stays
/// cheap and allocation-free while a cancel is seen within a few steps.
pub const CANCEL_POLL_STEPS: usize = 16;

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            horizon: 60.0,
            rest_threshold: None,
            settle: 1.0,
            record_every: None,
            record_frames: true,
            stop_at_rest: true,
            blow_up_factor: 10.0,
            blow_up_extent: 100.0,
            limits: Limits::default(),
            cancel: Cancel::never(),
        }
    }
}

impl RunOptions {
    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<(), Error> {
        positive("horizon", self.horizon)?;
        if let Some(threshold) = self.rest_threshold {
            positive("rest_threshold", threshold)?;
        }
        // A zero window would call a scene at rest before gravity has set it moving.
        positive("settle", self.settle)?;
        if self.record_every == Some(0) {
            return Err(Error::parameter("record_every", 0, "must be at least 1"));
        }
        positive("blow_up_factor", self.blow_up_factor)?;
        positive("blow_up_extent", self.blow_up_extent)?;
        Ok(())
    }

    /// Steps a run of time step `dt` takes at most: ⌊horizon/dt⌋ (so 60 s / 0.1 s is 600).
    pub fn max_steps(&self, dt: f64) -> f64 {
        ((self.horizon / dt) * (1.0 + 1e-12)).floor()
    }

    /// Position frames a run keeps at most (the first and last included).
    fn max_frames(&self, dt: f64) -> f64 {
        if !self.record_frames {
            return 2.0;
        }
        self.max_steps(dt) / self.record_every_for(dt) as f64 + 2.0
    }

    fn record_every_for(&self, dt: f64) -> usize {
        self.record_every.unwrap_or(((0.01 / dt).round() as usize).max(1))
    }

    /// Refuses, before anything is allocated, a run of `scene` at `dt` whose step count or
    /// memory exceeds [`RunOptions::limits`]: the error names the parameter, the estimate
    /// and the limit.
    pub fn check_limits<const D: usize>(&self, scene: &Scene<D>, dt: f64) -> Result<(), Error> {
        self.validate()?;
        positive("time_step", dt)?;
        let steps = self.max_steps(dt);
        self.limits.check_steps(steps, self.horizon, dt)?;
        self.limits.check_memory("run", self.run_bytes(scene, dt))
    }

    /// [`RunOptions::check_limits`] for the registry method `method` (or label) with
    /// `options` at `dt`: also counts the method's own memory (sparse factors with their
    /// fill-in, option-sized buffers; see [`crate::method::Resources`]) and refuses more
    /// work than [`Limits::max_work`] (steps × the method's work per step). Nothing is
    /// built or allocated beyond the symbolic analysis of the sparse pattern.
    pub fn check_method<const D: usize>(
        &self,
        scene: &Scene<D>,
        method: &str,
        dt: f64,
        options: &crate::MethodOptions,
    ) -> Result<(), Error> {
        let footprint = crate::method::Footprint::new(scene);
        self.check_method_on(&footprint, method, dt, options)
    }

    /// [`RunOptions::check_method`] on a footprint shared between checks of one scene.
    pub fn check_method_on<const D: usize>(
        &self,
        footprint: &crate::method::Footprint<D>,
        method: &str,
        dt: f64,
        options: &crate::MethodOptions,
    ) -> Result<(), Error> {
        let scene = footprint.scene;
        self.check_limits(scene, dt)?;
        // Method options first (e.g. a window of 1e12 entries), from their parsed values,
        // before the symbolic analysis of a pattern that may itself be large.
        let resources = crate::method::resources(method, footprint, dt, options)?;
        self.check_resources(scene, method, dt, resources)
    }

    /// Checks a run of `method` whose [`crate::method::Resources`] are `resources`.
    pub fn check_resources<const D: usize>(
        &self,
        scene: &Scene<D>,
        method: &str,
        dt: f64,
        resources: crate::method::Resources,
    ) -> Result<(), Error> {
        let steps = self.max_steps(dt);
        self.limits.check_work(method, steps, resources.work_per_step, dt)?;
        let bytes = self.run_bytes(scene, dt) + resources.bytes;
        self.limits.check_memory(&format!("run of {method}"), bytes)
    }

    /// The generic estimate of [`RunOptions::check_limits`] (bytes): frames, energy
    /// samples and the per-node and per-spring integrator estimate.
    fn run_bytes<const D: usize>(&self, scene: &Scene<D>, dt: f64) -> f64 {
        let per_frame = (scene.len() * D * 8) as f64;
        self.max_frames(dt) * per_frame
            + (self.max_steps(dt) + 1.0) * std::mem::size_of::<(f64, Energies)>() as f64
            + Limits::integrator_bytes(scene.len(), scene.springs().len(), D)
    }
}

/// How a run ended, without its data: the `outcome` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutcomeKind {
    /// Came to rest.
    Rest,
    /// Reached the horizon, bounded but still moving.
    Horizon,
    /// Blew up.
    Diverged,
}

impl OutcomeKind {
    /// `rest`, `horizon` or `diverged`.
    pub fn label(self) -> &'static str {
        match self {
            OutcomeKind::Rest => "rest",
            OutcomeKind::Horizon => "horizon",
            OutcomeKind::Diverged => "diverged",
        }
    }
}

impl std::fmt::Display for OutcomeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// Why a run diverged: the `divergence` column.
#[derive(Debug, Clone, PartialEq)]
pub enum Divergence {
    /// A coordinate became NaN or infinite.
    NonFinite,
    /// Energy above the bound of [`StepCheck`]: `blow_up_factor` × the energy available
    /// above the exact equilibrium (plus a floor).
    Energy,
    /// Bounding box above `blow_up_extent` × (initial extent + 1 m).
    Extent,
    /// The method's solver failed (its message).
    Solver(String),
}

impl Divergence {
    const NON_FINITE: &'static str = "non-finite state";
    const ENERGY: &'static str = "energy above blow-up bound";
    const EXTENT: &'static str = "extent above blow-up bound";
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Divergence::NonFinite => Self::NON_FINITE,
            Divergence::Energy => Self::ENERGY,
            Divergence::Extent => Self::EXTENT,
            Divergence::Solver(message) => message,
        })
    }
}

impl Serialize for Divergence {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Divergence {
    fn deserialize<De: serde::Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        let text = String::deserialize(d)?;
        Ok(match text.as_str() {
            Self::NON_FINITE => Divergence::NonFinite,
            Self::ENERGY => Divergence::Energy,
            Self::EXTENT => Divergence::Extent,
            _ => Divergence::Solver(text),
        })
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Came to rest (see [`RunOptions::settle`]).
    Rest,
    /// Reached the horizon, bounded but still moving.
    Horizon,
    /// The state became non-finite, left the blow-up bounds, or the solver failed.
    Diverged {
        /// Simulated time of the first bad step (s).
        time: f64,
        /// Why.
        reason: Divergence,
    },
}

impl Outcome {
    /// The outcome without its data.
    pub fn kind(&self) -> OutcomeKind {
        match self {
            Outcome::Rest => OutcomeKind::Rest,
            Outcome::Horizon => OutcomeKind::Horizon,
            Outcome::Diverged { .. } => OutcomeKind::Diverged,
        }
    }
    /// `rest`, `horizon` or `diverged`.
    pub fn label(&self) -> &'static str {
        self.kind().label()
    }
    /// When and why the run diverged, if it did.
    pub fn divergence(&self) -> (Option<f64>, Option<Divergence>) {
        match self {
            Outcome::Diverged { time, reason } => (Some(*time), Some(reason.clone())),
            _ => (None, None),
        }
    }
}

/// Everything a run recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult<const D: usize> {
    /// Registry name of the method.
    pub method: String,
    /// Time step (s).
    pub time_step: f64,
    /// How it ended.
    pub outcome: Outcome,
    /// Start of the final below-threshold window (s), if the run came to rest.
    pub time_to_rest: Option<f64>,
    /// The rest threshold the run used (J): [`RunOptions::rest_threshold`] if set, else
    /// the scene's own ([`scene_rest_threshold`]).
    pub rest_threshold_j: f64,
    /// Steps taken (successful ones).
    pub steps: usize,
    /// Simulated time reached (s).
    pub simulated: f64,
    /// Final state (the last finite one if the run diverged).
    pub final_state: State<D>,
    /// Time of every energy sample (s), starting at 0.
    pub time: Vec<f64>,
    /// Energies at each sample.
    pub energies: Vec<Energies>,
    /// Times of the position frames (s).
    pub frame_time: Vec<f64>,
    /// Positions at each frame (only the first and last unless [`RunOptions::record_frames`]).
    pub frames: Vec<Vec<Vector<D>>>,
    /// Iterations summed over all steps.
    pub total_iterations: usize,
    /// Largest step residual seen (method-specific measure, see [`crate::StepReport`]);
    /// `None` for methods without one.
    pub max_residual: Option<f64>,
    /// Largest spring stretch |l − l₀| seen (m).
    pub max_violation_m: f64,
    /// Wall-clock time of the step loop (s). Non-deterministic, like `cpu_s`.
    pub wall_s: f64,
    /// CPU time of the step loop (s): of the thread that ran it and of the tasks of its
    /// parallel loops on every other thread, over the same window as `wall_s` (the probe
    /// left out too); see [`crate::cpu`] for exactly what it counts. Unlike `wall_s` it
    /// does not grow with the machine's load. Non-deterministic.
    pub cpu_s: f64,
}

/// The one checked step of springbench: validates states against the scene and classifies
/// every step by the same divergence bounds, for `run`, the static fixed point, the
/// stability maps and Python's `Simulation`.
///
/// The energy rule (docs: README, "diverges"). Without damping and external forces other
/// than gravity, the total energy E = Ek + V (V = elastic + gravity potential) is
/// conserved, and with damping it can only fall; the exact equilibrium x_eq minimises V,
/// so E(t) − V(x_eq) never exceeds A = E₀ − V(x_eq), the energy available above the
/// equilibrium at the start. A run has diverged at the first step where
///
///   E(t) − V_ref > F · (A + S/10),  A = max(E₀ − V_ref, 0),
///
/// with F = [`RunOptions::blow_up_factor`] (default 10), S = [`energy_scale`]
/// (Σ m·|g|·(extent + 1 m), the work of lowering the whole mass by the extent + 1 m; S/10
/// is the floor for scenes that start at equilibrium, A = 0) and V_ref the reference
/// potential:
/// - V(x_eq) for a method that uses k, solved once with [`crate::equilibrium()`] (and
///   never above V at the start);
/// - for a method that ignores k (PBD), whose motion must get a verdict that does not
///   depend on k: E leaves out the elastic energy (computed with the k it ignores) and
///   V_ref is the gravity potential of the start; the floor covers how far it may fall;
/// - with nothing pinned, in the centre-of-mass frame: E is the kinetic energy relative
///   to the centre of mass (plus elastic), gravity, which does no work on the shape, is
///   left out and V_ref = 0, the elastic minimum;
/// - when the equilibrium cannot be solved (a free part under gravity, the solver's
///   limit), the gravity potential of the start (elastic ≥ 0 is the lower bound).
///
/// Every term is one the step loop already has ([`Energies`] of the new state), so the
/// check adds no pass over the springs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCheck {
    /// Bound on the checked energy (J): [`StepCheck::energy`] above it has diverged.
    pub energy_bound: f64,
    /// Count the elastic energy (the method uses k).
    counts_elastic: bool,
    /// Bounding-box diagonal bound (m).
    pub extent_bound: f64,
    /// Measure kinetic energy in the centre-of-mass frame (nothing pinned: the scene may
    /// fall freely without diverging) and leave gravity out.
    centre_of_mass_frame: bool,
    /// The reference potential V_ref (J), or `None` for the gravity potential of the start.
    reference: Option<f64>,
    /// F, [`RunOptions::blow_up_factor`].
    factor: f64,
    /// The floor S/10 (J) added to the available energy.
    floor: f64,
    /// V(x_eq) (J) when it was solved (a pinned scene, a method that uses k): the rest
    /// threshold reuses it rather than solving again.
    exact_potential: Option<f64>,
}

impl StepCheck {
    /// The bounds of `scene` with the factors of `options`, for the registered method
    /// `method` (unknown names count as using k), from the scene's initial state.
    pub fn new<const D: usize>(scene: &Scene<D>, options: &RunOptions, method: &str) -> Self {
        Self::counting_elastic(scene, options, crate::method_info(method).map_or(true, |m| m.uses_stiffness))
    }

    /// The bounds of `scene` with the factors of `options` for a method that uses the
    /// stiffness k (`uses_stiffness`, see [`crate::MethodInfo::uses_stiffness`]) or not:
    /// what [`run`] uses, from [`Integrator::uses_stiffness`], so that a custom method
    /// ([`crate::custom`]) is judged by its own flag. The energy bound is that of a run
    /// from the scene's initial state; [`StepCheck::start_at`] moves it to another start.
    pub fn counting_elastic<const D: usize>(scene: &Scene<D>, options: &RunOptions, uses_stiffness: bool) -> Self {
        let centre_of_mass_frame = scene.free_nodes().len() == scene.len();
        let exact_potential = if !centre_of_mass_frame && uses_stiffness {
            // A scene without an equilibrium (or whose solve fails) keeps the fallback.
            crate::equilibrium(scene).ok().map(|eq| {
                crate::physics::energy::elastic_energy(scene, &eq.positions)
                    + crate::physics::energy::gravity_energy(scene, &eq.positions)
            })
        } else {
            None
        };
        let reference = if centre_of_mass_frame { Some(0.0) } else { exact_potential };
        let mut check = Self {
            energy_bound: f64::INFINITY,
            counts_elastic: uses_stiffness,
            extent_bound: options.blow_up_extent * (extent(&scene.initial_positions()) + 1.0),
            centre_of_mass_frame,
            reference,
            factor: options.blow_up_factor,
            floor: energy_scale(scene) / 10.0,
            exact_potential,
        };
        check.start_at(scene, &State::initial(scene));
        check
    }

    /// Bounds in size only (no energy bound, no equilibrium solved): the static fixed
    /// point, whose velocities are reset every step, fails by going non-finite or running
    /// away in size, not by energy.
    pub fn size_only<const D: usize>(scene: &Scene<D>, options: &RunOptions) -> Self {
        Self {
            energy_bound: f64::INFINITY,
            counts_elastic: false,
            extent_bound: options.blow_up_extent * (extent(&scene.initial_positions()) + 1.0),
            centre_of_mass_frame: false,
            reference: None,
            factor: options.blow_up_factor,
            floor: energy_scale(scene) / 10.0,
            exact_potential: None,
        }
    }

    /// Sets the energy bound for a run that starts at `state` (E₀ is its energy).
    pub fn start_at<const D: usize>(&mut self, scene: &Scene<D>, state: &State<D>) {
        let e = Energies::of(scene, &state.positions, &state.velocities);
        let start = self.energy(scene, state, &e);
        let potential = start - self.kinetic(scene, state, e.kinetic);
        let reference = match self.reference {
            // A local equilibrium above the start would make A negative: the lower is safe.
            Some(v) => v.min(potential),
            None => e.gravity,
        };
        self.energy_bound = reference + self.factor * ((start - reference).max(0.0) + self.floor);
    }

    /// The checked energy of `state` whose [`Energies`] are `e` (J): kinetic (relative to
    /// the centre of mass when nothing is pinned), plus elastic if the method uses k, plus
    /// gravity unless nothing is pinned.
    pub fn energy<const D: usize>(&self, scene: &Scene<D>, state: &State<D>, e: &Energies) -> f64 {
        let elastic = if self.counts_elastic { e.elastic } else { 0.0 };
        let gravity = if self.centre_of_mass_frame { 0.0 } else { e.gravity };
        self.kinetic(scene, state, e.kinetic) + elastic + gravity
    }

    /// Checks that `state` fits `scene`: one position and velocity per node, every
    /// coordinate finite, pinned nodes at their scene positions with zero velocity (every
    /// method and its precomputed fixed-node terms use the scene's anchors).
    pub fn validate<const D: usize>(scene: &Scene<D>, state: &State<D>, what: &str) -> Result<(), Error> {
        for (name, len) in [("positions", state.positions.len()), ("velocities", state.velocities.len())] {
            if len != scene.len() {
                return Err(Error::parameter(
                    &format!("{what} {name}"),
                    format!("{len} nodes"),
                    format!("must have {} nodes, as the scene", scene.len()),
                ));
            }
        }
        for (name, points) in [("positions", &state.positions), ("velocities", &state.velocities)] {
            if let Some(n) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
                return Err(Error::parameter(
                    &format!("{what} {name}[{n}]"),
                    format!("{:?}", points[n].as_slice()),
                    "every coordinate must be finite",
                ));
            }
        }
        for n in 0..scene.len() {
            if scene.is_pinned(n)
                && (state.positions[n] != scene.nodes()[n].position || state.velocities[n].norm() != 0.0)
            {
                return Err(Error::parameter(
                    &format!("{what} of pinned node {n}"),
                    format!(
                        "position {:?}, velocity {:?}",
                        state.positions[n].as_slice(),
                        state.velocities[n].as_slice()
                    ),
                    format!(
                        "a pinned node must stay at its scene position {:?} with zero velocity",
                        scene.nodes()[n].position.as_slice()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// One step of `integrator` from `current` into `next`, classified: the energies of
    /// `next`, or why it diverged (solver failure, non-finite state, energy or extent
    /// above the bounds, see [`StepCheck`]). `next` holds the bad state on divergence.
    pub fn step<const D: usize>(
        &self,
        scene: &Scene<D>,
        integrator: &mut dyn Integrator<D>,
        current: &State<D>,
        next: &mut State<D>,
    ) -> Result<(StepReport, Energies), Divergence> {
        let report = integrator.step(current, next).map_err(|e| Divergence::Solver(e.to_string()))?;
        Ok((report, self.judge_with(scene, next, None, integrator.output_sums())?))
    }

    /// The verdict on `state`, a step's output: its energies, or why it diverged
    /// (non-finite, then energy, then extent above the bounds). `elastic` is V(state) (J)
    /// when the caller has it with the bits of [`crate::physics::energy::elastic_energy`] (a
    /// method's force pass, [`Integrator::measure_input`]); `None` computes it.
    pub fn judge<const D: usize>(
        &self,
        scene: &Scene<D>,
        state: &State<D>,
        elastic: Option<f64>,
    ) -> Result<Energies, Divergence> {
        self.judge_with(scene, state, elastic, None)
    }

    /// [`StepCheck::judge`] that also takes the [`NodeSums`] of `state` when the caller
    /// has them with the bits of [`crate::physics::energy::node_sums`] (the method's node update,
    /// [`Integrator::measure_output`]); `None` passes over the nodes.
    pub(crate) fn judge_with<const D: usize>(
        &self,
        scene: &Scene<D>,
        state: &State<D>,
        elastic: Option<f64>,
        nodes: Option<NodeSums<D>>,
    ) -> Result<Energies, Divergence> {
        // One pass over the nodes for finiteness, Ek, gravity and the box (same bits),
        // unless the method's update summed them.
        let nodes =
            nodes.unwrap_or_else(|| crate::physics::energy::node_sums(scene, &state.positions, &state.velocities));
        if !nodes.finite {
            return Err(Divergence::NonFinite);
        }
        let energies = Energies {
            kinetic: nodes.kinetic,
            elastic: elastic.unwrap_or_else(|| crate::physics::energy::elastic_energy(scene, &state.positions)),
            gravity: nodes.gravity,
        };
        if self.energy(scene, state, &energies) > self.energy_bound {
            return Err(Divergence::Energy);
        }
        if nodes.extent() > self.extent_bound {
            return Err(Divergence::Extent);
        }
        Ok(energies)
    }

    fn kinetic<const D: usize>(&self, scene: &Scene<D>, state: &State<D>, kinetic: f64) -> f64 {
        if !self.centre_of_mass_frame {
            return kinetic;
        }
        let mass: f64 = scene.nodes().iter().map(|n| n.mass).sum();
        let momentum =
            scene.nodes().iter().zip(&state.velocities).fold(Vector::<D>::zeros(), |p, (n, v)| p + v * n.mass);
        (kinetic - 0.5 * momentum.norm_squared() / mass).max(0.0)
    }
}

/// The study's rest threshold (J, docs/STUDY.md §5): what [`scene_rest_threshold`] gives
/// its rope, exactly.
pub const STUDY_REST_THRESHOLD: f64 = 1e-3;

/// [`energy_scale`] of the study's rope (J): 10 nodes of 0.1 kg summed in f64
/// (0.9999999999999999 kg) × 9.81 m/s² × (1 m extent + 1 m). The weight term of
/// [`scene_rest_threshold`] is [`STUDY_REST_THRESHOLD`] × S/S_rope, so on that rope the
/// ratio is exactly 1 and the term exactly 1e-3 J (a test checks the bits).
pub const STUDY_ENERGY_SCALE: f64 = 19.619999999999997;

/// η of [`scene_rest_threshold`]: the fraction of the energy released by the fall below
/// which Ek may be at rest. The study's 1e-3 J is 1.47 % of the 0.0679 J its rope releases
/// at k = 1e6 (0.15 % at k = 1e3); 2 % is the round value above it, so the weight term
/// still governs that rope at both stiffnesses.
pub const REST_FRACTION: f64 = 0.02;

/// The scene's own rest threshold (J), what a run uses unless given an absolute one
/// ([`RunOptions::rest_threshold`]):
///
///   threshold = min(1e-3 J × S / S_rope, η · A),
///
/// S = [`energy_scale`] (Σ m·|g|·(extent + 1 m)), S_rope = [`STUDY_ENERGY_SCALE`], η =
/// [`REST_FRACTION`] and A = E₀ − V(x_eq) the energy the scene releases between its initial
/// state and the exact equilibrium (the most Ek the true motion can reach). The first term
/// is the study's rule carried to the scene's weight and size (Ek/M below ≈ 1e-4·g·L, a
/// speed); the second makes a scene that barely moves (a stiff block releases 8.7e-4 J) rest
/// when its motion has died out rather than never, since its Ek never reaches 1e-3 J. The
/// study's rope keeps exactly 1e-3 J (A = 0.683 J and 0.0679 J at k = 1e3 and 1e6). The
/// second term is left out (the first alone) when A is not known or not meaningful: nothing
/// pinned, no equilibrium found, a start in static equilibrium, or A below 1e-12 S
/// (round-off). `exact_potential` is V(x_eq) (J) if the caller has it; `None` solves it.
/// docs/rest-rule.md.
pub fn scene_rest_threshold<const D: usize>(scene: &Scene<D>, exact_potential: Option<f64>) -> f64 {
    let scale = energy_scale(scene);
    let weight_term = STUDY_REST_THRESHOLD * (scale / STUDY_ENERGY_SCALE);
    let initial = State::initial(scene);
    if scene.free_nodes().len() == scene.len() || starts_in_equilibrium(scene, &initial) {
        return weight_term;
    }
    let Some(v_eq) = exact_potential.or_else(|| {
        crate::equilibrium(scene).ok().map(|eq| {
            crate::physics::energy::elastic_energy(scene, &eq.positions)
                + crate::physics::energy::gravity_energy(scene, &eq.positions)
        })
    }) else {
        return weight_term;
    };
    let released = Energies::of(scene, &initial.positions, &initial.velocities).total() - v_eq;
    if released > 1e-12 * scale { weight_term.min(REST_FRACTION * released) } else { weight_term }
}

impl RunOptions {
    /// The rest threshold (J) a run of `scene` uses: [`RunOptions::rest_threshold`] if
    /// set, else [`scene_rest_threshold`] (`exact_potential` as there).
    pub fn rest_threshold_for<const D: usize>(&self, scene: &Scene<D>, exact_potential: Option<f64>) -> f64 {
        self.rest_threshold.unwrap_or_else(|| scene_rest_threshold(scene, exact_potential))
    }
}

/// The rest rule: Ek has exceeded the threshold once (or, under the scene's threshold,
/// passed its first peak) and then stayed below it for `settle` seconds; or the scene
/// starts in static equilibrium and stays still that long.
pub(crate) struct RestClock {
    armed: bool,
    below_since: Option<f64>,
    time_to_rest: Option<f64>,
    /// The threshold in use (J).
    pub(crate) threshold: f64,
    settle: f64,
    /// Arm at the first fall of Ek (the scene's threshold): a method that damps the fall
    /// so hard that Ek never reaches η·A has still moved and passed its fastest instant.
    arm_at_peak: bool,
    previous: f64,
}

impl RestClock {
    /// The clock of a run from `initial` under `options`' threshold and settle time
    /// (`exact_potential` as in [`scene_rest_threshold`]).
    pub(crate) fn new<const D: usize>(
        scene: &Scene<D>,
        initial: &State<D>,
        options: &RunOptions,
        exact_potential: Option<f64>,
    ) -> Self {
        let armed = starts_in_equilibrium(scene, initial);
        Self {
            armed,
            below_since: armed.then_some(0.0),
            time_to_rest: None,
            threshold: options.rest_threshold_for(scene, exact_potential),
            settle: options.settle,
            arm_at_peak: options.rest_threshold.is_none(),
            previous: 0.0,
        }
    }

    /// Takes the sample Ek = `kinetic` (J) at time `t` (s), steps `dt` apart; returns the
    /// start of the below-threshold window once it has lasted `settle` (the run is at
    /// rest), `None` while it has not (or no longer has).
    pub(crate) fn sample(&mut self, t: f64, kinetic: f64, dt: f64) -> Option<f64> {
        if kinetic >= self.threshold {
            self.armed = true;
            self.below_since = None;
            self.time_to_rest = None;
        } else {
            if self.arm_at_peak && kinetic < self.previous {
                self.armed = true;
            }
            if self.below_since.is_none() && self.armed {
                self.below_since = Some(t);
            }
        }
        self.previous = kinetic;
        if let Some(since) = self.below_since
            && t - since >= self.settle - 1e-9 * dt
        {
            self.time_to_rest = Some(since);
        }
        self.time_to_rest
    }
}

/// Whether `positions` (with zero velocity) is a static equilibrium of `scene` to
/// round-off: no free node feels a net force above 1e-9 of the scene's force scale.
fn starts_in_equilibrium<const D: usize>(scene: &Scene<D>, state: &State<D>) -> bool {
    if state.velocities.iter().any(|v| v.norm() != 0.0) {
        return false;
    }
    let mut gradient = vec![Vector::<D>::zeros(); scene.len()];
    crate::physics::energy::elastic_gradient(scene, &state.positions, &mut gradient);
    let g = scene.gravity();
    let weight: f64 = scene.nodes().iter().map(|n| n.mass * g.norm()).sum();
    let springs: f64 = scene.springs().iter().map(|s| s.stiffness * s.rest_length).sum();
    let scale = weight.max(springs).max(f64::MIN_POSITIVE);
    scene.free_nodes().iter().all(|&n| (g * scene.mass(n) - gradient[n]).norm() <= 1e-9 * scale)
}

/// Runs `integrator` on `scene` from `initial` (the scene's initial state if `None`).
pub fn run<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    initial: Option<&State<D>>,
    options: &RunOptions,
) -> Result<RunResult<D>, Error> {
    run_observed(scene, integrator, initial, options, &mut |_, _| {})
}

/// [`run`], calling `progress(steps done, steps at most)` every 4096 steps (a progress bar).
pub fn run_observed<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    initial: Option<&State<D>>,
    options: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunResult<D>, Error> {
    run_inner(scene, integrator, initial, options, progress, None)
}

/// [`run`], calling `probe(positions)` with the initial positions and after every accepted
/// step (the samples of [`RunResult::time`]): what a metric that needs more than the
/// energies records (e.g. a modal coordinate, [`crate::physics::modal::Mode::coordinate`]) without
/// keeping whole trajectories. The probe's time is left out of [`RunResult::wall_s`] and
/// [`RunResult::cpu_s`].
pub fn run_probed<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    initial: Option<&State<D>>,
    options: &RunOptions,
    probe: &mut dyn FnMut(&[Vector<D>]),
) -> Result<RunResult<D>, Error> {
    run_inner(
        scene,
        integrator,
        initial,
        options,
        &mut |_, _| {},
        Some(&mut |x: &[Vector<D>]| {
            probe(x);
            true
        }),
    )
}

/// [`run_probed`] whose probe may end the run: when `probe(positions)` returns false after
/// a step, the run stops there as if that sample were its horizon ([`Outcome::Horizon`],
/// or [`Outcome::Rest`] if the rest rule holds by then). What the reference uses to stop
/// where it stops being trustworthy (`crate::sweep`, `reference_agreement`). The probe's
/// answer at the initial sample is ignored.
pub fn run_probed_until<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    initial: Option<&State<D>>,
    options: &RunOptions,
    probe: &mut dyn FnMut(&[Vector<D>]) -> bool,
) -> Result<RunResult<D>, Error> {
    run_inner(scene, integrator, initial, options, &mut |_, _| {}, Some(probe))
}

/// A per-sample callback of [`run_probed_until`]: false ends the run after this sample.
type Probe<'a, const D: usize> = &'a mut dyn FnMut(&[Vector<D>]) -> bool;

fn run_inner<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    initial: Option<&State<D>>,
    options: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
    mut probe: Option<Probe<'_, D>>,
) -> Result<RunResult<D>, Error> {
    let dt = integrator.time_step();
    options.check_limits(scene, dt)?;
    let mut current = initial.cloned().unwrap_or_else(|| State::initial(scene));
    StepCheck::validate(scene, &current, "initial state")?;
    let mut check = StepCheck::counting_elastic(scene, options, integrator.uses_stiffness());
    check.start_at(scene, &current);
    let mut next = current.clone();
    let record_every = options.record_every_for(dt);
    let max_steps = options.max_steps(dt) as usize;

    let mut result = RunResult {
        method: integrator.name().to_string(),
        time_step: dt,
        outcome: Outcome::Horizon,
        time_to_rest: None,
        rest_threshold_j: 0.0,
        steps: 0,
        simulated: 0.0,
        final_state: current.clone(),
        // Runs often stop at rest long before the horizon: reserve modestly, grow if needed.
        time: Vec::with_capacity(max_steps.min(100_000) + 1),
        energies: Vec::with_capacity(max_steps.min(100_000) + 1),
        frame_time: vec![0.0],
        frames: vec![current.positions.clone()],
        total_iterations: 0,
        max_residual: None,
        max_violation_m: 0.0,
        wall_s: 0.0,
        cpu_s: 0.0,
    };
    result.time.push(0.0);
    result.energies.push(Energies::of(scene, &current.positions, &current.velocities));

    if let Some(p) = probe.as_mut() {
        p(&current.positions);
    }
    let rest = RestClock::new(scene, &current, options, check.exact_potential);
    result.rest_threshold_j = rest.threshold;
    let mut books = Books {
        options,
        probe,
        probe_s: 0.0,
        rest,
        record_every,
        max_steps,
        progress,
        cpu: CpuMeter::start(),
        pause_probe: crate::parallel::is_large(scene.len().max(scene.springs().len())),
    };
    // A method that measures its input in its force pass is judged one step late, with
    // those sums: the loop then never passes over the springs itself (docs/performance.md).
    let lagged = integrator.measure_input(true);
    // A method that sums its output in its node update spares the loop its pass over the nodes.
    let summed = integrator.measure_output(true);
    let start = Instant::now();
    let ended = if lagged {
        lagged_loop(scene, integrator, &check, &mut current, &mut next, &mut result, &mut books)
    } else {
        plain_loop(scene, integrator, &check, &mut current, &mut next, &mut result, &mut books)
    };
    if lagged {
        integrator.measure_input(false);
    }
    if summed {
        integrator.measure_output(false);
    }
    ended?;
    let (probe_s, elapsed) = (books.probe_s, start.elapsed().as_secs_f64());
    result.wall_s = (elapsed - probe_s).max(0.0);
    result.cpu_s = if books.pause_probe || probe_s == 0.0 {
        books.cpu.stop()
    } else {
        books.cpu.stop_without_share(probe_s / elapsed.max(f64::MIN_POSITIVE))
    };
    if result.outcome == Outcome::Horizon && result.time_to_rest.is_some() {
        result.outcome = Outcome::Rest;
    }
    if result.frame_time.last() != Some(&result.simulated) {
        result.frame_time.push(result.simulated);
        result.frames.push(current.positions.clone());
    }
    result.final_state = current;
    Ok(result)
}

/// The run loop's bookkeeping of accepted steps, shared by [`plain_loop`] and
/// [`lagged_loop`].
struct Books<'a, 'p, const D: usize> {
    options: &'a RunOptions,
    probe: Option<Probe<'p, D>>,
    /// Time spent in the probe (s), left out of the wall time.
    probe_s: f64,
    rest: RestClock,
    record_every: usize,
    max_steps: usize,
    progress: &'a mut dyn FnMut(usize, usize),
    /// The run's CPU time (the probe left out of it, as out of the wall time).
    cpu: CpuMeter,
    /// Whether the probe is paused out of the CPU time exactly (large scenes, whose probe
    /// dwarfs two reads of the thread clock) or its share of the wall time is taken off
    /// at the end ([`CpuMeter::stop_without_share`]; small scenes).
    pause_probe: bool,
}

impl<const D: usize> Books<'_, '_, D> {
    /// The cancel poll before step `step` is taken.
    fn before(&self, step: usize) -> Result<(), Error> {
        if step.is_multiple_of(CANCEL_POLL_STEPS) {
            self.options.cancel.check("run")?;
            self.options.cancel.advance(CANCEL_POLL_STEPS);
        }
        Ok(())
    }

    /// Records step `step`, which reached `state` with `report` and `energies`, as
    /// accepted: Ok(false) when the run ends there (at rest, or the probe says so).
    fn accept(
        &mut self,
        result: &mut RunResult<D>,
        step: usize,
        state: &State<D>,
        report: &StepReport,
        energies: Energies,
    ) -> Result<bool, Error> {
        let (options, dt) = (self.options, result.time_step);
        let t = step as f64 * dt;
        result.steps = step;
        result.simulated = t;
        result.time.push(t);
        result.energies.push(energies);
        result.total_iterations += report.iterations;
        if report.iterations >= CANCEL_POLL_STEPS {
            options.cancel.check("run")?;
        }
        // Adaptive methods (the reference's step halving) may do more than estimated.
        if result.total_iterations as f64 > options.limits.max_work {
            return Err(Error::Limit {
                what: format!("work of {} at t = {t} s (iterations summed over steps)", result.method),
                estimate: format!("{:.3e} iterations so far", result.total_iterations as f64),
                limit: format!("{:.3e} (raise with --max-work, or max_work= in Python)", options.limits.max_work),
            });
        }
        // Methods without a residual report NaN; they leave `max_residual` at None.
        if report.residual.is_finite() {
            result.max_residual = Some(result.max_residual.map_or(report.residual, |m| m.max(report.residual)));
        }
        result.max_violation_m = result.max_violation_m.max(report.max_violation_m);
        let mut go_on = true;
        if let Some(p) = self.probe.as_mut() {
            let probe_start = Instant::now();
            if self.pause_probe {
                self.cpu.pause();
                go_on = p(&state.positions);
                self.cpu.resume();
            } else {
                go_on = p(&state.positions);
            }
            self.probe_s += probe_start.elapsed().as_secs_f64();
        }
        if options.record_frames && step.is_multiple_of(self.record_every) {
            result.frame_time.push(t);
            result.frames.push(state.positions.clone());
        }
        if step.is_multiple_of(4096) {
            (self.progress)(step, self.max_steps);
        }
        result.time_to_rest = self.rest.sample(t, energies.kinetic, dt);
        if result.time_to_rest.is_some() && options.stop_at_rest {
            result.outcome = Outcome::Rest;
            return Ok(false);
        }
        Ok(go_on)
    }
}

/// The run loop: each step judged as soon as it is taken ([`StepCheck::step`]); `current`
/// ends as the last accepted state.
fn plain_loop<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    check: &StepCheck,
    current: &mut State<D>,
    next: &mut State<D>,
    result: &mut RunResult<D>,
    books: &mut Books<'_, '_, D>,
) -> Result<(), Error> {
    for step in 1..=books.max_steps {
        books.before(step)?;
        match check.step(scene, integrator, current, next) {
            Ok((report, energies)) => {
                std::mem::swap(current, next);
                if !books.accept(result, step, current, &report, energies)? {
                    break;
                }
            }
            Err(reason) => {
                result.outcome = Outcome::Diverged { time: step as f64 * result.time_step, reason };
                break;
            }
        }
    }
    Ok(())
}

/// The run loop of a method that measures its input ([`Integrator::measure_input`]): the
/// state of step s is judged after step s + 1 was taken from it, with the elastic energy
/// and stretch that step's force pass measured of it (exactly the bits of
/// [`crate::physics::energy::elastic_energy`] and [`crate::physics::energy::max_stretch`], so every verdict,
/// time and energy is that of [`plain_loop`]); the last state, or one whose next step
/// failed, is measured directly. A run that ends (rest, divergence, the probe) has taken
/// one step it discards. `current` ends as the last accepted state.
fn lagged_loop<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    check: &StepCheck,
    current: &mut State<D>,
    next: &mut State<D>,
    result: &mut RunResult<D>,
    books: &mut Books<'_, '_, D>,
) -> Result<(), Error> {
    let dt = result.time_step;
    // Three states rotate: `current` the last accepted, `pending` the output of step s not
    // yet judged, `next` the output of step s + 1 (a divergence keeps `current` intact).
    let mut pending = current.clone();
    // The step judged next, its report and its output's node sums (taken at once: the next
    // step overwrites the method's).
    let mut judged: Option<(usize, StepReport, Option<NodeSums<D>>)> = None;
    for step in 1..=books.max_steps + 1 {
        let stepped = if step <= books.max_steps {
            books.before(step)?;
            let from = if judged.is_some() { &pending } else { &*current };
            Some(integrator.step(from, next))
        } else {
            None
        };
        if let Some((s, mut report, nodes)) = judged.take() {
            let sums = match &stepped {
                Some(Ok(_)) => integrator.input_sums(),
                _ => None,
            };
            match check.judge_with(scene, &pending, sums.map(|m| m.elastic_j), nodes) {
                Ok(energies) => {
                    report.max_violation_m = sums.map_or_else(
                        || crate::physics::energy::max_stretch(scene, &pending.positions),
                        |m| m.max_stretch_m,
                    );
                    let go_on = books.accept(result, s, &pending, &report, energies)?;
                    std::mem::swap(current, &mut pending);
                    if !go_on {
                        return Ok(());
                    }
                }
                Err(reason) => {
                    result.outcome = Outcome::Diverged { time: s as f64 * dt, reason };
                    return Ok(());
                }
            }
        }
        match stepped {
            None => break,
            Some(Err(e)) => {
                result.outcome =
                    Outcome::Diverged { time: step as f64 * dt, reason: Divergence::Solver(e.to_string()) };
                break;
            }
            Some(Ok(report)) => {
                judged = Some((step, report, integrator.output_sums()));
                std::mem::swap(&mut pending, next);
            }
        }
    }
    Ok(())
}

/// The diagonal of the bounding box of `positions` (m).
pub fn extent<const D: usize>(positions: &[Vector<D>]) -> f64 {
    let lo = positions.iter().fold(Vector::<D>::repeat(f64::INFINITY), |a, b| a.inf(b));
    let hi = positions.iter().fold(Vector::<D>::repeat(f64::NEG_INFINITY), |a, b| a.sup(b));
    (hi - lo).norm()
}

/// The energy scale of the blow-up bound: Σ m·|g|·(extent + 1 m) (J), with the extent
/// the diagonal of the initial bounding box and |g| at least 1 m/s²; a tenth of it is
/// the floor of the available energy (see [`StepCheck`]).
pub fn energy_scale<const D: usize>(scene: &Scene<D>) -> f64 {
    let weight: f64 = scene.nodes().iter().map(|n| n.mass).sum::<f64>() * scene.gravity().norm().max(1.0);
    weight * (extent(&scene.initial_positions()) + 1.0)
}
