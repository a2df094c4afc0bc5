//! Sweeps: a grid of methods × iterations × time steps × stiffnesses × scenes (builder
//! specs such as `cloth:nx=20,ny=20`, or rope sizes), run in parallel, rows in a deterministic order that does not depend on the thread count.
//!
//! A grid expands to a [`SweepPlan`]: independent [`Cell`]s (one row each) and the
//! [`ContextSpec`]s they are compared with, one per (stiffness, scene): the exact
//! equilibrium, the study's base solution (backward Euler, 5 iterations, dt = 0.001 s,
//! run to rest) and a `reference` trajectory over `reference_window`. Contexts and cells
//! are plain serialisable data, and a row depends only on its cell and its computed
//! [`SweepContext`], so whoever runs them (the rayon pool of [`run_plan`], a CLI that
//! resumes, Dask workers) gets the same rows.
//!
//! The module is split by stage, each using only the stages before it (no module
//! cycle): `grid` (the grid, its cells and settings); `row` (the row, its timing
//! columns, the run metrics shared by rows and reference rows); `context` (what cells
//! are compared with, as data); `plan` (the grid expanded); `timing` (short rows timed
//! again); `measure` (a cell's run made into its row); `compute` (computing a context,
//! its `reference` rows measured as cells are); `execution` runs plans. [`recording`] is
//! what rows keep for the charts and uses nothing of the sweep. Every public item is
//! re-exported here, so `sweep::SweepGrid` and the other paths are unchanged.

mod compute;
mod context;
mod execution;
mod grid;
mod measure;
mod plan;
pub mod recording;
mod row;
mod timing;

pub use compute::compute_context;
pub use context::{ContextSpec, ModalData, PreparedContext, ReferenceData, SweepContext};
pub use execution::{LocalRun, run_cell, run_plan, sweep, sweep_cancellable};
pub use grid::{
    Cell, CellSettings, DAMPING_REFERENCE_WINDOW, DAMPING_SCENES, GridOverrides, PRESETS, SweepGrid, SweepScene,
    split_scene_list,
};
pub(crate) use measure::run_cell_timed;
pub use plan::{SweepPlan, expected_cost, reference_positions_bytes};
pub use row::{LOSS_PERIODS, PEAK_PROMINENCE, SweepRow};
pub(crate) use timing::retime_short_rows;
pub use timing::{TIMING_BUDGET_S, TIMING_MAX_RUNS, TIMING_ROUNDS};
