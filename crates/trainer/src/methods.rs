//! Every IRL method by its `[method] name`: [`build`] makes one over a session and [`validate`]
//! checks that a config gives the method what it needs. The methods themselves implement
//! [`crate::method::Method`] and know nothing of each other.

use crate::config::{ExperimentConfig, MethodName};
use crate::error::TrainError;
use crate::fairl::Fairl;
use crate::method::Method;
use crate::session::Session;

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

/// The method-specific checks of `config` (its model family, backup and motion model); the
/// message names the key to change.
pub fn validate(config: &ExperimentConfig) -> Result<(), String> {
    match config.method.name {
        MethodName::Fairl => Ok(()),
        MethodName::Maxent | MethodName::DeepMaxent | MethodName::Bgi => {
            crate::baselines::validate_config(config)
        }
    }
}
