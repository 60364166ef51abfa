//! The FAIRL training loop: minibatches of observed pairs, Adam (or SGD), validation NLL, early
//! stopping, checkpoints; then the reward, value and Q of the chosen model.

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use burn::module::Module;
use fairl_model::vr::EnsembleVr;
use fairl_model::VrFunction;

use crate::checkpoint::TrainState;
use crate::cross_validation::{self, CrossValidation};
use crate::error::TrainError;
use crate::method::Method;
use crate::metrics::{ground_truth, EpochRecord};
use crate::model_dir::{self, ModelDir};
use crate::observer::Relay;
pub use crate::observer::{Observer, Silent};
use crate::output::{write_extraction, BellmanResidual, Summary};
use crate::registry;
use crate::session::Session;

/// Trains (or continues training) in `run_dir` until the last epoch or early stopping, then writes
/// the outputs of the run. Continues from the newest checkpoint when there is one. With
/// `train.early_stopping.folds` the epoch count is cross-validated first
/// ([`crate::cross_validation`]) and the reported model trains on every trajectory; with
/// `train.ensemble` several models train and their mean is reported ([`crate::ensemble`]).
pub fn train_session(
    session: &Session,
    run_dir: &Path,
    observer: &mut dyn Observer,
) -> Result<Summary, TrainError> {
    let started = Instant::now();
    session.in_pool(|| {
        for fallback in &session.fallbacks {
            observer.note(&format!("fallback: {fallback}"));
        }
        // `irl.consistency_choices`: the rest of the run trains with the chosen weight.
        let chosen = crate::consistency_choice::choose(session, run_dir, observer)?
            .map(|choice| {
                observer.note(&format!("irl.consistency = {} chosen", choice.chosen));
                session.with_consistency(choice)
            })
            .transpose()?;
        let session = chosen.as_ref().unwrap_or(session);
        let cv = match session.folds {
            None => None,
            Some(folds) => Some(cross_validation::epochs(session, folds, run_dir, observer)?),
        };
        let epochs = cv
            .as_ref()
            .map_or(session.config.train.epochs, |cv| cv.epochs);
        let members = session.config.train.ensemble;
        if members > 1 {
            observer.note(&format!("ensemble member 1 of {members}"));
        }
        let mut method = registry::build(session)?;
        if members <= 1 {
            let first = train_model(session, method.as_mut(), run_dir, observer, epochs)?;
            return finish(session, method.as_mut(), run_dir, first, cv, None, started);
        }
        // The members are independent trainings: they run side by side on the session's
        // threads, member 0 (this run directory) showing its progress. Each gives the bits it
        // gives alone (no product's bits depend on the thread count: fairl_model's dense layer).
        let shared = Mutex::new(observer);
        let (first, rest) = rayon::join(
            || {
                let mut relay = Relay::with_progress(&shared);
                train_model(session, method.as_mut(), run_dir, &mut relay, epochs)
            },
            || {
                // A stacked member's outputs, from its slice of the stack ([`crate::member_stack`]).
                let finish_member = |member: &Session,
                                     method: &mut dyn Method,
                                     dir: &Path,
                                     model: VrFunction,
                                     state: TrainState,
                                     started: Instant| {
                    let trained = Trained { model, state };
                    finish(member, method, dir, trained, None, None, started)
                };
                let train_one = |member: &Session, dir: &Path, obs: &mut dyn Observer| {
                    let member_started = Instant::now();
                    let mut method = registry::build(member)?;
                    let trained = train_model(member, method.as_mut(), dir, obs, epochs)?;
                    finish(
                        member,
                        method.as_mut(),
                        dir,
                        trained,
                        None,
                        None,
                        member_started,
                    )
                };
                crate::ensemble::train_members(
                    session,
                    run_dir,
                    epochs,
                    &shared,
                    train_one,
                    &finish_member,
                )
            },
        );
        // Member 0's outcome first: its interruption names the run directory itself.
        let (first, rest) = (first?, rest?);
        finish(
            session,
            method.as_mut(),
            run_dir,
            first,
            cv,
            Some(rest),
            started,
        )
    })
}

/// A model trained to its end: the reported parameters (the best validation epoch's when
/// restoring) on the inference device, and the loop's state.
struct Trained {
    /// The reported model, for inference.
    pub model: VrFunction,
    /// The training loop's state at its end.
    pub state: TrainState,
}

/// Trains one model in `run_dir` (its `checkpoints/` and `metrics.csv`) for `epochs` epochs or
/// until early stopping, continuing from the newest checkpoint there; on a session's thread.
fn train_model(
    session: &Session,
    method: &mut dyn Method,
    run_dir: &Path,
    observer: &mut dyn Observer,
    epochs: usize,
) -> Result<Trained, TrainError> {
    let t = &session.config.train;
    let mut files = ModelDir::new(session, run_dir);
    let (mut model, mut optim, mut state) = files.start(method, &mut |m| observer.warn(m))?;
    let truth = session.dataset.reward.as_deref();
    // The trips' destinations, for the EVD of trips (empty without destinations).
    let goals = session.dataset.demos.goal_trips();
    let has_valid = !session.valid_pairs.is_empty();
    let patience = if has_valid {
        t.early_stopping.patience
    } else {
        0
    };
    observer.start(epochs, state.epoch);

    while !state.stopped && state.epoch < epochs {
        let epoch = state.epoch + 1;
        let started = Instant::now();
        let (trained, train_nll) = method.train_epoch(model, &mut optim, epoch)?;
        model = trained;
        let seconds = started.elapsed().as_secs_f64();
        let valid_model = model.valid();
        let valid_nll = method.selection_nll(&valid_model);
        if has_valid && !valid_nll.is_finite() {
            return Err(TrainError::Diverged {
                epoch,
                loss: valid_nll,
            });
        }
        let mut record = EpochRecord {
            epoch,
            train_nll,
            valid_nll,
            seconds,
            pearson: None,
            evd: None,
        };
        if let Some(truth) = truth {
            let every = |n: usize| n > 0 && epoch % n == 0;
            let with_evd = t.evd && every(t.evd_every);
            if every(t.ground_truth_every) || with_evd {
                let gt = ground_truth(
                    &session.dataset.mdp,
                    truth,
                    &method.reward(&valid_model),
                    with_evd,
                    &goals,
                );
                record.pearson = Some(gt.pearson);
                record.evd = gt.evd;
            }
        }
        if has_valid && valid_nll < state.best_valid_nll - t.early_stopping.min_delta {
            state.best_valid_nll = valid_nll;
            state.best_epoch = epoch;
            state.epochs_since_best = 0;
            files.new_best(&model, epoch)?;
        } else {
            state.epochs_since_best += 1;
        }
        state.stopped = epoch == epochs || (patience > 0 && state.epochs_since_best >= patience);
        state.epoch = epoch;
        state.train_seconds += seconds;
        state.pending.push(record.clone());
        let interrupted = !state.stopped && observer.interrupted();
        files.end_epoch(&model, &optim, &mut state, method, interrupted)?;
        observer.epoch(&record, &state);
        if interrupted {
            observer.finish();
            return Err(TrainError::Interrupted {
                dir: run_dir.to_path_buf(),
                at: format!("epoch {epoch}"),
            });
        }
    }
    observer.finish();
    Ok(Trained {
        model: files.reported(&state, model)?,
        state,
    })
}

/// Writes reward, value, Q, the model and, last, `summary.json` of the trained `first` model,
/// or of the ensemble of `first` and `rest` ([`crate::ensemble`]); `started` is when this
/// attempt at the run began.
fn finish(
    session: &Session,
    method: &mut dyn Method,
    run_dir: &Path,
    first: Trained,
    cv: Option<CrossValidation>,
    rest: Option<crate::ensemble::Members>,
    started: Instant,
) -> Result<Summary, TrainError> {
    let config = &session.config;
    let restore = config.train.early_stopping.restore_best;
    let state = &first.state;
    // The ensemble's seconds and epochs are those of every member together.
    let (valid_model, members, train_seconds, all_epochs) = match rest {
        None => (first.model, None, state.train_seconds, state.epoch),
        Some(rest) => {
            let count = rest.models.len() + 1;
            let seconds = state.train_seconds + rest.train_seconds;
            let all_epochs = state.epoch + rest.epochs;
            let models = std::iter::once(first.model).chain(rest.models).collect();
            let ensemble = VrFunction::Ensemble(EnsembleVr::new(models));
            (ensemble, Some(count), seconds, all_epochs)
        }
    };
    let ex = method.extract(&valid_model);
    write_extraction(
        run_dir,
        &ex,
        session.dataset.mdp.actions(),
        config.train.write_q,
    )?;
    model_dir::write_model(run_dir, &valid_model)?;
    let gt = session.dataset.reward.as_deref().map(|truth| {
        let goals = session.dataset.demos.goal_trips();
        ground_truth(&session.dataset.mdp, truth, &ex.r, config.train.evd, &goals)
    });
    let epochs = state.epoch;
    let heldout =
        crate::routes::heldout_trips(&session.dataset, session.config.data.dir.as_deref())?;
    let routes = heldout
        .as_ref()
        .and_then(|h| crate::routes::route_metrics(method, &valid_model, &session.dataset, h));
    let summary = Summary {
        method: config.method.name.as_str().into(),
        pearson: gt.map(|g| g.pearson),
        evd: gt.and_then(|g| g.evd),
        valid_nll: match &cv {
            Some(cv) => cv.nll,
            None => method.nll(&valid_model, &session.valid_pairs),
        },
        train_nll: method.nll(&valid_model, &session.train_pairs),
        best_epoch: if restore && state.best_epoch > 0 {
            state.best_epoch
        } else {
            epochs
        },
        epochs,
        // `config.train.epochs` of a cross-validated run is the chosen count; patience stops
        // its fold phase.
        stopped_early: match &cv {
            Some(cv) => cv.stopped_early,
            None => epochs < config.train.epochs,
        },
        train_seconds,
        seconds_per_epoch: train_seconds / all_epochs.max(1) as f64,
        device: config.backend.device.to_string(),
        states: session.states(),
        actions: session.dataset.mdp.actions(),
        train_pairs: session.train_pairs.len(),
        valid_pairs: session.valid_pairs.len(),
        backup: session.backup.to_string(),
        motion: session.motion.to_string(),
        cross_validation: cv,
        ensemble: members,
        f_shift: (!session.dataset.mdp.terminal().is_empty()).then_some(ex.f_shift as f64),
        fallbacks: session.fallbacks.clone(),
        weight_decay: (config.train.weight_decay_pairs > 0).then(|| session.weight_decay()),
        consistency: (config.irl.consistency_pairs > 0 || session.consistency_choice.is_some())
            .then(|| session.consistency()),
        consistency_choice: session.consistency_choice.clone(),
        selection_objective: session
            .plans_selection()
            .then_some(crate::config::SelectionObjective::PlannedLikelihood),
        bellman_residual: valid_model
            .has_reward_head()
            .then(|| BellmanResidual::of(&ex.bellman_residuals(session.gamma)))
            .flatten(),
        wall_seconds: Some(started.elapsed().as_secs_f64()),
        routes,
    };
    summary.write(&run_dir.join("summary.json"))?;
    Ok(summary)
}
