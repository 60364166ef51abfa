//! The files of a finished run: reward, value, Q, summary.

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use fairl_model::Extraction;
use serde::{Deserialize, Serialize};

use crate::error::TrainError;

/// Writes `bytes` to `path` atomically (temporary file, sync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    Ok(fairl_mdp::io::write_atomic(path, bytes)?)
}

/// `reward.csv`, `value.csv` and (when `with_q`) `q.csv` of an extraction.
pub fn write_extraction(
    dir: &Path,
    ex: &Extraction,
    actions: usize,
    with_q: bool,
) -> Result<(), TrainError> {
    let column = |name: &str, values: &[f32]| {
        let mut s = String::with_capacity(values.len() * 12);
        let _ = writeln!(s, "state,{name}");
        for (i, v) in values.iter().enumerate() {
            let _ = writeln!(s, "{i},{v}");
        }
        s
    };
    write_atomic(&dir.join("reward.csv"), column("reward", &ex.r).as_bytes())?;
    write_atomic(&dir.join("value.csv"), column("value", &ex.v).as_bytes())?;
    if !with_q {
        return Ok(());
    }
    let mut q = String::with_capacity(ex.q.len() * 14);
    q.push_str("state,action,q\n");
    for (i, v) in ex.q.iter().enumerate() {
        let _ = writeln!(q, "{},{},{v}", i / actions, i % actions);
    }
    write_atomic(&dir.join("q.csv"), q.as_bytes())
}

/// `summary.json`: the headline numbers of a run. Its presence marks the run as finished.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub method: String,
    #[serde(default)]
    pub pearson: Option<f64>,
    #[serde(default)]
    pub evd: Option<f64>,
    /// The held-out NLL: on the validation pairs, NaN (written as `null` in JSON) without them;
    /// with cross-validation, the mean held-out objective over the folds at the chosen epoch
    /// count (for MaxEnt, its objective on the held-out trajectories).
    #[serde(deserialize_with = "nan_if_null")]
    pub valid_nll: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub train_nll: f64,
    pub best_epoch: usize,
    /// Epochs run.
    pub epochs: usize,
    pub stopped_early: bool,
    pub train_seconds: f64,
    pub seconds_per_epoch: f64,
    pub device: String,
    pub states: usize,
    pub actions: usize,
    pub train_pairs: usize,
    pub valid_pairs: usize,
    pub backup: String,
    pub motion: String,
    /// The fold phase of `train.early_stopping.folds`; absent without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_validation: Option<crate::cross_validation::CrossValidation>,
}

impl Summary {
    pub fn read(path: &Path) -> Result<Self, TrainError> {
        let text = fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| TrainError::Invalid(format!("{}: {e}", path.display())))
    }
    pub fn write(&self, path: &Path) -> Result<(), TrainError> {
        let json = serde_json::to_string_pretty(self).expect("summary serialises");
        write_atomic(path, json.as_bytes())
    }
}

/// JSON has no NaN: serde_json writes it as `null`, so read `null` back as NaN.
pub(crate) fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// JSON has no infinity either: read the `null` of a "none yet" minimum back as +infinity.
pub(crate) fn infinite_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}
