//! One default for every dataset the format accepts: where a setting of the config cannot apply
//! to the dataset, the run chooses a documented fallback from the dataset's shape (never from a
//! ground truth), applies it, and names it in `summary.json` and on the CLI's summary line.
//!
//! | setting | applies when | fallback |
//! |---|---|---|
//! | `model.value_coordinates = true` | the dataset has a grid (`mdp.toml grid`) | the value head reads the features alone, as the reward head |
//! | `train.early_stopping.folds >= 2` over trajectories (`fold_by = "auto"`) | 2 or more trajectories | folds over contiguous time blocks of the pairs |
//! | the same, over time blocks | 2 or more pairs | no cross-validation: `train.epochs` epochs |
//! | `train.early_stopping.folds` | each fold holds out at least `train.early_stopping.min_fold_pairs` pairs | no cross-validation: `train.epochs` epochs |
//! | `train.early_stopping.folds` and `train.ensemble` | fewer pairs than `train.single_model_from_pairs` (or fewer than 10 trajectories) | one model, its epoch count on 20 % of the trajectories held out |
//! | `irl.consistency_choices` | an MDP of at most `train.early_stopping.planned_max_states` states, no destinations, two folds | no choice: `irl.consistency` |
//!
//! An existing run (resume, evaluate, export) repeats its own choice: the value head's inputs are
//! read from the run's saved feature scaling, the folds from its data, which have not changed.

use serde::{Deserialize, Serialize};

/// A setting of the config that could not apply to the dataset, and what the run did instead.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fallback {
    /// The config key whose setting could not apply, e.g. `model.value_coordinates`.
    pub key: String,
    /// What the run does instead.
    pub instead: String,
    /// What in the dataset made the setting inapplicable.
    pub because: String,
}

impl Fallback {
    /// The value head reads the features alone: the dataset (or the run's, for an existing run)
    /// has no grid.
    pub(crate) fn value_head_on_features(existing_run: bool) -> Self {
        Self {
            key: "model.value_coordinates".into(),
            instead: "the value head reads the features alone, as the reward head".into(),
            because: if existing_run {
                "the run was trained on a dataset without a grid".into()
            } else {
                "the dataset has no grid (mdp.toml `grid`), so states have no cell coordinates"
                    .into()
            },
        }
    }

    /// Cross-validation over time blocks of the pairs: fewer than two trajectories.
    pub(crate) fn folds_over_time_blocks(folds: usize, trajectories: usize, pairs: usize) -> Self {
        Self {
            key: "train.early_stopping.folds".into(),
            instead: format!(
                "{folds}-fold cross-validation over contiguous time blocks of the {pairs} pairs"
            ),
            because: format!(
                "the dataset has {trajectories} trajectory (demonstrations given as one \
                 trajectory or as loose (state, action) pairs), and whole trajectories cannot be \
                 dealt into folds"
            ),
        }
    }

    /// No cross-validation: a single pair cannot be split.
    pub(crate) fn no_cross_validation(epochs: usize) -> Self {
        Self {
            key: "train.early_stopping.folds".into(),
            instead: format!("no cross-validation: the model trains for train.epochs = {epochs}"),
            because: "the dataset has a single (state, action) pair".into(),
        }
    }

    /// No cross-validation: the folds would hold out fewer pairs each than
    /// `train.early_stopping.min_fold_pairs`.
    pub(crate) fn too_few_pairs_to_fold(
        epochs: usize,
        folds: usize,
        pairs: usize,
        min: usize,
    ) -> Self {
        Self {
            key: "train.early_stopping.folds".into(),
            instead: format!("no cross-validation: the model trains for train.epochs = {epochs}"),
            because: format!(
                "{folds} folds of the dataset's {pairs} pairs would hold out fewer than \
                 train.early_stopping.min_fold_pairs = {min} pairs each, too few to judge an \
                 epoch count"
            ),
        }
    }

    /// One model with a held-out split instead of the folds and the ensemble: a large dataset
    /// (`train.single_model_from_pairs`).
    pub(crate) fn single_model(holdout: f64, pairs: usize, threshold: usize) -> Self {
        Self {
            key: "train.early_stopping.folds, train.ensemble".into(),
            instead: format!(
                "one model, its epoch count chosen on {:.0} % of the trajectories held out",
                holdout * 100.0
            ),
            because: format!(
                "the dataset has {pairs} pairs, at least train.single_model_from_pairs = \
                 {threshold}"
            ),
        }
    }
}

impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {} ({})", self.key, self.instead, self.because)
    }
}
