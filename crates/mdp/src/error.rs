//! Errors of the mdp crate. Dataset errors name the file, the line and the problem.

use std::path::PathBuf;

/// Every error of this crate: an invalid in-memory value, a bad dataset file or a failed file
/// operation.
#[derive(Debug, thiserror::Error)]
pub enum MdpError {
    /// A structural problem with an in-memory MDP, features or demonstrations.
    #[error("{0}")]
    Invalid(String),
    /// A problem in a dataset file, with the line when it is known (1-based, header is line 1).
    #[error("{}{}: {message}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Dataset {
        /// The file at fault (or the dataset folder, for a problem with the folder as a whole).
        file: PathBuf,
        /// The 1-based line of the problem (the header is line 1); `None` when it concerns the
        /// whole file.
        line: Option<usize>,
        /// What is wrong, in words for the user.
        message: String,
    },
    /// A file or folder could not be created, written, renamed or removed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder the operation was on.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// A setting that cannot be used: a config key's value, an operator's parameter, an environment's
/// field, a sweep file's entry. The message names the setting and what to do; the caller adds where
/// it came from (a file, a `--set` argument, a Python argument). Built with [`crate::invalid!`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct InvalidSetting(pub String);

impl From<String> for InvalidSetting {
    fn from(message: String) -> Self {
        Self(message)
    }
}

impl From<&str> for InvalidSetting {
    fn from(message: &str) -> Self {
        Self(message.to_string())
    }
}

/// A solver that could not produce its result from valid inputs: value iteration that does not
/// converge, a linear system that cannot be solved, an objective with nothing to average. Unlike
/// [`InvalidSetting`], a caller may retry with other numbers (a smaller learning rate, another
/// tolerance). Built with [`crate::solve_failed!`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct SolveFailed(pub String);

impl From<String> for SolveFailed {
    fn from(message: String) -> Self {
        Self(message)
    }
}

impl From<&str> for SolveFailed {
    fn from(message: &str) -> Self {
        Self(message.to_string())
    }
}

/// The message, so that a caller can read it as text (`e.contains("grid")`).
impl std::ops::Deref for InvalidSetting {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

/// The message, as for [`InvalidSetting`].
impl std::ops::Deref for SolveFailed {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl From<InvalidSetting> for String {
    fn from(e: InvalidSetting) -> Self {
        e.0
    }
}

impl From<SolveFailed> for String {
    fn from(e: SolveFailed) -> Self {
        e.0
    }
}

/// `invalid!("{key} must be positive")`: an [`InvalidSetting`] from `format!` arguments.
#[macro_export]
macro_rules! invalid {
    ($($arg:tt)*) => {
        $crate::error::InvalidSetting(format!($($arg)*))
    };
}

/// `solve_failed!("no convergence in {n} sweeps")`: a [`SolveFailed`] from `format!` arguments.
#[macro_export]
macro_rules! solve_failed {
    ($($arg:tt)*) => {
        $crate::error::SolveFailed(format!($($arg)*))
    };
}

impl From<InvalidSetting> for MdpError {
    fn from(e: InvalidSetting) -> Self {
        Self::Invalid(e.0)
    }
}

impl MdpError {
    /// An [`MdpError::Invalid`] with `message`.
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::Invalid(message.into())
    }
    /// An [`MdpError::Dataset`] about `file`, at `line` when it is known.
    pub fn dataset(
        file: impl Into<PathBuf>,
        line: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        Self::Dataset {
            file: file.into(),
            line,
            message: message.into(),
        }
    }
    /// An [`MdpError::Io`] for an operation on `path` that failed with `source`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
