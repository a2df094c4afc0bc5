//! The contexts cells are compared with ([`ContextSpec`] → `compute_context` →
//! [`SweepContext`] → [`PreparedContext`]): the exact equilibrium, the study's base
//! solution, the lowest mode and the `reference` trajectories, as data; and the run with
//! the modal coordinate ([`run_recording`]) every row and reference run is made with.
//! Computing a context is `compute.rs`. Uses the grid and the rows (the reference rows it
//! carries).

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::model::scene::{AnyScene, Scene, Vector};
use crate::physics::modal::Mode;
use crate::run::metrics::Peak;
use crate::run::{RunOptions, RunResult, run_probed_until};
use crate::study::sweep::recording::Trace;

use super::grid::{Cell, CellSettings, REFERENCE};
use super::row::SweepRow;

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
