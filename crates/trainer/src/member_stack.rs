//! `train.member_axis` for the ensemble: members after the first trained as stacks, one batched
//! computation per stack (`crate::stacked::Stack`), with checkpoints of their own.
//!
//! ```text
//! RUN/members/stack-<a>-<b>/checkpoints/   members a..=b stacked: the stacked model, the
//!                                          stacked optimiser and the stack's state per epoch
//! RUN/members/<i>/                         member i's metrics.csv and, once the stack ends,
//!                                          model.bpk, reward.csv, ..., summary.json last
//! ```
//!
//! Members 1.. of an ensemble share the run's data and epoch count and differ by seed alone
//! (their initial parameters, minibatch order and penalty states). Without a validation split
//! nothing stops one before the others, so they train in lockstep, and stacked every member's
//! losses, gradients and parameters are the bits of its own training (as for the folds,
//! [`crate::stacked`]); each member's outputs are written from its slice of the stack, so they
//! are byte for byte those of `member_axis = false` (`crates/trainer/tests/member_stack.rs`).
//!
//! A member's checkpoints cannot be its own here: burn's optimiser record is opaque, so the
//! stacked Adam state cannot be split into one `optim.bpk` per member. A stack therefore
//! checkpoints as one training (the format and schedule of [`crate::checkpoint`], atomically,
//! `train.checkpoint_every` / `train.checkpoint_seconds`), and `metrics.csv` of each member gets
//! the stack's epochs before each checkpoint and is cut back to it on resume, as a member's own
//! would. A run killed in the stacked phase resumes from the stack's newest checkpoint to the
//! same bits. Each epoch's `seconds` (and a member's `train_seconds`) is its share of the stack's
//! time (the stack's divided by its members), so the ensemble's `train_seconds` stays the time
//! its trainings took.
//!
//! Where the stacking applies (`crate::stacked::lockstep`, MLP heads, no validation split:
//! with one, each member's early stopping and best epoch are its own), the members after the
//! first form `threads - 1` stacks of consecutive members, beside member 0 on the remaining
//! thread: member 0 trains in the run directory with its own checkpoints and progress bar, and
//! on two cores one stack of four members takes about as long as member 0 alone (measured in
//! docs/speed.md). A stack of one member trains as a member of its own. The layout a run starts
//! with is the one it resumes with, whatever the machine: stack folders that exist are resumed
//! as stacks, a member with a `checkpoints/` folder of its own (a run from before stacking, or
//! one whose members could not stack) as its own training.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use fairl_model::vr::StackedVr;
use fairl_model::VrFunction;
use rayon::prelude::*;

use crate::checkpoint::{Checkpoints, TrainState};
use crate::error::TrainError;
use crate::method::Method;
use crate::metrics::{append_metrics, ground_truth, truncate_metrics, EpochRecord, METRICS_FILE};
use crate::model_dir::checkpoint_due;
use crate::observer::Observer;
use crate::output::{Summary, SUMMARY_FILE};
use crate::session::Session;
use crate::stacked::{lockstep, Stack};

/// How a finished member's outputs are written: its session, its method, its folder, its
/// reported model (for inference), its final state and when its training began; the member's
/// summary, written last ([`crate::train`]).
pub(crate) type FinishMember<'f> = dyn Fn(
        &Session,
        &mut dyn Method,
        &Path,
        VrFunction,
        TrainState,
        Instant,
    ) -> Result<Summary, TrainError>
    + Sync
    + 'f;

/// The folder of the stack of members `first..=last` in the ensemble's `members_dir`
/// (`RUN/members`).
pub fn stack_dir(members_dir: &Path, first: usize, last: usize) -> PathBuf {
    members_dir.join(format!("stack-{first}-{last}"))
}

/// The stacks (their members, ascending) whose folders exist in `members_dir` (`RUN/members`);
/// an error names a stack folder that names members outside `1..count` or overlaps another.
pub(crate) fn existing_stacks(
    members_dir: &Path,
    count: usize,
) -> Result<Vec<Vec<usize>>, TrainError> {
    let Ok(entries) = fs::read_dir(members_dir) else {
        return Ok(Vec::new());
    };
    let mut stacks: Vec<Vec<usize>> = Vec::new();
    for entry in entries.filter_map(|e| e.ok()) {
        let name = entry.file_name();
        let Some(range) = name.to_str().and_then(|n| n.strip_prefix("stack-")) else {
            continue;
        };
        let path = entry.path();
        let parsed = range
            .split_once('-')
            .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)));
        let members: Vec<usize> = match parsed {
            Some((a, b)) if 1 <= a && a < b && b < count => (a..=b).collect(),
            _ => {
                return Err(TrainError::RunDir {
                    dir: path,
                    message: format!(
                        "is not a stack of members 1 to {} of this ensemble (train.ensemble = \
                         {count}); remove the folder and resume to train those members again",
                        count - 1
                    ),
                })
            }
        };
        if stacks.iter().flatten().any(|m| members.contains(m)) {
            return Err(TrainError::RunDir {
                dir: path,
                message: "overlaps another stack folder of the same members; remove one and \
                          resume"
                    .into(),
            });
        }
        stacks.push(members);
    }
    stacks.sort();
    Ok(stacks)
}

/// `members` (consecutive runs of them) split into at most `stacks` stacks of consecutive
/// members each, when `sessions` (theirs, in the same order) can train stacked; a part of one
/// member is not a stack (it trains as its own training). Empty when they cannot stack.
pub(crate) fn plan(members: &[usize], sessions: &[&Session], stacks: usize) -> Vec<Vec<usize>> {
    if members.len() < 2 || !can_stack(sessions) {
        return Vec::new();
    }
    let per_stack = members.len().div_ceil(stacks.clamp(1, members.len()));
    let mut runs: Vec<Vec<usize>> = Vec::new();
    for &m in members {
        match runs.last_mut() {
            Some(run) if run.last() == Some(&(m - 1)) && run.len() < per_stack => run.push(m),
            _ => runs.push(vec![m]),
        }
    }
    runs.retain(|run| run.len() > 1);
    runs
}

/// Whether the members of `sessions` train as one stack to the bits of their own trainings:
/// [`lockstep`], no validation split (each member's early stopping and best epoch would be its
/// own) and models that stack ([`StackedVr::stack`]: MLP heads).
fn can_stack(sessions: &[&Session]) -> bool {
    sessions.iter().all(|s| s.valid_pairs.is_empty())
        && lockstep(sessions.iter().copied()).is_some()
        && StackedVr::stack(&initial(sessions)).is_some()
}

/// The members' fresh parameters: each from its own seed, as its own training starts.
fn initial(sessions: &[&Session]) -> Vec<VrFunction> {
    sessions
        .iter()
        .map(|s| s.init_model(&s.ad, s.config.train.seed))
        .collect()
}

/// Trains the stack of `members` (consecutive, with their `sessions` and their `folders`) of the
/// ensemble whose members live in `members_dir` for `epochs` epochs, continuing from its newest
/// checkpoint, then writes the outputs of each member that has no `summary.json` yet with
/// `finish`; every member's summary, in member order.
pub(crate) fn train_stack(
    members_dir: &Path,
    members: &[usize],
    sessions: &[&Session],
    folders: &[PathBuf],
    epochs: usize,
    observer: &mut dyn Observer,
    finish: &FinishMember<'_>,
) -> Result<Vec<Summary>, TrainError> {
    let started = Instant::now();
    let (first, last) = (members[0], members[members.len() - 1]);
    let dir = stack_dir(members_dir, first, last);
    let cannot = || TrainError::RunDir {
        dir: dir.clone(),
        message: "these members trained stacked (train.member_axis), which their config no \
                  longer allows; remove the folder and resume to train them apart"
            .into(),
    };
    let session = sessions[0];
    let t = &session.config.train;
    let methods = lockstep(sessions.iter().copied()).ok_or_else(cannot)?;
    let template = StackedVr::stack(&initial(sessions)).ok_or_else(cannot)?;
    let checkpoints = Checkpoints::new(&dir);
    let loaded =
        checkpoints.load_latest_into(|| template.clone(), || session.optimizer(), &mut |m| {
            observer.warn(m)
        })?;
    let (model, optim, mut state) =
        loaded.unwrap_or_else(|| (template, session.optimizer(), TrainState::new()));
    let metrics: Vec<PathBuf> = folders.iter().map(|f| f.join(METRICS_FILE)).collect();
    for (folder, path) in folders.iter().zip(&metrics) {
        fs::create_dir_all(folder).map_err(|e| TrainError::io(folder, e))?;
        truncate_metrics(path, state.epoch)?;
    }
    let mut stack = Stack::new(methods, model, optim);
    let share = members.len() as f64;
    let truth = session.dataset.reward.as_deref();
    // The trips' destinations, for the EVD of trips (empty without destinations).
    let goals = session.dataset.demos.goal_trips();
    let mut pending: Vec<Vec<EpochRecord>> = vec![Vec::new(); members.len()];
    let mut last_checkpoint = Instant::now();
    observer.start(epochs, state.epoch);
    while !state.stopped && state.epoch < epochs {
        let epoch = state.epoch + 1;
        let epoch_started = Instant::now();
        let train_nll = stack.train_members_epoch(epoch)?;
        let seconds = epoch_started.elapsed().as_secs_f64();
        let every = |n: usize| n > 0 && epoch % n == 0;
        let with_evd = t.evd && every(t.evd_every);
        let truths: Vec<Option<(f64, Option<f64>)>> = match truth {
            Some(truth) if every(t.ground_truth_every) || with_evd => {
                let models = stack.model().unstack();
                stack
                    .methods()
                    .par_iter_mut()
                    .zip(models)
                    .map(|(method, model)| {
                        let reward = method.reward(&model.valid());
                        let mdp = &session.dataset.mdp;
                        let gt = ground_truth(mdp, truth, &reward, with_evd, &goals);
                        Some((gt.pearson, gt.evd))
                    })
                    .collect()
            }
            _ => vec![None; members.len()],
        };
        // Without a validation split (a stack's precondition) there is no held-out NLL and no
        // early stopping: the run of one model records NaN and stops at the last epoch.
        state.epochs_since_best += 1;
        state.stopped = epoch == epochs;
        state.epoch = epoch;
        state.train_seconds += seconds;
        for ((pending, nll), gt) in pending.iter_mut().zip(train_nll).zip(truths) {
            pending.push(EpochRecord {
                epoch,
                train_nll: nll,
                valid_nll: f64::NAN,
                seconds: seconds / share,
                pearson: gt.map(|g| g.0),
                evd: gt.and_then(|g| g.1),
            });
        }
        let interrupted = !state.stopped && observer.interrupted();
        if checkpoint_due(t, epoch, last_checkpoint) || state.stopped || interrupted {
            for (pending, path) in pending.iter_mut().zip(&metrics) {
                append_metrics(path, pending, truth.is_some())?;
                pending.clear();
            }
            checkpoints.save(stack.model(), stack.optim(), &state, t.keep_checkpoints)?;
            last_checkpoint = Instant::now();
        }
        if interrupted {
            observer.finish();
            return Err(TrainError::Interrupted {
                dir,
                at: format!("epoch {epoch}"),
            });
        }
    }
    observer.finish();
    let member_state = TrainState {
        train_seconds: state.train_seconds / share,
        ..state
    };
    let models = stack.model().unstack();
    let outcomes: Vec<Result<Summary, TrainError>> = stack
        .methods()
        .par_iter_mut()
        .zip(models)
        .zip(folders.par_iter().zip(sessions))
        .map(|((method, model), (folder, &session))| {
            let summary = folder.join(SUMMARY_FILE);
            if summary.is_file() {
                return Summary::read(&summary);
            }
            let state = member_state.clone();
            finish(session, method, folder, model.valid(), state, started)
        })
        .collect();
    outcomes.into_iter().collect()
}
