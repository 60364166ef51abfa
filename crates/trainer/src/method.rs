//! IRL methods behind one interface, so every method shares the training loop, checkpoints,
//! early stopping and the run directory.
//!
//! A method owns its parameters as a burn module (a [`VrFunction`] family: for FAIRL the VR
//! function, for the baselines the reward function) and is driven one epoch at a time.

use burn::optim::ModuleOptimizer;
use fairl_mdp::Step;
use fairl_model::{Extraction, VrFunction};
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::error::TrainError;
use crate::fairl::Fairl;
use crate::session::Session;

/// `[method] name`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodName {
    /// Li & Burdick's function-approximation IRL (this project's method).
    #[default]
    Fairl,
    /// MaxEnt IRL (Ziebart et al. 2008): a linear reward, visitation-frequency gradient.
    Maxent,
    /// Deep MaxEnt IRL (Wulfmeier et al. 2015): the MaxEnt gradient through an MLP reward.
    DeepMaxent,
    /// Bellman Gradient Iteration (Li & Burdick 2017): Boltzmann-Q likelihood, pnorm or gsoft.
    Bgi,
}

impl MethodName {
    pub fn as_str(&self) -> &'static str {
        match self {
            MethodName::Fairl => "fairl",
            MethodName::Maxent => "maxent",
            MethodName::DeepMaxent => "deep-maxent",
            MethodName::Bgi => "bgi",
        }
    }
}

/// One IRL method, trained by [`crate::train::run`].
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

    /// State the next epoch starts from besides the parameters (BGI's warm-started fixed points),
    /// saved with each checkpoint so that a resumed run takes the steps of an uninterrupted one;
    /// empty for methods without any.
    fn warm_start(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Restores [`Method::warm_start`] from a checkpoint.
    fn set_warm_start(&mut self, _state: &[f64]) {}
}

/// The method `config` names, over `session`.
pub fn build<'a>(
    session: &'a Session,
    config: &ExperimentConfig,
) -> Result<Box<dyn Method + 'a>, TrainError> {
    match config.method.name {
        MethodName::Fairl => Ok(Box::new(Fairl::new(session, config))),
        MethodName::Maxent | MethodName::DeepMaxent | MethodName::Bgi => {
            crate::baselines::build(session, config)
        }
    }
}

impl std::str::FromStr for MethodName {
    type Err = String;
    /// Parses the config spelling (`fairl`, `maxent`, ...).
    fn from_str(s: &str) -> Result<Self, String> {
        use serde::de::value::{Error, StrDeserializer};
        MethodName::deserialize(StrDeserializer::<Error>::new(s))
            .map_err(|e| format!("method: {e}"))
    }
}
