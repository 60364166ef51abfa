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

/// One of several trainings that run side by side (ensemble members) and report to one observer:
/// notes, warnings and the interruption check reach it under a lock; the progress of an epoch
/// (`start`, `epoch`, `finish`) only from the training that owns the progress bar, so that the
/// bar follows one member instead of jumping between them.
pub(crate) struct Relay<'a, 'o> {
    shared: &'a std::sync::Mutex<&'o mut dyn Observer>,
    progress: bool,
}

impl<'a, 'o> Relay<'a, 'o> {
    /// The training whose epochs the observer shows.
    pub(crate) fn with_progress(shared: &'a std::sync::Mutex<&'o mut dyn Observer>) -> Self {
        Self {
            shared,
            progress: true,
        }
    }

    /// A training whose epochs the observer does not show.
    pub(crate) fn quiet(shared: &'a std::sync::Mutex<&'o mut dyn Observer>) -> Self {
        Self {
            shared,
            progress: false,
        }
    }

    fn with<R>(&self, op: impl FnOnce(&mut dyn Observer) -> R) -> R {
        // A panic in another training's observer call must not hide this one's reports.
        let mut guard = self.shared.lock().unwrap_or_else(|p| p.into_inner());
        op(&mut **guard)
    }
}

impl Observer for Relay<'_, '_> {
    fn start(&mut self, total_epochs: usize, completed: usize) {
        if self.progress {
            self.with(|o| o.start(total_epochs, completed));
        }
    }
    fn epoch(&mut self, record: &EpochRecord, state: &TrainState) {
        if self.progress {
            self.with(|o| o.epoch(record, state));
        }
    }
    fn note(&mut self, message: &str) {
        self.with(|o| o.note(message));
    }
    fn warn(&mut self, message: &str) {
        self.with(|o| o.warn(message));
    }
    fn finish(&mut self) {
        if self.progress {
            self.with(|o| o.finish());
        }
    }
    fn interrupted(&mut self) -> bool {
        self.with(|o| o.interrupted())
    }
}
