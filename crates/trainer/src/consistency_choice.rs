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
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::SelectionObjective;
use crate::error::TrainError;
use crate::fallback::Fallback;
use crate::folds::{self, FoldUnit, Folds};
use crate::observer::Observer;
use crate::output::write_atomic;
use crate::registry;
use crate::session::Session;

/// The file of a run directory with the choice's scores.
pub const FILE: &str = "consistency-choice.csv";

/// The choice's folds where `train.early_stopping.folds` asks for no cross-validation.
pub const DEFAULT_FOLDS: usize = 5;

/// The outcome of the choice, part of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConsistencyChoice {
    /// The candidates, `irl.consistency_choices` in their order.
    pub candidates: Vec<f64>,
    /// The mean over the folds of each candidate's planned held-out NLL.
    pub scores: Vec<f64>,
    /// The weight the run trained with: the candidate of the lowest score.
    pub chosen: f64,
    /// The folds each candidate trained (whole trajectories or time blocks held out).
    pub folds: usize,
    /// What each fold held out.
    pub unit: FoldUnit,
}

/// Where the choice cannot run, the fallback that says why; `None` where it can (or where
/// `irl.consistency_choices` is empty).
pub(crate) fn fallback(session: &Session) -> Option<Fallback> {
    let config = &session.config;
    if config.irl.consistency_choices.is_empty() {
        return None;
    }
    let max = config.train.early_stopping.planned_max_states;
    let because = if session.dataset.demos.has_goals() {
        Some("trips with destinations have no single MDP to plan on".to_string())
    } else if max > 0 && session.states() > max {
        Some(format!(
            "the MDP has {} states, more than train.early_stopping.planned_max_states = {max}, \
             and each candidate plans on it once per fold",
            session.states()
        ))
    } else if fold_plan(session).is_none() {
        Some("the demonstrations cannot be dealt into two folds".to_string())
    } else {
        None
    };
    because.map(|because| Fallback {
        key: "irl.consistency_choices".into(),
        instead: format!(
            "no choice: irl.consistency = {} at every size",
            config.irl.consistency
        ),
        because,
    })
}

/// The folds of the choice: `train.early_stopping.folds` of them ([`DEFAULT_FOLDS`] when it asks
/// for none), over whole trajectories or time blocks of the pairs as the epoch count's, however
/// few pairs each holds out; `None` when not even two can be made.
fn fold_plan(session: &Session) -> Option<Folds> {
    let mut train = session.config.train.clone();
    train.early_stopping.min_fold_pairs = 0;
    if train.early_stopping.folds < 2 {
        train.early_stopping.folds = DEFAULT_FOLDS;
    }
    folds::plan(&train, &session.dataset.demos).ok()?.0
}

/// Chooses the consistency weight of `session` among `irl.consistency_choices`, or reads the
/// choice back from `run_dir`; `None` when there are no candidates or the choice cannot run
/// ([`fallback`], which the session names).
pub fn choose(
    session: &Session,
    run_dir: &Path,
    observer: &mut dyn Observer,
) -> Result<Option<ConsistencyChoice>, TrainError> {
    let candidates = session.config.irl.consistency_choices.clone();
    if candidates.is_empty() || fallback(session).is_some() {
        return Ok(None);
    }
    let folds = fold_plan(session).expect("fallback() checked the folds");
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
        for &c in &candidates {
            table.push(fold_scores(session, folds, c)?);
            if observer.interrupted() {
                return Err(TrainError::Interrupted {
                    dir: run_dir.to_path_buf(),
                    at: "the choice of irl.consistency (resume repeats it)".into(),
                });
            }
        }
        write_atomic(&path, render(&candidates, &table).as_bytes())?;
        table
    };
    let scores: Vec<f64> = table.iter().map(|row| mean(row)).collect();
    // The first of the lowest; a NaN score (a fold without held-out pairs) never wins.
    let mut best = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s < scores[best] || scores[best].is_nan() {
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
/// weight `c`; the folds train side by side, each with the bits it has alone.
fn fold_scores(session: &Session, folds: Folds, c: f64) -> Result<Vec<f64>, TrainError> {
    let t = &session.config.train;
    let demos = &session.dataset.demos;
    (0..folds.count)
        .into_par_iter()
        .map(|fold| {
            let (train, held_out) = match folds.unit {
                FoldUnit::Trajectories => demos.fold(fold, folds.count, t.seed),
                FoldUnit::TimeBlocks => demos.fold_time_blocks(fold, folds.count),
            };
            let mut s = session.with_split(train, held_out)?;
            s.fold_phase = true;
            s.config.irl.consistency = c;
            let e = &mut s.config.train.early_stopping;
            e.objective = SelectionObjective::PlannedLikelihood;
            e.planned_max_states = 0;
            let mut method = registry::build(&s)?;
            let mut optim = s.optimizer();
            let mut model = s.init_model(&s.ad, t.seed);
            for epoch in 1..=t.epochs {
                model = method.train_epoch(model, &mut optim, epoch)?.0;
            }
            Ok(method.selection_nll(&model.valid()))
        })
        .collect()
}

fn mean(row: &[f64]) -> f64 {
    row.iter().sum::<f64>() / row.len() as f64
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
