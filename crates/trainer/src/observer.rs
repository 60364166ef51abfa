//! What a run reports while it trains, and how a caller stops it between epochs.

use crate::checkpoint::TrainState;
use crate::metrics::EpochRecord;

/// Receives progress; the command line draws a progress bar with it.
pub trait Observer: Send {
    /// Called once before the first epoch that runs, with the epoch to start from (0-based).
    fn start(&mut self, _total_epochs: usize, _completed: usize) {}
    fn epoch(&mut self, _record: &EpochRecord, _state: &TrainState) {}
    fn note(&mut self, _message: &str) {}
    /// Something the user should know even when nothing else is shown (a damaged checkpoint
    /// skipped on resume); printed to standard error unless overridden.
    fn warn(&mut self, message: &str) {
        eprintln!("fairl: warning: {message}");
    }
    fn finish(&mut self) {}
    /// Asked after every epoch: `true` stops the run there with a checkpoint of that epoch
    /// ([`crate::error::TrainError::Interrupted`]), so that `fairl resume` continues it. A fold phase of
    /// cross-validation that is interrupted is repeated on resume (it is deterministic).
    fn interrupted(&mut self) -> bool {
        false
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}
