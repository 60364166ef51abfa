//! M MLP-family VR functions (MLP, split heads with an MLP reward head) as one module whose
//! parameters carry a leading member axis: the ensemble members (or any set of trainings of one
//! configuration) trained as one batched computation.
//!
//! The members' inputs are not padded to one shape: each member evaluates its own rows (its own
//! minibatch's successors), so the member axis is a split of the rows into one block per member
//! ([`crate::layer::dense_blocks`]: `[n, d]` rows in M blocks times `[M, d, h]` weights, one op
//! per layer). Block m of every output is what member m computes alone, to the bit, and so are
//! the gradients at its slice of each stacked parameter; Adam is elementwise, so one optimiser
//! step over the stacked parameters is each member's own step.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::Tensor;

use super::mlp::{Activation, MlpVr};
use super::split::SplitVr;
use super::VrFunction;
use crate::layer::{dense_blocks, LayerActivation};

/// The layers of M MLPs of one shape, stacked: weight `[M, d_in, d_out]`, bias `[M, d_out]`,
/// input side first, the last layer the output (one value, no activation).
#[derive(Module, Debug)]
pub struct StackedMlp {
    weights: Vec<Param<Tensor<3>>>,
    biases: Vec<Param<Tensor<2>>>,
    #[module(skip)]
    activation: Activation,
}

/// M VR functions of one MLP-family configuration with a leading member axis; see the module
/// documentation. Built from the members ([`StackedVr::stack`]) and taken apart into them
/// ([`StackedVr::unstack`]), so a member's checkpoints and outputs are those of its own
/// training.
#[derive(Module, Debug)]
pub struct StackedVr {
    /// f itself (one network), or the value head of split heads.
    net: StackedMlp,
    /// The reward head of split heads.
    reward: Option<StackedMlp>,
    #[module(skip)]
    gamma: f64,
    #[module(skip)]
    reward_inputs: Option<usize>,
    #[module(skip)]
    goal_differences: Option<usize>,
    #[module(skip)]
    members: usize,
}

/// One stacked parameter from the members' tensors: a fresh leaf `[M, ...]`.
fn stack<const D: usize, const S: usize>(parts: Vec<Tensor<D>>) -> Param<Tensor<S>> {
    let parts = parts.into_iter().map(|t| t.unsqueeze_dim(0)).collect();
    Param::from_tensor(Tensor::cat(parts, 0).detach())
}

impl StackedMlp {
    fn stack(members: &[&MlpVr]) -> Option<Self> {
        let first = members.first()?;
        let depth = first.layers.len() + 1;
        let layer =
            |m: &MlpVr, i: usize| -> Linear { m.layers.get(i).unwrap_or(&m.output).clone() };
        let (mut weights, mut biases) = (Vec::new(), Vec::new());
        for i in 0..depth {
            let mut ws = Vec::new();
            let mut bs = Vec::new();
            for m in members {
                if m.layers.len() + 1 != depth || m.activation != first.activation {
                    return None;
                }
                let l = layer(m, i);
                let w = l.weight.val();
                let b = match &l.bias {
                    Some(b) => b.val(),
                    None => Tensor::zeros([w.dims()[1]], &w.device()),
                };
                ws.push(w);
                bs.push(b);
            }
            weights.push(stack(ws));
            biases.push(stack(bs));
        }
        Some(Self {
            weights,
            biases,
            activation: first.activation,
        })
    }

    /// Member `m`'s network, its parameters fresh leaves with member m's values.
    fn member(&self, m: usize) -> MlpVr {
        let linear = |i: usize| {
            let [_, d_in, d_out] = self.weights[i].val().dims();
            let w = self.weights[i].val().narrow(0, m, 1).reshape([d_in, d_out]);
            let b = self.biases[i].val().narrow(0, m, 1).reshape([d_out]);
            Linear {
                weight: Param::from_tensor(w.detach()),
                bias: Some(Param::from_tensor(b.detach())),
            }
        };
        let depth = self.weights.len();
        MlpVr {
            layers: (0..depth - 1).map(linear).collect(),
            output: linear(depth - 1),
            activation: self.activation,
        }
    }

    /// `x` `[n, d_in]` in the members' `blocks` of rows -> `[n]`, block m member m's values.
    fn forward(&self, x: Tensor<2>, blocks: &[usize]) -> Tensor<1> {
        let last = self.weights.len() - 1;
        let hidden = match self.activation {
            Activation::Relu => LayerActivation::Relu,
            Activation::Tanh => LayerActivation::Tanh,
            Activation::Elu => LayerActivation::Identity,
        };
        let mut x = x;
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            let act = if i == last {
                LayerActivation::Identity
            } else {
                hidden
            };
            x = dense_blocks(x, w.val(), b.val(), blocks, act);
            if i != last && self.activation == Activation::Elu {
                x = burn::tensor::activation::elu(x, 1.0);
            }
        }
        x.squeeze_dim::<1>(1)
    }
}

impl StackedVr {
    /// The members stacked, in order; `None` when they are not all of one MLP-family shape (MLP
    /// networks of one depth, or split heads with MLP reward heads) or there are none.
    pub fn stack(members: &[VrFunction]) -> Option<Self> {
        let mlps: Option<Vec<&MlpVr>> = members
            .iter()
            .map(|m| match m {
                VrFunction::Mlp(m) => Some(m),
                _ => None,
            })
            .collect();
        if let Some(mlps) = mlps {
            return Some(Self {
                net: StackedMlp::stack(&mlps)?,
                reward: None,
                gamma: 0.0,
                reward_inputs: None,
                goal_differences: None,
                members: members.len(),
            });
        }
        let splits: Vec<&SplitVr> = members
            .iter()
            .map(|m| match m {
                VrFunction::Split(s) if s.reward.is_some() => Some(s),
                _ => None,
            })
            .collect::<Option<_>>()?;
        let first = splits.first()?;
        if splits.iter().any(|s| {
            s.gamma != first.gamma
                || s.reward_inputs != first.reward_inputs
                || s.goal_differences != first.goal_differences
        }) {
            return None;
        }
        let rewards: Vec<&MlpVr> = splits.iter().filter_map(|s| s.reward.as_ref()).collect();
        let values: Vec<&MlpVr> = splits.iter().map(|s| &s.value).collect();
        Some(Self {
            net: StackedMlp::stack(&values)?,
            reward: Some(StackedMlp::stack(&rewards)?),
            gamma: first.gamma,
            reward_inputs: first.reward_inputs,
            goal_differences: first.goal_differences,
            members: members.len(),
        })
    }

    /// The members, in order, each a VR function of its own with fresh parameters holding its
    /// values (what [`StackedVr::stack`] took, to the bit, after as many identical steps).
    pub fn unstack(&self) -> Vec<VrFunction> {
        (0..self.members)
            .map(|m| match &self.reward {
                None => VrFunction::Mlp(self.net.member(m)),
                Some(reward) => VrFunction::Split(SplitVr {
                    reward: Some(reward.member(m)),
                    reward_gp: None,
                    value: self.net.member(m),
                    gamma: self.gamma,
                    reward_inputs: self.reward_inputs,
                    goal_differences: self.goal_differences,
                }),
            })
            .collect()
    }

    /// The number of members.
    pub fn members(&self) -> usize {
        self.members
    }

    /// f at `features` `[n, d_input]` in the members' `blocks` of rows -> `[n]`.
    pub fn forward(&self, features: Tensor<2>, blocks: &[usize]) -> Tensor<1> {
        match &self.reward {
            None => self.net.forward(features, blocks),
            Some(_) => {
                let r = self.reward(features.clone(), blocks).expect("split heads");
                let v = self.value(features, blocks).expect("split heads");
                r + v.mul_scalar(self.gamma)
            }
        }
    }

    /// The reward heads of split heads (`None` for one network): `[n, d_input]` -> `[n]`.
    pub fn reward(&self, features: Tensor<2>, blocks: &[usize]) -> Option<Tensor<1>> {
        let head = self.reward.as_ref()?;
        let features = match self.reward_inputs {
            Some(d) => features.narrow(1, 0, d),
            None => features,
        };
        Some(head.forward(features, blocks))
    }

    /// The discount joining split heads; `None` for one network.
    pub fn split_gamma(&self) -> Option<f64> {
        self.reward.as_ref().map(|_| self.gamma)
    }

    /// The value heads of split heads (`None` for one network): `[n, d_input]` -> `[n]`.
    pub fn value(&self, features: Tensor<2>, blocks: &[usize]) -> Option<Tensor<1>> {
        self.reward.as_ref()?;
        let inputs = super::split::value_inputs(features, self.goal_differences);
        Some(self.net.forward(inputs, blocks))
    }
}
