//! `fairl sweep --status DIR`: where every cell of a sweep's output folder stands, read from the
//! folder alone (no scheduler is asked), so that it works the same for a local sweep, shards on
//! several machines and Slurm job arrays.
//!
//! A cell is, in this order of precedence:
//! - **done**: its `summary.json` reads;
//! - **running**: another process holds its run directory's lock ([`fairl_trainer::lock`]);
//! - **failed**: its last attempt ended with an error, which
//!   [`super::failure::record_failure`] kept in `failure.json` (cleared when an attempt
//!   finishes), or its `summary.json` is unreadable;
//! - **missing**: neither; an interrupted one (a task cancelled or killed mid-cell) resumes from
//!   its newest checkpoint when the sweep runs again.

use std::fs::{self, File, TryLockError};
use std::path::{Path, PathBuf};

use super::cells::{cell_dir, cell_state, read_manifest, CellState};
use super::failure::{Failure, FAILURE_FILE};
use super::only::Only;
use super::spec::Sweep;
use fairl_trainer::error::TrainError;
use fairl_trainer::lock::LOCK_FILE;
use fairl_trainer::output::Summary;
use fairl_trainer::run::SUMMARY_FILE;

/// Where one cell stands; see the module documentation.
#[derive(Debug, Clone)]
pub enum CellStatus {
    /// Finished, with its summary.
    Done(Box<Summary>),
    /// Another process writes it; `pid` as its lock file names it (empty when unknown). On a
    /// cluster the process may run on another node.
    Running {
        /// The writer's process id.
        pid: String,
    },
    /// Its last attempt failed with `error` (on `host`, when known).
    Failed {
        /// What went wrong, as `fairl` printed it.
        error: String,
        /// The machine it ran on.
        host: Option<String>,
    },
    /// Not finished and not running; `interrupted` when it has a checkpoint to resume from.
    Missing {
        /// Whether a run was started and stopped (it resumes) rather than never started.
        interrupted: bool,
    },
}

impl CellStatus {
    /// `done`, `running`, `failed` or `missing`, as `--status` prints it.
    pub fn as_str(&self) -> &'static str {
        match self {
            CellStatus::Done(_) => "done",
            CellStatus::Running { .. } => "running",
            CellStatus::Failed { .. } => "failed",
            CellStatus::Missing { .. } => "missing",
        }
    }
}

/// The status of the cell whose run directory is `dir`.
pub fn cell_status(dir: &Path) -> CellStatus {
    let state = cell_state(dir);
    let mut damaged = None;
    if state == CellState::Finished {
        match Summary::read(&dir.join(SUMMARY_FILE)) {
            Ok(s) => return CellStatus::Done(Box::new(s)),
            Err(e) => damaged = Some(e.to_string()),
        }
    }
    if let Some(pid) = lock_holder(dir) {
        return CellStatus::Running { pid };
    }
    if let Some(e) = damaged {
        return CellStatus::Failed {
            error: format!("its summary is damaged ({e}); remove the folder to rerun the cell"),
            host: None,
        };
    }
    let record = dir.join(FAILURE_FILE);
    if record.is_file() {
        let failure = fs::read_to_string(&record)
            .ok()
            .and_then(|t| serde_json::from_str::<Failure>(&t).ok());
        return match failure {
            Some(f) => CellStatus::Failed {
                error: f.error,
                host: f.host,
            },
            None => CellStatus::Failed {
                error: format!("{} is unreadable", record.display()),
                host: None,
            },
        };
    }
    CellStatus::Missing {
        interrupted: state == CellState::Interrupted,
    }
}

/// The process id in `dir/.lock` when another process holds that lock; `None` when nobody does
/// (or there is no lock file). The probe takes a shared lock for an instant, so a writer that
/// tries the exclusive lock in that instant skips the cell as in use; it never waits, and never
/// creates or changes a file.
fn lock_holder(dir: &Path) -> Option<String> {
    let path = dir.join(LOCK_FILE);
    let file = File::open(&path).ok()?;
    match file.try_lock_shared() {
        Ok(()) => None,
        Err(TryLockError::WouldBlock) => Some(
            fs::read_to_string(&path)
                .map(|p| p.trim().to_string())
                .unwrap_or_default(),
        ),
        Err(TryLockError::Error(_)) => None,
    }
}

/// A cell of the sweep and its status.
#[derive(Debug, Clone)]
pub struct CellReport {
    /// The cell's folder name.
    pub slug: String,
    /// Its run directory.
    pub dir: PathBuf,
    /// Where it stands.
    pub status: CellStatus,
}

/// The status of a sweep's output folder: the sweep of its manifest (restricted by `only`) and
/// every cell's status, in the sweep's order.
#[derive(Debug, Clone)]
pub struct SweepStatus {
    /// The sweep the folder holds.
    pub sweep: Sweep,
    /// One entry per cell.
    pub cells: Vec<CellReport>,
}

impl SweepStatus {
    /// The number of cells whose status is named `state` (`done`, `running`, ...).
    pub fn count(&self, state: &str) -> usize {
        self.cells
            .iter()
            .filter(|c| c.status.as_str() == state)
            .count()
    }

    /// Whether every cell is done.
    pub fn complete(&self) -> bool {
        self.cells
            .iter()
            .all(|c| matches!(c.status, CellStatus::Done(_)))
    }

    /// The cells that are not done, by folder name.
    pub fn unfinished(&self) -> Vec<&str> {
        self.cells
            .iter()
            .filter(|c| !matches!(c.status, CellStatus::Done(_)))
            .map(|c| c.slug.as_str())
            .collect()
    }
}

/// The status of every cell of the sweep in the output folder `out` (its `sweep.json`),
/// restricted to the cells of `only` when it is not empty.
pub fn sweep_status(out: &Path, only: &[Only]) -> Result<SweepStatus, TrainError> {
    let whole = read_manifest(out)?;
    let sweep = if only.is_empty() {
        whole
    } else {
        whole
            .restricted(only)
            .map_err(|m| TrainError::run_dir(out, format!("--only does not fit its sweep: {m}")))?
    };
    let cells = sweep
        .cells
        .iter()
        .map(|cell| {
            let dir = cell_dir(out, cell);
            CellReport {
                slug: cell.slug.clone(),
                status: cell_status(&dir),
                dir,
            }
        })
        .collect();
    Ok(SweepStatus { sweep, cells })
}
