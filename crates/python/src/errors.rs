//! Library errors as Python exceptions, with the library's message.

use fairl_mdp::MdpError;
use fairl_trainer::error::TrainError;
use std::io::ErrorKind;

use pyo3::exceptions::{
    PyFileNotFoundError, PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::PyErr;

pyo3::create_exception!(
    fairl,
    FairlError,
    PyValueError,
    "Bad input to fairl (a dataset, config, argument or run directory), with the message the \
     command line prints."
);

/// A [`TrainError`] as the Python exception a caller expects: files are `OSError`, a run
/// directory another process writes is `RuntimeError`, an interrupted run `KeyboardInterrupt`,
/// everything else is bad input (`FairlError`, a `ValueError`).
pub fn train(e: TrainError) -> PyErr {
    let message = e.to_string();
    match e {
        TrainError::Io { reason, .. } if reason.kind() == ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(message)
        }
        TrainError::Io { .. } => PyOSError::new_err(message),
        TrainError::InUse { .. } | TrainError::Diverged { .. } => PyRuntimeError::new_err(message),
        TrainError::Interrupted { .. } => PyKeyboardInterrupt::new_err(message),
        TrainError::Data(inner) => mdp(inner),
        _ => FairlError::new_err(message),
    }
}

/// An [`MdpError`]: a file or folder that is not there is `FileNotFoundError`, other file
/// errors `OSError`, the rest (bad contents) `FairlError`.
pub fn mdp(e: MdpError) -> PyErr {
    let message = e.to_string();
    match e {
        MdpError::Dataset { file, .. } if !file.exists() => PyFileNotFoundError::new_err(message),
        MdpError::Io { source, .. } if source.kind() == ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(message)
        }
        MdpError::Io { .. } => PyOSError::new_err(message),
        _ => FairlError::new_err(message),
    }
}
