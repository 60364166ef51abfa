//! `train.ensemble`: the members after the first, each trained like a run of one model in its own
//! folder, and their mean as the reported VR function ([`fairl_model::vr::EnsembleVr`]).
//!
//! ```text
//! RUN/                 member 0: checkpoints/, metrics.csv (a run of one model's files)
//! RUN/members/<i>/     member i >= 1: checkpoints/, metrics.csv, model.bpk, reward.csv, ...
//!                      and summary.json, written last: the member has finished
//! RUN/model.bpk        the ensemble; reward.csv, value.csv, q.csv and summary.json are its own
//! ```
//!
//! Member i is the run of one model with `train.seed + i`: its initial parameters, minibatch order
//! and penalty states differ, its data (the validation split, the folds' epoch count) are the
//! run's. A run interrupted in any member resumes in that member, from its own checkpoints.

use std::path::{Path, PathBuf};

use burn::module::Module;
use fairl_model::VrFunction;

use crate::error::TrainError;
use crate::observer::Observer;
use crate::output::{Summary, SUMMARY_FILE};
use crate::session::Session;

/// The folder of the members after the first.
pub const MEMBERS_DIR: &str = "members";

/// The folder of member `i` (1-based past member 0, which is the run directory itself).
pub fn member_dir(run_dir: &Path, i: usize) -> PathBuf {
    run_dir.join(MEMBERS_DIR).join(i.to_string())
}

/// Members 1.. of an ensemble, trained.
pub(crate) struct Members {
    /// Their reported models, for inference, in the order of their seeds.
    pub models: Vec<VrFunction>,
    /// Their optimisation seconds, together.
    pub train_seconds: f64,
    /// Their epochs, together.
    pub epochs: usize,
}

/// Trains (or reads back, when finished) members 1 to `train.ensemble - 1`: `train_one` trains
/// the member session it is given in the folder it is given to its end and writes its outputs
/// there, `summary.json` last, as a run of one model ([`crate::train`]).
pub(crate) fn train_members(
    session: &Session,
    run_dir: &Path,
    observer: &mut dyn Observer,
    mut train_one: impl FnMut(&Session, &Path, &mut dyn Observer) -> Result<Summary, TrainError>,
) -> Result<Members, TrainError> {
    let count = session.config.train.ensemble;
    let mut members = Members {
        models: Vec::with_capacity(count - 1),
        train_seconds: 0.0,
        epochs: 0,
    };
    for i in 1..count {
        let dir = member_dir(run_dir, i);
        let summary_path = dir.join(SUMMARY_FILE);
        let summary = if summary_path.is_file() {
            Summary::read(&summary_path)?
        } else {
            observer.note(&format!("ensemble member {} of {count}", i + 1));
            std::fs::create_dir_all(&dir).map_err(|e| TrainError::io(&dir, e))?;
            let member = session.member(i as u64)?;
            train_one(&member, &dir, observer).map_err(|e| resumed_from(e, run_dir))?
        };
        // A member's VR function configuration and devices are the run's.
        let path = dir.join("model.bpk");
        let model = session
            .vr_config
            .init(&session.device)
            .try_load_file(&path)
            .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", path.display())))?;
        members.models.push(model);
        members.train_seconds += summary.train_seconds;
        members.epochs += summary.epochs;
    }
    Ok(members)
}

/// An interruption inside a member is resumed from the run directory, not the member's.
fn resumed_from(e: TrainError, run_dir: &Path) -> TrainError {
    match e {
        TrainError::Interrupted { dir, at } => TrainError::Interrupted {
            at: format!("{at} of {}", dir.display()),
            dir: run_dir.to_path_buf(),
        },
        other => other,
    }
}
