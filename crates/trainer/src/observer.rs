//! What a run reports while it trains, and how a caller stops it between epochs.

use crate::checkpoint::TrainState;
use crate::metrics::EpochRecord;

/// Receives progress; the command line draws a progress bar with it.
pub trait Observer: Send {
    /// Called once before the first epoch that runs, with the epoch to start from (0-based).
    fn start(&mut self, _total_epochs: usize, _completed: usize) {}
    /// Called after every epoch, once its checkpoint (when one is due) is written, with the epoch's
    /// record and the state after it.
    fn epoch(&mut self, _record: &EpochRecord, _state: &TrainState) {}
    /// A line of information about the run, e.g. that cross-validation starts.
    fn note(&mut self, _message: &str) {}
    /// Something the user should know even when nothing else is shown (a damaged checkpoint
    /// skipped on resume); printed to standard error unless overridden.
    fn warn(&mut self, message: &str) {
        eprintln!("fairl: warning: {message}");
    }
    /// Called once when the epochs end (the last one, early stopping or an interruption), before
    /// the outputs are written.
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
