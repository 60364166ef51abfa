//! The folds of `train.early_stopping.folds` as they apply to a dataset: how many, and whether
//! they hold out whole trajectories or time blocks of the pairs ([`plan`]).

use fairl_mdp::Demonstrations;
use serde::{Deserialize, Serialize};

use crate::config::{FoldBy, TrainConfig};
use crate::error::TrainError;
use crate::fallback::Fallback;

/// The folds of a run's cross-validation as they apply to its dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Folds {
    /// How many: `train.early_stopping.folds`, at most one per trajectory (or pair).
    pub count: usize,
    /// What each holds out.
    pub unit: FoldUnit,
}

impl Folds {
    /// Fold `fold`'s split of `demos`: (the training demonstrations, the held-out ones), whole
    /// trajectories dealt by `seed` or contiguous time blocks of the pairs.
    pub fn split(
        &self,
        demos: &Demonstrations,
        fold: usize,
        seed: u64,
    ) -> (Demonstrations, Demonstrations) {
        match self.unit {
            FoldUnit::Trajectories => demos.fold(fold, self.count, seed),
            FoldUnit::TimeBlocks => demos.fold_time_blocks(fold, self.count),
        }
    }
}

/// What a fold holds out ([`crate::config::FoldBy`] resolved for a dataset).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FoldUnit {
    /// Whole trajectories ([`fairl_mdp::Demonstrations::fold`]).
    #[default]
    Trajectories,
    /// Contiguous time blocks of the pairs ([`fairl_mdp::Demonstrations::fold_time_blocks`]).
    TimeBlocks,
}

impl FoldUnit {
    /// The unit's name in messages, plural.
    pub fn name(self) -> &'static str {
        match self {
            FoldUnit::Trajectories => "trajectories",
            FoldUnit::TimeBlocks => "time blocks",
        }
    }
}

/// The folds of `train` (`train.early_stopping.folds` and `fold_by`) for `demos`, and the
/// fallback taken when they do not apply as configured ([`crate::fallback`]): `fold_by = "auto"`
/// folds over trajectories when there are two or more, over time blocks of the pairs otherwise,
/// and without a second pair does not cross-validate. At most one fold per trajectory (or pair):
/// leave-one-out on small datasets. An explicit `fold_by = "trajectories"` on one trajectory is
/// refused.
pub fn plan(
    train: &TrainConfig,
    demos: &Demonstrations,
) -> Result<(Option<Folds>, Option<Fallback>), TrainError> {
    let folds = train.early_stopping.folds;
    if folds < 2 {
        return Ok((None, None));
    }
    let (trajectories, pairs) = (demos.len(), demos.steps());
    let over_blocks = |fallback: bool| {
        let count = folds.min(pairs);
        let folds = Some(Folds {
            count,
            unit: FoldUnit::TimeBlocks,
        });
        (
            folds,
            fallback.then(|| Fallback::folds_over_time_blocks(count, trajectories, pairs)),
        )
    };
    let planned = match train.early_stopping.fold_by {
        _ if pairs < 2 => (None, Some(Fallback::no_cross_validation(train.epochs))),
        FoldBy::TimeBlocks => over_blocks(false),
        FoldBy::Auto if trajectories < 2 => over_blocks(true),
        FoldBy::Trajectories if trajectories < 2 => {
            return Err(TrainError::Invalid(format!(
                "train.early_stopping.folds = {folds} with fold_by = \"trajectories\" needs at \
                 least 2 trajectories; the dataset has {trajectories} (use fold_by = \"auto\" or \
                 \"time-blocks\", or folds = 0)"
            )))
        }
        FoldBy::Auto | FoldBy::Trajectories => (
            Some(Folds {
                count: folds.min(trajectories),
                unit: FoldUnit::Trajectories,
            }),
            None,
        ),
    };
    // Each fold holds out pairs / count on average (whole trajectories or time blocks).
    let min = train.early_stopping.min_fold_pairs;
    Ok(match planned {
        (Some(f), _) if min > 0 && pairs < f.count * min => (
            None,
            Some(Fallback::too_few_pairs_to_fold(
                train.epochs,
                f.count,
                pairs,
                min,
            )),
        ),
        other => other,
    })
}

/// The share of the trajectories that `train.single_model_from_pairs` holds out for the epoch
/// count.
pub const SINGLE_MODEL_HOLDOUT: f64 = 0.2;

/// Fewest trajectories for `train.single_model_from_pairs`: a held-out fifth of fewer would be
/// one or two.
pub const SINGLE_MODEL_MIN_TRAJECTORIES: usize = 10;

/// `train.single_model_from_pairs`: on a dataset of at least that many pairs (and
/// [`SINGLE_MODEL_MIN_TRAJECTORIES`] trajectories) one model trains, its epoch count chosen on
/// [`SINGLE_MODEL_HOLDOUT`] of the trajectories held out (`validation_fraction`, when the config
/// sets none), instead of `early_stopping.folds` and `ensemble`; `train` is changed to say so, and
/// the returned fallback names it. With many pairs one held-out split estimates the epoch count
/// about as well as the folds, and the members of an ensemble differ little, at a tenth of the
/// cost (tuning round 13, docs/results-scale.md).
pub(crate) fn single_model_rule(
    train: &mut TrainConfig,
    demos: &Demonstrations,
) -> Option<Fallback> {
    let threshold = train.single_model_from_pairs;
    let (trajectories, pairs) = (demos.len(), demos.steps());
    let replaces = train.early_stopping.folds >= 2 || train.ensemble > 1;
    if threshold == 0
        || pairs < threshold
        || trajectories < SINGLE_MODEL_MIN_TRAJECTORIES
        || !replaces
    {
        return None;
    }
    train.early_stopping.folds = 0;
    train.ensemble = 1;
    if train.validation_fraction == 0.0 {
        train.validation_fraction = SINGLE_MODEL_HOLDOUT;
    }
    Some(Fallback::single_model(
        train.validation_fraction,
        pairs,
        threshold,
    ))
}
