//! Errors of the trainer; each says what is wrong and, where it helps, what to do.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{}: {message}", file.display())]
    Config { file: PathBuf, message: String },
    #[error(transparent)]
    Data(#[from] fairl_mdp::MdpError),
    /// The OS reason is part of the message and not a separate `source`, so that printing the
    /// error chain (`{:#}`) does not repeat it.
    #[error("{}: {reason}", path.display())]
    Io {
        path: PathBuf,
        reason: std::io::Error,
    },
    #[error("{}: {message}", dir.display())]
    RunDir { dir: PathBuf, message: String },
    /// Another process holds the run directory's lock ([`crate::lock`]); `pid` as it wrote it.
    #[error("{}: is in use by another fairl process{}; wait for it to finish, or stop it first", dir.display(), if pid.is_empty() { String::new() } else { format!(" (pid {pid})") })]
    InUse { dir: PathBuf, pid: String },
    #[error("{0}")]
    Checkpoint(String),
    /// The observer asked to stop ([`crate::train::Observer::interrupted`], e.g. Ctrl-C in
    /// Python) at an epoch boundary; the run directory holds a checkpoint of that epoch.
    /// `at` says where: "epoch 12", or a fold phase's epoch (which resume repeats).
    #[error("{}: interrupted at {at}; `fairl resume {}` continues it", dir.display(), dir.display())]
    Interrupted { dir: PathBuf, at: String },
    #[error("training diverged at epoch {epoch}: the loss is {loss}; the last good checkpoint is kept (try a smaller train.learning_rate or set train.grad_clip)")]
    Diverged { epoch: usize, loss: f64 },
    #[error("{0}")]
    Invalid(String),
}

impl TrainError {
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.as_ref().to_path_buf(),
            reason: source,
        }
    }
    pub fn run_dir(dir: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Self::RunDir {
            dir: dir.as_ref().to_path_buf(),
            message: message.into(),
        }
    }
}
