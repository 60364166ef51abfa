//! VR functions f(s) = r(s) + gamma V(s): every family behind one [`VrFunction`] enum, so the
//! trainer treats them all the same.

pub mod cholesky;
pub mod dense;
mod ensemble;
mod gp;
mod linear;
mod mlp;
mod split;
mod stacked;

pub use cholesky::Factorisation;
pub use ensemble::EnsembleVr;
pub use gp::{GpVr, GpVrConfig, KernelPrior};
pub use linear::{LinearVr, LinearVrConfig};
pub use mlp::{default_hidden, Activation, MlpVr, MlpVrConfig};
pub use split::{goal_difference_inputs, SplitVr, SplitVrConfig};
pub use stacked::StackedVr;

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// Which VR function to build.
#[derive(Config, Debug)]
pub enum VrFunctionConfig {
    /// A multi-layer perceptron for f (`model.kind = "mlp"`, `model.heads = "joint"`).
    Mlp(MlpVrConfig),
    /// f linear in the features (`model.kind = "linear"`).
    Linear(LinearVrConfig),
    /// A sparse Gaussian process (`model.kind = "gp"`).
    Gp(GpVrConfig),
    /// A reward head (an MLP or a sparse GP) and an MLP value head (`model.heads = "split"`).
    Split(SplitVrConfig),
}

/// A VR function of any family.
// The GP variant is a few hundred bytes of parameter handles, moved once per optimiser step:
// boxing it would buy nothing measurable.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum VrFunction {
    /// A multi-layer perceptron; see [`MlpVr`].
    Mlp(MlpVr),
    /// Linear in the features; see [`LinearVr`].
    Linear(LinearVr),
    /// A sparse Gaussian process; see [`GpVr`].
    Gp(GpVr),
    /// A reward head and a value head; see [`SplitVr`].
    Split(SplitVr),
    /// The mean of members trained apart (`train.ensemble`); see [`EnsembleVr`].
    Ensemble(EnsembleVr),
}

impl VrFunctionConfig {
    /// Initialises the parameters on `device` (an autodiff device for training).
    pub fn init(&self, device: &Device) -> VrFunction {
        match self {
            VrFunctionConfig::Mlp(c) => VrFunction::Mlp(c.init(device)),
            VrFunctionConfig::Linear(c) => VrFunction::Linear(c.init(device)),
            VrFunctionConfig::Gp(c) => VrFunction::Gp(c.init(device)),
            VrFunctionConfig::Split(c) => VrFunction::Split(c.init(device)),
        }
    }

    /// `members` freshly initialised VR functions of this configuration as an ensemble (the
    /// shape a finished `train.ensemble` run's model loads into); one member is the plain VR
    /// function.
    pub fn init_ensemble(&self, device: &Device, members: usize) -> VrFunction {
        if members <= 1 {
            return self.init(device);
        }
        VrFunction::Ensemble(EnsembleVr::new(
            (0..members).map(|_| self.init(device)).collect(),
        ))
    }
    /// Number of input features.
    pub fn d_input(&self) -> usize {
        match self {
            VrFunctionConfig::Mlp(c) => c.d_input,
            VrFunctionConfig::Linear(c) => c.d_input,
            VrFunctionConfig::Gp(c) => c.d_input,
            VrFunctionConfig::Split(c) => c.d_input,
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
            VrFunction::Split(m) => m.forward(features),
            VrFunction::Ensemble(m) => m.forward(features),
        }
    }

    /// Whether the reported reward is a reward head ([`VrFunction::reward_head`]) rather than
    /// R = f - gamma V.
    pub fn has_reward_head(&self) -> bool {
        match self {
            VrFunction::Split(_) => true,
            VrFunction::Ensemble(m) => m.has_reward_head(),
            _ => false,
        }
    }

    /// The reward head r `[n]` of a split VR function at `features` `[n, d_input]`; `None` for
    /// the families that learn f alone (their reward is R = f - gamma V).
    pub fn reward_head(&self, features: Tensor<2>) -> Option<Tensor<1>> {
        match self {
            VrFunction::Split(m) => Some(m.reward(features)),
            VrFunction::Ensemble(m) => m.reward(features),
            _ => None,
        }
    }

    /// The value head V `[n]` of a split VR function at `features` `[n, d_input]`; `None` for
    /// the other families.
    pub fn value_head(&self, features: Tensor<2>) -> Option<Tensor<1>> {
        match self {
            VrFunction::Split(m) => Some(m.value(features)),
            VrFunction::Ensemble(m) => m.value(features),
            _ => None,
        }
    }

    /// The discount joining the heads of a split VR function (of every member, for an
    /// ensemble of them); `None` for the families that learn f alone.
    pub fn split_gamma(&self) -> Option<f64> {
        match self {
            VrFunction::Split(m) => Some(m.gamma()),
            VrFunction::Ensemble(m) => m.members().first().and_then(VrFunction::split_gamma),
            _ => None,
        }
    }

    /// The log-prior of the parameters added to the log-likelihood (the GP prior term for the
    /// Gaussian-process family and for split heads with a GP reward head): `[1]`; `None` for
    /// families without one and for an ensemble (which is never trained as a whole).
    pub fn log_prior(&self) -> Option<Tensor<1>> {
        match self {
            VrFunction::Mlp(_) | VrFunction::Linear(_) | VrFunction::Ensemble(_) => None,
            VrFunction::Gp(m) => Some(m.log_prior()),
            VrFunction::Split(m) => m.log_prior(),
        }
    }
}

/// What the FAIRL graph ([`crate::graph`]) evaluates: one VR function, or M members stacked
/// ([`StackedVr`]), each member on its own block of the rows (`blocks`: the rows of each member,
/// in order; `None` for one VR function).
pub trait Heads {
    /// f at `features` `[n, d_input]` -> `[n]`.
    fn f_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Tensor<1>;
    /// The reward head r `[n]`; `None` for a family without one.
    fn reward_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Option<Tensor<1>>;
    /// The value head V `[n]`; `None` for a family without one.
    fn value_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Option<Tensor<1>>;
    /// The log-prior of the parameters ([`VrFunction::log_prior`]), one per member: `[1]` or
    /// `[M]`; `None` without one.
    fn prior(&self) -> Option<Tensor<1>>;
    /// The discount that joins split heads (f = r + gamma V); `None` for a family without a
    /// value head.
    fn value_weight(&self) -> Option<f64>;
}

impl Heads for VrFunction {
    fn f_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Tensor<1> {
        debug_assert!(blocks.is_none(), "one VR function has no member blocks");
        self.forward(features)
    }
    fn reward_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Option<Tensor<1>> {
        debug_assert!(blocks.is_none(), "one VR function has no member blocks");
        self.reward_head(features)
    }
    fn value_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Option<Tensor<1>> {
        debug_assert!(blocks.is_none(), "one VR function has no member blocks");
        self.value_head(features)
    }
    fn prior(&self) -> Option<Tensor<1>> {
        self.log_prior()
    }
    fn value_weight(&self) -> Option<f64> {
        self.split_gamma()
    }
}

impl Heads for StackedVr {
    fn f_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Tensor<1> {
        self.forward(features, blocks.expect("stacked members need their blocks"))
    }
    fn reward_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Option<Tensor<1>> {
        self.reward(features, blocks.expect("stacked members need their blocks"))
    }
    fn value_rows(&self, features: Tensor<2>, blocks: Option<&[usize]>) -> Option<Tensor<1>> {
        self.value(features, blocks.expect("stacked members need their blocks"))
    }
    /// The stacked families (MLP heads) have no prior.
    fn prior(&self) -> Option<Tensor<1>> {
        None
    }
    fn value_weight(&self) -> Option<f64> {
        self.split_gamma()
    }
}
