//! `[train.early_stopping]`: patience, restoring the best epoch, the cross-validated epoch count
//! and the held-out objective they minimise.

use serde::{Deserialize, Serialize};

/// `[train.early_stopping]` on the validation NLL.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EarlyStoppingConfig {
    /// Stop after this many epochs without an improvement of at least `min_delta`; 0 disables.
    pub patience: usize,
    /// Smallest decrease of the validation NLL that counts as an improvement (0: any decrease).
    pub min_delta: f64,
    /// Restore the parameters of the best validation epoch at the end.
    pub restore_best: bool,
    /// k-fold cross-validated epoch count (0: off, the validation split of
    /// `train.validation_fraction` decides). With k >= 2 the run first trains k models in
    /// lockstep, model i on every trajectory but the i-th fold, stops when the mean held-out
    /// objective over the folds has not improved for `patience` epochs, and then trains the
    /// reported model on every trajectory for the epoch count that minimised that mean
    /// (`cross-validation.csv`). The epoch is chosen by held-out behaviour alone, from k times
    /// more held-out trajectories than one split, and no trajectory is withheld from the final
    /// model. Needs `train.validation_fraction = 0`; costs about k + 1 trainings. A dataset of
    /// fewer than k trajectories gets one fold per trajectory (leave-one-out).
    pub folds: usize,
    /// What the folds hold out: whole trajectories, or contiguous time blocks of the pairs (every
    /// pair, trajectory after trajectory, cut into k blocks). `auto` (the default) folds over
    /// trajectories when there are two or more, and over time blocks otherwise (one trajectory,
    /// or loose (state, action) pairs), named in `summary.json` ([`crate::fallback`]).
    pub fold_by: FoldBy,
    /// The held-out objective that early stopping and the folds minimise: the NLL of the
    /// held-out pairs under the VR function's own policy (`"likelihood"`, the default), or under
    /// the policy planned from its reward (`"planned-likelihood"`, [`crate::planned`]).
    pub objective: SelectionObjective,
    /// With `objective = "planned-likelihood"`: plan only in MDPs of at most this many states
    /// (0: at every size), and take f's likelihood in larger ones, where one solve of the MDP
    /// per held-out evaluation costs several epochs of training (`summary.json` names the
    /// objective that applied).
    #[serde(skip_serializing_if = "is_zero_usize")]
    pub planned_max_states: usize,
    /// With `objective = "planned-likelihood"`: the planned policy's confidence as the motion
    /// model states it (`"fixed"`, the default), or scaled by the temperature that fits the
    /// training pairs best (`"fitted"`, [`PlannedTemperature`]).
    #[serde(skip_serializing_if = "PlannedTemperature::is_fixed")]
    pub planned_temperature: PlannedTemperature,
    /// Cross-validate only when each fold holds out at least this many pairs on average (0:
    /// always); with fewer the run trains `train.epochs` epochs without folds, a fallback named
    /// in `summary.json` ([`crate::fallback`]). A handful of held-out pairs judges an epoch count
    /// worse than none: f's held-out NLL on them is lowest long before the reward is learned.
    #[serde(skip_serializing_if = "is_zero_usize")]
    pub min_fold_pairs: usize,
}

fn is_zero_usize(n: &usize) -> bool {
    *n == 0
}

/// `train.early_stopping.objective`: what a held-out pair's NLL is computed under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SelectionObjective {
    /// The Boltzmann policy of f's own Q (the likelihood that training maximises).
    #[default]
    Likelihood,
    /// The policy of the reward that the run reports: value iteration on the MDP from `r` with
    /// the run's backup and discount, then the run's motion model on that Q. It judges the reward
    /// by the behaviour it explains on held-out demonstrations, as MaxEnt's held-out NLL does,
    /// rather than f, whose value part can fit the training states' behaviour in ways the reward
    /// does not carry (FAIRL only; Boltzmann motions).
    PlannedLikelihood,
}

/// `train.early_stopping.planned_temperature`: the confidence of the planned policy that scores
/// held-out pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PlannedTemperature {
    /// The motion model's confidence on the planned Q.
    #[default]
    Fixed,
    /// The confidence times the scale t > 0 that maximises the likelihood of the *training*
    /// pairs under the planned Q, fitted anew at each evaluation; the held-out pairs are scored
    /// at that t. Why: the planned policy sharpens as the reward's scale grows over the epochs,
    /// so with a fixed confidence the held-out score also rewards a larger scale, not only a
    /// better shape; with t fitted, only the shape of Q (the order and gaps of the actions'
    /// values) is judged, as pearson judges the reward.
    Fitted,
}

impl PlannedTemperature {
    fn is_fixed(&self) -> bool {
        *self == PlannedTemperature::Fixed
    }
}

/// `train.early_stopping.fold_by`: the unit that the cross-validation's folds hold out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FoldBy {
    /// Trajectories when the dataset has two or more, time blocks otherwise.
    #[default]
    Auto,
    /// Whole trajectories (the folds of [`fairl_mdp::Demonstrations::fold`]); needs two or more.
    Trajectories,
    /// Contiguous time blocks of the pairs ([`fairl_mdp::Demonstrations::fold_time_blocks`]).
    TimeBlocks,
}

impl Default for EarlyStoppingConfig {
    fn default() -> Self {
        Self {
            patience: 10,
            min_delta: 0.0,
            restore_best: true,
            folds: 0,
            fold_by: FoldBy::Auto,
            objective: SelectionObjective::Likelihood,
            planned_max_states: 0,
            planned_temperature: PlannedTemperature::Fixed,
            min_fold_pairs: 0,
        }
    }
}
