//! # fairl-mdp
//!
//! Everything of fairl that needs no neural network: finite MDPs with sparse (CSR) transitions,
//! state features and demonstrations, planning with every Bellman backup operator, trajectory
//! sampling, the gridworld, objectworld, terrain and road-network environments, metrics
//! (Pearson correlation, expected value difference) and the dataset directory format
//! (docs/datasets.md).
//!
//! ```no_run
//! use fairl_mdp::env::objectworld::ObjectworldConfig;
//! let data = ObjectworldConfig::default().generate().unwrap();
//! data.write(std::path::Path::new("/tmp/ow")).unwrap();
//! let back = fairl_mdp::Dataset::read(std::path::Path::new("/tmp/ow")).unwrap();
//! assert_eq!(data, back);
//! ```

#![warn(missing_docs)]

pub mod dataset;
pub mod demos;
pub mod env;
pub mod error;
pub mod features;
pub mod io;
pub mod mdp;
pub mod metrics;
pub mod objects;
pub mod operators;
pub mod planning;
pub mod planning_goals;
pub mod routes;
pub mod sampling;
pub mod trip_metrics;

/// The discount of every generated environment, of the pose MDP and of a Gymnasium dataset when
/// none is given: the one default of fairl (the paper's experiments use 0.9).
pub const DEFAULT_GAMMA: f64 = 0.9;

pub use dataset::Dataset;
pub use demos::{Demonstrations, Step, Trajectory};
pub use error::{InvalidSetting, MdpError, SolveFailed};
pub use features::Features;
pub use mdp::{Mdp, Transitions};
pub use operators::{Backup, MotionModel};
