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
//! The reward head is of one of two families: an MLP (`model.kind = "mlp"`) or the sparse
//! Gaussian process of [`super::GpVr`] (`model.kind = "gp"`, `reward_gp`), with its supporting
//! inputs, kernel, whitening and log prior; the value head is always an MLP. The GP head's log
//! prior is the split function's ([`SplitVr::log_prior`]), so training keeps the paper's GP prior
//! term on the part of f that is the reward.
//!
//! With `reward_inputs` the reward head reads only the leading columns, and the value head also
//! the rest: inputs on which the value of a state depends but its reward should not (the trainer's
//! `model.value_coordinates` appends a grid cell's coordinates this way).
//!
//! With `goal_differences` (destinations, issue #34) the inputs are a state's row beside a goal's,
//! `[x_s | x_g]`, and the value head also reads the rectified differences of their last
//! `goal_differences` columns v: `[x_s | x_g | max(0, v_g - v_s) | max(0, v_s - v_g)]`
//! ([`goal_difference_inputs`]). For landmark distances these are the terms of the triangle
//! inequality's lower bound on the road distance from s to g, which a tanh layer on the raw rows
//! can only approximate.

use burn::config::Config;
use burn::module::Module;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use super::gp::{GpVr, GpVrConfig};
use super::mlp::{Activation, MlpVr, MlpVrConfig};

/// Configuration of [`SplitVr`]: a reward head (an MLP of `reward_hidden`, or the sparse GP of
/// `reward_gp`) and an MLP value head (`hidden`, `activation`) on `d_input` features, joined by
/// the discount `gamma`.
#[derive(Config, Debug)]
pub struct SplitVrConfig {
    /// Number of input features, the same for both heads.
    pub d_input: usize,
    /// Hidden layer sizes of the value head, and of an MLP reward head unless `reward_hidden` is
    /// given.
    #[config(default = "vec![32, 32]")]
    pub hidden: Vec<usize>,
    /// An MLP reward head's hidden layer sizes, when they differ from `hidden` (`Some(vec![])`:
    /// r is linear in the features). Must be `None` with `reward_gp`.
    #[config(default = "None")]
    pub reward_hidden: Option<Vec<usize>>,
    /// The non-linearity of the MLP heads.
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
    /// A sparse-GP reward head instead of an MLP (`None`: an MLP). Its `d_input` must be the
    /// number of columns the reward head reads (`reward_inputs`, or `d_input`), and its
    /// supporting inputs are rows of those columns.
    #[config(default = "None")]
    pub reward_gp: Option<GpVrConfig>,
    /// Start both MLP heads' output layers at zero ([`MlpVrConfig::zero_output`]): r = V = 0.
    #[config(default = false)]
    pub zero_output: bool,
    /// With inputs `[x_s | x_g]` (`d_input` even): the value head also reads the rectified
    /// differences of the last this-many columns of each half ([`goal_difference_inputs`]), so
    /// its first layer has `d_input + 2 goal_differences` inputs. `None`: the rows alone.
    #[config(default = "None")]
    pub goal_differences: Option<usize>,
}

/// The value head's inputs with goal differences: `[n, 2 d]` rows `[x_s | x_g]` ->
/// `[n, 2 d + 2 m]`, `[x_s | x_g | max(0, v_g - v_s) | max(0, v_s - v_g)]` with v the last `m`
/// columns of each half.
pub fn goal_difference_inputs(x: Tensor<2>, m: usize) -> Tensor<2> {
    let d = x.dims()[1] / 2;
    let state = x.clone().narrow(1, d - m, m);
    let goal = x.clone().narrow(1, 2 * d - m, m);
    let ahead = goal.sub(state);
    // relu rather than clamp_min(0): the same values (up to the sign of a zero), but burn's
    // autodiff backend runs clamp_min as a comparison and a mask fill even on these inputs, which
    // no gradient reaches: it was a seventh of a road step. relu is one elementwise pass.
    let behind = relu(ahead.clone().neg());
    Tensor::cat(vec![x, relu(ahead), behind], 1)
}

/// The value head's inputs: the features, with goal differences when `m` is given.
pub(super) fn value_inputs(x: Tensor<2>, m: Option<usize>) -> Tensor<2> {
    match m {
        Some(m) => goal_difference_inputs(x, m),
        None => x,
    }
}

/// f(s) = r(s) + gamma V(s) with an MLP or a sparse GP for r and an MLP for V.
///
/// Exactly one of `reward` and `reward_gp` is present. Two optional fields rather than an enum of
/// heads: burn names a parameter by its path, an enum adds the variant's name to every path, and
/// this way a split MLP's parameters keep the paths (`reward.layers.0.weight`, ...) of the
/// checkpoints written before the GP head existed.
#[derive(Module, Debug)]
pub struct SplitVr {
    pub(super) reward: Option<MlpVr>,
    pub(super) reward_gp: Option<GpVr>,
    pub(super) value: MlpVr,
    #[module(skip)]
    pub(super) gamma: f64,
    #[module(skip)]
    pub(super) reward_inputs: Option<usize>,
    #[module(skip)]
    pub(super) goal_differences: Option<usize>,
}

impl SplitVrConfig {
    /// Initialises the reward head, then the value head (a fixed order, so a seed fixes both; the
    /// GP head draws nothing).
    ///
    /// Panics when `reward_gp` is given together with `reward_hidden`, or with a `d_input` other
    /// than the reward head's columns (and as [`GpVrConfig::init`] does), and when
    /// `goal_differences` asks for more columns than half of `d_input` or `d_input` is odd.
    pub fn init(&self, device: &Device) -> SplitVr {
        let head = |d_input: usize, hidden: &[usize]| {
            MlpVrConfig::new(d_input)
                .with_hidden(hidden.to_vec())
                .with_activation(self.activation)
                .with_zero_output(self.zero_output)
        };
        let reward_inputs = self.reward_inputs.unwrap_or(self.d_input);
        let value_inputs = match self.goal_differences {
            Some(m) => {
                assert!(
                    self.d_input.is_multiple_of(2) && m <= self.d_input / 2,
                    "SplitVrConfig: goal_differences = {m} on {} inputs",
                    self.d_input
                );
                self.d_input + 2 * m
            }
            None => self.d_input,
        };
        let (reward, reward_gp) = match &self.reward_gp {
            Some(gp) => {
                assert!(
                    self.reward_hidden.is_none(),
                    "SplitVrConfig: reward_hidden and reward_gp are two reward heads"
                );
                assert_eq!(
                    gp.d_input, reward_inputs,
                    "SplitVrConfig: the GP reward head reads {reward_inputs} columns"
                );
                (None, Some(gp.init(device)))
            }
            None => {
                let hidden = self.reward_hidden.as_deref().unwrap_or(&self.hidden);
                (Some(head(reward_inputs, hidden).init(device)), None)
            }
        };
        SplitVr {
            reward,
            reward_gp,
            value: head(value_inputs, &self.hidden).init(device),
            gamma: self.gamma,
            reward_inputs: self.reward_inputs,
            goal_differences: self.goal_differences,
        }
    }
}

impl SplitVr {
    /// `features`: `[n, d_input]` -> f = r + gamma V `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        let r = self.reward(features.clone());
        r + self.value(features).mul_scalar(self.gamma)
    }

    /// The reward head: `[n, d_input]` -> r `[n]` (of the first `reward_inputs` columns).
    pub fn reward(&self, features: Tensor<2>) -> Tensor<1> {
        let features = match self.reward_inputs {
            Some(d) => features.narrow(1, 0, d),
            None => features,
        };
        match (&self.reward, &self.reward_gp) {
            (Some(mlp), _) => mlp.forward(features),
            (None, Some(gp)) => gp.forward(features),
            (None, None) => unreachable!("SplitVrConfig::init builds one reward head"),
        }
    }

    /// The value head: `[n, d_input]` -> V `[n]` (with goal differences, of
    /// [`goal_difference_inputs`]).
    pub fn value(&self, features: Tensor<2>) -> Tensor<1> {
        self.value
            .forward(value_inputs(features, self.goal_differences))
    }

    /// The columns whose goal differences the value head reads (`None`: none).
    pub fn goal_differences(&self) -> Option<usize> {
        self.goal_differences
    }

    /// The GP reward head's log prior (see [`GpVr::log_prior`]): `[1]`; `None` for an MLP head.
    pub fn log_prior(&self) -> Option<Tensor<1>> {
        self.reward_gp.as_ref().map(GpVr::log_prior)
    }

    /// The reward head when it is a sparse GP (its kernel parameters and supporting inputs).
    pub fn reward_gp(&self) -> Option<&GpVr> {
        self.reward_gp.as_ref()
    }

    /// The discount that joins the heads.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
}
