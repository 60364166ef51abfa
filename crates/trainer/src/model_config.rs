//! `[model]`: the VR function family and its keys, one type per family.
//!
//! `kind` selects the family (`mlp` when absent); every other key must belong to that family, so
//! that a GP key on an MLP is refused instead of silently ignored, and the resolved `config.toml`
//! of a run lists only the keys its model uses. An override that changes `model.kind`
//! (`--set model.kind=gp`) drops the keys of the previous family ([`ModelKind::retain_own_keys`]),
//! so that switching families from the command line or in a sweep variant needs nothing else.

use fairl_mdp::error::InvalidSetting;
use fairl_model::vr::Activation;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize};

pub use crate::gp_config::GpConfig;
pub use crate::model_keys::VrHeads;
use crate::model_keys::{check_span, is_zero};
use crate::normalization::FeatureNormalization;

/// The VR function family (`model.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// A multilayer perceptron over the features ([`MlpConfig`]).
    Mlp,
    /// f linear in the state's features, MaxEnt's reward family ([`LinearConfig`]).
    Linear,
    /// Sparse Gaussian process ([`GpConfig`]).
    Gp,
}

impl ModelKind {
    /// Every family, in the order of the documentation.
    pub const ALL: [ModelKind; 3] = [ModelKind::Mlp, ModelKind::Linear, ModelKind::Gp];

    /// The config spelling of `model.kind`: `mlp`, `linear` or `gp`.
    pub fn name(&self) -> &'static str {
        match self {
            ModelKind::Mlp => "mlp",
            ModelKind::Linear => "linear",
            ModelKind::Gp => "gp",
        }
    }

    /// The keys of `[model]` this family accepts besides `kind`.
    pub fn keys(&self) -> &'static [&'static str] {
        match self {
            ModelKind::Mlp => &[
                "heads",
                "hidden",
                "reward_hidden",
                "value_features",
                "goal_differences",
                "value_coordinates",
                "coordinate_span",
                "activation",
                "normalize_features",
                "output_init",
            ],
            ModelKind::Linear => &["normalize_features"],
            ModelKind::Gp => &[
                "heads",
                "hidden",
                "value_coordinates",
                "coordinate_span",
                "activation",
                "normalize_features",
                "inducing",
                "inducing_method",
                "inducing_states",
                "jitter",
                "beta_prior",
                "lambda_prior",
                "whiten",
                "gp_factorisation",
                "prior_weight",
                "gp_mean",
            ],
        }
    }

    /// The family a `[model]` table names: `mlp` when it has no `kind`, `None` when its `kind` is
    /// not a family (the parse then names it).
    pub fn of_table(model: &toml::Table) -> Option<ModelKind> {
        match model.get("kind") {
            None => Some(ModelKind::Mlp),
            Some(kind) => ModelKind::deserialize(kind.clone()).ok(),
        }
    }

    /// Removes from a `[model]` table the keys that another family owns; keys of no family stay,
    /// for the parse to refuse. What a check of one override that cannot know the cell's family
    /// needs (a sweep axis of layer sizes beside a variant that makes the model an MLP).
    pub fn drop_other_families_keys(&self, model: &mut toml::Table) {
        model.retain(|key, _| {
            self.keys().contains(&key) || !ModelKind::ALL.iter().any(|k| k.keys().contains(&key))
        });
    }

    /// Removes from a `[model]` table the keys that this family does not accept, and, unless the
    /// table asks for split heads, the keys that only split heads read: what an override
    /// switching `model.kind` to this family does to the keys of the previous one.
    ///
    /// The second rule is why a switch to `gp` gives the paper's GP from a base whose MLP is
    /// joint (`hidden` and `activation` are then the MLP's network, not a value head) and the
    /// split GP from a base with `heads = "split"`, whose value-head keys carry over.
    pub fn retain_own_keys(&self, model: &mut toml::Table) {
        let own = self.keys();
        let split = model.get("heads").and_then(toml::Value::as_str) == Some("split");
        let split_only = self.split_only_keys();
        model.retain(|key, _| {
            key == "kind" || (own.contains(&key) && (split || !split_only.contains(&key)))
        });
    }

    /// The keys of this family that only split heads (`heads = "split"`) read.
    pub fn split_only_keys(&self) -> &'static [&'static str] {
        match self {
            ModelKind::Mlp => &[
                "reward_hidden",
                "value_features",
                "goal_differences",
                "value_coordinates",
                "coordinate_span",
            ],
            ModelKind::Linear => &[],
            ModelKind::Gp => &[
                "hidden",
                "activation",
                "value_coordinates",
                "coordinate_span",
            ],
        }
    }

    /// The family that owns `key`, when another one does (for error messages).
    fn owner_of(key: &str, not: ModelKind) -> Option<ModelKind> {
        ModelKind::ALL
            .into_iter()
            .find(|k| *k != not && k.keys().contains(&key))
    }
}

/// `[model]` with `kind = "mlp"` (the default family).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpConfig {
    /// One network for f (`joint`, the paper) or a reward and a value head (`split`).
    pub heads: VrHeads,
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Split heads: the reward head's hidden layer sizes, when they differ from `hidden` (`[]`
    /// makes r linear in the features, as MaxEnt's reward; the value head keeps `hidden`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reward_hidden: Option<Vec<usize>>,
    /// Split heads: the value head also sees the state's cell on the dataset's grid, as two
    /// columns `grid_x` and `grid_y` appended to the features (standardised with them); the
    /// reward head does not. A departure from the paper for grid datasets whose features alias
    /// cells (objectworld's thresholded distances give 7 to 14 distinct rows of 25 cells at 5 x 5):
    /// there V differs between cells that look alike, and a value head on the features alone
    /// cannot follow it, so the fit of f, and the reward through it, suffers. The reward stays a
    /// function of the features, as MaxEnt's.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub value_coordinates: bool,
    /// Split heads: feature columns (by name) that only the value head reads, such as a road
    /// segment's travel-time distances to landmarks (`fairl generate road`): inputs on which the
    /// value to a destination depends but the reward should not. Moved after the others.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub value_features: Vec<String>,
    /// Split heads on trips with destinations: the value head also reads max(0, v(g) - v(s))
    /// and max(0, v(s) - v(g)) of the value-only columns v (`value_features`, and the cell with
    /// `value_coordinates`) of the state s and the goal g (`fairl_model::vr::goal_difference_inputs`).
    /// For landmark distances, the terms of the triangle inequality's bound on the road
    /// distance from s to g. A departure from the paper (which has no destinations).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub goal_differences: bool,
    /// With `value_coordinates`: the value head reads each cell as x / (width - 1) and
    /// y / (height - 1) times this span, whatever the grid's size and `normalize_features` (0,
    /// the default: the coordinates are scaled as the features are). Raw cell coordinates run to
    /// N - 1 and standardised ones span about 3.5 at every size; a fixed span of about 15 reads a
    /// world of any size as the raw cells of a 16 x 16 one, where the default was tuned.
    #[serde(skip_serializing_if = "is_zero")]
    pub coordinate_span: f64,
    /// The non-linearity between hidden layers, `tanh` (default), `relu` or `elu`.
    pub activation: Activation,
    /// Which feature columns are standardised (see [`ModelConfig::normalize_features`]).
    pub normalize_features: FeatureNormalization,
    /// How the output layer of the network (of each head, with split heads) starts.
    #[serde(skip_serializing_if = "OutputInit::is_random")]
    pub output_init: OutputInit,
}

/// `model.output_init`: how an MLP's output layer starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputInit {
    /// burn's default initialiser, as every other layer (the paper's network).
    #[default]
    Random,
    /// Weights and bias at zero: f (r and V) starts at 0, the uniform policy, whatever the hidden
    /// layers' draws, so that early stopping shrinks towards a zero reward rather than towards
    /// a random one (`fairl_model::vr::MlpVrConfig::zero_output`).
    Zeros,
}

impl OutputInit {
    fn is_random(&self) -> bool {
        *self == OutputInit::Random
    }

    /// Whether the output layer starts at zero.
    pub fn zeros(&self) -> bool {
        *self == OutputInit::Zeros
    }
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self {
            heads: VrHeads::Joint,
            // The library's defaults (fairl_model::vr::mlp), one place for every config: two
            // layers of 64 (they recovered objectworld rewards best of the sizes tried, 16 to 64
            // wide, 2 to 4 deep) and tanh, the paper's activation (fused on flex, it steps as
            // fast as relu).
            hidden: fairl_model::vr::default_hidden(),
            reward_hidden: None,
            value_features: Vec::new(),
            goal_differences: false,
            value_coordinates: false,
            coordinate_span: 0.0,
            activation: Activation::default(),
            normalize_features: FeatureNormalization::Standardize,
            output_init: OutputInit::Random,
        }
    }
}

/// `[model]` with `kind = "linear"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearConfig {
    /// Which feature columns are standardised (see [`ModelConfig::normalize_features`]).
    pub normalize_features: FeatureNormalization,
}

impl Default for LinearConfig {
    fn default() -> Self {
        Self {
            normalize_features: FeatureNormalization::Standardize,
        }
    }
}

/// `[model]`: one of the three families, tagged by `kind` (`mlp` when absent).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ModelConfig {
    /// `kind = "mlp"`.
    Mlp(MlpConfig),
    /// `kind = "linear"`.
    Linear(LinearConfig),
    /// `kind = "gp"`.
    Gp(GpConfig),
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig::Mlp(MlpConfig::default())
    }
}

impl ModelConfig {
    /// The family.
    pub fn kind(&self) -> ModelKind {
        match self {
            ModelConfig::Mlp(_) => ModelKind::Mlp,
            ModelConfig::Linear(_) => ModelKind::Linear,
            ModelConfig::Gp(_) => ModelKind::Gp,
        }
    }

    /// Which feature columns are standardised to zero mean and unit variance (statistics of the
    /// training MDP, stored in the run directory and reused on transfer): `true` every column,
    /// `false` none, `"except-indicators"` all but the 0/1 columns. Every family has this key.
    pub fn normalize_features(&self) -> FeatureNormalization {
        match self {
            ModelConfig::Mlp(c) => c.normalize_features,
            ModelConfig::Linear(c) => c.normalize_features,
            ModelConfig::Gp(c) => c.normalize_features,
        }
    }

    /// The MLP's keys, when the family is `mlp`.
    pub fn mlp(&self) -> Option<&MlpConfig> {
        match self {
            ModelConfig::Mlp(c) => Some(c),
            _ => None,
        }
    }

    /// The MLP's keys to change, when the family is `mlp`.
    pub fn mlp_mut(&mut self) -> Option<&mut MlpConfig> {
        match self {
            ModelConfig::Mlp(c) => Some(c),
            _ => None,
        }
    }

    /// `model.value_coordinates` of split heads (false for the linear family).
    pub fn value_coordinates(&self) -> bool {
        match self {
            ModelConfig::Mlp(c) => c.value_coordinates,
            ModelConfig::Gp(c) => c.value_coordinates,
            ModelConfig::Linear(_) => false,
        }
    }

    /// `model.value_features` of split MLP heads (empty otherwise).
    pub fn value_features(&self) -> &[String] {
        match self {
            ModelConfig::Mlp(c) if c.heads == VrHeads::Split => &c.value_features,
            _ => &[],
        }
    }

    /// `model.goal_differences` of split MLP heads (false otherwise).
    pub fn goal_differences(&self) -> bool {
        matches!(self, ModelConfig::Mlp(c) if c.heads == VrHeads::Split && c.goal_differences)
    }

    /// Turns `model.value_coordinates` off (the fallback on a dataset without a grid).
    pub fn disable_value_coordinates(&mut self) {
        match self {
            ModelConfig::Mlp(c) => c.value_coordinates = false,
            ModelConfig::Gp(c) => c.value_coordinates = false,
            ModelConfig::Linear(_) => {}
        }
    }

    /// `model.coordinate_span` with `model.value_coordinates` (0 without them, or for the linear
    /// family): the span the value head reads the cell at, 0 for the features' scaling.
    pub fn coordinate_span(&self) -> f64 {
        match self {
            ModelConfig::Mlp(c) if c.value_coordinates => c.coordinate_span,
            ModelConfig::Gp(c) if c.value_coordinates => c.coordinate_span,
            _ => 0.0,
        }
    }

    /// `model.heads` of an MLP or a GP; the linear family has one function for f (`joint`).
    pub fn heads(&self) -> VrHeads {
        match self {
            ModelConfig::Mlp(c) => c.heads,
            ModelConfig::Gp(c) => c.heads,
            ModelConfig::Linear(_) => VrHeads::Joint,
        }
    }

    /// The weight of the family's log prior in the objective relative to the paper's
    /// (`model.prior_weight` of a GP; 1 for a family without a prior).
    pub fn prior_weight(&self) -> f64 {
        match self {
            ModelConfig::Gp(c) => c.prior_weight,
            ModelConfig::Mlp(_) | ModelConfig::Linear(_) => 1.0,
        }
    }

    /// The checks of the family's keys; the message names the key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        match self {
            ModelConfig::Mlp(c) => {
                if c.hidden.contains(&0) {
                    return Err("model.hidden: layer sizes must be positive".into());
                }
                if let Some(sizes) = &c.reward_hidden {
                    if c.heads != VrHeads::Split {
                        return Err(
                            "model.reward_hidden: only split heads have a reward head (model.heads = \"split\")"
                                .into(),
                        );
                    }
                    if sizes.contains(&0) {
                        return Err("model.reward_hidden: layer sizes must be positive".into());
                    }
                }
                check_span(c.coordinate_span)?;
                if c.value_coordinates && c.heads != VrHeads::Split {
                    return Err(
                        "model.value_coordinates: only split heads have a value head of their own (model.heads = \"split\")"
                            .into(),
                    );
                }
                Ok(())
            }
            ModelConfig::Linear(_) => Ok(()),
            ModelConfig::Gp(c) => c.validate(),
        }
    }
}

impl<'de> Deserialize<'de> for ModelConfig {
    /// Reads `kind` (default `mlp`), then the other keys as that family's; a key of another
    /// family is refused with a message naming it and its family.
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let mut table = toml::Table::deserialize(deserializer)?;
        let kind = match table.remove("kind") {
            None => ModelKind::Mlp,
            Some(v) => ModelKind::deserialize(v).map_err(|e| {
                D::Error::custom(format!(
                    "model.kind: {}",
                    e.message().replace("unknown variant", "unknown family")
                ))
            })?,
        };
        let rest = toml::Value::Table(table);
        let family = |e: toml::de::Error| D::Error::custom(foreign_key_hint(e.message(), kind));
        Ok(match kind {
            ModelKind::Mlp => ModelConfig::Mlp(rest.try_into().map_err(family)?),
            ModelKind::Linear => ModelConfig::Linear(rest.try_into().map_err(family)?),
            ModelKind::Gp => ModelConfig::Gp(rest.try_into().map_err(family)?),
        })
    }
}

/// serde's `message` about a `[model]` table of family `kind`, with the family that owns an
/// unknown key when there is one. The message keeps serde's form (`unknown field `x`, expected
/// ...`), which the override errors parse.
fn foreign_key_hint(message: &str, kind: ModelKind) -> String {
    let unknown = message
        .strip_prefix("unknown field `")
        .and_then(|rest| rest.split_once('`'))
        .map(|(field, _)| field);
    match unknown.and_then(|field| Some((field, ModelKind::owner_of(field, kind)?))) {
        Some((field, owner)) => format!(
            "{message} (model.{field} is a key of model.kind = \"{}\"; this model is \"{}\")",
            owner.name(),
            kind.name()
        ),
        None => message.to_string(),
    }
}
