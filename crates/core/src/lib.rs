//! springbench core: mass-spring scenes, their energies, the integrators used in
//! physics-based animation, exact references, run loops, metrics and sweeps.
//!
//! Everything here is pure computation: no printing, no files, no command line. Scenes
//! are plain data ([`Scene`]), a [`State`] is positions and velocities, an
//! [`Integrator`] advances a state by one time step, and [`run::run`] owns the loop.
//! Units are SI throughout (m, kg, s, N, J), y is up.
//!
//! The modules are layered, each folder using only the ones before it (the exceptions
//! are listed in `docs/ARCHITECTURE.md`): the base modules `error`, [`cancel`], [`cpu`]
//! and [`parallel`]; [`model`] (scenes, builders, specs, limits); [`physics`] (energies,
//! linear systems, equilibrium, modes); [`method`] (the integrators); [`run`](mod@run) (the run
//! loop, simulations, custom methods, metrics); [`study`] (sweeps, stability maps,
//! convergence, conclusions). The old flat module paths (`springbench_core::sweep`, …)
//! are re-exported below.
#![warn(missing_docs)]
// Node loops index several parallel arrays (positions, velocities, masses) by node:
// an index reads like the equations; iterator chains would not.
#![allow(clippy::needless_range_loop)]

pub mod cancel;
pub mod cpu;
mod error;
pub mod method;
pub mod model;
pub mod parallel;
pub mod physics;
pub mod run;
pub mod study;

// The old flat paths (`springbench_core::scene::Scene`, …) kept for the CLI, Python,
// tests and examples; inside core the layered paths are used.
pub use model::{builders, input, mesh, scene, spec, units};
pub use physics::{blocks, energy, equilibrium, linsys, modal, spectrum};
pub use run::{custom, fixed_point, metrics, simulation};
pub use study::sweep::recording;
pub use study::{advise, analysis, animation, conclusions, convergence, estimate, stability, suite, sweep};

pub use analysis::{AccuracyMeasure, CostMeasure};
pub use builders::{Block, Cloth, ClothPins};
pub use cancel::Cancel;
pub use custom::{CustomMethod, Method, Methods};
pub use equilibrium::{Equilibrium, EquilibriumOptions, equilibrium};
pub use error::{Error, SceneError};
pub use mesh::{Mesh, MeshMass, MeshPins, ObjMesh};
pub use method::{
    DampingSupport, Footprint, Integrator, MethodInfo, MethodOptions, OptionInfo, OptionValue, Resources, Role,
    StepReport, build_integrator, iterations_in_effect, method_info, methods, set_iterations, study_methods,
};
pub use run::{Divergence, Limits, Outcome, OutcomeKind, RunOptions, RunResult, StepCheck, run};
pub use scene::{AnyScene, Node, Rayleigh, Rope, Scene, Spring, State, Vector};
pub use simulation::{simulate, simulate_integrator};
