//! The k-fold cross-validated epoch count (`train.early_stopping.folds`).
//!
//! One validation split of a small dataset is a noisy judge: with 20 trajectories it holds out
//! four, and when those four visit states the other sixteen never reach, the held-out NLL can be
//! lowest at the first epoch, so early stopping returns a nearly untrained model. Here k models
//! train in lockstep, model i on every trajectory but fold i (the folds of
//! [`fairl_mdp::Demonstrations::fold`]), all from the parameters the final model starts from
//! (with `train.member_axis`, as one batched computation: [`crate::stacked`]).
//! Their mean held-out objective decides the epoch count: patience applies to the mean, and the
//! count is its minimum. The reported model then trains on every trajectory for that many
//! epochs, through the ordinary, checkpointed loop of [`crate::train`].
//!
//! The fold phase writes no checkpoints: it is a pure function of the config and the data, and
//! its outcome, `cross-validation.csv`, is written atomically once it ends. A run interrupted
//! during it repeats it on resume and gets the same curves; a run interrupted later reads the
//! file back.

use std::fmt::Write as _;
use std::path::Path;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use fairl_model::VrFunction;
use rayon::prelude::*;

use crate::error::TrainError;
pub use crate::folds::{FoldUnit, Folds};
use crate::method::Method;
use crate::observer::Observer;
use crate::output::write_atomic;
pub use crate::output::CrossValidation;
use crate::registry;
use crate::session::Session;
use crate::stacked::StackedFolds;

/// The file of a run directory with the fold phase's curves.
pub const FILE: &str = "cross-validation.csv";

/// The held-out objective of every fold at every epoch: `curves[epoch - 1][fold]`.
type Curves = Vec<Vec<f64>>;

/// Runs the fold phase of `folds` over `session`'s trajectories, or reads its outcome back from
/// `run_dir` when an earlier attempt of this run finished it.
pub fn epochs(
    session: &Session,
    folds: Folds,
    run_dir: &Path,
    observer: &mut dyn Observer,
) -> Result<CrossValidation, TrainError> {
    let config = &session.config;
    let path = run_dir.join(FILE);
    let curves = if path.exists() {
        read(&path, folds.count)?
    } else {
        observer.note(&format!(
            "choosing the epoch count by {}-fold cross-validation over {}",
            folds.count,
            folds.unit.name()
        ));
        let curves = train_folds(session, folds, run_dir, observer)?;
        write_atomic(&path, render(&curves).as_bytes())?;
        curves
    };
    let min_delta = config.train.early_stopping.min_delta;
    let (epochs, nll) = best(&curves, min_delta)
        .ok_or_else(|| TrainError::Invalid(format!("{}: no epoch recorded", path.display())))?;
    Ok(CrossValidation {
        folds: folds.count,
        unit: folds.unit,
        fold_epochs: curves.len(),
        stopped_early: curves.len() < config.train.epochs,
        epochs,
        nll,
    })
}

/// The mean over folds of each epoch's held-out objective.
fn means(curves: &Curves) -> impl Iterator<Item = f64> + '_ {
    curves
        .iter()
        .map(|row| row.iter().sum::<f64>() / row.len() as f64)
}

/// The 1-based epoch whose mean improved last by more than `min_delta` (the rule of early
/// stopping), and that mean; `None` without any epoch.
fn best(curves: &Curves, min_delta: f64) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, mean) in means(curves).enumerate() {
        if best.is_none_or(|(_, b)| mean < b - min_delta) {
            best = Some((i + 1, mean));
        }
    }
    best
}

/// Trains the `folds` fold models in lockstep until `train.epochs`, or until the mean held-out objective
/// has not improved for `patience` epochs. An interruption ([`Observer::interrupted`]) ends the
/// phase without a trace: a resumed run repeats it.
fn train_folds(
    session: &Session,
    folds: Folds,
    run_dir: &Path,
    observer: &mut dyn Observer,
) -> Result<Curves, TrainError> {
    let t = &session.config.train;
    let demos = &session.dataset.demos;
    let plan = folds;
    let folds = plan.count;
    let sessions = (0..folds)
        .map(|fold| {
            let (train, held_out) = plan.split(demos, fold, t.seed);
            let mut fold = session.with_split(train, held_out)?;
            fold.fold_phase = true;
            Ok::<_, TrainError>(fold)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let initial: Vec<VrFunction> = sessions
        .iter()
        .map(|s| s.init_model(&s.ad, t.seed))
        .collect();
    // The folds as one batched computation where they can be (`train.member_axis`), the same
    // bits as below; otherwise side by side.
    let mut stacked = StackedFolds::new(&sessions, &initial);
    if let Some(stacked) = &stacked {
        observer.note(&format!(
            "the {folds} fold models train as {} batched computation(s) (train.member_axis)",
            stacked.stacks()
        ));
    }
    let mut fold_models = match stacked {
        Some(_) => Vec::new(),
        None => sessions
            .iter()
            .zip(initial)
            .map(|(s, model)| {
                Ok(FoldModel {
                    method: registry::build(s)?,
                    model: Some(model),
                    optim: s.optimizer(),
                })
            })
            .collect::<Result<Vec<_>, TrainError>>()?,
    };
    let mut curves = Curves::new();
    let (mut best_mean, mut since_best) = (f64::INFINITY, 0);
    for epoch in 1..=t.epochs {
        let row = match stacked.as_mut() {
            Some(stacked) => stacked.train_epoch(epoch)?,
            None => {
                // The folds' epochs are independent computations, run side by side on the
                // session's threads; each gives the bits it gives alone (no product's bits
                // depend on the thread count: fairl_model's dense layer), and errors are taken
                // in fold order, so the outcome does not depend on which thread finishes first.
                let outcomes: Vec<Result<f64, TrainError>> = fold_models
                    .par_iter_mut()
                    .map(|fold| fold.train_epoch(epoch))
                    .collect();
                outcomes.into_iter().collect::<Result<Vec<f64>, _>>()?
            }
        };
        let mean = row.iter().sum::<f64>() / folds as f64;
        curves.push(row);
        if mean < best_mean - t.early_stopping.min_delta {
            (best_mean, since_best) = (mean, 0);
        } else {
            since_best += 1;
        }
        if t.early_stopping.patience > 0 && since_best >= t.early_stopping.patience {
            break;
        }
        if observer.interrupted() {
            return Err(TrainError::Interrupted {
                dir: run_dir.to_path_buf(),
                at: format!("epoch {epoch} of the cross-validation (resume repeats it)"),
            });
        }
    }
    Ok(curves)
}

/// One fold's model in the lockstep of [`train_folds`].
struct FoldModel<'s> {
    method: Box<dyn Method + 's>,
    /// Taken while an epoch trains it.
    model: Option<VrFunction>,
    optim: ModuleOptimizer,
}

impl FoldModel<'_> {
    /// Trains one epoch; its held-out objective, which must be finite.
    fn train_epoch(&mut self, epoch: usize) -> Result<f64, TrainError> {
        let model = self.model.take().expect("every fold holds its model");
        let (model, _) = self.method.train_epoch(model, &mut self.optim, epoch)?;
        let held_out = self.method.selection_nll(&model.valid());
        self.model = Some(model);
        if !held_out.is_finite() {
            return Err(TrainError::Diverged {
                epoch,
                loss: held_out,
            });
        }
        Ok(held_out)
    }
}

/// `epoch,fold_1,...,fold_k,mean`, one row per epoch; f64 written in full (Rust's shortest
/// round-trip form), so a resumed run chooses what the first attempt chose.
fn render(curves: &Curves) -> String {
    let folds = curves.first().map_or(0, Vec::len);
    let mut out = String::from("epoch");
    for fold in 1..=folds {
        let _ = write!(out, ",fold_{fold}");
    }
    out.push_str(",mean\n");
    for (i, (row, mean)) in curves.iter().zip(means(curves)).enumerate() {
        let _ = write!(out, "{}", i + 1);
        for v in row {
            let _ = write!(out, ",{v}");
        }
        let _ = writeln!(out, ",{mean}");
    }
    out
}

/// Reads [`render`]'s output back, checking it has `folds` folds and consecutive epochs.
fn read(path: &Path, folds: usize) -> Result<Curves, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    let bad = |line: usize, what: String| {
        TrainError::Invalid(format!(
            "{}:{line}: {what}; delete the file to run the cross-validation again",
            path.display()
        ))
    };
    let mut curves = Curves::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != folds + 2 {
            return Err(bad(
                i + 1,
                format!(
                    "{} fields, expected {} (epoch, {folds} folds, mean)",
                    fields.len(),
                    folds + 2
                ),
            ));
        }
        if fields[0].parse::<usize>().ok() != Some(curves.len() + 1) {
            return Err(bad(i + 1, format!("epoch {:?}, expected {}", fields[0], i)));
        }
        let row = fields[1..=folds]
            .iter()
            .map(|f| f.parse::<f64>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| bad(i + 1, format!("not a number: {e}")))?;
        curves.push(row);
    }
    Ok(curves)
}
