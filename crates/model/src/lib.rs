//! # fairl-model
//!
//! The heart of FAIRL (Li & Burdick, section III) as burn tensor graphs. A learned VR function
//! f(s) = r(s) + gamma V(s) gives, in closed form and for any parameters,
//!
//! ```text
//! Q(s,a) = sum_s' P(s'|s,a) f(s')      V(s) = backup_a Q(s,a)      R(s) = f(s) - gamma V(s)
//! ```
//!
//! which satisfy the Bellman equation of R under the chosen backup, so the reward is learned by
//! maximising the likelihood of observed (state, action) pairs with no planning inside the loop.
//!
//! ```no_run
//! use burn::tensor::{Device, Tensor, TensorData};
//! use fairl_model::{batch::{BatchBuilder, PairBatch}, graph, vr::*};
//! # let (transitions, features, pairs): (fairl_mdp::Transitions, fairl_mdp::Features, Vec<fairl_mdp::Step>) = todo!();
//! let device = Device::flex().autodiff();
//! let model = VrFunctionConfig::Mlp(MlpVrConfig::new(features.dim())).init(&device);
//! let table = Tensor::<2>::from_data(
//!     TensorData::new(features.data().to_vec(), [features.states(), features.dim()]), &device);
//! let data = BatchBuilder::new(transitions.states()).build(&transitions, &pairs);
//! let batch = PairBatch::new(&data, &device);
//! let motion = fairl_mdp::MotionModel::BoltzmannQ { confidence: 1.0 };
//! let loss = graph::loss(&model, &table, &batch, motion, 0.0);
//! let grads = loss.backward();
//! ```
//!
//! Modules: [`vr`] (the function families), [`batch`] (minibatches with distinct successors),
//! [`graph`] (Q and the likelihood), [`backup`] and [`motion`] (the operators), [`mod@extract`] (the
//! full-state pass), [`mask`] (variable action sets: which entries of Q are unavailable actions), [`goals`]
//! (destinations: rows of (state, goal) and a value head that reads the goal).

#![warn(missing_docs)]

pub mod activation;
pub mod backup;
pub mod batch;
pub mod chains;
pub mod extract;
pub mod gather;
pub mod goals;
pub mod graph;
pub mod layer;
pub mod linalg;
pub mod mask;
pub mod motion;
pub mod params;
pub mod successors;
pub mod vr;

pub use burn;
pub use extract::{extract, Extraction};
pub use vr::{VrFunction, VrFunctionConfig};
