//! A multi-layer perceptron VR function.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// The non-linearity between hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Relu,
    Tanh,
    Elu,
}

impl Activation {
    fn apply<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Relu => activation::relu(x),
            // tanh(x) = 2 sigmoid(2x) - 1: burn-flex evaluates tanh with scalar libm calls and its
            // backward recomputes it, while sigmoid has a fused backward on its output. On a
            // [9025, 64] activation this is 3x faster forward + backward
            // (`cargo run --release -p fairl-model --example act_bench`).
            Activation::Tanh => activation::sigmoid(x.mul_scalar(2.0))
                .mul_scalar(2.0)
                .sub_scalar(1.0),
            Activation::Elu => activation::elu(x, 1.0),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Elu => "elu",
        }
    }
}

impl std::str::FromStr for Activation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "relu" => Ok(Activation::Relu),
            "tanh" => Ok(Activation::Tanh),
            "elu" => Ok(Activation::Elu),
            other => Err(format!(
                "unknown activation `{other}`: expected relu, tanh or elu"
            )),
        }
    }
}

/// Configuration of [`MlpVr`]: `d_input` features, then one `Linear` + activation per entry of
/// `hidden`, then a `Linear` to one output. The paper uses tanh with `[100, 50, 25]` for the clinical
/// data and four layers as wide as the features for objectworld.
#[derive(Config, Debug)]
pub struct MlpVrConfig {
    pub d_input: usize,
    #[config(default = "vec![64, 64]")]
    pub hidden: Vec<usize>,
    #[config(default = "Activation::Tanh")]
    pub activation: Activation,
}

/// f(s) as a multi-layer perceptron of the state's features.
#[derive(Module, Debug)]
pub struct MlpVr {
    layers: Vec<Linear>,
    output: Linear,
    #[module(skip)]
    activation: Activation,
}

impl MlpVrConfig {
    pub fn init(&self, device: &Device) -> MlpVr {
        let mut layers = Vec::with_capacity(self.hidden.len());
        let mut d = self.d_input;
        for &h in &self.hidden {
            layers.push(LinearConfig::new(d, h).init(device));
            d = h;
        }
        MlpVr {
            layers,
            output: LinearConfig::new(d, 1).init(device),
            activation: self.activation,
        }
    }
}

impl MlpVr {
    /// `features`: `[n, d_input]` -> VR values `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        let mut x = features;
        for layer in &self.layers {
            x = self.activation.apply(layer.forward(x));
        }
        self.output.forward(x).squeeze_dim::<1>(1)
    }
}
