//! The model layer: what is simulated. Scenes and their builders (rope, cloth, block,
//! mesh), scene specs (`cloth:nx=20`), the user files they are read from, units and the
//! resource [`limits::Limits`] a scene is checked against. Depends only on the base
//! modules (`error`) — except `spec`'s damping ratio, which asks
//! [`crate::physics::modal`] for the Rayleigh coefficient.

pub mod builders;
pub mod input;
pub mod limits;
pub mod mesh;
pub mod scene;
pub mod spec;
pub mod units;
