//! The run layer, and in this file the run loop: it owns time, recording, rest
//! detection, divergence detection and timing. Integrators only step; metrics
//! ([`metrics`]) read the recorded [`RunResult`].
//!
//! The layer runs one method on one scene: the loop (here), what it is asked to do
//! (`options.rs`: [`RunOptions`] and its checks against the limits), how it ends and what
//! it records (`outcome.rs`: [`Outcome`], [`RunResult`]), the checked step that judges
//! every step (`step_check.rs`: [`StepCheck`]), the rest rule (`rest.rs`:
//! [`scene_rest_threshold`]), [`simulation`] (a run and its summary), [`custom`] (methods
//! supplied by the caller), [`metrics`] (pure functions of a run) and [`fixed_point`] (the
//! static bias of a method, measured by running it). Every item of those files is
//! re-exported here, so `run::RunOptions` and the other paths are unchanged. It uses the
//! method, physics and model layers and the base modules; the studies use it.

pub mod custom;
pub mod fixed_point;
pub mod metrics;
pub mod simulation;

mod options;
mod outcome;
mod rest;
mod step_check;

use std::time::Instant;

use crate::cpu::CpuMeter;
use crate::error::Error;
use crate::method::{Integrator, StepReport};
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::{Energies, NodeSums};

// Limits moved to the model layer (the scene builders check against them); kept here so
// `run::Limits` and the other old paths still resolve.
// Cancel moved to the base module `cancel` (the equilibrium solver and the reference
// method poll it too); the old path still resolves.
pub use crate::cancel::Cancel;
pub use crate::model::limits::{Limits, MAX_AXIS, MAX_CELLS, MAX_JOBS, format_bytes};

pub use options::{CANCEL_POLL_STEPS, RunOptions};
pub use outcome::{Divergence, Outcome, OutcomeKind, RunResult};
pub(crate) use rest::RestClock;
pub use rest::{REST_FRACTION, STUDY_ENERGY_SCALE, STUDY_REST_THRESHOLD, scene_rest_threshold};
pub use step_check::{StepCheck, energy_scale, extent};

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
