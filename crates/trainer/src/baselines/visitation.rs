//! Expected state-visitation frequencies of the maximum-entropy model (Ziebart et al. 2008) over
//! the demonstrations' horizon.
//!
//! Conventions (shared with the rest of fairl: the reward is collected on arrival):
//!
//! - A demonstration of `T` recorded steps visits the states `s_0 .. s_{T-1}`; its first `T - 1`
//!   actions lead to the recorded arrivals `s_1 .. s_{T-1}` and its last action is not used (its
//!   arrival is not recorded). Visitation counts cover `s_0 .. s_{T-1}`, so one trajectory's
//!   expected counts sum to `T` and all of them to the number of recorded pairs.
//! - The backward pass is soft value iteration with logsumexp over the remaining horizon, with
//!   `U_0 = 0`, `Q_k(s, a) = sum_s' P(s'|s,a) (r(s') + U_{k-1}(s'))`, `U_k(s) = log sum_a exp
//!   Q_k(s, a)`, and the stochastic policy `pi_k(a|s) = exp(Q_k(s, a) - U_k(s))` when `k` actions
//!   remain. It is undiscounted, like Ziebart's finite-horizon model.
//! - The forward pass starts from the demonstrations' own first states and pushes the mass
//!   through `pi_k` and `P`. Trajectories of different lengths share one pass: they are aligned
//!   on their *end* (mass with `k` actions to go uses `pi_k`, whatever its start time).
//!
//! Using the time-indexed policy `pi_k` (rather than one stationary policy) makes "empirical
//! minus expected visitation counts" the exact gradient of the log-likelihood
//! `sum_t r(s_t) - log Z(s_0)` with `log Z(s_0) = r(s_0) + U_{T-1}(s_0)`: `dU_k(s)/dr(x)` is the
//! expected number of arrivals in `x` within `k` steps from `s` under `pi`, by induction on `k`.
//!
//! - Variable action sets (issue #34): `Q_k(s, a)` is -inf for an action unavailable in `s`,
//!   so the soft backup and the policy run over the available actions only, and a state with no
//!   action (a dead end, which ends the episode) has `U_k = 0` and passes its mass nowhere: a
//!   trajectory of the model stops there, as the recorded ones do.
//!
//! Cost: `2 (T - 1)` sweeps of `O(S x A x successors)`; memory `O(T x S)` for the soft values
//! (the policy is recomputed from them in the forward pass instead of being stored).

use std::collections::BTreeMap;

use fairl_mdp::operators::log_sum_exp;
use fairl_mdp::{Trajectory, Transitions};

/// The demonstrations' start states, grouped by how many actions follow the first state.
#[derive(Debug, Clone, PartialEq)]
pub struct Starts {
    /// `by_steps[k]`: `(state, count)` of the trajectories with `k + 1` recorded states, sorted by
    /// state.
    by_steps: Vec<Vec<(u32, f64)>>,
}

impl Starts {
    /// `(first state, recorded states T >= 1)` of each trajectory. Empty trajectories are skipped.
    pub fn new(starts: impl IntoIterator<Item = (u32, usize)>) -> Self {
        // A BTreeMap, so that the order (and so every floating-point sum) is fixed.
        let mut map: BTreeMap<(usize, u32), f64> = BTreeMap::new();
        for (s, horizon) in starts {
            if horizon > 0 {
                *map.entry((horizon - 1, s)).or_insert(0.0) += 1.0;
            }
        }
        let steps = map.keys().map(|&(k, _)| k + 1).max().unwrap_or(0);
        let mut by_steps = vec![Vec::new(); steps];
        for ((k, s), c) in map {
            by_steps[k].push((s, c));
        }
        Self { by_steps }
    }

    /// The starts of `trajectories`.
    pub fn from_trajectories(trajectories: &[Trajectory]) -> Self {
        Self::new(
            trajectories
                .iter()
                .filter_map(|t| t.steps.first().map(|s| (s.state, t.steps.len()))),
        )
    }

    /// The largest number of actions after a first state (`T - 1` of the longest trajectory);
    /// 0 when there is no trajectory.
    pub fn max_steps(&self) -> usize {
        self.by_steps.len().saturating_sub(1)
    }

    /// Total recorded states: what the expected visitation counts sum to.
    pub fn total_states(&self) -> f64 {
        self.by_steps
            .iter()
            .enumerate()
            .map(|(k, v)| (k + 1) as f64 * v.iter().map(|&(_, c)| c).sum::<f64>())
            .sum()
    }

    /// `(state, count)` of the starts with `k` actions to go.
    pub fn with_steps(&self, k: usize) -> &[(u32, f64)] {
        self.by_steps.get(k).map_or(&[], Vec::as_slice)
    }
}

/// The soft backward pass: `U_k(s)` for `k = 0 ..= steps`.
#[derive(Debug, Clone)]
pub struct SoftBackward {
    states: usize,
    /// Row-major `[(steps + 1), states]`: row `k` is `U_k`.
    values: Vec<f64>,
}

impl SoftBackward {
    /// Runs `steps` sweeps of finite-horizon soft value iteration for `reward` `[states]`.
    pub fn new(t: &Transitions, reward: &[f64], steps: usize) -> Self {
        let (states, actions) = (t.states(), t.actions());
        assert_eq!(reward.len(), states, "reward needs one value per state");
        let mut values = vec![0.0; (steps + 1) * states];
        let mut target = reward.to_vec();
        let mut q = vec![0.0; actions];
        for k in 1..=steps {
            let (done, rest) = values.split_at_mut(k * states);
            let previous = &done[(k - 1) * states..];
            for (tg, (&r, &u)) in target.iter_mut().zip(reward.iter().zip(previous)) {
                *tg = r + u;
            }
            for (s, u) in rest[..states].iter_mut().enumerate() {
                if soft_q(t, s, &target, &mut q) {
                    *u = log_sum_exp(&q, 1.0);
                }
            }
        }
        Self { states, values }
    }

    /// Number of steps computed.
    pub fn steps(&self) -> usize {
        self.values.len() / self.states.max(1) - 1
    }

    /// `U_k` `[states]` (soft value with `k` actions to go, in nats).
    pub fn value(&self, k: usize) -> &[f64] {
        &self.values[k * self.states..(k + 1) * self.states]
    }
}

/// `Q(s, a) = sum_s' P(s'|s,a) target(s')` into `q` `[actions]`, -inf for an unavailable action;
/// false (and `q` untouched) for a state with no available action, whose value is 0.
fn soft_q(t: &Transitions, s: usize, target: &[f64], q: &mut [f64]) -> bool {
    if t.all_available() {
        for (a, qa) in q.iter_mut().enumerate() {
            *qa = t.expect(s, a, target);
        }
        return true;
    }
    if t.action_count(s) == 0 {
        return false;
    }
    for (a, qa) in q.iter_mut().enumerate() {
        *qa = if t.available(s, a) {
            t.expect(s, a, target)
        } else {
            f64::NEG_INFINITY
        };
    }
    true
}

/// The result of [`forward_backward`].
#[derive(Debug, Clone, PartialEq)]
pub struct Visitation {
    /// Expected visitation counts `[states]` of `s_0 .. s_{T-1}`, summed over the trajectories.
    pub counts: Vec<f64>,
    /// `sum_i U_{T_i - 1}(s_0^i)`: the log-partition of the arrivals, summed over the starts.
    pub start_value: f64,
}

/// The backward pass over the longest horizon of `starts`, then the forward pass from `starts`
/// under the time-indexed soft policy.
pub fn forward_backward(t: &Transitions, reward: &[f64], starts: &Starts) -> Visitation {
    let (states, actions) = (t.states(), t.actions());
    let steps = starts.max_steps();
    let back = SoftBackward::new(t, reward, steps);
    let mut start_value = 0.0;
    let mut d = vec![0.0; states];
    let mut next = vec![0.0; states];
    let mut counts = vec![0.0; states];
    let mut target = vec![0.0; states];
    let mut q = vec![0.0; actions];
    for k in (0..=steps).rev() {
        let u = back.value(k);
        for &(s, c) in starts.with_steps(k) {
            d[s as usize] += c;
            start_value += c * u[s as usize];
        }
        for (c, &x) in counts.iter_mut().zip(&d) {
            *c += x;
        }
        if k == 0 {
            break;
        }
        for (tg, (&r, &up)) in target.iter_mut().zip(reward.iter().zip(back.value(k - 1))) {
            *tg = r + up;
        }
        next.iter_mut().for_each(|x| *x = 0.0);
        for s in 0..states {
            let mass = d[s];
            // Early steps carry mass on a few start states only.
            if mass == 0.0 {
                continue;
            }
            if !soft_q(t, s, &target, &mut q) {
                // A dead end: the episode ends, the mass goes nowhere.
                continue;
            }
            for (a, &qa) in q.iter().enumerate() {
                let m = mass * (qa - u[s]).exp();
                let (succ, probs) = t.successors(s, a);
                for (&n, &p) in succ.iter().zip(probs) {
                    next[n as usize] += m * p as f64;
                }
            }
        }
        std::mem::swap(&mut d, &mut next);
    }
    Visitation {
        counts,
        start_value,
    }
}

/// Empirical visitation counts `[states]` of the recorded states of `trajectories`.
pub fn empirical_counts(states: usize, trajectories: &[Trajectory]) -> Vec<f64> {
    let mut counts = vec![0.0; states];
    for step in trajectories.iter().flat_map(|t| &t.steps) {
        counts[step.state as usize] += 1.0;
    }
    counts
}
