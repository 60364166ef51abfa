//! Per-epoch records and the ground-truth metrics (docs/method.md, "Metrics").

use std::io::Write;
use std::path::Path;

use fairl_mdp::trip_metrics::trip_value_difference;
use fairl_mdp::{metrics, Mdp};
use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::output::write_atomic;

/// The per-epoch records of a run directory, one row per epoch ([`EpochRecord`]).
pub const METRICS_FILE: &str = "metrics.csv";

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based epoch.
    pub epoch: usize,
    /// Mean training NLL seen during the epoch's optimisation, each minibatch scored with the
    /// parameters before its step ([`crate::method::Method::train_epoch`]).
    pub train_nll: f64,
    /// Mean NLL of the held-out trajectories (NaN, `null` in a checkpoint's JSON, without a
    /// validation set).
    #[serde(deserialize_with = "crate::output::nan_if_null")]
    pub valid_nll: f64,
    /// Wall-clock seconds of this epoch's optimisation (not of its evaluation).
    pub seconds: f64,
    /// Pearson correlation of the extracted reward with the ground truth, on the epochs that
    /// `train.ground_truth_every` selects; absent on the others and without a ground truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pearson: Option<f64>,
    /// Expected value difference from the ground truth, on the same epochs when `train.evd` is on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evd: Option<f64>,
}

/// Ground-truth metrics of a learned reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Pearson correlation of the learned reward with the true one over every state.
    pub pearson: f64,
    /// None when not computed (`train.evd = false`).
    pub evd: Option<f64>,
}

/// Pearson correlation and (when `with_evd`) expected value difference of `learned` against
/// `truth` on `mdp`. The EVD solves two MDPs; the correlation is a single pass. With `goals`
/// (the trips' destinations and their counts,
/// [`fairl_mdp::Demonstrations::goal_trips`]) the EVD is the trips' own,
/// toward each destination ([`fairl_mdp::trip_metrics`]), two solves and an evaluation per
/// destination.
pub fn ground_truth(
    mdp: &Mdp,
    truth: &[f64],
    learned: &[f32],
    with_evd: bool,
    goals: &[(u32, usize)],
) -> GroundTruth {
    let learned: Vec<f64> = learned.iter().map(|&r| r as f64).collect();
    let evd = || {
        if goals.is_empty() {
            metrics::expected_value_difference(mdp, truth, &learned)
        } else {
            trip_value_difference(mdp, truth, &learned, goals).unwrap_or(f64::NAN)
        }
    };
    GroundTruth {
        pearson: metrics::pearson(truth, &learned),
        evd: with_evd.then(evd),
    }
}

/// The header of `metrics.csv`.
fn header(with_truth: bool) -> &'static str {
    if with_truth {
        "epoch,train_nll,valid_nll,seconds,pearson,evd\n"
    } else {
        "epoch,train_nll,valid_nll,seconds\n"
    }
}

/// Appends `records` to `metrics.csv` (with its header when the file is new) and syncs it.
///
/// The training loop appends the epochs since the last checkpoint just before writing the next
/// checkpoint, so the file always holds at least the epochs of the newest checkpoint; a crash in
/// between leaves extra rows, which [`truncate_metrics`] removes on resume. Each checkpoint thus
/// writes only its own epochs, not the whole history.
pub fn append_metrics(
    path: &Path,
    records: &[EpochRecord],
    with_truth: bool,
) -> Result<(), TrainError> {
    let io = |e| TrainError::io(path, e);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io)?;
    let mut out = Vec::new();
    if file.metadata().map_err(io)?.len() == 0 {
        out.extend_from_slice(header(with_truth).as_bytes());
    }
    for r in records {
        write!(
            out,
            "{},{},{},{}",
            r.epoch, r.train_nll, r.valid_nll, r.seconds
        )
        .expect("vec write");
        if with_truth {
            let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
            write!(out, ",{},{}", opt(r.pearson), opt(r.evd)).expect("vec write");
        }
        out.push(b'\n');
    }
    file.write_all(&out).map_err(io)?;
    file.sync_data().map_err(io)
}

/// Cuts `metrics.csv` back to the epochs up to `epoch` (those of the checkpoint a run resumes
/// from), atomically. A missing file stays missing: the resumed epochs start a new one.
pub fn truncate_metrics(path: &Path, epoch: usize) -> Result<(), TrainError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(TrainError::io(path, e)),
    };
    let mut kept = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        let row_epoch = line.split(',').next().and_then(|f| f.parse::<usize>().ok());
        // The header, and complete rows of the checkpoint's epochs (a torn last line goes).
        if i == 0 || row_epoch.is_some_and(|e| e <= epoch) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    if kept.len() != text.len() {
        write_atomic(path, kept.as_bytes())?;
    }
    Ok(())
}
