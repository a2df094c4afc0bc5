//! A row of `sweep.csv` ([`SweepRow`]) and how a cell's run becomes one: the run,
//! sampled against the reference, then its metrics.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::Vector;
use crate::run::custom::Methods;
use crate::run::fixed_point::{self, FixedPointOptions, FixedPointStatus};
use crate::run::metrics::{
    DecayWindow, Peak, TrajectoryError, energy_loss_per_oscillation, finite, mean_period, modal_decay, peaks,
    shape_error,
};
use crate::run::{Divergence, Outcome, OutcomeKind, RunOptions, RunResult, run_probed};
use crate::study::sweep::recording::{Recorded, Recording, Trace, flatten};

use super::context::{Context, run_recording};
use super::grid::Cell;
use super::grid::REFERENCE;
use super::timing::{Timing, timed_wall};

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

pub(super) fn row<const D: usize>(
    ctx: &Context<D>,
    cell: &Cell,
    methods: &Methods,
    repeat: bool,
) -> Result<SweepRow, Error> {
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
    let options = methods.iteration_options(&cell.method, cell.iterations)?;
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
pub(super) fn row_from_run<const D: usize>(
    ctx: &Context<D>,
    cell: &Cell,
    methods: &Methods,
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
