//! The experiment configuration: one TOML file (plus `--set` overrides) is a complete,
//! reproducible experiment. Unknown keys are refused.

use std::path::{Path, PathBuf};

use fairl_mdp::env::gridworld::GridworldConfig;
use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::{Backup, MotionModel};
use fairl_model::vr::Activation;
use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::method::MethodName;
use crate::overrides;

/// The whole experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    pub data: DataConfig,
    #[serde(default)]
    pub model: ModelConfig,
    #[serde(default)]
    pub irl: IrlConfig,
    #[serde(default)]
    pub train: TrainConfig,
    #[serde(default)]
    pub backend: BackendConfig,
    #[serde(default)]
    pub method: MethodConfig,
}

/// `[method]`: which IRL method learns the reward.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MethodConfig {
    pub name: MethodName,
}

/// Where the demonstrations come from: a dataset directory or an inline generator.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generate: Option<GenerateConfig>,
}

/// `[data.generate]`: the fields of `fairl generate`, with `env` naming the environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "env", rename_all = "lowercase")]
pub enum GenerateConfig {
    Objectworld(ObjectworldConfig),
    Gridworld(GridworldConfig),
}

/// The VR function family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    Mlp,
    Linear,
}

/// `[model]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    pub kind: ModelKind,
    /// Hidden layer sizes of the MLP.
    pub hidden: Vec<usize>,
    pub activation: Activation,
    /// Standardise every feature column to zero mean and unit variance (statistics of the training
    /// MDP, stored in the run directory and reused on transfer).
    pub normalize_features: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            kind: ModelKind::Mlp,
            hidden: vec![32, 32],
            activation: Activation::Tanh,
            normalize_features: true,
        }
    }
}

/// `[irl]`: the backup operator and the motion model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IrlConfig {
    /// max, logsumexp, gsoft or pnorm.
    pub backup: String,
    /// Parameter of gsoft and pnorm.
    pub k: f64,
    /// boltzmann-q, maxent-reward or lmdp-value.
    pub motion: String,
    /// Confidence b of boltzmann-q.
    pub confidence: f64,
    /// Discount; the dataset's when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
}

impl Default for IrlConfig {
    fn default() -> Self {
        Self {
            backup: "max".into(),
            k: fairl_mdp::operators::DEFAULT_K,
            motion: "boltzmann-q".into(),
            confidence: 1.0,
            gamma: None,
        }
    }
}

impl IrlConfig {
    pub fn backup(&self) -> Result<Backup, String> {
        Backup::from_name(&self.backup, self.k)
    }
    pub fn motion(&self) -> Result<MotionModel, String> {
        MotionModel::from_name(&self.motion, self.confidence)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    Adam,
    Sgd,
}

/// `[train]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub optimizer: OptimizerKind,
    pub learning_rate: f64,
    /// Observed (state, action) pairs per gradient step.
    pub batch_size: usize,
    pub epochs: usize,
    /// Share of the trajectories held out for the validation NLL.
    pub validation_fraction: f64,
    pub early_stopping: EarlyStoppingConfig,
    /// L2 penalty on the parameters.
    pub weight_decay: f64,
    /// Largest gradient norm; no clipping when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grad_clip: Option<f64>,
    /// Write a checkpoint every this many epochs.
    pub checkpoint_every: usize,
    /// Checkpoints kept besides the best one.
    pub keep_checkpoints: usize,
    /// Compute pearson and evd every this many epochs when the dataset has a ground truth (0:
    /// only at the end). They are reported, never used for stopping.
    pub ground_truth_every: usize,
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            optimizer: OptimizerKind::Adam,
            learning_rate: 0.01,
            batch_size: 400,
            epochs: 100,
            validation_fraction: 0.2,
            early_stopping: EarlyStoppingConfig::default(),
            weight_decay: 0.0,
            grad_clip: None,
            checkpoint_every: 1,
            keep_checkpoints: 2,
            ground_truth_every: 1,
            seed: 0,
        }
    }
}

/// `[train.early_stopping]` on the validation NLL.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EarlyStoppingConfig {
    /// Stop after this many epochs without an improvement of at least `min_delta`; 0 disables.
    pub patience: usize,
    pub min_delta: f64,
    /// Restore the parameters of the best validation epoch at the end.
    pub restore_best: bool,
}

impl Default for EarlyStoppingConfig {
    fn default() -> Self {
        Self {
            patience: 10,
            min_delta: 0.0,
            restore_best: true,
        }
    }
}

/// `[backend]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BackendConfig {
    /// flex (default), ndarray; wgpu and cuda when built with those cargo features.
    pub device: String,
    /// Worker threads of the CPU backends; 0 = one per core.
    pub threads: usize,
}

impl Default for BackendConfig {
    fn default() -> Self {
        Self {
            device: "flex".into(),
            threads: 0,
        }
    }
}

impl ExperimentConfig {
    /// Reads `path`, applies `overrides` (`section.key=value`) and validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::parse(&text, path, overrides)
    }

    /// Parses `text` (from `origin`, named in errors), applies `overrides` and validates.
    pub fn parse(text: &str, origin: &Path, overrides: &[String]) -> Result<Self, TrainError> {
        let config_err = |message: String| TrainError::Config {
            file: origin.to_path_buf(),
            message,
        };
        let config: ExperimentConfig = if overrides.is_empty() {
            toml::from_str(text).map_err(|e| config_err(e.to_string()))?
        } else {
            let mut table: toml::Table =
                toml::from_str(text).map_err(|e| config_err(e.to_string()))?;
            for o in overrides {
                overrides::apply(&mut table, o)
                    .map_err(|m| config_err(format!("--set {o}: {m}")))?;
            }
            // Re-parse the merged document so that errors quote the offending key.
            let merged = toml::to_string(&table).map_err(|e| config_err(e.to_string()))?;
            toml::from_str(&merged)
                .map_err(|e| config_err(format!("after the --set overrides: {e}")))?
        };
        config.validate().map_err(config_err)?;
        Ok(config)
    }

    /// Range and consistency checks; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        match (&self.data.dir, &self.data.generate) {
            (Some(_), Some(_)) => {
                return Err("[data]: give either `dir` or `[data.generate]`, not both".into())
            }
            (None, None) => {
                return Err("[data]: give `dir = \"DATASET\"` or a `[data.generate]` table".into())
            }
            _ => {}
        }
        if let Some(g) = &self.data.generate {
            match g {
                GenerateConfig::Objectworld(c) => c.validate(),
                GenerateConfig::Gridworld(c) => c.validate(),
            }
            .map_err(|e| format!("[data.generate]: {e}"))?;
        }
        if self.model.kind == ModelKind::Mlp && self.model.hidden.contains(&0) {
            return Err("model.hidden: layer sizes must be positive".into());
        }
        self.irl.backup().map_err(|e| format!("irl.backup: {e}"))?;
        self.irl.motion().map_err(|e| format!("irl.motion: {e}"))?;
        if let Some(g) = self.irl.gamma {
            if !(0.0..1.0).contains(&g) {
                return Err(format!("irl.gamma = {g} must lie in [0, 1)"));
            }
        }
        let t = &self.train;
        positive("train.learning_rate", t.learning_rate)?;
        if t.batch_size == 0 {
            return Err("train.batch_size must be at least 1".into());
        }
        if t.epochs == 0 {
            return Err("train.epochs must be at least 1".into());
        }
        if !(0.0..1.0).contains(&t.validation_fraction) {
            return Err(format!(
                "train.validation_fraction = {} must lie in [0, 1)",
                t.validation_fraction
            ));
        }
        if !(t.weight_decay >= 0.0 && t.weight_decay.is_finite()) {
            return Err(format!(
                "train.weight_decay = {} must be >= 0",
                t.weight_decay
            ));
        }
        if let Some(c) = t.grad_clip {
            positive("train.grad_clip", c)?;
        }
        if t.checkpoint_every == 0 {
            return Err("train.checkpoint_every must be at least 1".into());
        }
        if !(t.early_stopping.min_delta >= 0.0 && t.early_stopping.min_delta.is_finite()) {
            return Err("train.early_stopping.min_delta must be >= 0".into());
        }
        crate::backend::check_device_name(&self.backend.device)
            .map_err(|e| format!("backend.device: {e}"))?;
        Ok(())
    }

    /// The resolved configuration as TOML (every default written out).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("an ExperimentConfig always serialises")
    }
}

fn positive(key: &str, v: f64) -> Result<(), String> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} = {v} must be a positive number"))
    }
}
