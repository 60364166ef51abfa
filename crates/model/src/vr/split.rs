//! A VR function split into a reward head and a value head: f(s) = r(s) + gamma V(s).
//!
//! A departure from the paper, behind `model.heads = "split"`. With one network for f, the
//! network's smoothness acts on f, and the reward R = f - gamma backup(P f) is a difference of two
//! large, nearly equal quantities wherever the demonstrations leave f loosely pinned: every error of
//! f reaches R amplified. With two heads the smoothness acts on r and V separately, and r is the
//! reward that is reported. The likelihood depends on f alone, so on its own it does not say how f
//! divides into r and V; [`crate::graph::consistency_penalty`] ties V to the backup of Q, which
//! makes r the reward whose Bellman equation the heads satisfy.
//!
//! With `reward_inputs` the reward head reads only the leading columns, and the value head also
//! the rest: inputs on which the value of a state depends but its reward should not (the trainer's
//! `model.value_coordinates` appends a grid cell's coordinates this way).

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::mlp::{Activation, MlpVr, MlpVrConfig};

/// Configuration of [`SplitVr`]: two MLPs (`hidden`, `activation`; the reward head's hidden
/// layers `reward_hidden` when given) on `d_input` features, joined by the discount `gamma`.
#[derive(Config, Debug)]
pub struct SplitVrConfig {
    /// Number of input features, the same for both heads.
    pub d_input: usize,
    /// Hidden layer sizes of the value head, and of the reward head unless `reward_hidden` is
    /// given.
    #[config(default = "vec![32, 32]")]
    pub hidden: Vec<usize>,
    /// The reward head's hidden layer sizes, when they differ from `hidden` (`Some(vec![])`: r
    /// is linear in the features).
    #[config(default = "None")]
    pub reward_hidden: Option<Vec<usize>>,
    /// The non-linearity of both heads.
    #[config(default = "Activation::Tanh")]
    pub activation: Activation,
    /// The discount that joins the heads: f = r + gamma V.
    #[config(default = 0.9)]
    pub gamma: f64,
    /// The number of leading feature columns the reward head sees, when fewer than `d_input`
    /// (`None`: all). The columns after them are the value head's alone: inputs on which the
    /// value depends but the reward should not, such as a state's position on a grid whose
    /// features alias distinct cells.
    #[config(default = "None")]
    pub reward_inputs: Option<usize>,
}

/// f(s) = r(s) + gamma V(s) with an MLP for each of r and V.
#[derive(Module, Debug)]
pub struct SplitVr {
    pub(super) reward: MlpVr,
    pub(super) value: MlpVr,
    #[module(skip)]
    pub(super) gamma: f64,
    #[module(skip)]
    pub(super) reward_inputs: Option<usize>,
}

impl SplitVrConfig {
    /// Initialises the reward head, then the value head (a fixed order, so a seed fixes both).
    pub fn init(&self, device: &Device) -> SplitVr {
        let head = |d_input: usize, hidden: &[usize]| {
            MlpVrConfig::new(d_input)
                .with_hidden(hidden.to_vec())
                .with_activation(self.activation)
        };
        let reward_hidden = self.reward_hidden.as_deref().unwrap_or(&self.hidden);
        let reward_inputs = self.reward_inputs.unwrap_or(self.d_input);
        SplitVr {
            reward: head(reward_inputs, reward_hidden).init(device),
            value: head(self.d_input, &self.hidden).init(device),
            gamma: self.gamma,
            reward_inputs: self.reward_inputs,
        }
    }
}

impl SplitVr {
    /// `features`: `[n, d_input]` -> f = r + gamma V `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        let r = self.reward(features.clone());
        r + self.value.forward(features).mul_scalar(self.gamma)
    }

    /// The reward head: `[n, d_input]` -> r `[n]` (of the first `reward_inputs` columns).
    pub fn reward(&self, features: Tensor<2>) -> Tensor<1> {
        match self.reward_inputs {
            Some(d) => self.reward.forward(features.narrow(1, 0, d)),
            None => self.reward.forward(features),
        }
    }

    /// The value head: `[n, d_input]` -> V `[n]`.
    pub fn value(&self, features: Tensor<2>) -> Tensor<1> {
        self.value.forward(features)
    }

    /// The discount that joins the heads.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
}
