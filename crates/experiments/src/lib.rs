//! # fairl-experiments
//!
//! The experiment harness around the trainer: [`sweep`] (grids of runs over any config keys,
//! resumable, parallel, sharded, with reports), [`mod@bench`] (seconds per iteration, per step and
//! per extraction, shared with the criterion benches), [`plot`] (SVG line plots and the shared
//! palettes) and [`reward_plot`] (a run's `reward.svg`). Nothing in `fairl-trainer` depends on
//! it: a change of a report or a plot rebuilds and retests only this crate and its users.

#![warn(missing_docs)]

pub mod bench;
pub mod plot;
pub mod reward_plot;
pub mod sweep;
