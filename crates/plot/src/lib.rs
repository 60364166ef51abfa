//! # fairl-plot
//!
//! fairl's SVG pictures, below every crate that draws: [`lines`] (line plots, for benchmarks,
//! sweep reports and curves), [`palette`] (the colours every plot shares), [`reward`] (a run's
//! `reward.svg`, which `fairl train`, `fairl plot` and the Python module write) and [`road_map`]
//! (road segments coloured by reward, with routes). The sweep
//! harness, the clinical pipeline and the bindings depend on it, not on each other.

#![warn(missing_docs)]

pub mod lines;
pub mod palette;
pub mod reward;
pub mod road_map;

pub use lines::{line_plot, Scale, Series};
pub use palette::{viridis, PALETTE};
pub use road_map::{draw_road_map, RouteDrawing};
