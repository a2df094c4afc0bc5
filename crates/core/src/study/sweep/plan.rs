//! A grid expanded into contexts and cells ([`SweepPlan`]), checked before anything runs.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::{AnyScene, Scene};
use crate::run::RunOptions;
use crate::run::custom::Methods;
use crate::study::sweep::recording::RecordingSpec;

use super::context::ContextSpec;
use super::grid::REFERENCE;
use super::grid::{Cell, SweepGrid, SweepScene};
use super::row::options_for;

/// A sweep expanded: its contexts and its cells in grid order. Equal plans give equal rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepPlan {
    /// One per (stiffness, scene), in grid order.
    pub contexts: Vec<ContextSpec>,
    /// One per row, in grid order (`cells[i].index == i`).
    pub cells: Vec<Cell>,
}

impl SweepPlan {
    /// Validates the grid and expands it, on its scenes axis ([`SweepGrid::scene_axis`])
    /// or, if given, on `scene` alone (named `custom`, every spring set to each stiffness);
    /// the grid's methods are those of `methods`.
    pub fn new(grid: &SweepGrid, scene: Option<&AnyScene>, methods: &Methods) -> Result<Self, Error> {
        match scene {
            Some(s) => {
                Self::with_scenes(grid, &[SweepScene::Given { name: "custom".into(), scene: s.clone() }], methods)
            }
            None => Self::with_scenes(grid, &grid.scene_axis(), methods),
        }
    }

    /// Validates the grid and expands it on `scenes` (in place of its scenes axis), the
    /// grid's methods those of `methods`.
    pub fn with_scenes(grid: &SweepGrid, scenes: &[SweepScene], methods: &Methods) -> Result<Self, Error> {
        grid.validate(methods)?;
        if scenes.is_empty() {
            return Err(Error::parameter("scenes", "[]", "at least one scene is needed"));
        }
        let settings = grid.settings();
        let mut contexts = Vec::new();
        let mut axis = Vec::new();
        for &stiffness in &grid.stiffnesses {
            for s in scenes {
                let scene = s.at_stiffness(stiffness, &grid.limits)?;
                let nodes = match &scene {
                    AnyScene::Planar(s) => s.len(),
                    AnyScene::Spatial(s) => s.len(),
                };
                if axis.len() < scenes.len() {
                    axis.push((s.name(), nodes));
                }
                match &scene {
                    AnyScene::Planar(sc) => check_scene_runs(grid, methods, sc)?,
                    AnyScene::Spatial(sc) => check_scene_runs(grid, methods, sc)?,
                }
                contexts.push(ContextSpec {
                    index: contexts.len(),
                    stiffness,
                    nodes,
                    name: s.name(),
                    scene: scene.to_toml_string(),
                    settings: settings.clone(),
                });
            }
        }
        Ok(Self { contexts, cells: grid.cells(&axis, methods) })
    }

    /// Makes the rows record what `spec` asks for the charts (in every context's settings;
    /// [`crate::recording`]). Recording changes no row's numbers.
    pub fn record(&mut self, spec: RecordingSpec) -> Result<(), Error> {
        spec.validate()?;
        let mut spec = spec;
        // The player's positions only where they fit in a quarter of the memory limit (3
        // coordinates taken for every node); otherwise the player makes its runs (each
        // checked against the limit on its own).
        let frames = (spec.seconds / spec.time_step.max(0.01)).floor() + 2.0;
        let bytes: f64 = self
            .contexts
            .iter()
            .filter(|c| c.stiffness == spec.stiffness)
            .map(|c| spec.shown.len() as f64 * frames * (c.nodes * 3 * 8) as f64)
            .sum();
        let limit = self.contexts.first().map_or(f64::INFINITY, |c| c.settings.max_memory);
        spec.frames = spec.frames && bytes <= limit / 4.0;
        for c in &mut self.contexts {
            c.settings.recording = Some(spec.clone());
        }
        Ok(())
    }

    /// The (method, iterations) pairs the dynamics charts and the player show for this
    /// plan's cells: every method but the reference, in grid order, at its middle count
    /// ([`crate::study::sweep::recording::middle_iterations`]).
    pub fn shown_counts(&self) -> Vec<(String, Option<usize>)> {
        let mut out: Vec<(String, Option<usize>)> = Vec::new();
        for c in &self.cells {
            if c.method == REFERENCE || out.iter().any(|(m, _)| *m == c.method) {
                continue;
            }
            let counts = self.cells.iter().filter(|d| d.method == c.method).filter_map(|d| d.iterations);
            out.push((c.method.clone(), crate::study::sweep::recording::middle_iterations(&c.method, counts)));
        }
        out
    }

    /// Cell indices costliest first (a rough estimate, [`expected_cost`]): started first,
    /// no worker is left with a long run at the end.
    pub fn cost_order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.cells.len()).collect();
        order.sort_by(|&a, &b| expected_cost(&self.cells[b]).total_cmp(&expected_cost(&self.cells[a])));
        order
    }
}

/// Checks every run a sweep makes on `scene` (one stiffness of one scene) against the
/// grid's limits before any starts: each (method, iterations, time step) cell (memory
/// with the factors' fill-in and option-sized buffers, work), the context's exact
/// equilibrium, study base run and reference trajectory.
pub(super) fn check_scene_runs<const D: usize>(
    grid: &SweepGrid,
    methods: &Methods,
    scene: &Scene<D>,
) -> Result<(), Error> {
    let footprint = crate::method::Footprint::new(scene);
    let options = grid.run_options();
    crate::physics::equilibrium::check_equilibrium_memory(&footprint, &grid.limits)?;
    for cell in grid.cells(&[(String::new(), scene.len())], methods) {
        if cell.stiffness != grid.stiffnesses[0] {
            break; // the same checks at every stiffness but the reference's (below)
        }
        let method_options = methods.iteration_options(&cell.method, cell.iterations)?;
        methods.check_run(&options, &footprint, &cell.method, cell.time_step, &method_options)?;
    }
    if grid.study_base {
        options.check_method_on(&footprint, "backward-euler", 0.001, &options_for("backward-euler", Some(5))?)?;
    }
    if grid.reference_window > 0.0 {
        let window = RunOptions { horizon: grid.reference_window, stop_at_rest: false, ..grid.run_options() };
        let finest = grid.time_steps.iter().copied().fold(f64::INFINITY, f64::min);
        window.check_method_on(&footprint, REFERENCE, finest, &MethodOptions::new())?;
        grid.limits.check_memory(
            &format!(
                "reference trajectory kept for trajectory_error_* (reference_window {} s at time steps {:?} s; \
                 shorten --reference-window)",
                grid.reference_window, grid.time_steps
            ),
            reference_positions_bytes(scene, grid.reference_window, &grid.time_steps),
        )?;
    }
    Ok(())
}

/// Bytes of the reference positions a context keeps ([`ReferenceData::positions`](super::ReferenceData::positions)): every
/// sample of the window at every time step, nodes × dimension doubles each (m).
pub fn reference_positions_bytes<const D: usize>(scene: &Scene<D>, window: f64, time_steps: &[f64]) -> f64 {
    let options = RunOptions { horizon: window, ..RunOptions::default() };
    let samples: f64 = time_steps.iter().map(|&dt| options.max_steps(dt) + 1.0).sum();
    samples * (scene.len() * D * 8) as f64
}

/// A rough relative cost of a cell, for scheduling only: steps × iterations, and for the
/// reference its internal RK4 steps (dt·ω̂/accuracy per step).
pub fn expected_cost(cell: &Cell) -> f64 {
    let steps = 1.0 / cell.time_step;
    if cell.method == "reference" {
        // ω̂ ≈ 2√(k/m) for a chain of 0.1 kg nodes; accuracy 0.02 (the default).
        steps * (cell.time_step * 2.0 * (cell.stiffness / 0.1).sqrt() / 0.02).max(1.0) * 4.0
    } else {
        steps * cell.iterations.unwrap_or(1) as f64
    }
}
