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
