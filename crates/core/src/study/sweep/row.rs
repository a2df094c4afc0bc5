//! A row of `sweep.csv` ([`SweepRow`]), its timing columns ([`Timing`]) and the run
//! metrics both a cell's row and the context's reference rows read (Ek peaks, energy
//! loss). Uses no other stage of the sweep: the contexts, the timing and the measuring
//! of a cell's run (`measure.rs`) use it.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::MethodOptions;
use crate::run::fixed_point::FixedPointStatus;
use crate::run::metrics::{DecayWindow, Peak, energy_loss_per_oscillation, finite, peaks};
use crate::run::{Divergence, OutcomeKind, RunResult};
use crate::study::sweep::recording::Recorded;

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
    /// q₁(t) = φ₁ᵀM(x(t) − x_eq) fitted as a damped oscillation ([`modal_decay`](crate::run::metrics::modal_decay)(crate::run::metrics::modal_decay), window in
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
    /// reference trajectory sampled at the row's time step ([`TrajectoryError`](crate::run::metrics::TrajectoryError)(crate::run::metrics::TrajectoryError),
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

/// Kinetic-energy maxima have at least this fraction of the largest as prominence.
pub const PEAK_PROMINENCE: f64 = 0.05;
/// Periods used by the energy-loss measure.
pub const LOSS_PERIODS: usize = 10;

/// Ek maxima of the first `samples` samples of a run (the prominence threshold depends on
/// the largest Ek among them, so a window must be cut before, not after, finding peaks).
pub(super) fn ek_peaks<const D: usize>(r: &RunResult<D>, samples: usize) -> Vec<Peak> {
    let ek: Vec<f64> = r.energies[..samples].iter().map(|e| e.kinetic).collect();
    peaks(&r.time[..samples], &ek, PEAK_PROMINENCE)
}

pub(super) fn loss<const D: usize>(r: &RunResult<D>, exact_potential: f64, p: &[Peak]) -> Option<f64> {
    let total: Vec<f64> = r.energies.iter().map(|e| e.total()).collect();
    energy_loss_per_oscillation(&r.time, &total, exact_potential, p, LOSS_PERIODS).and_then(finite)
}

pub(super) fn options_for(method: &str, iterations: Option<usize>) -> Result<MethodOptions, Error> {
    let mut o = MethodOptions::new();
    if let Some(n) = iterations {
        crate::method::set_iterations(method, n, &mut o)?;
    }
    Ok(o)
}

/// The wall and CPU time of one run (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Timing {
    pub(super) wall_s: f64,
    pub(super) cpu_s: f64,
}

impl Timing {
    /// Each time the smaller of the two (interference only ever adds time, to each).
    pub(super) fn min(self, other: Timing) -> Timing {
        Timing { wall_s: self.wall_s.min(other.wall_s), cpu_s: self.cpu_s.min(other.cpu_s) }
    }
}

// The row's own timing columns, set where rows are timed (timing.rs, measure.rs).
impl SweepRow {
    /// Sets the row's wall and CPU time and the costs derived from them.
    pub(super) fn set_timing(&mut self, timing: Timing) {
        let Timing { wall_s, cpu_s } = timing;
        let per_simulated = |t: f64| if self.simulated_s > 0.0 { t / self.simulated_s } else { 0.0 };
        (self.wall_per_simulated_s, self.cpu_per_simulated_s) = (per_simulated(wall_s), Some(per_simulated(cpu_s)));
        self.wall_s = wall_s;
        self.wall_per_step_s = wall_s / self.steps.max(1) as f64;
        self.cpu_s = Some(cpu_s);
    }

    /// The row's wall and CPU time (a row without `cpu_s`, from an older table, counts
    /// its wall time as CPU time: it is only re-timed where it was made).
    pub(super) fn timing(&self) -> Timing {
        Timing { wall_s: self.wall_s, cpu_s: self.cpu_s.unwrap_or(self.wall_s) }
    }
}
