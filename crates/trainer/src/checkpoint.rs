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
    /// +infinity (written as `null` in JSON) before the first validation epoch, and in runs
    /// without a validation set.
    #[serde(deserialize_with = "crate::output::infinite_if_null")]
    pub best_valid_nll: f64,
    /// Epochs since the validation NLL last improved by more than `train.early_stopping.min_delta`;
    /// early stopping ends the run when it reaches `patience`.
    pub epochs_since_best: usize,
    /// True once early stopping fired or the last epoch ran.
    pub stopped: bool,
    /// Wall-clock seconds of optimisation summed over the epochs so far, across resumes (the
    /// [`EpochRecord::seconds`] of each).
    pub train_seconds: f64,
    /// The epochs since the last checkpoint, not yet appended to `metrics.csv`; not saved
    /// (a checkpoint's epochs are in `metrics.csv` by the time it is written, so checkpoints do
    /// not grow with the run; older checkpoints' `history` field is ignored).
    #[serde(skip)]
    pub pending: Vec<EpochRecord>,
    /// The method's [`crate::method::Method::warm_start`] after the last epoch.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warm_start: Vec<f64>,
}

impl TrainState {
    /// The state before the first epoch: no epoch run, no best epoch, a best validation NLL of
    /// +infinity.
    pub fn new() -> Self {
        Self {
            epoch: 0,
            best_epoch: 0,
            best_valid_nll: f64::INFINITY,
            epochs_since_best: 0,
            stopped: false,
            train_seconds: 0.0,
            pending: Vec::new(),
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
    /// The checkpoints of the run in `run_dir`, in `run_dir/checkpoints/`; the folder is created by
    /// the first save.
    pub fn new(run_dir: &Path) -> Self {
        Self {
            dir: run_dir.join("checkpoints"),
        }
    }

    /// The `checkpoints/` folder itself.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn epoch_dir(&self, epoch: usize) -> PathBuf {
        self.dir.join(format!("epoch-{epoch:06}"))
    }

    /// The best-model file of `epoch`: `best-epoch-NNNNNN.bpk`, the epoch zero-padded to six
    /// digits.
    pub fn best_file(&self, epoch: usize) -> PathBuf {
        self.dir.join(format!("best-epoch-{epoch:06}.bpk"))
    }

    /// Writes the checkpoint of `state.epoch` atomically, then keeps only the newest `keep` epoch
    /// folders (at least this one) and the best-model file the state names.
    pub fn save(
        &self,
        model: &impl Module,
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
        // Last: the checksums of the three files, which loading verifies.
        let sums = serde_json::to_string_pretty(&Checksums::of(&tmp)?).expect("serialises");
        fs::write(tmp.join(CHECKSUMS_FILE), sums)
            .map_err(|e| TrainError::io(tmp.join(CHECKSUMS_FILE), e))?;
        for file in CHECKED_FILES.iter().chain([&CHECKSUMS_FILE]) {
            fairl_mdp::io::sync_file(&tmp.join(file));
        }
        fairl_mdp::io::sync_dir(&tmp);
        if final_dir.exists() {
            // The same epoch written again (a resumed run repeating it): replace it.
            fs::remove_dir_all(&final_dir).map_err(|e| TrainError::io(&final_dir, e))?;
        }
        fs::rename(&tmp, &final_dir).map_err(|e| TrainError::io(&final_dir, e))?;
        fairl_mdp::io::sync_dir(&self.dir);
        self.prune(state, keep.max(1))
    }

    /// Writes the best model of `epoch` atomically (temporary file, then rename).
    pub fn save_best(&self, model: &VrFunction, epoch: usize) -> Result<(), TrainError> {
        fs::create_dir_all(&self.dir).map_err(|e| TrainError::io(&self.dir, e))?;
        let tmp = self.dir.join(format!(".best-epoch-{epoch:06}.tmp.bpk"));
        model.clone().save_file(&tmp).map_err(|e| ck_err(&tmp, e))?;
        let target = self.best_file(epoch);
        fairl_mdp::io::rename_synced(&tmp, &target).map_err(|e| TrainError::io(&target, e))?;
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

    /// Loads the newest checkpoint that verifies: (model on `device`, optimiser, state).
    ///
    /// A checkpoint whose files do not match their checksums, or do not load, is renamed
    /// `epoch-NNNNNN.corrupt` (kept for inspection, never loaded again) and `warn` is told why;
    /// the next older one is tried. Resuming from an older checkpoint repeats the epochs after
    /// it and ends where the uninterrupted run ends. If checkpoints exist but none verifies, the
    /// error names each and why.
    pub fn load_latest(
        &self,
        config: &VrFunctionConfig,
        fresh_optim: impl Fn() -> ModuleOptimizer,
        device: &burn::tensor::Device,
        warn: &mut dyn FnMut(&str),
    ) -> Result<Option<(VrFunction, ModuleOptimizer, TrainState)>, TrainError> {
        self.load_latest_into(|| config.init(device), fresh_optim, warn)
    }

    /// [`Checkpoints::load_latest`] for any module: each checkpoint's `model.bpk` is loaded into
    /// a `template()` of the module's shape (the stacked members of [`crate::member_stack`]).
    pub fn load_latest_into<M: Module>(
        &self,
        template: impl Fn() -> M,
        fresh_optim: impl Fn() -> ModuleOptimizer,
        warn: &mut dyn FnMut(&str),
    ) -> Result<Option<(M, ModuleOptimizer, TrainState)>, TrainError> {
        let mut rejected = Vec::new();
        for epoch in self.epochs().into_iter().rev() {
            let dir = self.epoch_dir(epoch);
            match self.load_epoch(&dir, template(), fresh_optim()) {
                Ok(loaded) => return Ok(Some(loaded)),
                Err(why) => {
                    let corrupt = self.dir.join(format!("epoch-{epoch:06}.corrupt"));
                    let kept = match fs::rename(&dir, &corrupt) {
                        Ok(()) => format!("kept as {}", corrupt.display()),
                        Err(e) => format!("could not be renamed: {e}"),
                    };
                    warn(&format!(
                        "checkpoint {} is damaged ({why}); {kept}; trying the one before",
                        dir.display()
                    ));
                    rejected.push(format!("{}: {why}", dir.display()));
                }
            }
        }
        if rejected.is_empty() {
            return Ok(None);
        }
        Err(TrainError::Checkpoint(format!(
            "no checkpoint of {} verifies ({}); remove the checkpoints folder and resume to \
             train again from the start",
            self.dir.display(),
            rejected.join("; ")
        )))
    }

    /// One checkpoint folder, verified against its checksums (folders written before checksums
    /// existed have none and are only loaded).
    fn load_epoch<M: Module>(
        &self,
        dir: &Path,
        template: M,
        fresh_optim: ModuleOptimizer,
    ) -> Result<(M, ModuleOptimizer, TrainState), String> {
        let sums = dir.join(CHECKSUMS_FILE);
        if sums.is_file() {
            let text = fs::read_to_string(&sums).map_err(|e| format!("{CHECKSUMS_FILE}: {e}"))?;
            let expected: Checksums =
                serde_json::from_str(&text).map_err(|e| format!("{CHECKSUMS_FILE}: {e}"))?;
            let found = Checksums::of(dir).map_err(|e| e.to_string())?;
            if let Some(file) = expected.first_mismatch(&found) {
                return Err(format!("{file} does not match its checksum"));
            }
        }
        let text =
            fs::read_to_string(dir.join("state.json")).map_err(|e| format!("state.json: {e}"))?;
        let state: TrainState =
            serde_json::from_str(&text).map_err(|e| format!("state.json: {e}"))?;
        let model = template
            .try_load_file(dir.join("model.bpk"))
            .map_err(|e| format!("model.bpk: {e}"))?;
        let optim = fresh_optim
            .load(dir.join("optim.bpk"))
            .map_err(|e| format!("optim.bpk: {e}"))?;
        Ok((model, optim, state))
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

/// The files of a checkpoint folder that [`Checksums`] covers.
const CHECKED_FILES: [&str; 3] = ["model.bpk", "optim.bpk", "state.json"];
/// Written last into each checkpoint folder.
pub const CHECKSUMS_FILE: &str = "checksums.json";

/// Size and CRC-32 of each of [`CHECKED_FILES`]: enough to catch a truncated or damaged copy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Checksums {
    files: std::collections::BTreeMap<String, (u64, u32)>,
}

impl Checksums {
    fn of(dir: &Path) -> Result<Self, TrainError> {
        let mut files = std::collections::BTreeMap::new();
        for name in CHECKED_FILES {
            let path = dir.join(name);
            let bytes = fs::read(&path).map_err(|e| TrainError::io(&path, e))?;
            files.insert(
                name.to_string(),
                (bytes.len() as u64, crc32fast::hash(&bytes)),
            );
        }
        Ok(Self { files })
    }

    fn first_mismatch(&self, found: &Checksums) -> Option<String> {
        CHECKED_FILES
            .iter()
            .find(|name| self.files.get(**name) != found.files.get(**name))
            .map(|name| name.to_string())
    }
}
