//! # fairl-trainer
//!
//! Config-driven FAIRL experiments: a TOML [`config::ExperimentConfig`] (with `--set` overrides)
//! names the data, the VR function, the IRL operators and the optimisation; [`run::train`] writes a
//! run directory with metrics, checkpoints and the learned reward; [`run::resume`] continues one
//! bit for bit; [`evaluate::evaluate`] scores it, also on another MDP.
//!
//! ```no_run
//! use std::path::Path;
//! let prepared = fairl_trainer::run::prepare(Path::new("configs/objectworld.toml"), &[], None)?;
//! let summary = fairl_trainer::run::train(prepared, Path::new("runs/ow"), false, &mut fairl_trainer::train::Silent)?;
//! println!("pearson {:?}", summary.pearson);
//! # Ok::<(), fairl_trainer::error::TrainError>(())
//! ```

#![warn(missing_docs)]

pub mod backend;
pub mod baselines;
pub mod batch_size;
pub mod checkpoint;
pub mod config;
mod config_reading;
pub mod consistency_choice;
mod consistency_plan;
pub mod cross_validation;
pub mod data;
pub mod early_stopping;
pub mod ensemble;
pub mod error;
pub mod evaluate;
pub mod export;
pub mod fairl;
pub mod fallback;
pub mod folds;
pub mod goals;
pub mod gp_config;
pub mod inducing;
pub mod lock;
pub mod member_stack;
pub mod method;
pub mod metrics;
pub mod model_config;
pub mod model_dir;
pub mod model_keys;
pub mod normalization;
pub mod observer;
pub mod output;
pub mod overrides;
pub mod planned;
pub mod progress;
pub mod registry;
pub mod routes;
pub mod run;
pub mod session;
pub mod stacked;
pub mod train;
pub mod weight_decay;

pub use config::ExperimentConfig;
pub use error::TrainError;
pub use fairl_mdp;
pub use fairl_model;
