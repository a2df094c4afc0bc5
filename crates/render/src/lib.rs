//! springbench's drawing and encoding: what turns core's computed runs into images.
//!
//! [`animation`] draws the panels of an animation (core's [`springbench_core::animation`]
//! computes their runs) and encodes them as an animated GIF or PNG; [`plot`] draws a
//! figure of panels, axes, legend and notes to PNG and to SVG ([`svg`]: text as glyph
//! outlines); [`font`] is the bundled DejaVu Sans every drawing uses. What a chart shows
//! and where files go are the callers' (the CLI's charts, report and player; the Python
//! module's `animate`); core itself has no image, font or encoder dependency. Everything
//! is deterministic: the same inputs give the same bytes.
#![warn(missing_docs)]

pub mod animation;
pub mod font;
pub mod plot;
pub mod svg;
