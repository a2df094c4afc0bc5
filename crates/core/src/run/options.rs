//! What a run is asked to do ([`RunOptions`]) and the checks of its size before anything
//! is built: steps, memory and work against the [`Limits`].

use crate::cancel::Cancel;
use crate::error::{Error, positive};
use crate::model::limits::Limits;
use crate::model::scene::Scene;
use crate::physics::energy::Energies;

/// Options of a run. Every field's doc gives its default and unit.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Simulated time limit (s, default 60).
    pub horizon: f64,
    /// Kinetic energy below which the scene may be at rest (J): `None` (the default) is
    /// the scene's own threshold, [`scene_rest_threshold`](super::scene_rest_threshold) (min(1e-3 J × S/S_rope, 2 % of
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
    /// ignore k, nothing pinned) and the choice of 10 are in [`StepCheck`](super::StepCheck)'s docs.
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

    pub(super) fn record_every_for(&self, dt: f64) -> usize {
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
