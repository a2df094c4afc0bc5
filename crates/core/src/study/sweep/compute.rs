//! Computing a context ([`compute_context`]): the exact equilibrium, the study's base
//! solution, the lowest mode, the reference runs and the `reference` rows made from them.
//! The top of the row stages: uses the contexts, the rows and the measuring of a run.

use crate::error::Error;
use crate::method::{MethodOptions, build_integrator};
use crate::model::scene::{AnyScene, Scene, State, Vector};
use crate::physics::energy::{elastic_energy, gravity_energy};
use crate::physics::modal::{Mode, Solver, modal_analysis};
use crate::run::custom::Methods;
use crate::run::metrics::mean_period;
use crate::run::{Outcome, RestClock, RunOptions, RunResult, run};

use super::context::{
    Context, ContextSpec, ModalData, ReferenceData, SweepContext, run_recording, to_lists, to_vectors,
};
use super::grid::{Cell, CellSettings, REFERENCE};
use super::measure::row_from_run;
use super::row::{Timing, ek_peaks, loss, options_for};

/// The reference trajectory over the reference window, sampled at each of the grid's
/// time steps (in their order). One run serves every time step that is a whole multiple
/// of the smallest (and whose window is a whole number of its steps): the trajectory at
/// the smallest step with the internal RK4 step that divides it, every m-th sample taken
/// for a step m times larger — one trajectory per (scene, stiffness) instead of one per
/// time step, and the same trajectory behind every time step's metrics. Other steps get
/// runs of their own. The shared run's wall time is given to each sampling. Each comes
/// with its modal coordinate and its positions (flattened, [`ReferenceData::positions`])
/// at every sample.
pub(super) fn reference_runs<const D: usize>(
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
pub(super) type ReferenceRun<const D: usize> = (RunResult<D>, Vec<f64>, Vec<f64>);

/// The lowest mode of `scene` about `exact` and its target damping ratio, `None` if the
/// modal analysis refuses the scene (no pins, or K not positive definite there).
pub(super) fn lowest_mode<const D: usize>(scene: &Scene<D>, exact: &[Vector<D>]) -> Option<(Mode<D>, f64)> {
    let mode = modal_analysis(scene, exact, 1, Solver::Auto).ok()?.modes.into_iter().next()?;
    let target = crate::physics::modal::target_damping_ratio(scene, &mode, exact);
    Some((mode, target))
}

/// `fine` seen every `m`-th step: the run at step `dt` = m × fine's step would have taken
/// the same states (the same internal RK4 steps), so its samples are these; times are
/// recomputed as `step × dt`, as a run at `dt` computes them, and the rest rule is
/// applied to the samples as a run at `dt` applies it.
pub(super) fn sampled<const D: usize>(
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
                let registry = Methods::builtin();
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
