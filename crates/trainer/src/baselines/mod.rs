//! The IRL baselines of the paper's comparison, in the same harness as FAIRL: MaxEnt IRL
//! (Ziebart et al. 2008), Deep MaxEnt IRL (Wulfmeier et al. 2015) and Bellman Gradient Iteration
//! (Li & Burdick 2017).
//!
//! For a baseline the burn module *is* the reward function: `r_theta(s) = module(x(s))`. One epoch is
//! one full-data gradient iteration:
//!
//! 1. evaluate `r_theta` on every state (on the autodiff device, keeping the graph);
//! 2. on the host, in f64 and on the sparse transitions, compute the method's objective (a mean
//!    negative log-likelihood per demonstrated pair) and its gradient `g(s) = dNLL/dr(s)`;
//! 3. back-propagate the surrogate `sum_s g(s) r_theta(s)` (plus the family's log-prior, if any),
//!    whose parameter gradient is exactly `dNLL/dtheta` by the chain rule, and take an optimiser
//!    step. Adam, weight decay, clipping, checkpoints and resume then work as for FAIRL.
//!
//! Everything on the host is sequential, so a run is bit-for-bit reproducible and a resumed run
//! equals an uninterrupted one. Each step costs `O(S x A x successors x sweeps)` time and
//! `O(S x A x successors)` memory (MaxEnt adds `O(T x S)` for its horizon of `T` steps).
//!
//! Trips with destinations (a `goal` column, issue #34) train MaxEnt and Deep MaxEnt with the
//! per-destination model of [`destinations`], one value iteration and one adjoint solve per
//! distinct goal; those are planned in parallel (rayon), and their results summed in the order of
//! the goals, so the bits still do not depend on the number of threads. BGI refuses such
//! datasets ([`crate::session::Session::new`]).

pub mod bgi;
pub mod destinations;
pub mod goal_policy;
pub mod maxent;
pub mod visitation;

use fairl_mdp::error::{InvalidSetting, SolveFailed};
use fairl_mdp::{invalid, solve_failed};
use std::borrow::Cow;

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Gradients, Tensor, TensorData};
use fairl_mdp::operators::log_sum_exp;
use fairl_mdp::planning::{q_values, value_iteration, value_iteration_from};
use fairl_mdp::planning_goals::goal_log_policy;
use fairl_mdp::{Backup, Mdp, MotionModel, Step};
use fairl_model::extract::{vr_values, DEFAULT_CHUNK};
use fairl_model::{Extraction, VrFunction};
use goal_policy::{goal_nll_sum, solve_goal_values, GoalCache};
use rayon::prelude::*;
use std::collections::BTreeMap;

use crate::config::{BackupName, ExperimentConfig, ModelKind, MotionName, VrHeads};
use crate::error::TrainError;
use crate::method::{Method, MethodBuilder, MethodName};
use crate::session::Session;

pub use bgi::Bgi;
pub use maxent::MaxEnt;

/// Relative convergence tolerance of value iteration: sweeps stop when no value changes by more
/// than this times `1 + max |r|`. Tight, so that the analytic gradients agree with finite
/// differences and the values do not depend on how far the iteration happened to run.
pub const VALUE_TOLERANCE: f64 = 1e-10;

/// Sweep cap of every fixed-point iteration here.
pub const MAX_SWEEPS: usize = 100_000;

/// The host side of a baseline: its objective as a function of the per-state rewards.
pub trait RewardObjective: Send {
    /// The mean NLL per training pair at `reward` `[states]` and its gradient `[states]` with
    /// respect to every `r(s)`; an error when a fixed point does not converge.
    fn value_and_gradient(&mut self, reward: &[f64]) -> Result<(f64, Vec<f64>), SolveFailed>;

    /// The MDP the values are planned on (the session's discount).
    fn mdp(&self) -> &Mdp;

    /// The backup of the method's value function (extraction and held-out likelihood).
    fn backup(&self) -> Backup;

    /// Confidence `b` of the likelihood of held-out pairs, `b Q(s,a) - log sum exp(b Q(s, .))`
    /// (1 for MaxEnt, where this is the soft policy `exp(Q - V)`).
    fn confidence(&self) -> f64;

    /// What the next [`RewardObjective::value_and_gradient`] starts its fixed points from (BGI's
    /// warm start), for a checkpoint; empty when it starts from scratch.
    fn warm_start(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Restores [`RewardObjective::warm_start`] from a checkpoint (ignored when it does not fit).
    fn set_warm_start(&mut self, _state: &[f64]) {}
}

/// `mdp` with discount `gamma`: borrowed when it already has it.
pub fn with_gamma(mdp: &Mdp, gamma: f64) -> Cow<'_, Mdp> {
    if mdp.gamma == gamma {
        Cow::Borrowed(mdp)
    } else {
        let mut owned = mdp.clone();
        owned.gamma = gamma;
        Cow::Owned(owned)
    }
}

/// Value iteration with `backup` to [`VALUE_TOLERANCE`]: `V` `[states]`, or an error when it
/// does not converge (a diverging `pnorm`, non-finite rewards).
pub fn solve_values(mdp: &Mdp, reward: &[f64], backup: Backup) -> Result<Vec<f64>, SolveFailed> {
    solve_values_from(mdp, reward, None, backup, VALUE_TOLERANCE)
}

/// A relative `tolerance` on values as an absolute one: times `1 + max |r|`, so that the
/// solvers stop at the same relative accuracy whatever the reward's scale.
pub(crate) fn absolute_tolerance(reward: &[f64], tolerance: f64) -> f64 {
    tolerance * (1.0 + reward.iter().fold(0.0f64, |m, r| m.max(r.abs())))
}

/// [`solve_values`] from `initial` values (V = 0 when `None`) to the relative `tolerance` (times
/// `1 + max |r|`).
pub fn solve_values_from(
    mdp: &Mdp,
    reward: &[f64],
    initial: Option<&[f64]>,
    backup: Backup,
    tolerance: f64,
) -> Result<Vec<f64>, SolveFailed> {
    let tolerance = absolute_tolerance(reward, tolerance);
    let vi = match initial {
        Some(v) => value_iteration_from(mdp, reward, v, backup, tolerance, MAX_SWEEPS),
        None => value_iteration(mdp, reward, backup, tolerance, MAX_SWEEPS),
    };
    if vi.converged {
        Ok(vi.values)
    } else {
        Err(solve_failed!(
            "value iteration with {backup} did not converge ({} sweeps, residual {:e})",
            vi.iterations,
            vi.residual
        ))
    }
}

/// Mean `-log p(a|s)` over `pairs` of the Boltzmann model `p(a|s) ∝ exp(b Q(s, a))` over the
/// available actions of s, with `Q` from `values` `[states]` under `reward` `[states]`; only the
/// pairs' Q rows are computed.
pub fn boltzmann_nll(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    confidence: f64,
    pairs: &[Step],
) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    boltzmann_nll_sum(mdp, reward, values, confidence, pairs) / pairs.len() as f64
}

/// The sum of [`boltzmann_nll`]'s terms (0 for no pairs).
fn boltzmann_nll_sum(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    confidence: f64,
    pairs: &[Step],
) -> f64 {
    let target: Vec<f64> = reward
        .iter()
        .zip(values)
        .map(|(&r, &v)| r + mdp.gamma * v)
        .collect();
    let mut logits = vec![0.0; mdp.actions()];
    let mut total = 0.0;
    for p in pairs {
        boltzmann_logits(mdp, p.state as usize, confidence, &target, &mut logits);
        total += log_sum_exp(&logits, 1.0) - logits[p.action as usize];
    }
    total
}

/// `b Q(s, a)` for every action of `s` into `logits`, with `Q(s, a) = sum_s' P(s'|s,a)
/// target(s')`, and -inf for an action unavailable in `s` (no probability, no share of the
/// normaliser).
pub(crate) fn boltzmann_logits(
    mdp: &Mdp,
    s: usize,
    confidence: f64,
    target: &[f64],
    logits: &mut [f64],
) {
    let t = &mdp.transitions;
    for (a, l) in logits.iter_mut().enumerate() {
        *l = if t.all_available() || t.available(s, a) {
            confidence * t.expect(s, a, target)
        } else {
            f64::NEG_INFINITY
        };
    }
}

fn host(values: Tensor<1>) -> Vec<f64> {
    values
        .into_data()
        .try_into_vec_as::<f64>()
        .expect("float tensor")
}

/// A baseline over a [`Session`]: the shared [`Method`] around a [`RewardObjective`].
pub struct Baseline<'a> {
    session: &'a Session,
    objective: Box<dyn RewardObjective + 'a>,
    /// The feature table `[states, d]` on the training (autodiff) device and on the inference one.
    table_ad: Tensor<2>,
    learning_rate: f64,
    /// `model.prior_weight` / training pairs: the per-pair share of the family's log-prior.
    prior_scale: f64,
    /// The last rewards and their values: `nll` and `extract` of one epoch plan once.
    cache: Option<(Vec<f64>, Vec<f64>)>,
    /// MaxEnt's objective on the validation trajectories (`selection_nll`); `None` for BGI, or
    /// without validation trajectories.
    held_out: Option<MaxEnt<'a>>,
    /// The values toward each destination planned for the last rewards (`nll` of pairs with
    /// goals and `goal_log_policy`).
    goal_cache: GoalCache,
}

impl<'a> Baseline<'a> {
    /// The baseline the session's config names (`maxent`, `deep-maxent` or `bgi`) over `session`.
    pub fn new(session: &'a Session) -> Result<Self, TrainError> {
        let config = &session.config;
        let mdp = with_gamma(&session.dataset.mdp, session.gamma);
        let mut held_out = None;
        let objective: Box<dyn RewardObjective + 'a> = match config.method.name {
            MethodName::Maxent | MethodName::DeepMaxent => {
                // MaxEnt needs whole trajectories: the session's split of them.
                let (train, valid) = (&session.train_demos, &session.valid_demos);
                // Trips toward destinations solve fixed points, to BGI's training tolerance (the
                // goal-free model has none: its passes are exact).
                let tolerance = bgi::TRAINING_TOLERANCE;
                if !valid.trajectories.is_empty() {
                    let objective = MaxEnt::new(mdp.clone(), &valid.trajectories);
                    held_out = Some(objective.with_tolerance(tolerance));
                }
                Box::new(MaxEnt::new(mdp, &train.trajectories).with_tolerance(tolerance))
            }
            MethodName::Bgi => {
                let confidence = match session.motion {
                    MotionModel::BoltzmannQ { confidence } => confidence,
                    other => {
                        return Err(TrainError::Invalid(format!(
                            "bgi needs irl.motion = \"boltzmann-q\", got {other}"
                        )))
                    }
                };
                Box::new(
                    Bgi::new(mdp, session.backup, confidence, &session.train_pairs)
                        .map_err(TrainError::from)?
                        .with_tolerance(bgi::TRAINING_TOLERANCE),
                )
            }
            MethodName::Fairl => {
                return Err(TrainError::Invalid(
                    "fairl is not a baseline; use registry::build".into(),
                ))
            }
        };
        Ok(Self {
            table_ad: session.table(&session.ad),
            learning_rate: config.train.learning_rate,
            prior_scale: session.prior_scale(),
            objective,
            session,
            cache: None,
            held_out,
            goal_cache: GoalCache::default(),
        })
    }

    /// The objective (mean NLL per training pair, minus the log-prior share) of the autodiff
    /// module `model` and the gradients of its parameters.
    pub fn objective_and_gradients(
        &mut self,
        model: &VrFunction,
    ) -> Result<(f64, Gradients), SolveFailed> {
        let r = model.forward(self.table_ad.clone());
        let reward = host(r.clone());
        let (mut value, grad) = self.objective.value_and_gradient(&reward)?;
        let n = grad.len();
        let g32: Vec<f32> = grad.iter().map(|&g| g as f32).collect();
        let g = Tensor::<1>::from_data(TensorData::new(g32, [n]), &self.session.ad);
        // d/dtheta sum_s g(s) r_theta(s) = sum_s dNLL/dr(s) dr(s)/dtheta = dNLL/dtheta.
        let mut loss = (r * g).sum();
        if let Some(prior) = model.log_prior() {
            value -= prior.clone().into_scalar::<f64>() * self.prior_scale;
            loss = loss - prior.mul_scalar(self.prior_scale);
        }
        Ok((value, loss.backward()))
    }

    /// Rewards `[states]` of the inference module `model` and their values under the method's
    /// backup (cached for the last rewards seen).
    fn planned(&mut self, model: &VrFunction) -> Result<(Vec<f64>, Vec<f64>), SolveFailed> {
        let reward = self.inference_reward(model);
        if let Some((r, v)) = &self.cache {
            if *r == reward {
                return Ok((reward, v.clone()));
            }
        }
        let values = solve_values(self.objective.mdp(), &reward, self.objective.backup())?;
        self.cache = Some((reward.clone(), values.clone()));
        Ok((reward, values))
    }

    /// The rewards `[states]` of the inference module `model`, in f64.
    fn inference_reward(&self, model: &VrFunction) -> Vec<f64> {
        let s = self.session;
        host(vr_values(
            model,
            &s.dataset.features,
            &s.device,
            DEFAULT_CHUNK,
        ))
    }

    /// The values toward each of `goals` under `reward` (planned in parallel where the cache
    /// lacks them; the cache holds the last rewards only).
    fn goal_values(&mut self, reward: &[f64], goals: &[u32]) -> Result<(), SolveFailed> {
        if self.goal_cache.reward != reward {
            self.goal_cache = GoalCache::new(reward);
        }
        let missing: Vec<u32> = goals
            .iter()
            .copied()
            .filter(|g| !self.goal_cache.values.contains_key(g))
            .collect();
        let mdp = self.objective.mdp();
        let planned: Vec<(u32, Vec<f64>)> = missing
            .par_iter()
            .map(|&g| Ok((g, solve_goal_values(mdp, reward, g)?)))
            .collect::<Result<_, SolveFailed>>()?;
        self.goal_cache.values.extend(planned);
        Ok(())
    }

    /// Mean `-log pi(a | s, goal)` over `pairs` under the soft policy toward each pair's own goal
    /// ([`Method::goal_log_policy`]); pairs without one use the goal-free values. The pairs are
    /// grouped by goal and the groups' sums added in the order of their goals, so the bits do not
    /// depend on the number of threads.
    fn goal_nll(&mut self, model: &VrFunction, pairs: &[Step]) -> Result<f64, SolveFailed> {
        let mut by_goal: BTreeMap<Option<u32>, Vec<Step>> = BTreeMap::new();
        for p in pairs {
            by_goal.entry(p.goal).or_default().push(*p);
        }
        let mut total = 0.0;
        if let Some(free) = by_goal.remove(&None) {
            let (reward, values) = self.planned(model)?;
            total += boltzmann_nll_sum(self.objective.mdp(), &reward, &values, 1.0, &free);
        }
        let reward = self.inference_reward(model);
        let goals: Vec<u32> = by_goal.keys().filter_map(|&g| g).collect();
        if let Some(&bad) = goals.iter().find(|&&g| g as usize >= reward.len()) {
            return Err(solve_failed!("goal state {bad} is out of range"));
        }
        self.goal_values(&reward, &goals)?;
        let (mdp, values) = (self.objective.mdp(), &self.goal_cache.values);
        let sums: Vec<f64> = goals
            .par_iter()
            .map(|g| goal_nll_sum(mdp, &reward, &values[g], *g, &by_goal[&Some(*g)]))
            .collect();
        for s in sums {
            total += s;
        }
        Ok(total / pairs.len() as f64)
    }
}

impl Method for Baseline<'_> {
    fn train_epoch(
        &mut self,
        model: VrFunction,
        optim: &mut ModuleOptimizer,
        epoch: usize,
    ) -> Result<(VrFunction, f64), TrainError> {
        let (value, grads) = match self.objective_and_gradients(&model) {
            Ok(ok) => ok,
            Err(why) => {
                return Err(TrainError::Invalid(format!(
                    "training diverged at epoch {epoch}: {why} (try a smaller train.learning_rate)"
                )))
            }
        };
        if !value.is_finite() {
            return Err(TrainError::Diverged { epoch, loss: value });
        }
        let grads = GradientsParams::from_grads(grads, &model);
        Ok((optim.step(self.learning_rate, model, grads), value))
    }

    fn nll(&mut self, model: &VrFunction, pairs: &[Step]) -> f64 {
        if pairs.is_empty() {
            return f64::NAN;
        }
        if pairs.iter().any(|p| p.goal.is_some()) {
            return self.goal_nll(model, pairs).unwrap_or(f64::NAN);
        }
        match self.planned(model) {
            Ok((reward, values)) => boltzmann_nll(
                self.objective.mdp(),
                &reward,
                &values,
                self.objective.confidence(),
                pairs,
            ),
            Err(_) => f64::NAN,
        }
    }

    /// The soft policy toward `goal` of [`fairl_mdp::planning_goals::goal_soft_values`] with the
    /// session's discount (MaxEnt and Deep MaxEnt; `None` for BGI, for a goal out of range and
    /// where the values do not converge).
    fn goal_log_policy(&mut self, model: &VrFunction, goal: u32) -> Option<Vec<f64>> {
        if !matches!(
            self.session.config.method.name,
            MethodName::Maxent | MethodName::DeepMaxent
        ) || goal as usize >= self.session.states()
        {
            return None;
        }
        let reward = self.inference_reward(model);
        self.goal_values(&reward, &[goal]).ok()?;
        let values = &self.goal_cache.values[&goal];
        goal_log_policy(self.objective.mdp(), &reward, values, goal).ok()
    }

    fn warm_start(&self) -> Vec<f64> {
        self.objective.warm_start()
    }

    fn set_warm_start(&mut self, state: &[f64]) {
        self.objective.set_warm_start(state);
    }

    fn selection_nll(&mut self, model: &VrFunction) -> f64 {
        let s = self.session;
        if s.valid_pairs.is_empty() {
            return f64::NAN;
        }
        let Some(held_out) = self.held_out.as_mut() else {
            return self.nll(model, &s.valid_pairs);
        };
        let reward = host(vr_values(
            model,
            &s.dataset.features,
            &s.device,
            DEFAULT_CHUNK,
        ));
        held_out.value(&reward).unwrap_or(f64::NAN)
    }

    /// The network's output on every state: the reward of MaxEnt, Deep MaxEnt and BGI, the
    /// values of [`Method::extract`]'s `r` without the value iteration it also runs (the
    /// per-epoch pearson of `train.ground_truth_every` needs only this).
    fn reward(&mut self, model: &VrFunction) -> Vec<f32> {
        let s = self.session;
        let reward = vr_values(model, &s.dataset.features, &s.device, DEFAULT_CHUNK);
        reward
            .into_data()
            .try_into_vec_as::<f32>()
            .expect("a float tensor")
    }

    fn extract(&mut self, model: &VrFunction) -> Extraction {
        let (reward, values) = self.planned(model).unwrap_or_else(|_| {
            let n = self.session.states();
            (vec![f64::NAN; n], vec![f64::NAN; n])
        });
        let mdp = self.objective.mdp();
        let q = q_values(mdp, &reward, &values);
        let narrow = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let f: Vec<f64> = reward
            .iter()
            .zip(&values)
            .map(|(&r, &v)| r + mdp.gamma * v)
            .collect();
        Extraction {
            f: narrow(&f),
            q: narrow(&q),
            v: narrow(&values),
            r: narrow(&reward),
            f_shift: 0.0,
        }
    }
}

impl MethodBuilder for Baseline<'_> {
    fn build(session: &Session) -> Result<Box<dyn Method + '_>, TrainError> {
        Ok(Box::new(Baseline::new(session)?))
    }

    /// The constraints a baseline puts on the rest of the config: no FAIRL VR function or
    /// penalty of one, and the model family and operators it plans with.
    fn validate(config: &ExperimentConfig) -> Result<(), InvalidSetting> {
        let name = config.method.name.as_str();
        if config.model.heads() == VrHeads::Split {
            return Err(invalid!(
                "model.heads = \"split\" is a FAIRL VR function; method.name = \"{name}\" learns a reward directly: remove model.heads"
            ));
        }
        for (key, value) in [
            ("irl.consistency", config.irl.consistency),
            ("irl.reward_l2", config.irl.reward_l2),
        ] {
            if value != 0.0 {
                return Err(invalid!(
                    "{key} = {value} is a penalty of FAIRL's split heads; method.name = \"{name}\" has none: remove {key}"
                ));
            }
        }
        if !config.irl.consistency_choices.is_empty() {
            return Err(invalid!(
                "irl.consistency_choices chooses the weight of FAIRL's consistency penalty; method.name = \"{name}\" has none: remove irl.consistency_choices"
            ));
        }
        if config.irl.exact_single_exits {
            return Err(invalid!(
                "irl.exact_single_exits reads FAIRL's value head only where a choice is made; method.name = \"{name}\" plans exactly: remove irl.exact_single_exits"
            ));
        }
        validate_config(config)
    }
}

fn validate_config(config: &ExperimentConfig) -> Result<(), InvalidSetting> {
    let name = config.method.name;
    let (model, irl) = (&config.model, &config.irl);
    let need = |key: &str, value: &str, why: &str| {
        Err(invalid!(
            "method.name = \"{}\" {why}: set {key} = \"{value}\"",
            name.as_str()
        ))
    };
    match name {
        MethodName::Fairl => Err("fairl is not a baseline".into()),
        MethodName::Maxent | MethodName::DeepMaxent => {
            let (kind, family) = if name == MethodName::Maxent {
                (ModelKind::Linear, "linear")
            } else {
                (ModelKind::Mlp, "mlp")
            };
            if model.kind() != kind {
                return need("model.kind", family, &format!("learns a {family} reward"));
            }
            if irl.backup != BackupName::Logsumexp {
                return need("irl.backup", "logsumexp", "plans with soft value iteration");
            }
            if irl.motion != MotionName::MaxentReward {
                return need(
                    "irl.motion",
                    "maxent-reward",
                    "scores pairs by its soft policy",
                );
            }
            Ok(())
        }
        MethodName::Bgi => {
            if !matches!(irl.backup, BackupName::Gsoft | BackupName::Pnorm) {
                return Err(invalid!(
                    "method.name = \"bgi\" needs irl.backup = \"gsoft\" or \"pnorm\", got \"{}\"",
                    irl.backup.as_str()
                ));
            }
            if irl.motion != MotionName::BoltzmannQ {
                return need(
                    "irl.motion",
                    "boltzmann-q",
                    "scores pairs by Boltzmann on Q",
                );
            }
            Ok(())
        }
    }
}
