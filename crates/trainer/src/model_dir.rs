//! One model's state on disk in its run directory: the periodic and best checkpoints,
//! `metrics.csv`, the method's warm start and, at the end, `model.bpk`.
//!
//! The training loop only loops: it asks [`ModelDir::start`] for the model, optimiser and state
//! to continue from, hands every finished epoch to [`ModelDir::end_epoch`] and takes the reported
//! model from [`ModelDir::reported`]. This module decides when a checkpoint is due and keeps the
//! files consistent with each other: a checkpoint's epochs reach `metrics.csv` before the
//! checkpoint does, and a resumed run cuts `metrics.csv` back to the checkpoint it continues from,
//! so a run killed at any point resumes to the same bits.

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use fairl_model::VrFunction;

use crate::checkpoint::{Checkpoints, TrainState};
use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::method::Method;
use crate::metrics::{append_metrics, truncate_metrics, METRICS_FILE};
use crate::session::Session;

/// The file of a finished run's reported model.
pub const MODEL_FILE: &str = "model.bpk";

/// The on-disk state of one model's training in `run_dir` (a run directory, or a fold's or an
/// ensemble member's folder inside one).
pub struct ModelDir<'a> {
    session: &'a Session,
    checkpoints: Checkpoints,
    metrics: PathBuf,
    last_checkpoint: Instant,
}

impl<'a> ModelDir<'a> {
    /// The state of the model that `session` trains in `run_dir`.
    pub fn new(session: &'a Session, run_dir: &Path) -> Self {
        Self {
            session,
            checkpoints: Checkpoints::new(run_dir),
            metrics: run_dir.join(METRICS_FILE),
            last_checkpoint: Instant::now(),
        }
    }

    /// What training continues from: the newest checkpoint that verifies (a damaged one is set
    /// aside and `warn` told why), or fresh parameters, optimiser and state. `metrics.csv` is cut
    /// back to that checkpoint's epoch (rows appended before a crash that came before the next
    /// checkpoint go) and `method` gets its warm start back.
    pub fn start(
        &mut self,
        method: &mut dyn Method,
        warn: &mut dyn FnMut(&str),
    ) -> Result<(VrFunction, ModuleOptimizer, TrainState), TrainError> {
        let (s, t) = (self.session, &self.session.config.train);
        let loaded = self
            .checkpoints
            .load_latest(&s.vr_config, || s.optimizer(), &s.ad, warn)?;
        let (model, optim, state) = match loaded {
            Some(loaded) => loaded,
            None => (
                s.init_model(&s.ad, t.seed),
                s.optimizer(),
                TrainState::new(),
            ),
        };
        truncate_metrics(&self.metrics, state.epoch)?;
        method.set_warm_start(&state.warm_start);
        self.last_checkpoint = Instant::now();
        Ok((model, optim, state))
    }

    /// Keeps `model` as the best of `epoch` (the model a run restoring the best epoch reports).
    pub fn new_best(&self, model: &VrFunction, epoch: usize) -> Result<(), TrainError> {
        self.checkpoints.save_best(model, epoch)
    }

    /// After an epoch whose record is in `state.pending`: writes a checkpoint when one is due
    /// (`train.checkpoint_every` epochs, `train.checkpoint_seconds` since the last one), at the
    /// run's last epoch (`state.stopped`) and when `interrupted`. The pending epochs are appended
    /// to `metrics.csv` first, then the checkpoint with the method's warm start.
    pub fn end_epoch(
        &mut self,
        model: &VrFunction,
        optim: &ModuleOptimizer,
        state: &mut TrainState,
        method: &dyn Method,
        interrupted: bool,
    ) -> Result<(), TrainError> {
        let t = &self.session.config.train;
        let due = checkpoint_due(t, state.epoch, self.last_checkpoint);
        if !(due || state.stopped || interrupted) {
            return Ok(());
        }
        let with_truth = self.session.dataset.reward.is_some();
        append_metrics(&self.metrics, &state.pending, with_truth)?;
        state.pending.clear();
        state.warm_start = method.warm_start();
        self.checkpoints
            .save(model, optim, state, t.keep_checkpoints)?;
        self.last_checkpoint = Instant::now();
        Ok(())
    }

    /// The model the run reports, on the inference device: the best validation epoch's with
    /// `train.early_stopping.restore_best` (once an epoch was validated), otherwise `last`.
    pub fn reported(&self, state: &TrainState, last: VrFunction) -> Result<VrFunction, TrainError> {
        let s = self.session;
        let restore = s.config.train.early_stopping.restore_best;
        let best = self.checkpoints.load_best(&s.vr_config, state, &s.ad)?;
        Ok(match best {
            Some(best) if restore => best,
            _ => last,
        }
        .valid())
    }
}

/// Whether a checkpoint is due after `epoch` by `[train]`'s schedule: every
/// `train.checkpoint_every` epochs, or `train.checkpoint_seconds` after `last` (the previous
/// checkpoint, or the start of this attempt). The last epoch and an interruption checkpoint too,
/// whatever the schedule.
pub(crate) fn checkpoint_due(t: &TrainConfig, epoch: usize, last: Instant) -> bool {
    (t.checkpoint_every > 0 && epoch.is_multiple_of(t.checkpoint_every))
        || (t.checkpoint_seconds > 0.0 && last.elapsed().as_secs_f64() >= t.checkpoint_seconds)
}

/// Writes `model` as `run_dir/model.bpk`, atomically (a temporary file, synced, then renamed):
/// a crash leaves the old file or the new one, never half of one.
pub fn write_model(run_dir: &Path, model: &VrFunction) -> Result<(), TrainError> {
    let path = run_dir.join(MODEL_FILE);
    let tmp = run_dir.join(format!(".{MODEL_FILE}.tmp"));
    model
        .clone()
        .save_file(&tmp)
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", tmp.display())))?;
    fairl_mdp::io::rename_synced(&tmp, &path).map_err(|e| TrainError::io(&path, e))
}
