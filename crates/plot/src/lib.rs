//! # fairl-plot
//!
//! fairl's SVG pictures, below every crate that draws: [`lines`] (line plots, for benchmarks,
//! sweep reports and curves), [`palette`] (the colours every plot shares) and [`reward`] (a run's
//! `reward.svg`, which `fairl train`, `fairl plot` and the Python module write). The sweep
//! harness, the clinical pipeline and the bindings depend on it, not on each other.

#![warn(missing_docs)]

pub mod lines;
pub mod palette;
pub mod reward;

pub use lines::{line_plot, Scale, Series};
pub use palette::{viridis, PALETTE};
