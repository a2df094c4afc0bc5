//! What a sweep's runs leave for the charts, the report and its player, so that they draw
//! what the sweep computed instead of simulating it again (docs/charts.md): the motion
//! (energies and positions) over the dynamics window of the rows the dynamics charts and
//! the player show, each row's own rest shape (its static fixed point) at the dynamics
//! time step, and the reference trajectory of the row's context.
//!
//! A recording rides on its [`crate::study::sweep::SweepRow`] in memory ([`Recorded`]); it is not
//! a column of `sweep.csv` and rows compare equal whatever they carry. Rows read back from
//! a table, a resumed log or another process carry none, and the charts then make the runs
//! themselves.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::model::scene::Vector;
use crate::run::RunResult;

/// Which rows of a grid record what ([`crate::study::sweep::CellSettings::recording`]): set by
/// whoever draws the charts, before the sweep runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingSpec {
    /// Stiffness of the dynamics charts (N/m).
    pub stiffness: f64,
    /// Time step of the dynamics and rest-shape charts (s): rows at it keep their rest shape.
    pub time_step: f64,
    /// Simulated time the dynamics charts and the player show (s).
    pub seconds: f64,
    /// The (method, iterations) the dynamics charts and the player show: their rows at
    /// (`stiffness`, `time_step`) keep their motion over `seconds` — energies at every step,
    /// positions every ~10 ms of simulated time (as `run` records frames), and past rest
    /// the same integrator goes on, as a run that does not stop at rest would.
    pub shown: Vec<(String, Option<usize>)>,
    /// Whether the shown rows keep their positions too (the player's); off where they
    /// would not fit in memory ([`crate::study::sweep::SweepPlan::record`] decides).
    #[serde(default = "keep_frames")]
    pub frames: bool,
}

fn keep_frames() -> bool {
    true
}

impl RecordingSpec {
    /// Checks the window and the step.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, v) in [("recording.stiffness", self.stiffness), ("recording.time_step", self.time_step)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::parameter(name, v, "must be finite and > 0"));
            }
        }
        if !(self.seconds.is_finite() && self.seconds > 0.0) {
            return Err(Error::parameter("recording.seconds", self.seconds, "must be finite and > 0"));
        }
        Ok(())
    }
}

/// The iteration count a chart shows for `method` among the counts a sweep ran: the
/// middle one (the upper of two), else the method's study middle count; `None` for a
/// method without iterations. The charts, the player and [`RecordingSpec::shown`] use
/// this one rule unless told which counts to show.
pub fn middle_iterations(method: &str, counts: impl IntoIterator<Item = usize>) -> Option<usize> {
    let mut counts: Vec<usize> = counts.into_iter().collect();
    counts.sort_unstable();
    counts.dedup();
    // Cells with counts are of a method with iterations, registered in core or outside it.
    if let Some(&n) = counts.get(counts.len() / 2) {
        return Some(n);
    }
    let info = crate::method_info(method).ok()?;
    info.default_iterations()?;
    info.study_middle_iterations()
}

/// One recorded motion: energies at every step, positions at frame times.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Coordinates per node (2 or 3).
    pub dimension: usize,
    /// Times of the energy samples (s), from 0.
    pub time_s: Vec<f64>,
    /// Kinetic energy at those times (J).
    pub kinetic_j: Vec<f64>,
    /// Total energy minus the potential of the exact equilibrium (J).
    pub excess_j: Vec<f64>,
    /// Times of the frames (s); empty when no positions were kept.
    pub frame_time_s: Vec<f64>,
    /// Positions at those times, node by node, coordinate by coordinate (m).
    pub frames: Vec<Vec<f64>>,
    /// When the run diverged (s), if it did within the window.
    pub diverged_at_s: Option<f64>,
}

impl Trace {
    /// An empty trace of `dimension`.
    pub fn new(dimension: usize) -> Self {
        Self { dimension, ..Self::default() }
    }

    /// Appends `r`'s energy samples from time `offset` (s) on, up to `seconds` (s), the
    /// first skipped when the trace already ends where `r` starts (a continuation).
    pub fn extend<const D: usize>(&mut self, r: &RunResult<D>, offset: f64, exact_potential: f64, seconds: f64) {
        let end = seconds * (1.0 + 1e-12);
        let skip = usize::from(!self.time_s.is_empty());
        for (t, e) in r.time.iter().zip(&r.energies).skip(skip) {
            let t = offset + t;
            if t > end {
                break;
            }
            self.time_s.push(t);
            self.kinetic_j.push(e.kinetic);
            self.excess_j.push(e.total() - exact_potential);
        }
    }

    /// The last sample's time (s), 0 when empty.
    pub fn end_s(&self) -> f64 {
        self.time_s.last().copied().unwrap_or(0.0)
    }

    /// The frames as vectors of dimension `D` (empty if the trace is of another dimension).
    pub fn frames_as<const D: usize>(&self) -> Vec<Vec<Vector<D>>> {
        if self.dimension != D {
            return Vec::new();
        }
        self.frames.iter().map(|f| unflatten(f)).collect()
    }
}

/// Positions node by node, coordinate by coordinate.
pub fn flatten<const D: usize>(x: &[Vector<D>]) -> Vec<f64> {
    x.iter().flat_map(|p| p.iter().copied()).collect()
}

/// The inverse of [`flatten`].
pub fn unflatten<const D: usize>(x: &[f64]) -> Vec<Vector<D>> {
    x.chunks_exact(D).map(Vector::<D>::from_column_slice).collect()
}

/// What one row recorded.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// The row's motion from the start over the window (its run, and past its rest the same
    /// integrator continued, as a run that does not stop at rest would have gone on).
    pub motion: Option<Trace>,
    /// The row's static fixed point (its rest shape), flattened, when it converged.
    pub rest_shape: Option<Vec<f64>>,
    /// The reference trajectory at the row's time step and stiffness over the window
    /// (shared by the rows of its context).
    pub reference: Option<Arc<Trace>>,
}

/// A row's recording, if it has one: evidence attached to a row, not part of its value.
#[derive(Debug, Clone, Default)]
pub struct Recorded(pub Option<Arc<Recording>>);

impl PartialEq for Recorded {
    /// Always equal: a row read back from its table (no recording) is the same row.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Recorded {
    /// The recording, if any.
    pub fn get(&self) -> Option<&Recording> {
        self.0.as_deref()
    }

    /// The row's motion, if recorded.
    pub fn motion(&self) -> Option<&Trace> {
        self.get().and_then(|r| r.motion.as_ref())
    }

    /// The row's rest shape, if recorded.
    pub fn rest_shape(&self) -> Option<&[f64]> {
        self.get().and_then(|r| r.rest_shape.as_deref())
    }

    /// The reference trajectory of the row's context, if recorded.
    pub fn reference(&self) -> Option<&Trace> {
        self.get().and_then(|r| r.reference.as_deref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_middle_count_is_the_upper_of_two_and_none_without_iterations() {
        assert_eq!(middle_iterations("xpbd", [1, 100, 20, 20]), Some(20));
        assert_eq!(middle_iterations("xpbd", [1, 2]), Some(2));
        assert_eq!(middle_iterations("symplectic-euler", []), None);
        // No counts run: the study's middle count.
        assert_eq!(middle_iterations("xpbd", []), crate::method_info("xpbd").unwrap().study_middle_iterations());
    }

    #[test]
    fn flatten_and_unflatten_are_inverse() {
        let x = vec![Vector::<3>::new(1.0, 2.0, 3.0), Vector::<3>::new(-4.0, 5.0, 0.5)];
        assert_eq!(unflatten::<3>(&flatten(&x)), x);
    }
}
