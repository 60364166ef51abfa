//! `[model]` with `kind = "gp"` ([`GpConfig`]): the paper's sparse GP for f, or a sparse-GP reward
//! head beside an MLP value head.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use fairl_model::vr::{Activation, Factorisation, KernelPrior};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize};

use crate::inducing::InducingMethod;
use crate::model_keys::{check_span, is_zero, VrHeads};
use crate::normalization::FeatureNormalization;

/// `[model]` with `kind = "gp"`: the paper's GP for f (`heads = "joint"`, the default), or a
/// sparse-GP reward head beside an MLP value head (`heads = "split"`, a departure: the split
/// heads of `kind = "mlp"` with the GP as the reward head's family).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpConfig {
    /// One GP for f (`joint`, the paper) or a GP reward head and an MLP value head (`split`).
    pub heads: VrHeads,
    /// Split heads: the value head's hidden layer sizes (the MLP default, [64, 64], when absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hidden: Option<Vec<usize>>,
    /// Split heads: the value head's non-linearity (`tanh` when absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub activation: Option<Activation>,
    /// Split heads: the value head also reads the state's cell, as for `kind = "mlp"`
    /// (`MlpConfig::value_coordinates`); the GP reward head and its supporting inputs keep the
    /// features alone.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub value_coordinates: bool,
    /// With `value_coordinates`: the span of the cell coordinates, as for `kind = "mlp"`
    /// (`MlpConfig::coordinate_span`).
    #[serde(skip_serializing_if = "is_zero")]
    pub coordinate_span: f64,
    /// Which feature columns are standardised (see `ModelConfig::normalize_features`).
    pub normalize_features: FeatureNormalization,
    /// Number of supporting states S_u (fewer when the data offer fewer distinct ones).
    pub inducing: usize,
    /// How S_u is chosen: random, kmeans, demonstrated or explicit (seeded by train.seed).
    pub inducing_method: InducingMethod,
    /// The states of `inducing_method = "explicit"`.
    pub inducing_states: Vec<usize>,
    /// Jitter on the kernel matrix's diagonal, relative to beta.
    pub jitter: f64,
    /// Prior on the signal variance beta, e.g. `{ kind = "lognormal", mean = 0.0, std = 1.0 }`
    /// or `{ kind = "gamma", shape = 2.0, rate = 1.0 }`; `{ kind = "none" }` (flat) by default.
    pub beta_prior: KernelPrior,
    /// Prior on every inverse squared length scale lambda_i (same forms as `beta_prior`).
    pub lambda_prior: KernelPrior,
    /// Learn f_u in whitened coordinates (same objective, far better conditioned for Adam);
    /// false learns f_u itself, as the paper's algorithm states it.
    pub whiten: bool,
    /// How the kernel matrix is factorised and back-substituted: `"ops"` (the default), the
    /// op-by-op recurrences, or `"fused"`, one op each with an analytic backward (the same
    /// results up to rounding, several times faster on the CPU backends; see
    /// `fairl_model::linalg`). Left out of the resolved config when `"ops"`.
    #[serde(skip_serializing_if = "is_ops", deserialize_with = "gp_factorisation")]
    pub gp_factorisation: Factorisation,
    /// The weight of the GP's log prior in the objective, relative to the paper's (1, the
    /// default: the log prior counted once against the summed NLL of the training pairs, so
    /// `prior_weight / N` per pair). 0 drops it (the whitened values then have Adam's weight
    /// decay alone); a departure from the paper when not 1. Left out of the resolved config
    /// when 1.
    #[serde(skip_serializing_if = "is_one")]
    pub prior_weight: f64,
    /// The GP's mean function: `"zero"` (the default, the paper's) or `"linear"`, a learned
    /// w . x + b of the GP's columns under the kernel expansion (a departure; see
    /// `fairl_model::vr::gp`). Left out of the resolved config when `"zero"`.
    #[serde(skip_serializing_if = "GpMean::is_zero", deserialize_with = "gp_mean")]
    pub gp_mean: GpMean,
}

/// `model.gp_mean`: the GP's mean function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GpMean {
    /// The zero mean (the paper's GP).
    #[default]
    Zero,
    /// A learned linear function of the GP's input columns.
    Linear,
}

impl GpMean {
    fn is_zero(&self) -> bool {
        *self == GpMean::Zero
    }
}

impl Default for GpConfig {
    fn default() -> Self {
        Self {
            heads: VrHeads::Joint,
            hidden: None,
            activation: None,
            value_coordinates: false,
            coordinate_span: 0.0,
            normalize_features: FeatureNormalization::Standardize,
            inducing: 64,
            inducing_method: InducingMethod::Random,
            inducing_states: Vec::new(),
            jitter: 1e-6,
            beta_prior: KernelPrior::None,
            lambda_prior: KernelPrior::None,
            whiten: true,
            gp_factorisation: Factorisation::Ops,
            prior_weight: 1.0,
            gp_mean: GpMean::Zero,
        }
    }
}

impl GpConfig {
    /// The value head's hidden layer sizes of split heads: `hidden`, or the MLP default.
    pub fn value_hidden(&self) -> Vec<usize> {
        self.hidden
            .clone()
            .unwrap_or_else(fairl_model::vr::default_hidden)
    }

    /// The checks of the GP keys; the message names the key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if self.heads != VrHeads::Split {
            let given = [
                ("hidden", self.hidden.is_some()),
                ("activation", self.activation.is_some()),
                ("value_coordinates", self.value_coordinates),
                ("coordinate_span", self.coordinate_span != 0.0),
            ];
            if let Some((key, _)) = given.iter().find(|(_, given)| *given) {
                return Err(invalid!(
                    "model.{key} is a key of the value head of split heads (model.heads = \"split\"); \
                     the paper's GP (model.heads = \"joint\", the default of model.kind = \"gp\") \
                     is one kernel expansion for f: remove model.{key} or set model.heads = \"split\""
                ));
            }
        }
        if self.hidden.as_ref().is_some_and(|h| h.contains(&0)) {
            return Err("model.hidden: layer sizes must be positive".into());
        }
        check_span(self.coordinate_span)?;
        if self.inducing == 0 {
            return Err("model.inducing must be at least 1".into());
        }
        if !(self.jitter > 0.0 && self.jitter.is_finite()) {
            return Err(invalid!(
                "model.jitter = {} must be a positive number",
                self.jitter
            ));
        }
        if !(self.prior_weight >= 0.0 && self.prior_weight.is_finite()) {
            return Err(invalid!(
                "model.prior_weight = {} must be a finite number >= 0 (1 is the paper's objective)",
                self.prior_weight
            ));
        }
        self.beta_prior
            .validate()
            .map_err(|e| invalid!("model.beta_prior: {e}"))?;
        self.lambda_prior
            .validate()
            .map_err(|e| invalid!("model.lambda_prior: {e}"))?;
        let explicit = self.inducing_method == InducingMethod::Explicit;
        if explicit && self.inducing_states.is_empty() {
            return Err(
                "model.inducing_method = \"explicit\" needs a non-empty model.inducing_states"
                    .into(),
            );
        }
        if !explicit && !self.inducing_states.is_empty() {
            return Err(invalid!(
                "model.inducing_states is given but model.inducing_method = \"{}\"; set it to \"explicit\"",
                self.inducing_method.name()
            ));
        }
        let mut seen = std::collections::HashSet::new();
        if let Some(s) = self.inducing_states.iter().find(|&&s| !seen.insert(s)) {
            return Err(invalid!("model.inducing_states lists state {s} twice"));
        }
        Ok(())
    }
}

/// `model.gp_factorisation`, its error naming the key (serde's names only the value).
fn gp_factorisation<'de, D: Deserializer<'de>>(d: D) -> Result<Factorisation, D::Error> {
    Factorisation::deserialize(d)
        .map_err(|e| D::Error::custom(format!("model.gp_factorisation: {e}")))
}

/// `model.gp_mean`, its error naming the key.
fn gp_mean<'de, D: Deserializer<'de>>(d: D) -> Result<GpMean, D::Error> {
    GpMean::deserialize(d).map_err(|e| D::Error::custom(format!("model.gp_mean: {e}")))
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

fn is_ops(f: &Factorisation) -> bool {
    *f == Factorisation::Ops
}
