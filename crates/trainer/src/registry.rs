//! Every IRL method by its `[method] name`: [`build`] makes one over a session and [`validate`]
//! checks that a config gives the method what it needs, each through the method's own
//! [`MethodBuilder`]. The methods themselves implement [`crate::method::Method`] and know nothing
//! of each other.

use crate::baselines::Baseline;
use crate::config::{ExperimentConfig, MethodName};
use crate::error::TrainError;
use crate::fairl::Fairl;
use crate::method::{Method, MethodBuilder};
use crate::session::Session;
use fairl_mdp::error::InvalidSetting;

/// The method the session's config names, over `session`.
pub fn build(session: &Session) -> Result<Box<dyn Method + '_>, TrainError> {
    match session.config.method.name {
        MethodName::Fairl => Fairl::build(session),
        MethodName::Maxent | MethodName::DeepMaxent | MethodName::Bgi => Baseline::build(session),
    }
}

/// The method-specific checks of `config` (its model family, backup and motion model); the
/// message names the key to change.
pub fn validate(config: &ExperimentConfig) -> Result<(), InvalidSetting> {
    match config.method.name {
        MethodName::Fairl => Fairl::validate(config),
        MethodName::Maxent | MethodName::DeepMaxent | MethodName::Bgi => Baseline::validate(config),
    }
}
