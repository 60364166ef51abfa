//! `train.ensemble`: the members after the first, each trained like a run of one model in its own
//! folder, and their mean as the reported VR function ([`fairl_model::vr::EnsembleVr`]).
//!
//! ```text
//! RUN/                    member 0: checkpoints/, metrics.csv (a run of one model's files)
//! RUN/members/<i>/        member i >= 1: metrics.csv, model.bpk, reward.csv, ... and
//!                         summary.json, written last: the member has finished; checkpoints/
//!                         when it trains as its own training
//! RUN/members/stack-a-b/  members a..=b trained as one stack (`train.member_axis`): its
//!                         checkpoints/ replace theirs ([`crate::member_stack`])
//! RUN/model.bpk           the ensemble; reward.csv, value.csv, q.csv and summary.json are its own
//! ```
//!
//! Member i is the run of one model with `train.seed + i`: its initial parameters, minibatch order
//! and penalty states differ, its data (the validation split, the folds' epoch count) are the
//! run's. Member 0 trains in the run directory beside the others on the session's threads; the
//! others train as stacks where they can ([`crate::member_stack`]: the same bits), otherwise each
//! as its own training. A run interrupted while they train resumes each stack from the stack's
//! checkpoints and each member trained alone from its own; a run directory from before the
//! stacks (members with checkpoints of their own) resumes each such member as its own training.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use burn::module::Module;
use fairl_model::VrFunction;
use rayon::prelude::*;

use crate::error::TrainError;
use crate::member_stack::{existing_stacks, plan, train_stack, FinishMember};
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

/// What trains which unfinished members: a stack of them, or one member alone.
enum Task {
    Stack(Vec<usize>),
    One(usize),
}

/// Trains (or reads back, when finished) members 1 to `train.ensemble - 1` for `epochs` epochs,
/// side by side on the session's threads: as stacks where they can ([`crate::member_stack`]),
/// whose members' outputs `finish` writes; otherwise `train_one` trains the member session it
/// is given in the folder it is given to its end and writes its outputs there, `summary.json`
/// last, as a run of one model ([`crate::train`]). The members report to `observer` without
/// progress bars ([`Relay::quiet`]); an error is the first member's in seed order.
pub(crate) fn train_members(
    session: &Session,
    run_dir: &Path,
    epochs: usize,
    observer: &Mutex<&mut dyn Observer>,
    train_one: impl Fn(&Session, &Path, &mut dyn Observer) -> Result<Summary, TrainError> + Sync,
    finish: &FinishMember<'_>,
) -> Result<Members, TrainError> {
    let count = session.config.train.ensemble;
    let finished = |i: usize| member_dir(run_dir, i).join(SUMMARY_FILE).is_file();
    let sessions: Vec<Session> = (1..count)
        .map(|i| session.member(i as u64))
        .collect::<Result<_, _>>()?;
    let of = |members: &[usize]| -> Vec<&Session> {
        members.iter().map(|&i| &sessions[i - 1]).collect()
    };
    // The layout a run started with wins: its stacks resume as stacks, a member with
    // checkpoints of its own resumes alone; the rest stack where they can, beside member 0.
    let members_dir = run_dir.join(MEMBERS_DIR);
    let mut tasks: Vec<Task> = existing_stacks(&members_dir, count)?
        .into_iter()
        .filter(|stack| stack.iter().any(|&i| !finished(i)))
        .map(Task::Stack)
        .collect();
    let claimed = |i: usize, tasks: &[Task]| {
        tasks
            .iter()
            .any(|t| matches!(t, Task::Stack(s) if s.contains(&i)))
    };
    let fresh: Vec<usize> = (1..count)
        .filter(|&i| !finished(i) && !claimed(i, &tasks))
        .filter(|&i| !member_dir(run_dir, i).join("checkpoints").exists())
        .collect();
    let threads = rayon::current_num_threads();
    tasks.extend(
        plan(&fresh, &of(&fresh), threads.saturating_sub(1))
            .into_iter()
            .map(Task::Stack),
    );
    for i in 1..count {
        if !finished(i) && !claimed(i, &tasks) {
            tasks.push(Task::One(i));
        }
    }
    for task in &tasks {
        if let Task::Stack(members) = task {
            let (a, b) = (members[0] + 1, members[members.len() - 1] + 1);
            observer
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .note(&format!(
                    "ensemble members {a}-{b} of {count} train as one batched computation \
                     (train.member_axis)"
                ));
        }
    }
    let outcomes: Vec<Vec<(usize, Result<Summary, TrainError>)>> = tasks
        .into_par_iter()
        .map(|task| {
            let mut relay = Relay::quiet(observer);
            match task {
                Task::Stack(members) => {
                    let folders: Vec<PathBuf> =
                        members.iter().map(|&i| member_dir(run_dir, i)).collect();
                    let sessions = of(&members);
                    let trained = train_stack(
                        &members_dir,
                        &members,
                        &sessions,
                        &folders,
                        epochs,
                        &mut relay,
                        finish,
                    )
                    .map_err(|e| resumed_from(e, run_dir));
                    match trained {
                        Ok(summaries) => members
                            .into_iter()
                            .zip(summaries.into_iter().map(Ok))
                            .collect(),
                        // The stack's error is its first member's.
                        Err(e) => vec![(members[0], Err(e))],
                    }
                }
                Task::One(i) => {
                    let dir = member_dir(run_dir, i);
                    relay.note(&format!("ensemble member {} of {count}", i + 1));
                    let trained = std::fs::create_dir_all(&dir)
                        .map_err(|e| TrainError::io(&dir, e))
                        .and_then(|()| train_one(&sessions[i - 1], &dir, &mut relay))
                        .map_err(|e| resumed_from(e, run_dir));
                    vec![(i, trained)]
                }
            }
        })
        .collect();
    let mut summaries: Vec<Option<Result<Summary, TrainError>>> =
        (0..count).map(|_| None).collect();
    for (i, outcome) in outcomes.into_iter().flatten() {
        summaries[i] = Some(outcome);
    }
    let mut members = Members {
        models: Vec::with_capacity(count - 1),
        train_seconds: 0.0,
        epochs: 0,
    };
    for (i, summary) in summaries.into_iter().enumerate().skip(1) {
        let summary = match summary {
            Some(summary) => summary?,
            None => Summary::read(&member_dir(run_dir, i).join(SUMMARY_FILE))?,
        };
        // A member's VR function configuration and devices are the run's.
        let path = member_dir(run_dir, i).join(crate::model_dir::MODEL_FILE);
        let model = session
            .vr_config
            .init(&session.device)
            .try_load_file(&path)
            .map_err(|e| TrainError::model_mismatch(&path, e))?;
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
