//! Figures: a small description model (figure → panels → series), the paper's Fig 3–6 and the
//! generic run/sweep layouts built from it, and PNG/SVG rendering with plotters. A crate of its
//! own (plotters, image and the embedded font) for `hsc-sim`, `hsc-log plot` and `hsc-trial
//! report`; nothing else links it.
//!
//! - [`model`]: `Figure`, `Panel`, `Series` (pure data; tests inspect layouts without pixels).
//! - [`layouts`]: which series go in which panel for each figure.
//! - [`render`]: plotters drawing and the embedded font.

#![warn(missing_docs)]

pub mod layouts;
pub mod model;
pub mod render;

pub use model::{Figure, Panel, Series};
pub use render::{FigureError, write_png_and_svg};
