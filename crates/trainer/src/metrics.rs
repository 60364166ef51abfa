//! Per-epoch records and the ground-truth metrics (SPEC section 3).

use std::io::Write;
use std::path::Path;

use fairl_mdp::{metrics, Mdp};
use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::output::write_atomic;

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based epoch.
    pub epoch: usize,
    pub train_nll: f64,
    /// Mean NLL of the held-out trajectories (NaN, `null` in a checkpoint's JSON, without a
    /// validation set).
    #[serde(deserialize_with = "crate::output::nan_if_null")]
    pub valid_nll: f64,
    /// Wall-clock seconds of this epoch's optimisation (not of its evaluation).
    pub seconds: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pearson: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evd: Option<f64>,
}

/// Ground-truth metrics of a learned reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub pearson: f64,
    /// None when not computed (`train.evd = false`).
    pub evd: Option<f64>,
}

/// Pearson correlation and (when `with_evd`) expected value difference of `learned` against
/// `truth` on `mdp`. The EVD solves two MDPs; the correlation is a single pass.
pub fn ground_truth(mdp: &Mdp, truth: &[f64], learned: &[f32], with_evd: bool) -> GroundTruth {
    let learned: Vec<f64> = learned.iter().map(|&r| r as f64).collect();
    GroundTruth {
        pearson: metrics::pearson(truth, &learned),
        evd: with_evd.then(|| metrics::expected_value_difference(mdp, truth, &learned)),
    }
}

/// Writes `metrics.csv` from the whole history (atomically, so it always matches a state).
pub fn write_metrics(
    path: &Path,
    history: &[EpochRecord],
    with_truth: bool,
) -> Result<(), TrainError> {
    let mut out = Vec::new();
    let header = if with_truth {
        "epoch,train_nll,valid_nll,seconds,pearson,evd\n"
    } else {
        "epoch,train_nll,valid_nll,seconds\n"
    };
    out.extend_from_slice(header.as_bytes());
    for r in history {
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
    write_atomic(path, &out)
}
