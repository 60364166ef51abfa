//! A linear VR function: the log-likelihood is concave in its parameters.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

/// Configuration of [`LinearVr`]: f(s) = w . x(s) + c.
#[derive(Config, Debug)]
pub struct LinearVrConfig {
    /// Number of input features: the length of w.
    pub d_input: usize,
}

/// f(s) linear in the state's features.
#[derive(Module, Debug)]
pub struct LinearVr {
    pub(super) linear: Linear,
}

impl LinearVrConfig {
    /// Starts from zero weights: with a concave objective any start reaches the optimum, and zero
    /// is the start that assumes nothing.
    pub fn init(&self, device: &Device) -> LinearVr {
        let linear = LinearConfig::new(self.d_input, 1)
            .with_initializer(Initializer::Zeros)
            .init(device);
        LinearVr { linear }
    }
}

impl LinearVr {
    /// `features`: `[n, d_input]` -> VR values `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        self.linear.forward(features).squeeze_dim::<1>(1)
    }
}
