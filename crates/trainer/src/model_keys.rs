//! What the `[model]` families share: `model.heads` ([`VrHeads`]) and the checks of the keys
//! that more than one family takes.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use serde::{Deserialize, Serialize};

/// `model.heads`: how an MLP or GP VR function is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VrHeads {
    /// One network for f, the reward R = f - gamma V (the paper).
    #[default]
    Joint,
    /// A reward head r (an MLP, or the sparse GP for `kind = "gp"`) and an MLP value head V,
    /// f = r + gamma V, the reward R = r; the heads are tied by `irl.consistency` (a departure
    /// from the paper: see `fairl_model::vr::SplitVr`).
    Split,
}

impl VrHeads {
    /// The config spelling of `model.heads`: `joint` or `split`.
    pub fn name(&self) -> &'static str {
        match self {
            VrHeads::Joint => "joint",
            VrHeads::Split => "split",
        }
    }
}

pub(crate) fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// `model.coordinate_span` must be a finite span >= 0.
pub(crate) fn check_span(span: f64) -> Result<(), InvalidSetting> {
    if span.is_finite() && span >= 0.0 {
        return Ok(());
    }
    Err(invalid!(
        "model.coordinate_span = {span} must be a finite span >= 0 (0: the coordinates are \
         scaled as the features)"
    ))
}
