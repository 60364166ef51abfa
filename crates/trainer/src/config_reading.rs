//! Reading an experiment config: the TOML, the `--set` overrides, and every check, those of the
//! sections ([`ExperimentConfig::validate_sections`]), of the method
//! ([`crate::registry::validate`]) and of the backend. Apart from `config.rs`, which knows neither
//! methods nor backends, so that they can depend on the config types.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::path::Path;

use crate::config::ExperimentConfig;
use crate::error::TrainError;

impl ExperimentConfig {
    /// Reads `path`, applies `overrides` (`section.key=value`) and validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::parse(&text, path, overrides)
    }

    /// Parses `text` (from `origin`, named in errors), applies `overrides` and validates.
    pub fn parse(text: &str, origin: &Path, overrides: &[String]) -> Result<Self, TrainError> {
        let config_err = |e: InvalidSetting| TrainError::Config {
            file: origin.to_path_buf(),
            message: e.0,
        };
        let config: ExperimentConfig = crate::overrides::parse_document(text, overrides, |_| {})
            .map_err(|InvalidSetting(mut message)| {
                if message.contains("unknown field `base`") {
                    message.push_str(&format!(
                        "\nthis is a sweep file: run it with `fairl sweep --config {}`",
                        origin.display()
                    ));
                }
                config_err(InvalidSetting(message))
            })?;
        config.validate().map_err(config_err)?;
        Ok(config)
    }

    /// Every check of a parsed config; the message names the key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.validate_sections()?;
        crate::registry::validate(self)?;
        self.backend
            .device
            .check_built()
            .map_err(|e| invalid!("backend.device: {e}"))
    }
}
