//! `train.member_axis`: the fold models of the cross-validation and the ensemble members as
//! batched computations.
//!
//! The k fold models train in lockstep for the same epochs (the fold phase stops on their mean),
//! from the same initial parameters, each on its own training set. Stacked, their parameters
//! carry a leading member axis ([`StackedVr`]); each step joins the k minibatches into one batch
//! whose rows are k blocks ([`PairBatch::stacked`]), so every op of the step, the network's
//! layers included ([`fairl_model::layer::dense_blocks`]), runs once for all folds instead of k
//! times. The loss is the sum of the folds' losses, so each fold's gradient is its own; Adam
//! (and SGD) are elementwise, so one optimiser step over the stacked parameters is each fold's
//! own step. Every fold's losses, gradients and parameters are the bits of its separate
//! training (`crates/model/tests/stacked.rs`, `crates/trainer/tests/member_axis.rs`).
//!
//! There is one stack per thread of the session's pool (on two cores folds 1-3 and 4-5), the
//! stacks side by side: a step's ops are too small to split over threads, so a single stack
//! would leave the second core idle where the separate folds used it.
//!
//! The ensemble members after the first train the same way (`Stack`, driven with its
//! checkpoints by [`crate::member_stack`]): they share the run's data and epoch count, differ
//! by seed, and without a validation split nothing stops one before the others.
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use fairl_model::batch::{PairBatch, PairBatchData};
use fairl_model::vr::StackedVr;
use fairl_model::VrFunction;
use rayon::prelude::*;

use crate::config::{ConsistencyAt, MethodName};
use crate::error::TrainError;
use crate::fairl::Fairl;
use crate::method::Method;
use crate::session::Session;

/// The fold models of one cross-validation in stacks, one per thread of the session's pool
/// (contiguous runs of folds), trained side by side: on two cores two stacks keep both busy,
/// where one stack would leave the second idle (its ops are too small to split).
pub(crate) struct StackedFolds<'a> {
    stacks: Vec<Stack<'a>>,
}

impl<'a> StackedFolds<'a> {
    /// The folds of `sessions` stacked, each from `initial` (its fresh parameters); `None` when
    /// they cannot train this way (see `train.member_axis`) and train apart.
    pub fn new(sessions: &'a [Session], initial: &[VrFunction]) -> Option<Self> {
        let first = sessions.first()?;
        let folds = lockstep(sessions.iter())?;
        let per_stack = folds
            .len()
            .div_ceil(rayon::current_num_threads().clamp(1, folds.len()));
        let mut folds = folds.into_iter();
        let stacks = initial
            .chunks(per_stack)
            .map(|initial| {
                let model = StackedVr::stack(initial)?;
                let folds = folds.by_ref().take(initial.len()).collect();
                Some(Stack::new(folds, model, first.optimizer()))
            })
            .collect::<Option<_>>()?;
        Some(Self { stacks })
    }

    /// How many stacks the folds train in.
    pub fn stacks(&self) -> usize {
        self.stacks.len()
    }

    /// Trains every fold one epoch; each fold's held-out objective, in fold order, which must be
    /// finite (the first stack's error, in fold order, is the error).
    pub fn train_epoch(&mut self, epoch: usize) -> Result<Vec<f64>, TrainError> {
        let rows: Vec<Result<Vec<f64>, TrainError>> = self
            .stacks
            .par_iter_mut()
            .map(|stack| stack.train_epoch(epoch))
            .collect();
        let mut row = Vec::new();
        for stack in rows {
            row.extend(stack?);
        }
        Ok(row)
    }
}

/// The methods of `sessions` (trainings of one configuration, in order) when one stack can train
/// them as their separate trainings would (`train.member_axis`): FAIRL without `grad_clip` (a
/// norm over a stacked parameter would mix the members), with one L2 penalty for one optimiser
/// (`train.weight_decay_pairs` scales each by its own training pairs), one consistency weight
/// for one loss (`irl.consistency_pairs` scales it likewise), penalties whose weights do
/// not depend on each batch's size (not `irl.consistency_at = "batch-and-drawn"`) and as many
/// steps per epoch for every member; `None` otherwise, or without sessions. Whether the models
/// stack (MLP heads) is [`StackedVr::stack`]'s to say.
pub(crate) fn lockstep<'a>(sessions: impl Iterator<Item = &'a Session>) -> Option<Vec<Fairl<'a>>> {
    let sessions: Vec<&'a Session> = sessions.collect();
    let first = sessions.first()?;
    let t = &first.config.train;
    // One optimiser per stack: the L2 penalties must agree; one loss: so must the consistency
    // weights (`irl.consistency_pairs`).
    let (decay, consistency) = (first.weight_decay(), first.consistency());
    if !t.member_axis
        || first.config.method.name != MethodName::Fairl
        || t.grad_clip.is_some()
        || sessions
            .iter()
            .any(|s| s.weight_decay() != decay || s.consistency() != consistency)
    {
        return None;
    }
    let methods: Vec<Fairl<'a>> = sessions.iter().map(|s| Fairl::new(s)).collect();
    if methods[0].penalty_at() == ConsistencyAt::BatchAndDrawn
        || methods
            .iter()
            .any(|f| f.steps_per_epoch() != methods[0].steps_per_epoch())
    {
        return None;
    }
    Some(methods)
}

/// Trainings of one configuration (folds, or ensemble members) stacked on a member axis, with
/// their methods (each over its member's session: its training pairs, held-out pairs, minibatch
/// order and penalty states). The caller checks that they can train in lockstep
/// ([`lockstep`]).
pub(crate) struct Stack<'a> {
    folds: Vec<Fairl<'a>>,
    /// Taken while an epoch trains it.
    model: Option<StackedVr>,
    optim: ModuleOptimizer,
    /// Every fold's batch of every state, when the penalties run over every state.
    all_states: Option<PairBatch>,
}

impl<'a> Stack<'a> {
    /// The trainings of `members` (their methods, in member order) stacked in `model`, with
    /// `optim` over the stacked parameters.
    pub fn new(members: Vec<Fairl<'a>>, model: StackedVr, optim: ModuleOptimizer) -> Self {
        Self {
            folds: members,
            model: Some(model),
            optim,
            all_states: None,
        }
    }

    /// The members' methods, in member order.
    pub fn methods(&mut self) -> &mut [Fairl<'a>] {
        &mut self.folds
    }

    /// The stacked model (between epochs).
    pub fn model(&self) -> &StackedVr {
        self.model.as_ref().expect("the stack holds its model")
    }

    /// The stacked optimiser.
    pub fn optim(&self) -> &ModuleOptimizer {
        &self.optim
    }

    /// Trains every member one epoch; each member's mean training NLL of the epoch, as its own
    /// training reports it ([`Method::train_epoch`]).
    pub fn train_members_epoch(&mut self, epoch: usize) -> Result<Vec<f64>, TrainError> {
        let model = self.model.take().expect("the stack holds its model");
        let (model, nll) = self.step_epoch(model, epoch)?;
        self.model = Some(model);
        Ok(nll)
    }

    /// Trains every fold one epoch; each fold's held-out objective, in fold order, which must be
    /// finite (the first that is not, in fold order, is the error).
    pub fn train_epoch(&mut self, epoch: usize) -> Result<Vec<f64>, TrainError> {
        let model = self
            .model
            .take()
            .expect("the stacked folds hold their model");
        let (model, _) = self.step_epoch(model, epoch)?;
        let members = model.unstack();
        self.model = Some(model);
        let held_out: Vec<f64> = self
            .folds
            .par_iter_mut()
            .zip(&members)
            .map(|(fold, m)| fold.selection_nll(&m.valid()))
            .collect();
        match held_out.iter().find(|v| !v.is_finite()) {
            Some(&loss) => Err(TrainError::Diverged { epoch, loss }),
            None => Ok(held_out),
        }
    }

    /// The gradient steps of `epoch`, each over the folds' minibatches of that step; the model
    /// after them and each fold's mean training NLL of the epoch (the batch's NLL of a full
    /// batch, otherwise the minibatches' NLLs weighted by their pairs, as [`Method::train_epoch`]
    /// computes it, so the same bits).
    fn step_epoch(
        &mut self,
        mut model: StackedVr,
        epoch: usize,
    ) -> Result<(StackedVr, Vec<f64>), TrainError> {
        let session = self.folds[0].session();
        let lr = session.config.train.learning_rate;
        let ad = session.ad.clone();
        let mut per_fold: Vec<std::vec::IntoIter<PairBatchData>> = self
            .folds
            .iter_mut()
            .map(|f| f.step_batches(epoch).into_iter())
            .collect();
        let full = self.folds[0].full_batch();
        let mut totals = vec![0.0; self.folds.len()];
        for step in 0..self.folds[0].steps_per_epoch() {
            let parts: Vec<PairBatchData> = per_fold
                .iter_mut()
                .map(|steps| steps.next().expect("one minibatch per step"))
                .collect();
            let batch = PairBatch::stacked(&parts, &ad).expect("folds of one MDP");
            let states = self.penalty_states(epoch, step);
            let (loss, nll) = self.folds[0].loss_of(&model, &batch, states.as_ref());
            let values = loss
                .clone()
                .into_data()
                .try_into_vec_as::<f64>()
                .expect("a float tensor");
            if let Some(&loss) = values.iter().find(|v| !v.is_finite()) {
                return Err(TrainError::Diverged { epoch, loss });
            }
            let nll = nll
                .into_data()
                .try_into_vec_as::<f64>()
                .expect("a float tensor");
            for ((total, nll), part) in totals.iter_mut().zip(nll).zip(&parts) {
                *total = if full {
                    nll
                } else {
                    *total + nll * part.batch as f64
                };
            }
            let grads = GradientsParams::from_grads(loss.sum().backward(), &model);
            model = self.optim.step(lr, model, grads);
        }
        if !full {
            for (total, fold) in totals.iter_mut().zip(&self.folds) {
                *total /= fold.session().train_pairs.len() as f64;
            }
        }
        Ok((model, totals))
    }

    /// The folds' penalty states of step `step` of `epoch`, stacked ([`Fairl::penalty_states`]
    /// of each fold); every state's batch is built once.
    fn penalty_states(&mut self, epoch: usize, step: usize) -> Option<PairBatch> {
        if let Some(all) = &self.all_states {
            return Some(all.clone());
        }
        let parts: Vec<PairBatchData> = self
            .folds
            .iter_mut()
            .map(|f| f.penalty_states(epoch, step))
            .collect::<Option<_>>()?;
        let session = self.folds[0].session();
        let batch = PairBatch::stacked(&parts, &session.ad).expect("folds of one MDP");
        // Every (state, goal) with destinations, as Fairl::penalty_batch counts them: with fewer
        // rows than that the draw changes from step to step and must not be kept.
        let every = self.folds[0].penalty_space() <= session.config.irl.consistency_states;
        if every {
            self.all_states = Some(batch.clone());
        }
        Some(batch)
    }
}
