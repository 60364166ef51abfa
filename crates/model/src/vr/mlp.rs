//! A multi-layer perceptron VR function.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::activation;
use burn::tensor::{Device, Tensor};
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use serde::{Deserialize, Serialize};

use crate::layer::{dense, LayerActivation};

/// The non-linearity between hidden layers; tanh, the paper's choice, by default (for every
/// config of fairl: the library's, `fairl train`'s `[model]` and the clinical one).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(0, x).
    Relu,
    /// tanh x (the paper's choice, the default), fused and vectorised on flex.
    #[default]
    Tanh,
    /// x for x > 0, exp(x) - 1 otherwise.
    Elu,
}

impl Activation {
    /// `act(x W + b)` for a hidden layer: one fused op for tanh and relu (`crate::layer`), the
    /// affine map and burn's elu for elu.
    fn layer(&self, layer: &Linear, x: Tensor<2>) -> Tensor<2> {
        match self {
            Activation::Relu => affine(layer, x, LayerActivation::Relu),
            Activation::Tanh => affine(layer, x, LayerActivation::Tanh),
            Activation::Elu => activation::elu(affine(layer, x, LayerActivation::Identity), 1.0),
        }
    }
    /// The lowercase name that parsing accepts (`relu`, `tanh`, `elu`).
    pub fn name(&self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Elu => "elu",
        }
    }
}

impl std::str::FromStr for Activation {
    type Err = InvalidSetting;
    fn from_str(s: &str) -> Result<Self, InvalidSetting> {
        match s {
            "relu" => Ok(Activation::Relu),
            "tanh" => Ok(Activation::Tanh),
            "elu" => Ok(Activation::Elu),
            other => Err(invalid!(
                "unknown activation `{other}`: expected relu, tanh or elu"
            )),
        }
    }
}

/// The hidden layer sizes of an MLP VR function when a config gives none.
pub fn default_hidden() -> Vec<usize> {
    vec![64, 64]
}

/// Configuration of [`MlpVr`]: `d_input` features, then one `Linear` + activation per entry of
/// `hidden`, then a `Linear` to one output. The paper uses tanh with `[100, 50, 25]` for the clinical
/// data and four layers as wide as the features for objectworld.
#[derive(Config, Debug)]
pub struct MlpVrConfig {
    /// Number of input features.
    pub d_input: usize,
    /// Hidden layer sizes, input side first (`[]`: f is linear in the features).
    #[config(default = "default_hidden()")]
    pub hidden: Vec<usize>,
    /// The non-linearity after every hidden layer.
    #[config(default = "Activation::default()")]
    pub activation: Activation,
    /// Start the output layer at zero (weights and bias), so that f starts at 0 whatever the
    /// hidden layers' draws: early stopping then shrinks towards f = 0 (the uniform policy)
    /// rather than towards a random function. `false`: burn's default initialiser.
    #[config(default = false)]
    pub zero_output: bool,
}

/// f(s) as a multi-layer perceptron of the state's features.
#[derive(Module, Debug)]
pub struct MlpVr {
    pub(super) layers: Vec<Linear>,
    pub(super) output: Linear,
    #[module(skip)]
    pub(super) activation: Activation,
}

impl MlpVrConfig {
    /// Initialises the hidden layers, input side first, then the output layer, with burn's default
    /// `Linear` initialiser (so a seeded device gives the same network; the output layer at zero
    /// with `zero_output`).
    pub fn init(&self, device: &Device) -> MlpVr {
        let mut layers = Vec::with_capacity(self.hidden.len());
        let mut d = self.d_input;
        for &h in &self.hidden {
            layers.push(LinearConfig::new(d, h).init(device));
            d = h;
        }
        let output = LinearConfig::new(d, 1);
        let output = if self.zero_output {
            output.with_initializer(Initializer::Zeros)
        } else {
            output
        };
        MlpVr {
            layers,
            output: output.init(device),
            activation: self.activation,
        }
    }
}

impl MlpVr {
    /// `features`: `[n, d_input]` -> VR values `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        let mut x = features;
        for layer in &self.layers {
            x = self.activation.layer(layer, x);
        }
        affine(&self.output, x, LayerActivation::Identity).squeeze_dim::<1>(1)
    }
}

/// `act(x W + b)` of `layer` as one fused op (`crate::layer`); a layer without a bias (none
/// that fairl builds) adds zeros.
fn affine(layer: &Linear, x: Tensor<2>, act: LayerActivation) -> Tensor<2> {
    let weight = layer.weight.val();
    let bias = match &layer.bias {
        Some(bias) => bias.val(),
        None => Tensor::zeros([weight.dims()[1]], &weight.device()),
    };
    dense(x, weight, bias, act)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    /// The tanh network equals the network with burn's own tanh layers.
    #[test]
    fn tanh_network_is_burns_tanh_network() {
        let device = Device::flex();
        for hidden in [vec![], vec![7], vec![16, 8, 5]] {
            device.seed(3);
            let mlp = MlpVrConfig::new(4)
                .with_hidden(hidden.clone())
                .with_activation(Activation::Tanh)
                .init(&device);
            let x: Vec<f32> = (0..40)
                .map(|i| ((i * 37 % 23) as f32 - 11.0) / 3.0)
                .collect();
            let x = Tensor::<2>::from_data(TensorData::new(x, [10, 4]), &device);
            let mut h = x.clone();
            for layer in &mlp.layers {
                h = layer.forward(h).tanh();
            }
            let reference = mlp.output.forward(h).squeeze_dim::<1>(1);
            let diff = (mlp.forward(x) - reference)
                .abs()
                .max()
                .into_scalar::<f32>();
            assert!(diff < 1e-5, "hidden {hidden:?}: differs by {diff}");
        }
    }

    /// `zero_output` starts f at 0 everywhere; without it f starts as a random function.
    #[test]
    fn zero_output_starts_f_at_zero() {
        let device = Device::flex();
        let config = MlpVrConfig::new(4).with_hidden(vec![6, 5]);
        let x: Vec<f32> = (0..20).map(|i| (i as f32 - 9.5) / 4.0).collect();
        let x = Tensor::<2>::from_data(TensorData::new(x, [5, 4]), &device);
        device.seed(5);
        let zero = config.clone().with_zero_output(true).init(&device);
        let f = zero
            .forward(x.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!(f.iter().all(|&v| v == 0.0), "{f:?}");
        device.seed(5);
        let random = config.init(&device);
        let r = random.forward(x).into_data().try_to_vec::<f32>().unwrap();
        assert!(r.iter().any(|&v| v != 0.0));
    }
}
