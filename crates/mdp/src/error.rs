//! Errors of the mdp crate. Dataset errors name the file, the line and the problem.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum MdpError {
    /// A structural problem with an in-memory MDP, features or demonstrations.
    #[error("{0}")]
    Invalid(String),
    /// A problem in a dataset file, with the line when it is known (1-based, header is line 1).
    #[error("{}{}: {message}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Dataset {
        file: PathBuf,
        line: Option<usize>,
        message: String,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl MdpError {
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::Invalid(message.into())
    }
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
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
