//! # fairl-experiments
//!
//! The experiment harness around the trainer: [`sweep`] (grids of runs over any config keys,
//! resumable, parallel, sharded, with reports), [`mod@bench`] (seconds per iteration, per step and
//! per extraction, shared with the criterion benches); its plots are `fairl-plot`'s. Nothing but the
//! `fairl` binary depends on it: a change of a report rebuilds and retests only this crate and the
//! binary.

#![warn(missing_docs)]

pub mod bench;
pub mod sweep;
