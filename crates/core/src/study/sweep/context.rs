//! The contexts cells are compared with ([`ContextSpec`] → [`compute_context`] →
//! [`SweepContext`] → [`PreparedContext`]): the exact equilibrium, the study's base
//! solution, the lowest mode and the `reference` trajectories.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::{MethodOptions, build_integrator};
use crate::model::scene::{AnyScene, Scene, State, Vector};
use crate::physics::energy::{elastic_energy, gravity_energy};
use crate::physics::modal::{Mode, Solver, modal_analysis};
use crate::run::custom::Methods;
use crate::run::metrics::{Peak, mean_period};
use crate::run::{Outcome, RestClock, RunOptions, RunResult, run, run_probed_until};
use crate::study::sweep::recording::Trace;

use super::grid::{Cell, CellSettings, REFERENCE};
use super::row::{SweepRow, ek_peaks, loss, options_for, row_from_run};
use super::timing::Timing;

/// What one context is computed from: a scene and the grid's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextSpec {
    /// Position among the plan's contexts ([`Cell::context`]).
    pub index: usize,
    /// The stiffness applied to every spring (N/m).
    pub stiffness: f64,
    /// Nodes of the scene.
    pub nodes: usize,
    /// The scene's name (the `scene` column).
    pub name: String,
    /// The scene as a scene file (TOML, which reads back bit for bit), stiffness applied.
    pub scene: String,
    /// The grid's settings.
    pub settings: CellSettings,
}

/// The reference trajectory's metrics at one time step (sampled at that step, so that
/// sampling errors cancel in the comparison).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceData {
    /// The time step the reference is sampled at (s).
    pub time_step: f64,
    /// Its first Ek maximum.
    pub first_peak: Option<Peak>,
    /// Its Ek period over the window (s).
    pub period: Option<f64>,
    /// Its energy loss per oscillation.
    pub loss: Option<f64>,
    /// Its positions at every sample t_k = k·dt over the window (k = 0..=K), flattened
    /// sample by sample, node by node, coordinate by coordinate (m): what the rows'
    /// `trajectory_error_*` columns compare with, on the fly, as each cell runs. Stored
    /// once per context and time step: (K + 1) × nodes × dimension numbers, checked against
    /// [`Limits::max_memory`](crate::model::limits::Limits::max_memory) before the sweep starts. Empty in contexts written before it
    /// existed (their trajectory columns are then empty).
    #[serde(default)]
    pub positions: Vec<f64>,
    /// Its kinetic energy at every sample (J), kept only at the time step and stiffness
    /// of [`CellSettings::recording`] (the dynamics charts' reference curve); else empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kinetic_j: Vec<f64>,
    /// Its total energy minus the exact equilibrium's potential at every sample (J), kept
    /// as [`ReferenceData::kinetic_j`] is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub excess_j: Vec<f64>,
}

/// A computed context: what every row of one (stiffness, scene) is compared with.
/// Serialisable, so that it is computed once and sent to whoever runs the cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepContext {
    /// What it was computed from.
    pub spec: ContextSpec,
    /// The exact equilibrium, node by node (m).
    pub exact: Vec<Vec<f64>>,
    /// The potential energy of the exact equilibrium (J).
    pub exact_potential: f64,
    /// The study's base solution, when asked for and at rest (m).
    pub base: Option<Vec<Vec<f64>>>,
    /// The reference's metrics at each of the grid's time steps.
    pub references: Vec<ReferenceData>,
    /// The `reference` rows, one per time step, when the grid has them
    /// ([`CellSettings::reference_rows`]): the reference trajectory sampled at that step
    /// over the reference window.
    #[serde(default)]
    pub reference_rows: Vec<SweepRow>,
    /// The lowest vibration mode about the exact equilibrium, if the modal analysis has one
    /// (it refuses scenes without pins or with an unstable equilibrium: the modal columns are
    /// then empty).
    #[serde(default)]
    pub mode1: Option<ModalData>,
}

/// The lowest mode of a context ([`crate::modal`]), as plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModalData {
    /// Angular frequency ω₁ (rad/s).
    pub omega: f64,
    /// Mass-normalised shape φ₁, node by node (m/√kg).
    pub shape: Vec<Vec<f64>>,
    /// Target damping ratio of the mode (1).
    pub target_damping_ratio: f64,
}

/// A [`SweepContext`] made ready to run cells: scene parsed, positions as vectors.
pub struct PreparedContext(pub(super) Prepared);

pub(super) enum Prepared {
    Planar(Context<2>),
    Spatial(Context<3>),
}

pub(super) struct Context<const D: usize> {
    pub(super) index: usize,
    pub(super) settings: CellSettings,
    pub(super) scene: Scene<D>,
    pub(super) exact: Vec<Vector<D>>,
    pub(super) exact_potential: f64,
    pub(super) base: Option<Vec<Vector<D>>>,
    pub(super) references: Vec<ReferenceData>,
    pub(super) reference_rows: Vec<SweepRow>,
    /// The lowest mode and its target damping ratio.
    pub(super) mode1: Option<(Mode<D>, f64)>,
    /// The reference trajectory recorded for the charts ([`CellSettings::recording`]),
    /// shared by the rows that record their motion.
    pub(super) reference_trace: Option<Arc<Trace>>,
}

impl<const D: usize> Context<D> {
    /// The row of `cell` computed with the context (a `reference` row), if any.
    pub(super) fn precomputed(&self, cell: &Cell) -> Option<&SweepRow> {
        if cell.method != REFERENCE {
            return None;
        }
        self.reference_rows.iter().find(|r| r.time_step_s == cell.time_step)
    }
}

impl PreparedContext {
    pub(super) fn has_precomputed(&self, cell: &Cell) -> bool {
        match &self.0 {
            Prepared::Planar(c) => c.precomputed(cell).is_some(),
            Prepared::Spatial(c) => c.precomputed(cell).is_some(),
        }
    }
}

pub(super) fn to_lists<const D: usize>(x: &[Vector<D>]) -> Vec<Vec<f64>> {
    x.iter().map(|p| p.iter().copied().collect()).collect()
}

pub(super) fn to_vectors<const D: usize>(field: &str, x: &[Vec<f64>], nodes: usize) -> Result<Vec<Vector<D>>, Error> {
    if x.len() != nodes || x.iter().any(|p| p.len() != D) {
        return Err(Error::parameter(
            field,
            format!("{} positions", x.len()),
            format!("expected {nodes} of {D} coordinates"),
        ));
    }
    Ok(x.iter().map(|p| Vector::<D>::from_column_slice(p)).collect())
}

/// The reference trajectory of `references` recorded for the charts: at the recording's
/// time step, in a context at its stiffness, over its window, with frames every ~10 ms of
/// simulated time (as `run` records them); `None` when the context records none.
pub(super) fn reference_trace<const D: usize>(
    spec: &ContextSpec,
    references: &[ReferenceData],
    nodes: usize,
) -> Option<Arc<Trace>> {
    let rec = spec.settings.recording.as_ref()?;
    if spec.stiffness != rec.stiffness {
        return None;
    }
    let data = references.iter().find(|r| r.time_step == rec.time_step && !r.kinetic_j.is_empty())?;
    let dt = data.time_step;
    let per_sample = nodes * D;
    let end = rec.seconds * (1.0 + 1e-12);
    let every = ((0.01 / dt).round() as usize).max(1);
    let mut trace = Trace::new(D);
    for (k, (kinetic, excess)) in data.kinetic_j.iter().zip(&data.excess_j).enumerate() {
        let time = k as f64 * dt;
        if time > end {
            break;
        }
        trace.time_s.push(time);
        trace.kinetic_j.push(*kinetic);
        trace.excess_j.push(*excess);
        if k % every == 0
            && let Some(x) = data.positions.get(k * per_sample..(k + 1) * per_sample)
        {
            trace.frame_time_s.push(time);
            trace.frames.push(x.to_vec());
        }
    }
    Some(Arc::new(trace))
}

impl SweepContext {
    /// Parses the scene and checks the positions against it.
    pub fn prepare(&self) -> Result<PreparedContext, Error> {
        fn typed<const D: usize>(c: &SweepContext, scene: Scene<D>) -> Result<Context<D>, Error> {
            let n = scene.len();
            Ok(Context {
                index: c.spec.index,
                settings: c.spec.settings.clone(),
                exact: to_vectors("context.exact", &c.exact, n)?,
                base: c.base.as_ref().map(|b| to_vectors("context.base", b, n)).transpose()?,
                exact_potential: c.exact_potential,
                references: c.references.clone(),
                reference_rows: c.reference_rows.clone(),
                reference_trace: reference_trace::<D>(&c.spec, &c.references, n),
                mode1: c
                    .mode1
                    .as_ref()
                    .map(|m| -> Result<_, Error> {
                        let shape = to_vectors("context.mode1.shape", &m.shape, n)?;
                        Ok((Mode { omega: m.omega, shape }, m.target_damping_ratio))
                    })
                    .transpose()?,
                scene,
            })
        }
        Ok(PreparedContext(match AnyScene::from_toml_str(&self.spec.scene)? {
            AnyScene::Planar(s) => Prepared::Planar(typed(self, s)?),
            AnyScene::Spatial(s) => Prepared::Spatial(typed(self, s)?),
        }))
    }
}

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

/// A run of `integrator` from the scene's initial state, with the modal coordinate
/// q(t) = φᵀM(x(t) − x_eq) of `modal`'s mode about its equilibrium at every sample
/// (empty without a mode), and `probe(k, x)` called with every sample k's positions;
/// the run ends after a sample whose probe returns false.
pub(super) fn run_recording<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn crate::Integrator<D>,
    options: &RunOptions,
    modal: Option<(&Mode<D>, &[Vector<D>])>,
    probe: &mut dyn FnMut(usize, &[Vector<D>]) -> bool,
) -> Result<(RunResult<D>, Vec<f64>), Error> {
    let mut q = Vec::new();
    let mut k = 0;
    let r = run_probed_until(scene, integrator, None, options, &mut |x| {
        if let Some((mode, x_eq)) = modal {
            q.push(mode.coordinate(scene, x, x_eq));
        }
        let go_on = probe(k, x);
        k += 1;
        go_on
    })?;
    Ok((r, q))
}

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
