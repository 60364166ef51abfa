//! The parameters of the dense VR functions (MLP, linear, split heads) as plain arrays, for
//! export to formats that evaluate f without fairl (`fairl export`, `Run.export_safetensors`).

use burn::nn::Linear;
use burn::tensor::Tensor;

use super::{Activation, LinearVr, MlpVr, SplitVr, VrFunction};

/// One `Linear` layer: y = x W + b with `weight` row-major `[d_in, d_out]` and `bias` `[d_out]`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseLayer {
    /// Number of inputs.
    pub d_in: usize,
    /// Number of outputs (1 for the last layer of a [`DenseNet`]).
    pub d_out: usize,
    /// The weights W, row-major `[d_in, d_out]`.
    pub weight: Vec<f32>,
    /// The bias b, `[d_out]` (zeros for a layer without a bias).
    pub bias: Vec<f32>,
}

/// A stack of dense layers with `activation` after every layer but the last (which outputs one
/// value): f(x) = L_n(act(... act(L_0(x)))).
#[derive(Debug, Clone, PartialEq)]
pub struct DenseNet {
    /// The layers from the input side to the output, which has one value.
    pub layers: Vec<DenseLayer>,
    /// `None` for a single linear layer.
    pub activation: Option<Activation>,
}

/// The dense form of a VR function: one network, or the split heads with f = r + gamma V.
#[derive(Debug, Clone, PartialEq)]
pub enum DenseVr {
    /// One network for f (the MLP and linear families).
    Single(DenseNet),
    /// Split heads: f = r + gamma V, with r the reported reward.
    Split {
        /// The reward head r.
        reward: DenseNet,
        /// The value head V.
        value: DenseNet,
        /// The discount that joins the heads.
        gamma: f64,
    },
}

fn host(t: Tensor<1>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap_or_default()
}

fn dense(linear: &Linear) -> DenseLayer {
    let [d_in, d_out] = linear.weight.val().dims();
    let weight = host(linear.weight.val().reshape([d_in * d_out]));
    let bias = match &linear.bias {
        Some(b) => host(b.val()),
        None => vec![0.0; d_out],
    };
    DenseLayer {
        d_in,
        d_out,
        weight,
        bias,
    }
}

impl MlpVr {
    /// The hidden layers and the output layer, in order.
    pub fn dense(&self) -> DenseNet {
        let mut layers: Vec<DenseLayer> = self.layers.iter().map(dense).collect();
        layers.push(dense(&self.output));
        DenseNet {
            layers,
            activation: Some(self.activation),
        }
    }
}

impl LinearVr {
    /// The single layer, with no activation.
    pub fn dense(&self) -> DenseNet {
        DenseNet {
            layers: vec![dense(&self.linear)],
            activation: None,
        }
    }
}

impl SplitVr {
    /// Both heads and the discount that joins them; `None` for a GP reward head (a kernel
    /// expansion, not layers) and for a value head that reads goal differences (not a plain
    /// stack of layers on the inputs).
    pub fn dense(&self) -> Option<DenseVr> {
        if self.goal_differences.is_some() {
            return None;
        }
        Some(DenseVr::Split {
            reward: self.reward.as_ref()?.dense(),
            value: self.value.dense(),
            gamma: self.gamma,
        })
    }
}

impl VrFunction {
    /// The dense form, or `None` for the GP and split heads with a GP reward head (a kernel
    /// expansion, not layers) and for an ensemble (several networks: take its members' dense
    /// forms).
    pub fn dense(&self) -> Option<DenseVr> {
        match self {
            VrFunction::Mlp(m) => Some(DenseVr::Single(m.dense())),
            VrFunction::Linear(l) => Some(DenseVr::Single(l.dense())),
            VrFunction::Split(s) => s.dense(),
            VrFunction::Gp(_) | VrFunction::Ensemble(_) => None,
        }
    }
}
