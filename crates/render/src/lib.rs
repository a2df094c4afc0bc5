//! springbench's drawing and encoding: what turns core's computed runs into images.
//!
//! [`animation`] draws the panels of an animation (core's [`springbench_core::animation`]
//! computes their runs) and encodes them as an animated GIF or PNG; [`font`] is the
//! bundled DejaVu Sans every drawing uses. The CLI and the Python module call this crate;
//! core itself has no image, font or encoder dependency. Everything is deterministic: the
//! same inputs give the same bytes.
#![warn(missing_docs)]

pub mod animation;
pub mod font;
