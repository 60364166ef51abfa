//! Training progress as the command line shows it (and Python's `train(progress=True)`): an
//! indicatif bar on a terminal, plain lines otherwise, nothing when quiet.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

use crate::checkpoint::TrainState;
use crate::metrics::EpochRecord;
use crate::train::Observer;

/// An [`Observer`] that reports every epoch.
pub enum Progress {
    /// A bar with the epoch, its NLLs and an ETA (standard output is a terminal).
    Bar(ProgressBar),
    /// One line per epoch (logs, pipes).
    Lines,
    /// Nothing but warnings.
    Quiet,
}

impl Progress {
    /// The bar when standard output is a terminal, lines otherwise; `Quiet` when `quiet`.
    pub fn new(quiet: bool) -> Self {
        if quiet {
            Progress::Quiet
        } else if std::io::stdout().is_terminal() {
            Progress::Bar(ProgressBar::hidden())
        } else {
            Progress::Lines
        }
    }
}

fn describe(r: &EpochRecord) -> String {
    let mut s = format!("train nll {:.4}", r.train_nll);
    if r.valid_nll.is_finite() {
        s.push_str(&format!("  valid nll {:.4}", r.valid_nll));
    }
    if let Some(p) = r.pearson {
        s.push_str(&format!("  pearson {p:.3}"));
    }
    if let Some(e) = r.evd {
        s.push_str(&format!("  evd {e:.3}"));
    }
    s
}

impl Observer for Progress {
    fn start(&mut self, total_epochs: usize, completed: usize) {
        match self {
            Progress::Bar(bar) => {
                *bar = ProgressBar::new(total_epochs as u64);
                bar.set_style(
                    ProgressStyle::with_template("epoch {pos}/{len} [{bar:30}] {msg} (eta {eta})")
                        .expect("valid template")
                        .progress_chars("=> "),
                );
                bar.set_position(completed as u64);
            }
            Progress::Lines if completed > 0 => {
                println!("resuming after epoch {completed} of {total_epochs}")
            }
            _ => {}
        }
    }

    fn epoch(&mut self, record: &EpochRecord, state: &TrainState) {
        match self {
            Progress::Bar(bar) => {
                bar.set_position(record.epoch as u64);
                bar.set_message(describe(record));
            }
            Progress::Lines => {
                let best = if state.best_epoch == record.epoch {
                    "  (best)"
                } else {
                    ""
                };
                println!(
                    "epoch {:>4}  {}  {:.3}s{best}",
                    record.epoch,
                    describe(record),
                    record.seconds
                );
            }
            Progress::Quiet => {}
        }
    }

    fn note(&mut self, message: &str) {
        match self {
            Progress::Bar(bar) => bar.println(message),
            Progress::Lines => println!("{message}"),
            Progress::Quiet => {}
        }
    }
    fn warn(&mut self, message: &str) {
        match self {
            Progress::Bar(bar) => bar.suspend(|| eprintln!("fairl: warning: {message}")),
            _ => eprintln!("fairl: warning: {message}"),
        }
    }

    fn finish(&mut self) {
        if let Progress::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}
