//! How a run ended ([`Outcome`], [`OutcomeKind`], [`Divergence`]) and everything it
//! recorded ([`RunResult`]): what the loop produces and the metrics read.

use serde::{Deserialize, Serialize};

use crate::model::scene::{State, Vector};
use crate::physics::energy::Energies;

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
    /// Energy above the bound of [`StepCheck`](super::StepCheck): `blow_up_factor` × the energy available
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
    /// Came to rest (see [`RunOptions::settle`](super::RunOptions::settle)).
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
    /// The rest threshold the run used (J): [`RunOptions::rest_threshold`](super::RunOptions::rest_threshold) if set, else
    /// the scene's own ([`scene_rest_threshold`](super::scene_rest_threshold)).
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
    /// Positions at each frame (only the first and last unless [`RunOptions::record_frames`](super::RunOptions::record_frames)).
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
