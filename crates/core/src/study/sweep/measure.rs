//! How a cell's run becomes its row ([`run_cell_timed`]): the run, sampled against the
//! reference, then its metrics ([`row_from_run`], which the contexts' reference rows use
//! too). Uses the contexts, the rows and the timing.

use std::sync::Arc;

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::Vector;
use crate::run::custom::Methods;
use crate::run::fixed_point::{self, FixedPointOptions};
use crate::run::metrics::{Peak, TrajectoryError, finite, mean_period, modal_decay, shape_error};
use crate::run::{Outcome, OutcomeKind, RunOptions, RunResult, run_probed};
use crate::study::sweep::recording::{Recorded, Recording, Trace, flatten};

use super::context::{Context, Prepared, PreparedContext, run_recording};
use super::grid::{Cell, REFERENCE};
use super::row::{SweepRow, Timing, ek_peaks, loss};
use super::timing::timed_wall;

/// [`run_cell`], timing a short run repeatedly ([`timed_wall`]) only if `repeat`
/// (a local plan times its short rows afterwards instead, in [`retime_short_rows`]).
pub(crate) fn run_cell_timed(
    ctx: &PreparedContext,
    cell: &Cell,
    methods: &Methods,
    repeat: bool,
) -> Result<SweepRow, Error> {
    match &ctx.0 {
        Prepared::Planar(c) => row(c, cell, methods, repeat),
        Prepared::Spatial(c) => row(c, cell, methods, repeat),
    }
}

fn row<const D: usize>(ctx: &Context<D>, cell: &Cell, methods: &Methods, repeat: bool) -> Result<SweepRow, Error> {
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
