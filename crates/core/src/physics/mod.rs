//! The physics layer: what the methods compute with. Spring energies, gradients and
//! Hessians, the block sparse systems, the stiffness spectrum, the exact static
//! equilibrium and the modal analysis. Uses the model layer and the base modules
//! (`error`, [`crate::parallel`], [`crate::cpu`]). [`blocks::Footprint`] (the sparse
//! factors' sizes) lives here, so the equilibrium's memory check and the methods'
//! resource estimates share it without an upward edge.

pub mod blocks;
pub mod energy;
pub mod equilibrium;
pub(crate) mod gather;
pub mod linsys;
pub mod modal;
pub(crate) mod ordering;
pub(crate) mod simplicial;
pub mod spectrum;
pub(crate) mod split;
