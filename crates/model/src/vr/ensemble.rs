//! An ensemble of VR functions trained apart (`train.ensemble`): f is the mean of the members' f,
//! and, when every member has split heads, the reward and value heads are the means of theirs.
//!
//! A departure from the paper. The members differ in their initial parameters and minibatch
//! order only; their mean keeps what the demonstrations pin down and averages away what each
//! network makes up where they do not, which is where the extracted reward is least reliable.
//! The mean is itself a VR function, so Q, V, R and the likelihood of the ensemble come from the
//! same closed forms as for one network: R = f - gamma V of the mean f (for one network per
//! member), or the mean reward head (split heads).

use burn::module::Module;
use burn::tensor::Tensor;

use super::VrFunction;

/// The members of an ensemble, evaluated on the same features and averaged. Built from trained
/// members ([`EnsembleVr::new`]), never trained itself.
#[derive(Module, Debug)]
pub struct EnsembleVr {
    pub(super) members: Vec<VrFunction>,
}

impl EnsembleVr {
    /// The ensemble of `members` (at least one, every one of the same family and shape).
    pub fn new(members: Vec<VrFunction>) -> Self {
        assert!(!members.is_empty(), "an ensemble needs at least one member");
        Self { members }
    }

    /// The members, in the order of their seeds.
    pub fn members(&self) -> &[VrFunction] {
        &self.members
    }

    /// `features`: `[n, d_input]` -> the members' mean f `[n]`.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        self.mean(|m| Some(m.forward(features.clone())))
            .expect("every member has f")
    }

    /// The members' mean reward head `[n]`, or `None` unless every member has split heads.
    pub fn reward(&self, features: Tensor<2>) -> Option<Tensor<1>> {
        self.mean(|m| m.reward_head(features.clone()))
    }

    /// The members' mean value head `[n]`, or `None` unless every member has split heads.
    pub fn value(&self, features: Tensor<2>) -> Option<Tensor<1>> {
        self.mean(|m| m.value_head(features.clone()))
    }

    /// Whether every member has a reward head.
    pub fn has_reward_head(&self) -> bool {
        self.members.iter().all(VrFunction::has_reward_head)
    }

    fn mean(&self, head: impl Fn(&VrFunction) -> Option<Tensor<1>>) -> Option<Tensor<1>> {
        let mut sum: Option<Tensor<1>> = None;
        for member in &self.members {
            let h = head(member)?;
            sum = Some(match sum {
                Some(s) => s + h,
                None => h,
            });
        }
        sum.map(|s| s.div_scalar(self.members.len() as f64))
    }
}
