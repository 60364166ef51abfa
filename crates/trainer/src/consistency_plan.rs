//! What `irl.consistency_choices` needs of a dataset, and the outcome it records
//! ([`crate::consistency_choice`] runs it): a leaf module, so that the session can name the
//! fallback and the summary the outcome without depending on the training code.

use fairl_mdp::Demonstrations;
use serde::{Deserialize, Serialize};

use crate::config::{ExperimentConfig, TrainConfig};
use crate::fallback::Fallback;
use crate::folds::{self, FoldUnit, Folds};

/// The choice's folds where `train.early_stopping.folds` asks for no cross-validation.
pub const DEFAULT_FOLDS: usize = 5;

/// The outcome of the choice, part of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConsistencyChoice {
    /// The candidates, `irl.consistency_choices` in their order.
    pub candidates: Vec<f64>,
    /// The mean over the folds of each candidate's planned held-out NLL.
    pub scores: Vec<f64>,
    /// The weight the run trained with: the candidate of the lowest score.
    pub chosen: f64,
    /// The folds each candidate trained (whole trajectories or time blocks held out).
    pub folds: usize,
    /// What each fold held out.
    pub unit: FoldUnit,
}

/// The folds the choice runs on (`Ok(None)`: `irl.consistency_choices` is empty), or where it
/// cannot run, the fallback that says why.
pub(crate) fn plan(
    config: &ExperimentConfig,
    states: usize,
    demos: &Demonstrations,
) -> Result<Option<Folds>, Fallback> {
    if config.irl.consistency_choices.is_empty() {
        return Ok(None);
    }
    let max = config.train.early_stopping.planned_max_states;
    let because = if demos.has_goals() {
        "trips with destinations have no single MDP to plan on".to_string()
    } else if max > 0 && states > max {
        format!(
            "the MDP has {states} states, more than train.early_stopping.planned_max_states = \
             {max}, and each candidate plans on it once per fold"
        )
    } else if let Some(folds) = folds_of(&config.train, demos) {
        return Ok(Some(folds));
    } else {
        "the demonstrations cannot be dealt into two folds".to_string()
    };
    Err(Fallback {
        key: "irl.consistency_choices".into(),
        instead: format!("no choice: irl.consistency = {}", config.irl.consistency),
        because,
    })
}

/// The folds of the choice: `train.early_stopping.folds` of them ([`DEFAULT_FOLDS`] when it asks
/// for none), over whole trajectories or time blocks of the pairs as the epoch count's, however
/// few pairs each holds out; `None` when not even two can be made.
fn folds_of(train: &TrainConfig, demos: &Demonstrations) -> Option<Folds> {
    let mut train = train.clone();
    train.early_stopping.min_fold_pairs = 0;
    if train.early_stopping.folds < 2 {
        train.early_stopping.folds = DEFAULT_FOLDS;
    }
    folds::plan(&train, demos).ok()?.0
}
