//! The study layer: what is measured across many runs. The sweep (grid, plan, contexts,
//! rows, timing, execution; its recordings for the charts), stability maps, the
//! convergence study, the cost estimate, the canonical suite, the analysis and
//! conclusions drawn from a sweep's rows, `advise`, and the runs an animation draws
//! ([`animation`], frames only: drawing is the render crate's). Every lower layer is used
//! here; nothing below imports a study.

pub mod advise;
pub mod analysis;
pub mod animation;
pub mod conclusions;
pub mod convergence;
pub mod estimate;
pub mod stability;
pub mod suite;
pub mod sweep;
