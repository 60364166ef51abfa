//! FAIRL (Li & Burdick): minibatch maximum likelihood of the observed pairs through the closed-form
//! Q of a VR function.

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Tensor, TensorData};
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use fairl_mdp::{Backup, Step};
use fairl_model::batch::{BatchBuilder, PairBatch, PairBatchData};
use fairl_model::vr::Heads;
use fairl_model::{graph, Extraction, VrFunction};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::{BatchSize, ConsistencyAt, ExperimentConfig, MotionName, VrHeads};
use crate::error::TrainError;
use crate::method::{Method, MethodBuilder};
use crate::planned::PlannedLikelihood;
use crate::session::Session;

/// How many pairs one inference forward pass takes.
pub const EVAL_CHUNK: usize = 8192;

/// The order of the training pairs in `epoch`: a function of (seed, epoch) alone, so a resumed run
/// sees exactly the minibatches of an uninterrupted one.
pub fn epoch_order(pairs: usize, seed: u64, epoch: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..pairs).collect();
    let stream = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (epoch as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(stream));
    order
}

/// The Bellman-consistency term of split heads (`irl.consistency`), added to every step's loss.
struct Consistency {
    weight: f64,
    /// Weight of the reward head's mean square over the same states (`irl.reward_l2`).
    reward_l2: f64,
    backup: Backup,
    /// States per step; every state when the MDP has no more.
    states: usize,
    /// Where the penalties run when the MDP has more than `states` states.
    at: ConsistencyAt,
    /// The batch of every state, built once, when the MDP has at most `states` states.
    all: Option<PairBatch>,
    /// 1 where an episode goes on, 0 at terminal states `[states]`; `None` without terminals.
    continuing: Option<Tensor<1>>,
}

/// FAIRL over a [`Session`].
pub struct Fairl<'a> {
    session: &'a Session,
    /// The feature table on the training (autodiff) device and on the inference device.
    table_ad: Tensor<2>,
    table: Tensor<2>,
    builder: BatchBuilder,
    /// The builder of the minibatch described ahead of the current step ([`Method::train_epoch`]).
    prefetch_builder: BatchBuilder,
    batch_size: BatchSize,
    learning_rate: f64,
    seed: u64,
    /// `model.prior_weight` / training pairs: the per-pair share of the family's log-prior.
    prior_scale: f64,
    /// The whole training set as one batch, built once, when a batch holds all the pairs (the
    /// order of pairs inside a batch does not change its gradient).
    full_batch: Option<PairBatch>,
    consistency: Option<Consistency>,
    /// The planned policy's held-out NLL, with `train.early_stopping.objective =
    /// "planned-likelihood"`.
    planned: Option<PlannedLikelihood<'a>>,
    /// The distinct destinations of the training trips (empty without destinations): the
    /// penalties' goals ([`crate::goals`]).
    goals: Vec<u32>,
    /// The destination the outputs are extracted toward ([`crate::goals::reference_goal`]).
    reference_goal: Option<u32>,
}

impl<'a> Fairl<'a> {
    /// FAIRL over `session`, with the batch size, learning rate and seed of `[train]` and, for
    /// split heads, the penalties of `[irl]`.
    pub fn new(session: &'a Session) -> Self {
        let config = &session.config;
        let (train, irl) = (&config.train, &config.irl);
        let split = config.model.heads() == VrHeads::Split;
        let penalised = irl.consistency > 0.0 || irl.reward_l2 > 0.0;
        let consistency = (split && penalised).then(|| Consistency {
            weight: session.consistency(),
            reward_l2: irl.reward_l2,
            backup: session.backup,
            states: irl.consistency_states,
            at: irl.consistency_at,
            all: None,
            continuing: session.dataset.mdp.terminal_mask().map(|mask| {
                let ones: Vec<f32> = mask.iter().map(|&t| if t { 0.0 } else { 1.0 }).collect();
                Tensor::from_data(TensorData::new(ones, [mask.len()]), &session.ad)
            }),
        });
        Self {
            table_ad: session.table(&session.ad),
            table: session.table(&session.device),
            builder: session.batch_builder(),
            prefetch_builder: session.batch_builder(),
            batch_size: train.batch_size,
            learning_rate: train.learning_rate,
            seed: train.seed,
            prior_scale: session.prior_scale(),
            full_batch: None,
            consistency,
            planned: session.plans_selection().then(|| {
                PlannedLikelihood::new(
                    &session.dataset.mdp,
                    session.gamma,
                    session.backup,
                    session.motion,
                    config.train.early_stopping.planned_temperature,
                    session.fold_phase,
                )
            }),
            goals: session.train_demos.goals(),
            reference_goal: crate::goals::reference_goal(&session.train_pairs),
            session,
        }
    }

    /// The number of rows the penalties could run over: the states, or with destinations every
    /// (state, goal).
    pub(crate) fn penalty_space(&self) -> usize {
        self.session.states() * self.goals.len().max(1)
    }

    /// Where the penalties of a step run: over every state or drawn ones ([`ConsistencyAt::Drawn`],
    /// also when the MDP has no more states than `irl.consistency_states`), over the batch's
    /// states, or both.
    pub(crate) fn penalty_at(&self) -> ConsistencyAt {
        self.consistency
            .as_ref()
            .filter(|c| self.penalty_space() > c.states)
            .map_or(ConsistencyAt::Drawn, |c| c.at)
    }

    /// The states of the penalties for gradient step `step` of `epoch` other than the batch's own
    /// (`None` without penalties, or when they run over the batch's states alone): every state,
    /// or `states` states drawn by a function of (seed, epoch, step) alone, so a resumed run
    /// draws what an uninterrupted one does. As pairs: one (state, action 0) per state.
    pub(crate) fn penalty_states(&mut self, epoch: usize, step: usize) -> Option<PairBatchData> {
        let c = self.consistency.as_ref()?;
        if self.penalty_at() == ConsistencyAt::Batch {
            return None;
        }
        let s = self.session;
        let n = s.states();
        if !self.goals.is_empty() {
            let mut rng = ChaCha8Rng::seed_from_u64(penalty_stream(self.seed, epoch, step));
            let pairs = crate::goals::penalty_pairs(n, &self.goals, c.states, &mut rng);
            return Some(self.builder.build(&s.dataset.mdp.transitions, &pairs));
        }
        let one_pair = |state: usize| Step {
            state: state as u32,
            action: 0,
            goal: None,
        };
        let pairs: Vec<Step> = if n <= c.states {
            (0..n).map(one_pair).collect()
        } else {
            let mut rng = ChaCha8Rng::seed_from_u64(penalty_stream(self.seed, epoch, step));
            rand::seq::index::sample(&mut rng, n, c.states)
                .into_iter()
                .map(one_pair)
                .collect()
        };
        Some(self.builder.build(&s.dataset.mdp.transitions, &pairs))
    }

    /// [`Fairl::penalty_states`] as a batch; the batch of every state is built once.
    fn penalty_batch(&mut self, epoch: usize, step: usize) -> Option<PairBatch> {
        let every = self
            .consistency
            .as_ref()
            .is_some_and(|c| self.penalty_space() <= c.states);
        if every {
            if let Some(all) = self.consistency.as_ref().and_then(|c| c.all.as_ref()) {
                // A clone of tensor handles, not of their data.
                return Some(all.clone());
            }
        }
        let batch = PairBatch::new(&self.penalty_states(epoch, step)?, &self.session.ad);
        if every {
            if let Some(c) = self.consistency.as_mut() {
                c.all = Some(batch.clone());
            }
        }
        Some(batch)
    }

    /// The loss of `batch` (the NLL, the family's prior share and the consistency penalty) and
    /// the batch's mean NLL alone, as host numbers; an error when the loss is not finite.
    fn step_loss(
        &mut self,
        model: &VrFunction,
        batch: &PairBatch,
        epoch: usize,
        step: usize,
    ) -> Result<(Tensor<1>, f64), TrainError> {
        let states = self.penalty_batch(epoch, step);
        let (loss, nll) = self.loss_of(model, batch, states.as_ref());
        let (value, nll) = (loss.clone().into_scalar::<f64>(), nll.into_scalar::<f64>());
        if !value.is_finite() {
            return Err(TrainError::Diverged { epoch, loss: value });
        }
        Ok((loss, nll))
    }

    /// The loss and the NLL of `batch` ([`Fairl::step_loss`]'s), with the penalties over
    /// `states` ([`Fairl::penalty_states`]) where they run there: `[1]` each, or one per member
    /// `[M]` for the stacked members' batch of [`crate::stacked`] (whose penalties do not run
    /// over both the batch and drawn states: their weights depend on each batch's size).
    pub(crate) fn loss_of(
        &self,
        model: &(impl Heads + ?Sized),
        batch: &PairBatch,
        states: Option<&PairBatch>,
    ) -> (Tensor<1>, Tensor<1>) {
        let s = self.session;
        let at = self.penalty_at();
        let table = &self.table_ad;
        let (mut loss, nll, penalty) = match (at, self.consistency.as_ref()) {
            (ConsistencyAt::Batch | ConsistencyAt::BatchAndDrawn, Some(c)) => {
                // f on the batch's successors serves the likelihood and the penalty alike.
                let f = graph::successor_values(model, table, batch);
                let (loss, nll) =
                    graph::loss_and_nll_of(model, f.clone(), batch, s.motion, self.prior_scale);
                let on_batch = weighted_penalties(c, model, table, batch, Some(f));
                let (rows, drawn) = (batch.rows as f64, c.states as f64);
                let penalty = match at {
                    // One mean over the batch's states and the drawn ones.
                    ConsistencyAt::BatchAndDrawn => {
                        debug_assert!(batch.members.is_none(), "one batch size per weight");
                        let drawn_penalty =
                            states.and_then(|st| weighted_penalties(c, model, table, st, None));
                        match (on_batch, drawn_penalty) {
                            (Some(a), Some(b)) => Some(
                                a.mul_scalar(rows / (rows + drawn))
                                    + b.mul_scalar(drawn / (rows + drawn)),
                            ),
                            (a, b) => a.or(b),
                        }
                    }
                    _ => on_batch,
                };
                (loss, nll, penalty)
            }
            _ => {
                let (loss, nll) =
                    graph::loss_and_nll(model, table, batch, s.motion, self.prior_scale);
                let penalty = match (self.consistency.as_ref(), states) {
                    (Some(c), Some(st)) => weighted_penalties(c, model, table, st, None),
                    _ => None,
                };
                (loss, nll, penalty)
            }
        };
        if let Some(penalty) = penalty {
            loss = loss + penalty;
        }
        (loss, nll)
    }

    /// The minibatches of `epoch`, in order, as [`Method::train_epoch`] steps through them (one
    /// batch of every training pair when a batch holds them all).
    pub(crate) fn step_batches(&mut self, epoch: usize) -> Vec<PairBatchData> {
        let s = self.session;
        let transitions = &s.dataset.mdp.transitions;
        let n = s.train_pairs.len();
        if self.batch_size.is_full(n) {
            return vec![self.builder.build(transitions, &s.train_pairs)];
        }
        let order = epoch_order(n, self.seed, epoch);
        let builder = &mut self.builder;
        order
            .chunks(self.batch_size.pairs(n))
            .map(|chunk| {
                let pairs: Vec<Step> = chunk.iter().map(|&i| s.train_pairs[i]).collect();
                builder.build(transitions, &pairs)
            })
            .collect()
    }

    /// Whether one batch holds every training pair (one step per epoch, whose NLL is the
    /// epoch's).
    pub(crate) fn full_batch(&self) -> bool {
        self.batch_size.is_full(self.session.train_pairs.len())
    }

    /// Gradient steps per epoch.
    pub(crate) fn steps_per_epoch(&self) -> usize {
        self.batch_size.steps(self.session.train_pairs.len())
    }

    /// The session this method trains over.
    pub(crate) fn session(&self) -> &Session {
        self.session
    }

    /// One gradient step on `batch` (gradient step `step` of `epoch`): the loss, its gradient
    /// and the optimiser's update. Returns the updated model and the batch's mean NLL.
    fn step(
        &mut self,
        model: VrFunction,
        optim: &mut ModuleOptimizer,
        batch: &PairBatch,
        epoch: usize,
        step: usize,
    ) -> Result<(VrFunction, f64), TrainError> {
        let (loss, nll) = self.step_loss(&model, batch, epoch, step)?;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        Ok((optim.step(self.learning_rate, model, grads), nll))
    }
}

/// The seed of the penalty states of gradient step `step` of `epoch`: a function of (seed,
/// epoch, step) alone, so a resumed run draws what an uninterrupted one does.
fn penalty_stream(seed: u64, epoch: usize, step: usize) -> u64 {
    seed.wrapping_mul(0xA076_1D64_78BD_642F)
        ^ (epoch as u64).wrapping_mul(0xE703_7ED1_A0B4_28DB)
        ^ (step as u64).wrapping_mul(0x8EBC_6AF0_9C88_C6E3)
}

/// The weighted consistency penalty and reward prior of split heads over the distinct states of
/// `states` (`None` without either); `f`, f on those states' successors when the caller has it
/// (the minibatch's own states), spares evaluating it again.
fn weighted_penalties(
    c: &Consistency,
    model: &(impl Heads + ?Sized),
    table: &Tensor<2>,
    states: &PairBatch,
    f: Option<Tensor<3>>,
) -> Option<Tensor<1>> {
    let consistency = (c.weight > 0.0)
        .then(|| {
            let continuing = c.continuing.as_ref();
            match f {
                Some(f) => {
                    graph::consistency_penalty_of(model, table, states, f, c.backup, continuing)
                }
                None => graph::consistency_penalty(model, table, states, c.backup, continuing),
            }
        })
        .flatten()
        .map(|p| p.mul_scalar(c.weight));
    let prior = (c.reward_l2 > 0.0)
        .then(|| graph::reward_square(model, table, states))
        .flatten()
        .map(|p| p.mul_scalar(c.reward_l2));
    match (consistency, prior) {
        (Some(a), Some(b)) => Some(a + b),
        (a, b) => a.or(b),
    }
}

impl MethodBuilder for Fairl<'_> {
    fn build(session: &Session) -> Result<Box<dyn Method + '_>, TrainError> {
        Ok(Box::new(Fairl::new(session)))
    }

    /// FAIRL takes every model family, backup and motion model (the p-norm's contraction, which
    /// needs the MDP's action count, is checked when the session is built); what it checks here
    /// is the consistency penalty of split heads.
    fn validate(config: &ExperimentConfig) -> Result<(), InvalidSetting> {
        let (model, irl) = (&config.model, &config.irl);
        for (key, value, needs_heads) in [
            (
                "irl.consistency",
                irl.consistency,
                "it ties a value head to the backup of Q",
            ),
            (
                "irl.reward_l2",
                irl.reward_l2,
                "it is a prior on the reward head",
            ),
        ] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(invalid!("{key} = {value} must be >= 0"));
            }
            if value > 0.0 && model.heads() != VrHeads::Split {
                return Err(invalid!(
                    "{key} = {value} needs model.heads = \"split\" ({needs_heads})"
                ));
            }
        }
        if irl.exact_single_exits && model.heads() != VrHeads::Split {
            return Err(invalid!(
                "irl.exact_single_exits needs model.heads = \"split\" (it unrolls the reward \
                 head along chains of single exits in place of the value head)"
            ));
        }
        if irl.consistency_states == 0 {
            return Err("irl.consistency_states must be at least 1".into());
        }
        if !irl.consistency_choices.is_empty() {
            if model.heads() != VrHeads::Split {
                return Err(invalid!(
                    "irl.consistency_choices needs model.heads = \"split\" (it chooses the weight \
                     of the penalty that ties a value head to the backup of Q)"
                ));
            }
            if !matches!(
                irl.motion,
                MotionName::BoltzmannQ | MotionName::NoisyBoltzmannQ
            ) {
                return Err(invalid!(
                    "irl.consistency_choices scores each candidate by the planned policy's \
                     held-out NLL, which needs irl.motion = \"boltzmann-q\" or \
                     \"noisy-boltzmann-q\" (got \"{}\")",
                    irl.motion.as_str()
                ));
            }
            if let Some(c) = irl
                .consistency_choices
                .iter()
                .find(|c| !(c.is_finite() && **c > 0.0))
            {
                return Err(invalid!(
                    "irl.consistency_choices = {:?}: every candidate must be > 0 (got {c})",
                    irl.consistency_choices
                ));
            }
        }
        Ok(())
    }
}

impl Method for Fairl<'_> {
    fn train_epoch(
        &mut self,
        mut model: VrFunction,
        optim: &mut ModuleOptimizer,
        epoch: usize,
    ) -> Result<(VrFunction, f64), TrainError> {
        let s = self.session;
        let transitions = &s.dataset.mdp.transitions;
        if self.batch_size.is_full(s.train_pairs.len()) {
            let batch = match self.full_batch.take() {
                Some(batch) => batch,
                None => PairBatch::new(&self.builder.build(transitions, &s.train_pairs), &s.ad),
            };
            let result = self.step(model, optim, &batch, epoch, 0);
            self.full_batch = Some(batch);
            return result;
        }
        let order = epoch_order(s.train_pairs.len(), self.seed, epoch);
        let chunks: Vec<&[usize]> = order
            .chunks(self.batch_size.pairs(s.train_pairs.len()))
            .collect();
        // The next minibatch is described on another thread of the pool while this one steps
        // (its description depends on the epoch's order alone, not on the model), so the host's
        // share of a step overlaps the tensor work; the builder is lent to that thread and
        // returned whatever the step's outcome.
        let mut builder = std::mem::replace(&mut self.prefetch_builder, BatchBuilder::new(0));
        let describe = |builder: &mut BatchBuilder, chunk: &[usize]| {
            let pairs: Vec<Step> = chunk.iter().map(|&i| s.train_pairs[i]).collect();
            builder.build(transitions, &pairs)
        };
        let mut next = chunks.first().map(|chunk| describe(&mut builder, chunk));
        let mut total = 0.0;
        for step in 0..chunks.len() {
            let data = next.take().expect("the minibatch described ahead");
            let batch = PairBatch::new(&data, &s.ad);
            let stepped = rayon::in_place_scope(|scope| {
                if let Some(chunk) = chunks.get(step + 1) {
                    let (builder, next) = (&mut builder, &mut next);
                    scope.spawn(move |_| *next = Some(describe(builder, chunk)));
                }
                self.step(model, optim, &batch, epoch, step)
            });
            let nll;
            (model, nll) = match stepped {
                Ok(stepped) => stepped,
                Err(e) => {
                    self.prefetch_builder = builder;
                    return Err(e);
                }
            };
            // Report the likelihood alone; the prior and the penalty are in the gradient, not in
            // the figure.
            total += nll * data.batch as f64;
        }
        self.prefetch_builder = builder;
        Ok((model, total / s.train_pairs.len() as f64))
    }

    fn nll(&mut self, model: &VrFunction, pairs: &[Step]) -> f64 {
        let s = self.session;
        if pairs.is_empty() {
            return f64::NAN;
        }
        let mut total = 0.0;
        for chunk in pairs.chunks(EVAL_CHUNK) {
            let data = self.builder.build(&s.dataset.mdp.transitions, chunk);
            let batch = PairBatch::new(&data, &s.device);
            let ll = graph::log_likelihood(model, &self.table, &batch, s.motion).sum();
            total -= ll.into_scalar::<f64>();
        }
        total / pairs.len() as f64
    }

    fn selection_nll(&mut self, model: &VrFunction) -> f64 {
        let valid = &self.session.valid_pairs;
        if self.planned.is_some() && !valid.is_empty() {
            let reward = self.reward(model);
            let planned = self.planned.as_mut().expect("checked above");
            return planned.nll(&reward, valid, &self.session.train_pairs);
        }
        self.nll(model, valid)
    }

    fn reward(&mut self, model: &VrFunction) -> Vec<f32> {
        let s = self.session;
        // Split heads report their reward head, the same values (the same chunks) as the full
        // pass, without Q and V; terminal states shift the reward (end_episodes), so they take
        // the full pass.
        let head = s.dataset.mdp.terminal().is_empty().then(|| {
            fairl_model::extract::reward_head_values(
                model,
                &s.dataset.features,
                &s.device,
                fairl_model::extract::DEFAULT_CHUNK,
            )
        });
        match head.flatten() {
            Some(r) => r
                .into_data()
                .try_into_vec_as::<f32>()
                .expect("a float tensor"),
            None => self.extract(model).r,
        }
    }

    fn extract(&mut self, model: &VrFunction) -> Extraction {
        let s = self.session;
        if let Some(goal) = self.reference_goal {
            return self.extract_toward(model, goal);
        }
        let mut ex = fairl_model::extract(
            model,
            &s.dataset.features,
            &s.dataset.mdp.transitions,
            s.gamma,
            s.backup,
            &s.device,
            fairl_model::extract::DEFAULT_CHUNK,
        );
        fairl_model::extract::end_episodes(&mut ex, s.dataset.mdp.terminal(), s.gamma, s.backup);
        ex
    }

    fn goal_log_policy(&mut self, model: &VrFunction, goal: u32) -> Option<Vec<f64>> {
        if self.goals.is_empty() {
            return None;
        }
        let ex = self.extract_toward(model, goal);
        let s = self.session;
        crate::goals::log_policy(&ex.q, s.dataset.mdp.actions(), s.motion)
    }
}

impl Fairl<'_> {
    /// f, Q, V and R toward destination `goal` ([`crate::goals`]), the goal absorbing and the
    /// MDP's terminal states ended as [`Method::extract`] ends them.
    fn extract_toward(&self, model: &VrFunction, goal: u32) -> Extraction {
        let s = self.session;
        let table = crate::goals::goal_table(&s.dataset.features, goal);
        let mut ex = fairl_model::extract::extract_toward(
            model,
            &table,
            &s.dataset.mdp.transitions,
            goal,
            s.single_exits.as_ref(),
            s.gamma,
            s.backup,
            &s.device,
            fairl_model::extract::DEFAULT_CHUNK,
        )
        .expect("goal datasets train split heads (crate::goals::check_config)");
        fairl_model::extract::end_episodes(&mut ex, s.dataset.mdp.terminal(), s.gamma, s.backup);
        ex
    }
}
