//! VR functions f(s) = r(s) + gamma V(s): every family behind one [`VrFunction`] enum, so the
//! trainer treats them all the same.

pub mod cholesky;
mod gp;
mod linear;
mod mlp;

pub use gp::{GpVr, GpVrConfig, KernelPrior};
pub use linear::{LinearVr, LinearVrConfig};
pub use mlp::{Activation, MlpVr, MlpVrConfig};

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// Which VR function to build.
#[derive(Config, Debug)]
pub enum VrFunctionConfig {
    Mlp(MlpVrConfig),
    Linear(LinearVrConfig),
    Gp(GpVrConfig),
}

/// A VR function of any family.
// The GP variant is a few hundred bytes of parameter handles, moved once per optimiser step:
// boxing it would buy nothing measurable.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum VrFunction {
    Mlp(MlpVr),
    Linear(LinearVr),
    Gp(GpVr),
}

impl VrFunctionConfig {
    /// Initialises the parameters on `device` (an autodiff device for training).
    pub fn init(&self, device: &Device) -> VrFunction {
        match self {
            VrFunctionConfig::Mlp(c) => VrFunction::Mlp(c.init(device)),
            VrFunctionConfig::Linear(c) => VrFunction::Linear(c.init(device)),
            VrFunctionConfig::Gp(c) => VrFunction::Gp(c.init(device)),
        }
    }
    /// Number of input features.
    pub fn d_input(&self) -> usize {
        match self {
            VrFunctionConfig::Mlp(c) => c.d_input,
            VrFunctionConfig::Linear(c) => c.d_input,
            VrFunctionConfig::Gp(c) => c.d_input,
        }
    }
}

impl VrFunction {
    /// `features`: `[n, d_input]` -> VR values f `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        match self {
            VrFunction::Mlp(m) => m.forward(features),
            VrFunction::Linear(m) => m.forward(features),
            VrFunction::Gp(m) => m.forward(features),
        }
    }

    /// The log-prior of the parameters added to the log-likelihood (the GP prior term for the
    /// Gaussian-process family); `None` for families without one.
    pub fn log_prior(&self) -> Option<Tensor<1>> {
        match self {
            VrFunction::Mlp(_) | VrFunction::Linear(_) => None,
            VrFunction::Gp(m) => Some(m.log_prior()),
        }
    }
}
