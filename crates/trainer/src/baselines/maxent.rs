//! MaxEnt IRL (Ziebart et al. 2008) and, with an MLP reward, Deep MaxEnt IRL (Wulfmeier et al.
//! 2015): the same visitation-frequency gradient, back-propagated through whichever reward
//! module the session holds.
//!
//! The objective is the negative log-likelihood of the training trajectories under the
//! maximum-entropy model over their own horizon, per recorded pair:
//!
//! ```text
//! NLL = -(1/N) sum_i [ sum_{t=1}^{T_i - 1} r(s_t^i) - U_{T_i - 1}(s_0^i) ]
//! dNLL/dr(s) = -(1/N) (empirical(s) - expected(s))
//! ```
//!
//! with `U` and the expected visitation counts of [`super::visitation`] (soft value iteration with
//! logsumexp, the stochastic policy, a forward pass from the demonstrations' start states). The
//! gradient is the classical "empirical minus expected feature counts" (here per state; the
//! features enter through the back-propagation) and is exact for this objective, because the
//! forward pass uses the time-indexed policy of the same backward recursion.
//!
//! Model selection (early stopping, `restore_best`) uses the same objective on the held-out
//! trajectories ([`crate::method::Method::selection_nll`]), so MaxEnt is judged by the model it
//! trains and by nothing of another model. Pairs alone carry no time index, so `fairl evaluate`
//! and the summary's `train_nll` and `valid_nll` score pairs with the soft policy `exp(Q - V)` of
//! the infinite-horizon soft value iteration with the session's discount (what `extract` writes
//! out), a per-pair NLL comparable across methods. So, for MaxEnt, the `train_nll` and `valid_nll`
//! columns of `metrics.csv` are the trajectory objective above and the summary's are the
//! soft-policy NLL: both fall as the fit improves, but they are different quantities.
//!
//! Destinations (issue #34): trips with a goal follow Ziebart et al. (2008)'s per-destination
//! model of [`super::destinations`] (only paths entering the goal count, the last action is the
//! one into the goal, the goal is absorbing for its trips alone; infinite-horizon with the
//! session's discount). The trips are grouped by goal, each group is planned on its own (in
//! parallel, the groups' results summed in the order of their goals, so the bits do not depend on
//! the number of threads), and the objective and gradient are the sums over the groups, per
//! recorded pair. Trips without a goal form one group of the model above, with the same bits as
//! before destinations existed: a goal-free dataset is that group alone.

use fairl_mdp::error::SolveFailed;
use rayon::prelude::*;
use std::borrow::Cow;
use std::collections::BTreeMap;

use fairl_mdp::{Backup, Mdp, Step, Trajectory};

use super::destinations::{goal_value, goal_value_and_gradient};
use super::visitation::{forward_backward, SoftBackward, Starts};
use super::{RewardObjective, VALUE_TOLERANCE};

/// The MaxEnt objective of a set of training trajectories.
pub struct MaxEnt<'a> {
    mdp: Cow<'a, Mdp>,
    /// The starts of every trajectory (each first state under its `T - 1` actions).
    starts: Starts,
    /// The starts of the trajectories without a goal.
    free_starts: Starts,
    /// Empirical counts `[states]` of the recorded states `s_0 .. s_{T-1}` of the trajectories
    /// without a goal.
    empirical: Vec<f64>,
    /// Empirical counts `[states]` of their arrivals `s_1 .. s_{T-1}` (the reward terms).
    arrivals: Vec<f64>,
    /// The recorded pairs of the trips toward each destination, by ascending goal.
    destinations: Vec<(u32, Vec<Step>)>,
    /// Number of recorded pairs N.
    pairs: f64,
    /// Relative tolerance of the fixed points toward destinations (times `1 + max |r|`).
    tolerance: f64,
    /// Why the trajectories do not fit the MDP (a goal out of range, a step taken in the trip's
    /// own goal), reported by every evaluation instead of a panic.
    invalid: Option<String>,
}

impl<'a> MaxEnt<'a> {
    /// The objective of `trajectories` on `mdp` (whose discount is used only for the held-out
    /// likelihood, the extracted values and the trips toward destinations). Trips with a goal
    /// are grouped by it.
    pub fn new(mdp: Cow<'a, Mdp>, trajectories: &[Trajectory]) -> Self {
        let states = mdp.states();
        let free: Vec<&Trajectory> = trajectories.iter().filter(|t| t.goal().is_none()).collect();
        // The goal-free trips exactly as before destinations existed (the additions of
        // `visitation::empirical_counts`, in the same order).
        let mut empirical = vec![0.0; states];
        for step in free.iter().flat_map(|t| &t.steps) {
            empirical[step.state as usize] += 1.0;
        }
        let mut arrivals = empirical.clone();
        for first in free.iter().filter_map(|t| t.steps.first()) {
            arrivals[first.state as usize] -= 1.0;
        }
        let free_starts = Starts::new(
            free.iter()
                .filter_map(|t| t.steps.first().map(|s| (s.state, t.steps.len()))),
        );
        let mut pairs = free_starts.total_states();
        let mut by_goal: BTreeMap<u32, Vec<Step>> = BTreeMap::new();
        let mut invalid = None;
        for t in trajectories {
            let Some(goal) = t.goal() else { continue };
            if goal as usize >= states {
                invalid = Some(format!(
                    "maxent: goal state {goal} of trajectory {} is out of range (states = {states})",
                    t.id
                ));
            } else if t.steps.iter().any(|s| s.state == goal) {
                invalid = Some(format!(
                    "maxent: trajectory {} takes a step in its own goal {goal}",
                    t.id
                ));
            }
            pairs += t.steps.len() as f64;
            by_goal.entry(goal).or_default().extend(&t.steps);
        }
        Self {
            pairs,
            starts: Starts::from_trajectories(trajectories),
            free_starts,
            empirical,
            arrivals,
            destinations: by_goal.into_iter().collect(),
            tolerance: VALUE_TOLERANCE,
            invalid,
            mdp,
        }
    }

    /// With the fixed points toward destinations solved to `tolerance` (relative to
    /// `1 + max |r|`; [`VALUE_TOLERANCE`] by default).
    pub fn with_tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// The demonstrations' starts (each trajectory's first state under its `T - 1` actions).
    pub fn starts(&self) -> &Starts {
        &self.starts
    }

    /// The distinct destinations of the trips, ascending (empty without goals).
    pub fn goals(&self) -> Vec<u32> {
        self.destinations.iter().map(|(g, _)| *g).collect()
    }

    /// The objective alone, without the forward pass of its gradient: what model selection on
    /// held-out trajectories needs. Equal, bit for bit, to the value of
    /// [`RewardObjective::value_and_gradient`] (the start values are summed in the same order).
    pub fn value(&self, reward: &[f64]) -> Result<f64, SolveFailed> {
        self.check(reward)?;
        let start_value = self.free_start_value(reward);
        if self.destinations.is_empty() {
            return Ok(self.nll(reward, start_value));
        }
        let (mdp, tolerance) = (&*self.mdp, self.tolerance);
        let shares: Vec<f64> = self
            .destinations
            .par_iter()
            .map(|(goal, pairs)| goal_value(mdp, reward, *goal, pairs, tolerance))
            .collect::<Result<_, _>>()?;
        Ok(self.total(reward, start_value, shares.into_iter()))
    }

    /// The goal-free trips' log partitions (the backward pass alone).
    fn free_start_value(&self, reward: &[f64]) -> f64 {
        let starts = &self.free_starts;
        let steps = starts.max_steps();
        let back = SoftBackward::new(&self.mdp.transitions, reward, steps);
        let mut start_value = 0.0;
        for k in (0..=steps).rev() {
            let u = back.value(k);
            for &(s, c) in starts.with_steps(k) {
                start_value += c * u[s as usize];
            }
        }
        start_value
    }

    /// An error for an evaluation that cannot run: no trajectories, trajectories that do not fit
    /// the MDP, a reward of the wrong length.
    fn check(&self, reward: &[f64]) -> Result<(), SolveFailed> {
        if self.pairs == 0.0 {
            return Err("maxent: no training trajectories".into());
        }
        if let Some(why) = &self.invalid {
            return Err(why.clone().into());
        }
        if reward.len() != self.mdp.states() {
            return Err(format!(
                "maxent: {} rewards for {} states",
                reward.len(),
                self.mdp.states()
            )
            .into());
        }
        Ok(())
    }

    /// `-(sum of the arrivals' rewards - sum of the starts' log-partitions) / N`.
    fn nll(&self, reward: &[f64], start_value: f64) -> f64 {
        let collected: f64 = self.arrivals.iter().zip(reward).map(|(&c, &r)| c * r).sum();
        -(collected - start_value) / self.pairs
    }

    /// The goal-free trips' NLL and the destinations' `shares` (in the order of their goals),
    /// per pair.
    fn total(&self, reward: &[f64], start_value: f64, shares: impl Iterator<Item = f64>) -> f64 {
        let collected: f64 = self.arrivals.iter().zip(reward).map(|(&c, &r)| c * r).sum();
        let mut total = -(collected - start_value);
        for share in shares {
            total += share;
        }
        total / self.pairs
    }
}

impl RewardObjective for MaxEnt<'_> {
    fn value_and_gradient(&mut self, reward: &[f64]) -> Result<(f64, Vec<f64>), SolveFailed> {
        self.check(reward)?;
        let pass = forward_backward(&self.mdp.transitions, reward, &self.free_starts);
        if self.destinations.is_empty() {
            // Exactly the model and the bits of MaxEnt before destinations.
            let nll = self.nll(reward, pass.start_value);
            let grad = self
                .empirical
                .iter()
                .zip(&pass.counts)
                .map(|(&e, &x)| -(e - x) / self.pairs)
                .collect();
            return Ok((nll, grad));
        }
        let (mdp, tolerance) = (&*self.mdp, self.tolerance);
        let shares: Vec<_> = self
            .destinations
            .par_iter()
            .map(|(goal, pairs)| goal_value_and_gradient(mdp, reward, *goal, pairs, tolerance))
            .collect::<Result<_, _>>()?;
        let nll = self.total(reward, pass.start_value, shares.iter().map(|s| s.nll));
        let mut grad: Vec<f64> = self
            .empirical
            .iter()
            .zip(&pass.counts)
            .map(|(&e, &x)| -(e - x))
            .collect();
        for share in &shares {
            for (g, &x) in grad.iter_mut().zip(&share.gradient) {
                *g += x;
            }
        }
        grad.iter_mut().for_each(|g| *g /= self.pairs);
        Ok((nll, grad))
    }

    fn mdp(&self) -> &Mdp {
        &self.mdp
    }

    fn backup(&self) -> Backup {
        Backup::LogSumExp
    }

    fn confidence(&self) -> f64 {
        1.0
    }
}
