//! Checkpoints: model, optimiser and training state, written atomically.
//!
//! A checkpoint is a folder `checkpoints/epoch-NNNNNN/` holding `model.bpk`, `optim.bpk` and
//! `state.json`. It is written under a temporary name and renamed into place, so a folder with the
//! final name is always complete: a crash (even SIGKILL) leaves at most a stale temporary folder,
//! which the next write removes. The best model so far is a file `best-epoch-NNNNNN.bpk` written the
//! same way and named in the state, so a resumed run always finds the best model of its own state.

use std::fs;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use fairl_model::{VrFunction, VrFunctionConfig};
use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::metrics::EpochRecord;

/// Everything besides parameters needed to continue a run exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Epochs completed.
    pub epoch: usize,
    /// Epoch (1-based) of the best validation NLL so far, 0 before the first.
    pub best_epoch: usize,
    pub best_valid_nll: f64,
    pub epochs_since_best: usize,
    /// True once early stopping fired or the last epoch ran.
    pub stopped: bool,
    pub train_seconds: f64,
    pub history: Vec<EpochRecord>,
    /// The method's [`crate::method::Method::warm_start`] after the last epoch.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warm_start: Vec<f64>,
}

impl TrainState {
    pub fn new() -> Self {
        Self {
            epoch: 0,
            best_epoch: 0,
            best_valid_nll: f64::INFINITY,
            epochs_since_best: 0,
            stopped: false,
            train_seconds: 0.0,
            history: Vec::new(),
            warm_start: Vec::new(),
        }
    }
}

impl Default for TrainState {
    fn default() -> Self {
        Self::new()
    }
}

/// The `checkpoints/` folder of a run.
#[derive(Debug, Clone)]
pub struct Checkpoints {
    dir: PathBuf,
}

fn ck_err(path: &Path, what: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint(format!("{}: {what}", path.display()))
}

impl Checkpoints {
    pub fn new(run_dir: &Path) -> Self {
        Self {
            dir: run_dir.join("checkpoints"),
        }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn epoch_dir(&self, epoch: usize) -> PathBuf {
        self.dir.join(format!("epoch-{epoch:06}"))
    }

    pub fn best_file(&self, epoch: usize) -> PathBuf {
        self.dir.join(format!("best-epoch-{epoch:06}.bpk"))
    }

    /// Writes the checkpoint of `state.epoch` atomically, then keeps only the newest `keep` epoch
    /// folders (at least this one) and the best-model file the state names.
    pub fn save(
        &self,
        model: &VrFunction,
        optim: &ModuleOptimizer,
        state: &TrainState,
        keep: usize,
    ) -> Result<(), TrainError> {
        fs::create_dir_all(&self.dir).map_err(|e| TrainError::io(&self.dir, e))?;
        let final_dir = self.epoch_dir(state.epoch);
        let tmp = self.dir.join(format!(".epoch-{:06}.tmp", state.epoch));
        if tmp.exists() {
            fs::remove_dir_all(&tmp).map_err(|e| TrainError::io(&tmp, e))?;
        }
        fs::create_dir_all(&tmp).map_err(|e| TrainError::io(&tmp, e))?;
        model
            .clone()
            .save_file(tmp.join("model.bpk"))
            .map_err(|e| ck_err(&tmp, e))?;
        optim
            .save(tmp.join("optim.bpk"))
            .map_err(|e| ck_err(&tmp, e))?;
        let json = serde_json::to_string_pretty(state).expect("state serialises");
        fs::write(tmp.join("state.json"), json)
            .map_err(|e| TrainError::io(tmp.join("state.json"), e))?;
        sync_dir(&tmp);
        if final_dir.exists() {
            // The same epoch written again (a resumed run repeating it): replace it.
            fs::remove_dir_all(&final_dir).map_err(|e| TrainError::io(&final_dir, e))?;
        }
        fs::rename(&tmp, &final_dir).map_err(|e| TrainError::io(&final_dir, e))?;
        sync_dir(&self.dir);
        self.prune(state, keep.max(1))
    }

    /// Writes the best model of `epoch` atomically (temporary file, then rename).
    pub fn save_best(&self, model: &VrFunction, epoch: usize) -> Result<(), TrainError> {
        fs::create_dir_all(&self.dir).map_err(|e| TrainError::io(&self.dir, e))?;
        let tmp = self.dir.join(format!(".best-epoch-{epoch:06}.tmp.bpk"));
        model.clone().save_file(&tmp).map_err(|e| ck_err(&tmp, e))?;
        let target = self.best_file(epoch);
        fs::rename(&tmp, &target).map_err(|e| TrainError::io(&target, e))?;
        Ok(())
    }

    /// Epochs of the complete checkpoints, ascending.
    pub fn epochs(&self) -> Vec<usize> {
        let Ok(entries) = fs::read_dir(&self.dir) else {
            return Vec::new();
        };
        let mut epochs: Vec<usize> = entries
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str()?.strip_prefix("epoch-")?.parse().ok())
            .filter(|&e| self.epoch_dir(e).join("state.json").is_file())
            .collect();
        epochs.sort_unstable();
        epochs
    }

    /// Loads the newest complete checkpoint: (model on `device`, optimiser, state).
    pub fn load_latest(
        &self,
        config: &VrFunctionConfig,
        fresh_optim: ModuleOptimizer,
        device: &burn::tensor::Device,
    ) -> Result<Option<(VrFunction, ModuleOptimizer, TrainState)>, TrainError> {
        let Some(&epoch) = self.epochs().last() else {
            return Ok(None);
        };
        let dir = self.epoch_dir(epoch);
        let text = fs::read_to_string(dir.join("state.json"))
            .map_err(|e| TrainError::io(dir.join("state.json"), e))?;
        let state: TrainState =
            serde_json::from_str(&text).map_err(|e| ck_err(&dir.join("state.json"), e))?;
        let model = config
            .init(device)
            .try_load_file(dir.join("model.bpk"))
            .map_err(|e| ck_err(&dir, e))?;
        let optim = fresh_optim
            .load(dir.join("optim.bpk"))
            .map_err(|e| ck_err(&dir, e))?;
        Ok(Some((model, optim, state)))
    }

    /// Loads the best model named by `state` (None before the first validated epoch).
    pub fn load_best(
        &self,
        config: &VrFunctionConfig,
        state: &TrainState,
        device: &burn::tensor::Device,
    ) -> Result<Option<VrFunction>, TrainError> {
        if state.best_epoch == 0 {
            return Ok(None);
        }
        let path = self.best_file(state.best_epoch);
        let model = config
            .init(device)
            .try_load_file(&path)
            .map_err(|e| ck_err(&path, e))?;
        Ok(Some(model))
    }

    fn prune(&self, state: &TrainState, keep: usize) -> Result<(), TrainError> {
        let epochs = self.epochs();
        for &e in epochs.iter().rev().skip(keep) {
            let dir = self.epoch_dir(e);
            fs::remove_dir_all(&dir).map_err(|err| TrainError::io(&dir, err))?;
        }
        // Best-model files other than the one this (now newest) state names are stale.
        let keep_best = self.best_file(state.best_epoch);
        if let Ok(entries) = fs::read_dir(&self.dir) {
            for entry in entries.filter_map(|e| e.ok()) {
                let path = entry.path();
                let name = entry.file_name();
                let name = name.to_string_lossy();
                // Best files of older checkpoints that are still kept must stay loadable too.
                let referenced = epochs.iter().rev().take(keep).any(|&e| {
                    self.state_best_epoch(e)
                        .map(|b| self.best_file(b) == path)
                        .unwrap_or(false)
                });
                if name.starts_with("best-epoch-") && path != keep_best && !referenced {
                    let _ = fs::remove_file(&path);
                }
            }
        }
        Ok(())
    }

    fn state_best_epoch(&self, epoch: usize) -> Option<usize> {
        let text = fs::read_to_string(self.epoch_dir(epoch).join("state.json")).ok()?;
        serde_json::from_str::<TrainState>(&text)
            .ok()
            .map(|s| s.best_epoch)
    }
}

/// Flushes a directory entry to disk where the platform allows it (best effort).
fn sync_dir(dir: &Path) {
    if let Ok(f) = fs::File::open(dir) {
        let _ = f.sync_all();
    }
}
