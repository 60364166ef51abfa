//! Errors of the trainer; each says what is wrong and, where it helps, what to do.

use std::path::{Path, PathBuf};

/// Everything that can go wrong while preparing, training, resuming, evaluating or exporting a
/// run; the `Display` text is the message the user sees.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A config file (an experiment config, a sweep file, a clinical config) cannot be parsed, a
    /// `--set` override does not apply, or a value fails validation.
    #[error("{}: {message}", file.display())]
    Config {
        /// The config file, or the origin named for a config given as text.
        file: PathBuf,
        /// What is wrong, naming the key (`train.epochs`) where there is one.
        message: String,
    },
    /// Reading, generating or writing a dataset failed, or its MDP, features or demonstrations are
    /// inconsistent ([`fairl_mdp::MdpError`], shown as it is).
    #[error(transparent)]
    Data(#[from] fairl_mdp::MdpError),
    /// A file or folder could not be read, written, created, renamed or removed.
    ///
    /// The OS reason is part of the message and not a separate `source`, so that printing the
    /// error chain (`{:#}`) does not repeat it.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file or folder the operation was on.
        path: PathBuf,
        /// The operating system's error.
        reason: std::io::Error,
    },
    /// A run directory cannot be used as asked: it is not empty for a new run, is not a run
    /// directory, or has not finished where a finished run is needed.
    #[error("{}: {message}", dir.display())]
    RunDir {
        /// The run directory.
        dir: PathBuf,
        /// What is wrong with it and what to do.
        message: String,
    },
    /// Another process holds the run directory's lock ([`crate::lock`]); `pid` as it wrote it.
    #[error("{}: is in use by another fairl process{}; wait for it to finish, or stop it first", dir.display(), if pid.is_empty() { String::new() } else { format!(" (pid {pid})") })]
    InUse {
        /// The locked run directory.
        dir: PathBuf,
        /// The process id the holder wrote into the lock file; empty when none could be read.
        pid: String,
    },
    /// A checkpoint, the best model or the final `model.bpk` could not be saved, loaded or
    /// verified against its checksums; the message names the file and why.
    #[error("{0}")]
    Checkpoint(String),
    /// The observer asked to stop ([`crate::train::Observer::interrupted`], e.g. Ctrl-C in
    /// Python) at an epoch boundary; the run directory holds a checkpoint of that epoch.
    /// `at` says where: "epoch 12", or a fold phase's epoch (which resume repeats).
    #[error("{}: interrupted at {at}; `fairl resume {}` continues it", dir.display(), dir.display())]
    Interrupted {
        /// The run directory, which `fairl resume` continues.
        dir: PathBuf,
        /// Where the run stopped, e.g. "epoch 12".
        at: String,
    },
    /// The training objective of an epoch, or the held-out NLL after it, is not finite (NaN or
    /// infinite).
    #[error("training diverged at epoch {epoch}: the loss is {loss}; the last good checkpoint is kept (try a smaller train.learning_rate or set train.grad_clip)")]
    Diverged {
        /// The 1-based epoch at which the loss stopped being finite.
        epoch: usize,
        /// The non-finite value.
        loss: f64,
    },
    /// Any other input or state that cannot be used: a config and dataset that do not fit
    /// together (feature columns, an empty training split, a non-contracting backup), an unknown
    /// device, a malformed run file, a failed plot; the message says what and where.
    #[error("{0}")]
    Invalid(String),
    /// The cluster's scheduler (Slurm's `sbatch`, `squeue`) could not be run or refused a
    /// request; the message says which command, its output, and what to do. A caller can tell
    /// this from a bad sweep: the same request may succeed once the scheduler is reachable.
    #[error("{command}: {message}")]
    Scheduler {
        /// The command line that failed, e.g. `sbatch --parsable --array=1-4 DIR/slurm/array.sbatch`.
        command: String,
        /// Why: the command's standard error, or that it is not installed.
        message: String,
    },
}

impl From<fairl_mdp::InvalidSetting> for TrainError {
    fn from(e: fairl_mdp::InvalidSetting) -> Self {
        Self::Invalid(e.0)
    }
}

impl TrainError {
    /// [`TrainError::Checkpoint`] for a trained model file at `path` that does not load into the
    /// model the run's `config.toml` describes (`e`, the loader's error), with what usually
    /// causes it: a `[model]` key of config.toml edited after training.
    pub fn model_mismatch(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Checkpoint(format!(
            "{}: {e} (the file does not fit the model the run's config.toml describes: was a \
             [model] key of config.toml, e.g. model.gp_mean or model.hidden, changed after \
             training? Restore it, or train again)",
            path.display()
        ))
    }

    /// [`TrainError::Io`] for the operation on `path` that failed with `source`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.as_ref().to_path_buf(),
            reason: source,
        }
    }
    /// [`TrainError::RunDir`] for `dir`, with `message` saying what is wrong.
    pub fn run_dir(dir: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Self::RunDir {
            dir: dir.as_ref().to_path_buf(),
            message: message.into(),
        }
    }
}
