//! A failed cell's error, kept in its run directory (`failure.json`) so that
//! `fairl sweep --status` can show it after the process that hit it has gone (a Slurm task, a
//! `--jobs` child); [`super::run_cell`] writes and clears it.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use fairl_trainer::error::TrainError;
use fairl_trainer::output::write_atomic;

/// A failed cell's last error, in its run directory.
pub const FAILURE_FILE: &str = "failure.json";

/// `failure.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The error as `fairl` printed it.
    pub error: String,
    /// The machine the attempt ran on (a cluster node), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
}

/// Keeps `error` as the failure of the cell in `dir` (created if missing), for `--status`.
pub fn record_failure(dir: &Path, error: &str) -> Result<(), TrainError> {
    fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
    let failure = Failure {
        error: error.to_string(),
        host: fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty()),
    };
    let json = serde_json::to_string_pretty(&failure).expect("a failure serialises");
    write_atomic(&dir.join(FAILURE_FILE), json.as_bytes())
}

/// Removes the failure record of the cell in `dir`, once an attempt has finished it.
pub fn clear_failure(dir: &Path) -> Result<(), TrainError> {
    let path = dir.join(FAILURE_FILE);
    match fs::remove_file(&path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(TrainError::io(&path, e)),
    }
}
