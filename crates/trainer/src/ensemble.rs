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
//! run's. The members train side by side on the session's threads; a run interrupted while they
//! train resumes each member that had not finished from its own checkpoints.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use burn::module::Module;
use fairl_model::VrFunction;
use rayon::prelude::*;

use crate::error::TrainError;
use crate::observer::{Observer, Relay};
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

/// Trains (or reads back, when finished) members 1 to `train.ensemble - 1`, side by side on the
/// session's threads: `train_one` trains the member session it is given in the folder it is
/// given to its end and writes its outputs there, `summary.json` last, as a run of one model
/// ([`crate::train`]). The members report to `observer` without progress bars
/// ([`Relay::quiet`]); an error is the first member's in seed order.
pub(crate) fn train_members(
    session: &Session,
    run_dir: &Path,
    observer: &Mutex<&mut dyn Observer>,
    train_one: impl Fn(&Session, &Path, &mut dyn Observer) -> Result<Summary, TrainError> + Sync,
) -> Result<Members, TrainError> {
    let count = session.config.train.ensemble;
    let summaries: Vec<Result<Summary, TrainError>> = (1..count)
        .into_par_iter()
        .map(|i| {
            let dir = member_dir(run_dir, i);
            let summary_path = dir.join(SUMMARY_FILE);
            if summary_path.is_file() {
                return Summary::read(&summary_path);
            }
            let mut relay = Relay::quiet(observer);
            relay.note(&format!("ensemble member {} of {count}", i + 1));
            std::fs::create_dir_all(&dir).map_err(|e| TrainError::io(&dir, e))?;
            let member = session.member(i as u64)?;
            train_one(&member, &dir, &mut relay).map_err(|e| resumed_from(e, run_dir))
        })
        .collect();
    let mut members = Members {
        models: Vec::with_capacity(count - 1),
        train_seconds: 0.0,
        epochs: 0,
    };
    for (i, summary) in (1..count).zip(summaries) {
        let summary = summary?;
        // A member's VR function configuration and devices are the run's.
        let path = member_dir(run_dir, i).join(crate::model_dir::MODEL_FILE);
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
