//! `irl.consistency_choices`: the split heads' consistency weight chosen per dataset by the
//! held-out likelihood of the reward's planned policy.
//!
//! The weight of the Bellman-consistency penalty decides how f divides into r and V, and no
//! single weight suits every dataset: on the paper's 5 x 5 worlds a weight of 3-10 tied V to the
//! reward's backup and lifted the reward's accuracy with a few trajectories, while on the 10 x 10
//! and 16 x 16 objectworlds the same weights lost to 0.3 (docs/method.md, "The consistency
//! weight chosen by the data"). f's own held-out NLL cannot choose it: a stronger penalty
//! constrains f, so the unpenalised fit always explains held-out pairs best. The planned policy
//! can: for each candidate, k fold models train for `train.epochs` epochs on all trajectories but
//! their fold's, and the reward head of each is judged by the policy planned from it on the MDP
//! ([`crate::planned`], the run's backup, motion and discount) on the held-out pairs, as MaxEnt's
//! held-out NLL judges its own reward. The candidate with the lowest mean wins (the earlier one on
//! a tie), and the run then trains as it would with that `irl.consistency`: its own
//! cross-validated epoch count, ensemble and outputs.
//!
//! Planning needs the whole MDP per fold and candidate, so the choice runs in MDPs of at most
//! `train.early_stopping.planned_max_states` states without destinations; elsewhere the run keeps
//! `irl.consistency`, a fallback named in `summary.json`. Like the fold phase, the choice writes
//! no checkpoints: its outcome, `consistency-choice.csv`, is written atomically once it ends, and
//! a resumed run reads it back (or repeats the choice, with the same bits, when it was
//! interrupted before).

use std::fmt::Write as _;
use std::path::Path;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use fairl_model::VrFunction;
use rayon::prelude::*;

use crate::config::SelectionObjective;
use crate::consistency_plan::plan;
pub use crate::consistency_plan::{ConsistencyChoice, DEFAULT_FOLDS};
use crate::error::TrainError;
use crate::folds::Folds;
use crate::method::Method;
use crate::observer::Observer;
use crate::output::write_atomic;
use crate::registry;
use crate::session::Session;

/// The file of a run directory with the choice's scores.
pub const FILE: &str = "consistency-choice.csv";

/// Chooses the consistency weight of `session` among `irl.consistency_choices`, or reads the
/// choice back from `run_dir`; `None` when there are no candidates or the choice cannot run
/// (the fallback that the session names).
pub fn choose(
    session: &Session,
    run_dir: &Path,
    observer: &mut dyn Observer,
) -> Result<Option<ConsistencyChoice>, TrainError> {
    let Ok(Some(folds)) = plan(&session.config, session.states(), &session.dataset.demos) else {
        return Ok(None);
    };
    let candidates = session.config.irl.consistency_choices.clone();
    let path = run_dir.join(FILE);
    let table = if path.exists() {
        read(&path, &candidates, folds.count)?
    } else {
        observer.note(&format!(
            "choosing irl.consistency among {candidates:?} by the planned policy's held-out NLL \
             ({}-fold over {})",
            folds.count,
            folds.unit.name()
        ));
        let mut table = Vec::with_capacity(candidates.len());
        for (i, &c) in candidates.iter().enumerate() {
            let row = fold_scores(session, folds, c, run_dir, observer)?;
            observer.note(&format!(
                "irl.consistency = {c} (candidate {} of {}): planned held-out NLL {:.4}",
                i + 1,
                candidates.len(),
                mean(&row)
            ));
            table.push(row);
        }
        write_atomic(&path, render(&candidates, &table).as_bytes())?;
        table
    };
    let scores: Vec<f64> = table.iter().map(|row| mean(row)).collect();
    // The first of the lowest. A NaN mean (no fold with held-out pairs: the same for every
    // candidate, as the folds are) never wins; if every mean is NaN, the first candidate stays.
    let mut best = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s < scores[best] || (scores[best].is_nan() && !s.is_nan()) {
            best = i;
        }
    }
    Ok(Some(ConsistencyChoice {
        chosen: candidates[best],
        candidates,
        scores,
        folds: folds.count,
        unit: folds.unit,
    }))
}

/// The planned held-out NLL of each fold's model after `train.epochs` epochs with consistency
/// weight `c`. The folds train in lockstep, side by side, each with the bits it has alone; an
/// interruption ends the phase between epochs without a trace (a resumed run repeats it).
fn fold_scores(
    session: &Session,
    folds: Folds,
    c: f64,
    run_dir: &Path,
    observer: &mut dyn Observer,
) -> Result<Vec<f64>, TrainError> {
    let t = &session.config.train;
    let demos = &session.dataset.demos;
    let sessions = (0..folds.count)
        .map(|fold| {
            let (train, held_out) = folds.split(demos, fold, t.seed);
            let mut s = session.with_split(train, held_out)?;
            s.config.irl.consistency = c;
            // Scored by the planned policy whatever the MDP's size: `plan` has bounded it.
            let e = &mut s.config.train.early_stopping;
            e.objective = SelectionObjective::PlannedLikelihood;
            e.planned_max_states = 0;
            // A phase without checkpoints, repeated whole on resume (as the epoch count's folds).
            s.fold_phase = true;
            Ok(s)
        })
        .collect::<Result<Vec<_>, TrainError>>()?;
    let mut fits = sessions
        .iter()
        .map(|s| {
            Ok(Fit {
                method: registry::build(s)?,
                optim: s.optimizer(),
                model: Some(s.init_model(&s.ad, t.seed)),
            })
        })
        .collect::<Result<Vec<_>, TrainError>>()?;
    for epoch in 1..=t.epochs {
        // Errors are taken in fold order, so which one a run reports does not depend on which
        // thread finishes first.
        let outcomes: Vec<Result<(), TrainError>> = fits
            .par_iter_mut()
            .map(|fit| fit.train_epoch(epoch))
            .collect();
        outcomes.into_iter().collect::<Result<(), _>>()?;
        if observer.interrupted() {
            return Err(TrainError::Interrupted {
                dir: run_dir.to_path_buf(),
                at: format!(
                    "epoch {epoch} of the choice of irl.consistency, candidate {c} (resume \
                     repeats the choice)"
                ),
            });
        }
    }
    Ok(fits.iter_mut().map(Fit::score).collect())
}

/// One fold's model under one candidate weight.
struct Fit<'s> {
    method: Box<dyn Method + 's>,
    optim: ModuleOptimizer,
    /// `None` once the fold diverged: the candidate scores +infinity there and loses.
    model: Option<VrFunction>,
}

impl Fit<'_> {
    fn train_epoch(&mut self, epoch: usize) -> Result<(), TrainError> {
        let Some(model) = self.model.take() else {
            return Ok(());
        };
        match self.method.train_epoch(model, &mut self.optim, epoch) {
            Ok((model, _)) => self.model = Some(model),
            // A weight under which the fold diverges is a bad candidate, not a failed run.
            Err(TrainError::Diverged { .. }) => {}
            Err(e) => return Err(e),
        }
        Ok(())
    }

    /// The planned held-out NLL (NaN without held-out pairs, +infinity after a divergence or
    /// a solve that did not converge).
    fn score(&mut self) -> f64 {
        match &self.model {
            Some(model) => self.method.selection_nll(&model.valid()),
            None => f64::INFINITY,
        }
    }
}

/// The mean of a candidate's fold scores over the folds that have one (not NaN); NaN when none
/// does.
fn mean(row: &[f64]) -> f64 {
    let scored: Vec<f64> = row.iter().copied().filter(|v| !v.is_nan()).collect();
    if scored.is_empty() {
        return f64::NAN;
    }
    scored.iter().sum::<f64>() / scored.len() as f64
}

/// `consistency,fold_1,...,fold_k,mean`, one row per candidate; f64 written in full (Rust's
/// shortest round-trip form), so a resumed run chooses what the first attempt chose.
fn render(candidates: &[f64], table: &[Vec<f64>]) -> String {
    let folds = table.first().map_or(0, Vec::len);
    let mut out = String::from("consistency");
    for fold in 1..=folds {
        let _ = write!(out, ",fold_{fold}");
    }
    out.push_str(",mean\n");
    for (c, row) in candidates.iter().zip(table) {
        let _ = write!(out, "{c}");
        for v in row {
            let _ = write!(out, ",{v}");
        }
        let _ = writeln!(out, ",{}", mean(row));
    }
    out
}

/// Reads a [`render`]ed table back, checking it is this config's: the same candidates, in order,
/// and `folds` scores each.
fn read(path: &Path, candidates: &[f64], folds: usize) -> Result<Vec<Vec<f64>>, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    let bad = |line: usize, what: &str| {
        TrainError::Invalid(format!(
            "{}:{line}: {what} (delete the file to choose again)",
            path.display()
        ))
    };
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let values: Vec<f64> = line
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad(i + 1, "not a row of numbers"))?;
        if values.len() != folds + 2 {
            return Err(bad(i + 1, &format!("expected {} columns", folds + 2)));
        }
        let want = candidates.get(rows.len()).copied();
        if want != Some(values[0]) {
            return Err(bad(
                i + 1,
                &format!(
                    "consistency {} is not irl.consistency_choices' entry {}",
                    values[0],
                    rows.len() + 1
                ),
            ));
        }
        rows.push(values[1..=folds].to_vec());
    }
    if rows.len() != candidates.len() {
        return Err(bad(
            text.lines().count(),
            &format!(
                "{} candidates for irl.consistency_choices' {}",
                rows.len(),
                candidates.len()
            ),
        ));
    }
    Ok(rows)
}
