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

/// The second column of a `state,<name>` file written by [`write_extraction`] (`reward.csv`,
/// `value.csv`), checking that it has one row per state in order; errors name the line.
pub fn read_state_column(path: &Path, states: usize) -> Result<Vec<f64>, TrainError> {
    let text = fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    let bad =
        |line: usize, what: &str| TrainError::Invalid(format!("{}:{line}: {what}", path.display()));
    let mut values = Vec::with_capacity(states);
    for (i, line) in text.lines().enumerate().skip(1) {
        let (state, value) = line
            .split_once(',')
            .ok_or_else(|| bad(i + 1, "expected `state,value`"))?;
        if state.trim().parse::<usize>().ok() != Some(values.len()) {
            return Err(bad(i + 1, &format!("expected state {}", values.len())));
        }
        let value: f64 = value
            .trim()
            .parse()
            .map_err(|_| bad(i + 1, &format!("{value:?} is not a number")))?;
        values.push(value);
    }
    if values.len() != states {
        return Err(TrainError::Invalid(format!(
            "{}: {} rows for {states} states",
            path.display(),
            values.len()
        )));
    }
    Ok(values)
}

/// The outcome of the fold phase, part of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossValidation {
    /// The folds used: `train.early_stopping.folds`, or the number of trajectories (time
    /// blocks: pairs) if smaller.
    pub folds: usize,
    /// What each fold held out: whole trajectories, or time blocks of the pairs.
    #[serde(default)]
    pub unit: crate::folds::FoldUnit,
    /// Epochs the fold models ran (fewer than `train.epochs` when patience stopped them).
    pub fold_epochs: usize,
    /// Whether patience stopped the fold phase before `train.epochs`.
    pub stopped_early: bool,
    /// The chosen epoch count: the minimum of the mean held-out objective.
    pub epochs: usize,
    /// The mean held-out objective over the folds at `epochs`.
    pub nll: f64,
}

/// How far a split-head run's reported reward (its reward head r) is from the reward its VR
/// function f implies, R = f - gamma backup(Q), over every state: part of `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BellmanResidual {
    /// Mean over states of |r(s) - (f(s) - gamma V(s))|.
    pub mean: f64,
    /// Its largest value over states.
    pub max: f64,
}

impl BellmanResidual {
    /// The mean and max of `residuals` (`None` for no states).
    pub fn of(residuals: &[f64]) -> Option<Self> {
        (!residuals.is_empty()).then(|| Self {
            mean: residuals.iter().sum::<f64>() / residuals.len() as f64,
            max: residuals.iter().copied().fold(0.0, f64::max),
        })
    }
}

/// The run's [`Summary`], written last: a run directory holding it has finished.
pub const SUMMARY_FILE: &str = "summary.json";

/// `summary.json`: the headline numbers of a run. Its presence marks the run as finished.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// `[method] name` of the run: `fairl`, `maxent`, `deep-maxent` or `bgi`.
    pub method: String,
    /// Pearson correlation of the final reward with the ground truth; absent without one.
    #[serde(default)]
    pub pearson: Option<f64>,
    /// Expected value difference of the final reward; absent without a ground truth or with
    /// `train.evd = false`.
    #[serde(default)]
    pub evd: Option<f64>,
    /// The held-out NLL: on the validation pairs, NaN (written as `null` in JSON) without them;
    /// with cross-validation, the mean held-out objective over the folds at the chosen epoch
    /// count (for MaxEnt, its objective on the held-out trajectories).
    #[serde(deserialize_with = "nan_if_null")]
    pub valid_nll: f64,
    /// Mean NLL of the training pairs under the final model.
    #[serde(deserialize_with = "nan_if_null")]
    pub train_nll: f64,
    /// The epoch of the reported model: the best validation epoch with `restore_best` and a
    /// validation set, otherwise the last one.
    pub best_epoch: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Whether patience ended training before `train.epochs` (with cross-validation, the fold
    /// phase).
    pub stopped_early: bool,
    /// Wall-clock seconds of optimisation over every epoch run, across resumes, without the
    /// per-epoch evaluation (with cross-validation, of the final training only; with an
    /// ensemble, of every member).
    pub train_seconds: f64,
    /// `train_seconds` per epoch run (with an ensemble, per epoch of any member).
    pub seconds_per_epoch: f64,
    /// The `[backend] device` the run trained on.
    pub device: String,
    /// States of the training MDP.
    pub states: usize,
    /// Actions of the training MDP.
    pub actions: usize,
    /// (state, action) pairs of the training split.
    pub train_pairs: usize,
    /// (state, action) pairs of the validation split; 0 without one.
    pub valid_pairs: usize,
    /// The backup operator with its parameter, e.g. `max` or `pnorm(k=10)`.
    pub backup: String,
    /// The motion model with its parameter, e.g. `boltzmann-q(b=1)`.
    pub motion: String,
    /// The fold phase of `train.early_stopping.folds`; absent without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_validation: Option<CrossValidation>,
    /// Members of `train.ensemble` whose mean is the reported VR function; absent for one model.
    /// `epochs` and `best_epoch` are then member 0's, the NLLs, pearson and evd the ensemble's,
    /// `train_seconds` every member's together.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ensemble: Option<usize>,
    /// With terminal states, the constant added to the model's f to report the least-norm
    /// reward ([`fairl_model::extract::end_episodes`]): reward, value and Q are those of
    /// f + f_shift. Absent without terminal states.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_shift: Option<f64>,
    /// The settings of the config that could not apply to the dataset, and what the run did
    /// instead ([`crate::fallback`]); absent when every setting applied.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fallbacks: Vec<crate::fallback::Fallback>,
    /// The L2 penalty the reported model trained with, when `train.weight_decay_pairs` sets a
    /// rule by the training set's size ([`crate::weight_decay`]); absent otherwise, when it is
    /// `train.weight_decay`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight_decay: Option<f64>,
    /// The split heads' consistency weight the reported model trained with, when
    /// `irl.consistency_pairs` sets a rule by the training set's size; absent otherwise, when it
    /// is `irl.consistency` (with `irl.consistency_choices`, the chosen one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub consistency: Option<f64>,
    /// The choice of `irl.consistency_choices` (each candidate's planned held-out NLL, the
    /// chosen weight, which `consistency` states); absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub consistency_choice: Option<crate::consistency_plan::ConsistencyChoice>,
    /// The held-out objective of early stopping and the folds, when it is the planned policy's
    /// likelihood (`train.early_stopping.objective`); absent for f's likelihood.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection_objective: Option<crate::config::SelectionObjective>,
    /// With split heads, the Bellman residual of the reported reward head against
    /// f - gamma backup(Q) ([`BellmanResidual`]); absent for one network, whose reward is that
    /// difference by definition.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bellman_residual: Option<BellmanResidual>,
    /// Wall-clock seconds of the attempt that finished the run, from its start to `summary.json`:
    /// the fold phase, every member, checkpoints, per-epoch metrics and the outputs included
    /// (a resumed run: of the last attempt only). Absent in summaries of older runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_seconds: Option<f64>,
    /// Route metrics of the dataset's held-out trips with destinations (`heldout.csv`,
    /// [`crate::routes`]): `route_jaccard`, `route_match`, `heldout_nll` and the counts, as
    /// keys of the summary itself. Absent without held-out trips.
    #[serde(default, flatten, skip_serializing_if = "Option::is_none")]
    pub routes: Option<crate::routes::RouteMetrics>,
}

impl Summary {
    /// Reads the `summary.json` at `path`; [`TrainError::Io`] when it cannot be read,
    /// [`TrainError::Invalid`] when it is not a summary.
    pub fn read(path: &Path) -> Result<Self, TrainError> {
        let text = fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| TrainError::Invalid(format!("{}: {e}", path.display())))
    }
    /// Writes this to `path` as pretty-printed JSON, atomically.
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
