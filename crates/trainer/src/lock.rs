//! One writer per run directory.
//!
//! Every command that writes a run directory (`train`, `resume`, a sweep's cells) holds an
//! exclusive advisory lock on `RUN/.lock` while it writes; the file holds the writer's process
//! id for the error a second writer gets ([`TrainError::InUse`]). The lock is the operating
//! system's (`flock` on Unix, through std's `File::try_lock`), so it ends with the process that
//! holds it: a run killed with SIGKILL leaves a `.lock` file but no lock, and nothing to clean
//! up. Readers (`evaluate`, `sweep --collect`) take no lock.

use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::TrainError;

/// The lock file of a run directory.
pub const LOCK_FILE: &str = ".lock";

/// An exclusive lock on a run directory, released when dropped (or when the process ends).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// Locks `run_dir` (created if missing), or fails with [`TrainError::InUse`] naming the process
/// that holds it.
pub fn lock(run_dir: &Path) -> Result<RunLock, TrainError> {
    let (path, mut file) = open(run_dir)?;
    let io = |e| TrainError::io(&path, e);
    match file.try_lock() {
        Ok(()) => {
            file.set_len(0).map_err(io)?;
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            Ok(RunLock { _file: file })
        }
        Err(TryLockError::WouldBlock) => {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            Err(TrainError::InUse {
                dir: run_dir.to_path_buf(),
                pid: pid.trim().to_string(),
            })
        }
        Err(TryLockError::Error(e)) => Err(io(e)),
    }
}

/// Waits for the lock of `dir` (created if missing) and holds it until dropped: for short
/// critical sections such as a sweep writing its reports, so that of two sweeps sharing an
/// output folder the one that writes last has also read last.
pub fn wait_for(dir: &Path) -> Result<RunLock, TrainError> {
    let (path, file) = open(dir)?;
    file.lock().map_err(|e| TrainError::io(&path, e))?;
    Ok(RunLock { _file: file })
}

/// `dir/.lock`, opened for reading and writing (and `dir` created) without changing it.
fn open(dir: &Path) -> Result<(PathBuf, File), TrainError> {
    fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
    let path = dir.join(LOCK_FILE);
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| TrainError::io(&path, e))?;
    Ok((path, file))
}
