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

use fairl_mdp::error::SolveFailed;
use std::borrow::Cow;

use fairl_mdp::{Backup, Mdp, Trajectory};

use super::visitation::{empirical_counts, forward_backward, SoftBackward, Starts};
use super::RewardObjective;

/// The MaxEnt objective of a set of training trajectories.
pub struct MaxEnt<'a> {
    mdp: Cow<'a, Mdp>,
    starts: Starts,
    /// Empirical counts `[states]` of the recorded states `s_0 .. s_{T-1}`.
    empirical: Vec<f64>,
    /// Empirical counts `[states]` of the arrivals `s_1 .. s_{T-1}` (the reward terms).
    arrivals: Vec<f64>,
    /// Number of recorded pairs N.
    pairs: f64,
}

impl<'a> MaxEnt<'a> {
    /// The objective of `trajectories` on `mdp` (whose discount is used only for the held-out
    /// likelihood and the extracted values).
    pub fn new(mdp: Cow<'a, Mdp>, trajectories: &[Trajectory]) -> Self {
        let states = mdp.states();
        let empirical = empirical_counts(states, trajectories);
        let mut arrivals = empirical.clone();
        for first in trajectories.iter().filter_map(|t| t.steps.first()) {
            arrivals[first.state as usize] -= 1.0;
        }
        let starts = Starts::from_trajectories(trajectories);
        Self {
            pairs: starts.total_states(),
            starts,
            empirical,
            arrivals,
            mdp,
        }
    }

    /// The demonstrations' starts.
    pub fn starts(&self) -> &Starts {
        &self.starts
    }

    /// The objective alone, without the forward pass of its gradient: what model selection on
    /// held-out trajectories needs. Equal, bit for bit, to the value of
    /// [`RewardObjective::value_and_gradient`] (the start values are summed in the same order).
    pub fn value(&self, reward: &[f64]) -> Result<f64, SolveFailed> {
        if self.pairs == 0.0 {
            return Err("maxent: no training trajectories".into());
        }
        let steps = self.starts.max_steps();
        let back = SoftBackward::new(&self.mdp.transitions, reward, steps);
        let mut start_value = 0.0;
        for k in (0..=steps).rev() {
            let u = back.value(k);
            for &(s, c) in self.starts.with_steps(k) {
                start_value += c * u[s as usize];
            }
        }
        Ok(self.nll(reward, start_value))
    }

    /// `-(sum of the arrivals' rewards - sum of the starts' log-partitions) / N`.
    fn nll(&self, reward: &[f64], start_value: f64) -> f64 {
        let collected: f64 = self.arrivals.iter().zip(reward).map(|(&c, &r)| c * r).sum();
        -(collected - start_value) / self.pairs
    }
}

impl RewardObjective for MaxEnt<'_> {
    fn value_and_gradient(&mut self, reward: &[f64]) -> Result<(f64, Vec<f64>), SolveFailed> {
        if self.pairs == 0.0 {
            return Err("maxent: no training trajectories".into());
        }
        let pass = forward_backward(&self.mdp.transitions, reward, &self.starts);
        let nll = self.nll(reward, pass.start_value);
        let grad = self
            .empirical
            .iter()
            .zip(&pass.counts)
            .map(|(&e, &x)| -(e - x) / self.pairs)
            .collect();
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
