//! IRL methods behind one interface, so every method shares the training loop, checkpoints,
//! early stopping and the run directory.
//!
//! A method owns its parameters as a burn module (a [`VrFunction`] family: for FAIRL the VR
//! function, for the baselines the reward function) and is driven one epoch at a time.

use burn::optim::ModuleOptimizer;
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::Step;
use fairl_model::{Extraction, VrFunction};

use crate::config::ExperimentConfig;
pub use crate::config::MethodName;
use crate::error::TrainError;
use crate::session::Session;

/// How a method comes from a config: it checks the keys it depends on and builds itself over a
/// session. [`crate::registry`] maps each `method.name` to the type that implements this. A new
/// method touches its own file, its [`MethodName`] variant (`config.rs`), its line in the two
/// matches of `registry.rs`, and its entry in docs/method.md.
pub trait MethodBuilder {
    /// The method's checks of `config` (its model family, backup and motion model), called by
    /// [`ExperimentConfig::validate`]; the message names the key to change.
    fn validate(config: &ExperimentConfig) -> Result<(), InvalidSetting>;

    /// The method over `session`, as its (validated) config says.
    fn build(session: &Session) -> Result<Box<dyn Method + '_>, TrainError>;
}

/// One IRL method, trained by [`crate::train::train_session`].
pub trait Method: Send {
    /// Runs the optimisation of one epoch (`epoch` is 1-based). Returns the updated module and
    /// the mean training NLL seen during the epoch; a non-finite loss is
    /// [`TrainError::Diverged`].
    fn train_epoch(
        &mut self,
        model: VrFunction,
        optim: &mut ModuleOptimizer,
        epoch: usize,
    ) -> Result<(VrFunction, f64), TrainError>;

    /// Mean negative log-likelihood of `pairs` under the inference module `model` (NaN if empty).
    fn nll(&mut self, model: &VrFunction, pairs: &[Step]) -> f64;

    /// The held-out objective that early stopping and `restore_best` minimise: the method's own
    /// training objective on the validation demonstrations (NaN without any). For FAIRL and BGI
    /// that is [`Method::nll`] of the validation pairs; MaxEnt scores whole held-out trajectories
    /// under the time-indexed model it trains.
    fn selection_nll(&mut self, model: &VrFunction) -> f64;

    /// f, Q, V and R on every state for the inference module `model`.
    fn extract(&mut self, model: &VrFunction) -> Extraction;

    /// R on every state for the inference module `model`: [`Method::extract`]'s `r`, which a
    /// method may compute alone when that is cheaper (the per-epoch metrics need nothing else).
    fn reward(&mut self, model: &VrFunction) -> Vec<f32> {
        self.extract(model).r
    }

    /// The learned policy toward destination `goal` (issue #34): log pi(a | s, goal) at every
    /// state and action, row-major `[states * actions]`, `-inf` at unavailable pairs, with
    /// `goal` absorbing (its row is irrelevant). Route metrics follow it from a held-out trip's
    /// origin. `None` for a method without destinations.
    fn goal_log_policy(&mut self, _model: &VrFunction, _goal: u32) -> Option<Vec<f64>> {
        None
    }

    /// State the next epoch starts from besides the parameters (BGI's warm-started fixed points),
    /// saved with each checkpoint so that a resumed run takes the steps of an uninterrupted one;
    /// empty for methods without any.
    fn warm_start(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Restores [`Method::warm_start`] from a checkpoint.
    fn set_warm_start(&mut self, _state: &[f64]) {}
}
