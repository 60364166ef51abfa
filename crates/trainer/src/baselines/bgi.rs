//! Bellman Gradient Iteration (Li & Burdick 2017): the likelihood of the Boltzmann-Q motion model
//! under a differentiable backup (`pnorm` or `gsoft`), with the gradient of the value function
//! obtained by iterating a Bellman-like equation to its fixed point.
//!
//! With `t(s) = r(s) + gamma V(s)`, `Q(s, a) = sum_s' P(s'|s,a) t(s')`, `V(s) = op_a Q(s, a)` and
//! the backup's derivatives `w(s, a) = dV(s)/dQ(s, a)` ([`Backup::apply_with_weights`]), the
//! paper's *forward mode* iterates, jointly with `V`, the tangent
//!
//! ```text
//! dV(s) = sum_a w(s,a) sum_s' P(s'|s,a) (dr(s') + gamma dV(s'))      (dV = (I - gamma M)^-1 M dr)
//! ```
//!
//! for each parameter direction `dr`, where `M(s, s') = sum_a w(s,a) P(s'|s,a)`. The NLL of the
//! pairs depends on the rewards only through `Q`; with `lambda(s, a) = dNLL/dQ(s, a)` its
//! differential is `lambda' P (dr + gamma dV) = lambda' P (I - gamma M)^-1 dr` (since
//! `I + gamma (I - gamma M)^-1 M = (I - gamma M)^-1`). Training uses the *reverse mode* of the same
//! fixed point: one adjoint solve
//!
//! ```text
//! u = P' lambda + gamma M' u      (u(x) = sum_{s,a} P(x|s,a) (lambda(s,a) + gamma w(s,a) u(s)))
//! ```
//!
//! gives `dNLL/dr = u` for every state at once, so a step costs one value iteration plus one
//! adjoint iteration, `O(S x A x successors x sweeps)`, whatever the number of parameters (the
//! forward mode would cost that per parameter). [`Bgi::forward_mode_derivative`] implements the
//! forward mode for a single direction; the tests check that both agree and match finite
//! differences. Where the episode ends ([`Mdp::episode_ends`]: a terminal state, whatever its
//! actions, or a dead end) value iteration holds `V = 0`, so `dV = 0` and the row of `M` is empty
//! there. The adjoint contracts exactly like value iteration (the spectral radius of
//! `gamma M'` is that of `gamma M`), so it converges whenever the values do.

use fairl_mdp::error::{InvalidSetting, SolveFailed};
use fairl_mdp::{invalid, solve_failed};
use std::borrow::Cow;
use std::collections::BTreeMap;

use fairl_mdp::operators::log_sum_exp;
use fairl_mdp::{Backup, Mdp, Step, Transitions};

use super::{boltzmann_logits, solve_values_from, RewardObjective, MAX_SWEEPS, VALUE_TOLERANCE};

/// Relative tolerance of the value and adjoint iterations while training (see
/// [`Bgi::with_tolerance`]). The gradient then carries a relative error of about
/// `1e-6 / (1 - gamma)`, 1e-5 at gamma 0.9: below the f32 rounding of the parameters it is
/// applied to (6e-8 relative per value, accumulated over a parameter's sum of state gradients) and
/// far below the step-to-step noise of Adam, while each iteration needs a handful of sweeps from
/// its warm start instead of hundreds from scratch.
pub const TRAINING_TOLERANCE: f64 = 1e-6;

/// The BGI objective of a set of training pairs.
pub struct Bgi<'a> {
    mdp: Cow<'a, Mdp>,
    backup: Backup,
    confidence: f64,
    /// The distinct demonstrated states, ascending.
    demo_states: Vec<u32>,
    /// Observed action counts `[demo_states.len(), actions]`.
    demo_counts: Vec<f64>,
    /// Number of training pairs N.
    pairs: f64,
    /// Relative convergence tolerance of both fixed points.
    tolerance: f64,
    /// One flag per state where the episode ends ([`Mdp::episode_ends`]: a terminal state or a
    /// dead end), or `None` where it never does.
    ends: Option<Vec<bool>>,
    /// V and the adjoint u of the last call: the next call starts from them.
    warm_values: Option<Vec<f64>>,
    warm_adjoint: Option<Vec<f64>>,
}

/// `M(s, .) = sum_a w(s, a) P(. | s, a)`, one merged sparse row per state.
struct Mixed {
    offsets: Vec<usize>,
    next: Vec<u32>,
    weights: Vec<f64>,
}

impl<'a> Bgi<'a> {
    /// The objective of `pairs` on `mdp` with `backup` (`gsoft` or `pnorm`) and the Boltzmann
    /// confidence `b`. Refuses a `pnorm` whose value iteration need not converge.
    pub fn new(
        mdp: Cow<'a, Mdp>,
        backup: Backup,
        confidence: f64,
        pairs: &[Step],
    ) -> Result<Self, InvalidSetting> {
        let actions = mdp.actions();
        match backup {
            Backup::GSoft { .. } => {}
            Backup::PNorm { k } => {
                // pnorm exceeds the max by up to A^(1/k): value iteration contracts only when
                // gamma A^(1/k) < 1.
                let growth = mdp.gamma * (actions as f64).powf(1.0 / k);
                if growth >= 1.0 {
                    let k_min = (actions as f64).ln() / -mdp.gamma.ln();
                    return Err(invalid!(
                        "bgi with pnorm(k={k}) on {actions} actions and gamma {} diverges \
                         (gamma A^(1/k) = {growth:.4} >= 1): set irl.k above {k_min:.1}",
                        mdp.gamma
                    ));
                }
            }
            other => return Err(invalid!("bgi needs the gsoft or pnorm backup, got {other}")),
        }
        let mut map: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for p in pairs {
            map.entry(p.state).or_insert_with(|| vec![0.0; actions])[p.action as usize] += 1.0;
        }
        let demo_states = map.keys().copied().collect();
        let demo_counts = map.into_values().flatten().collect();
        let ends = mdp.episode_ends();
        Ok(Self {
            mdp,
            backup,
            confidence,
            demo_states,
            demo_counts,
            pairs: pairs.len() as f64,
            tolerance: VALUE_TOLERANCE,
            ends,
            warm_values: None,
            warm_adjoint: None,
        })
    }

    /// Iterates both fixed points to `tolerance` (relative: times `1 + max |r|` for V, times
    /// `max |P' lambda|` for the adjoint) instead of [`VALUE_TOLERANCE`], which is tight enough
    /// for finite-difference checks; training uses [`TRAINING_TOLERANCE`].
    pub fn with_tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// Whether the episode ends in `s` (a terminal state or a dead end).
    fn ends_episode(&self, s: usize) -> bool {
        self.ends.as_ref().is_some_and(|m| m[s])
    }

    fn target(&self, reward: &[f64], values: &[f64]) -> Vec<f64> {
        reward
            .iter()
            .zip(values)
            .map(|(&r, &v)| r + self.mdp.gamma * v)
            .collect()
    }

    /// The mean NLL of the training pairs and `lambda = dNLL/dQ` `[demo_states, actions]`, for
    /// the arrival values `target` `[states]`.
    fn likelihood(&self, target: &[f64]) -> (f64, Vec<f64>) {
        let (actions, b) = (self.mdp.actions(), self.confidence);
        let mut lambda = vec![0.0; self.demo_counts.len()];
        let mut logits = vec![0.0; actions];
        let mut nll = 0.0;
        for (i, &s) in self.demo_states.iter().enumerate() {
            boltzmann_logits(&self.mdp, s as usize, b, target, &mut logits);
            let lse = log_sum_exp(&logits, 1.0);
            let counts = &self.demo_counts[i * actions..(i + 1) * actions];
            let n: f64 = counts.iter().sum();
            for a in 0..actions {
                if logits[a] == f64::NEG_INFINITY {
                    // An unavailable action: never demonstrated, probability 0, lambda 0.
                    continue;
                }
                nll -= counts[a] * (logits[a] - lse);
                // d/dQ(s,a) of -sum_pairs log p = -b (count(s,a) - n(s) p(a|s)).
                lambda[i * actions + a] =
                    -b * (counts[a] - n * (logits[a] - lse).exp()) / self.pairs;
            }
        }
        (nll / self.pairs, lambda)
    }

    /// `P' lambda` `[states]`: the direct effect of every arrival value on the NLL.
    fn pull_back(&self, lambda: &[f64]) -> Vec<f64> {
        let (t, actions) = (&self.mdp.transitions, self.mdp.actions());
        let mut b = vec![0.0; self.mdp.states()];
        for (i, &s) in self.demo_states.iter().enumerate() {
            for a in 0..actions {
                let l = lambda[i * actions + a];
                let (next, probs) = t.successors(s as usize, a);
                for (&n, &p) in next.iter().zip(probs) {
                    b[n as usize] += l * p as f64;
                }
            }
        }
        b
    }

    /// The backup weights at `target`, merged over the actions into one row per state.
    fn mixed(&self, target: &[f64]) -> Mixed {
        let (t, states, actions) = (&self.mdp.transitions, self.mdp.states(), self.mdp.actions());
        let mut out = Mixed {
            offsets: Vec::with_capacity(states + 1),
            next: Vec::with_capacity(t.nnz()),
            weights: Vec::with_capacity(t.nnz()),
        };
        out.offsets.push(0);
        let (mut q, mut w) = (vec![0.0; actions], vec![0.0; actions]);
        let mut row: Vec<(u32, f64)> = Vec::new();
        for s in 0..states {
            if self.ends_episode(s) || !action_values(t, s, target, &mut q) {
                // The episode ends here: value iteration holds V = 0 at a terminal state whatever
                // its actions (and at a dead end, which has none), so V does not depend on the
                // rewards there and its row of M is empty. Using a terminal state's backup
                // weights would differentiate a V that the objective never computes.
                out.offsets.push(out.next.len());
                continue;
            }
            self.backup.apply_with_weights(&q, &mut w);
            row.clear();
            for (a, &wa) in w.iter().enumerate() {
                let (next, probs) = t.successors(s, a);
                row.extend(next.iter().zip(probs).map(|(&n, &p)| (n, wa * p as f64)));
            }
            // A stable sort: equal successors are summed in action order, always the same.
            row.sort_by_key(|&(n, _)| n);
            for &(n, m) in &row {
                if out.next.len() > out.offsets[s] && *out.next.last().unwrap() == n {
                    *out.weights.last_mut().unwrap() += m;
                } else {
                    out.next.push(n);
                    out.weights.push(m);
                }
            }
            out.offsets.push(out.next.len());
        }
        out
    }

    /// Solves `u = b + gamma M' u` by Jacobi iteration from the last call's `u`, or from `u = b`.
    fn adjoint(&self, mixed: &Mixed, b: Vec<f64>) -> Result<Vec<f64>, SolveFailed> {
        let gamma = self.mdp.gamma;
        let tolerance = self.tolerance * b.iter().fold(f64::MIN_POSITIVE, |m, x| m.max(x.abs()));
        let mut u = match &self.warm_adjoint {
            Some(u) => u.clone(),
            None => b.clone(),
        };
        let mut next = vec![0.0; u.len()];
        for _ in 0..MAX_SWEEPS {
            next.copy_from_slice(&b);
            for (s, &us) in u.iter().enumerate() {
                if us == 0.0 {
                    continue;
                }
                let r = mixed.offsets[s]..mixed.offsets[s + 1];
                for (&x, &m) in mixed.next[r.clone()].iter().zip(&mixed.weights[r]) {
                    next[x as usize] += gamma * m * us;
                }
            }
            let mut residual = 0f64;
            for (a, b) in next.iter().zip(&u) {
                let change = (a - b).abs();
                if change > residual || change.is_nan() {
                    residual = change;
                }
            }
            std::mem::swap(&mut u, &mut next);
            if residual <= tolerance {
                return Ok(u);
            }
            if !residual.is_finite() {
                break;
            }
        }
        Err(solve_failed!(
            "the bgi adjoint with {} did not converge",
            self.backup
        ))
    }

    /// The paper's forward mode for one direction: iterates `V` and the tangent `dV` of the
    /// rewards' perturbation `direction` `[states]` jointly (Gauss-Seidel) to their fixed point,
    /// and returns the NLL and its directional derivative `sum_s dNLL/dr(s) direction(s)`.
    pub fn forward_mode_derivative(
        &self,
        reward: &[f64],
        direction: &[f64],
    ) -> Result<(f64, f64), SolveFailed> {
        let (t, states, actions) = (&self.mdp.transitions, self.mdp.states(), self.mdp.actions());
        let gamma = self.mdp.gamma;
        let scale = 1.0 + reward.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let (mut v, mut dv) = (vec![0.0; states], vec![0.0; states]);
        let (mut target, mut dtarget) = (reward.to_vec(), direction.to_vec());
        let (mut q, mut dq, mut w) = (vec![0.0; actions], vec![0.0; actions], vec![0.0; actions]);
        let mut converged = false;
        for _ in 0..MAX_SWEEPS {
            let mut residual = 0f64;
            for s in 0..states {
                if self.ends_episode(s) || !action_values(t, s, &target, &mut q) {
                    // The episode ends here (a terminal state or a dead end): V = dV = 0, as in
                    // value iteration.
                    continue;
                }
                for (a, d) in dq.iter_mut().enumerate() {
                    *d = t.expect(s, a, &dtarget);
                }
                let vs = self.backup.apply_with_weights(&q, &mut w);
                let dvs: f64 = w.iter().zip(&dq).map(|(w, d)| w * d).sum();
                residual = residual.max((vs - v[s]).abs()).max((dvs - dv[s]).abs());
                (v[s], dv[s]) = (vs, dvs);
                target[s] = reward[s] + gamma * vs;
                dtarget[s] = direction[s] + gamma * dvs;
            }
            if residual <= VALUE_TOLERANCE * scale {
                converged = true;
                break;
            }
            if !residual.is_finite() {
                break;
            }
        }
        if !converged {
            return Err("the bgi forward mode did not converge".into());
        }
        let (nll, lambda) = self.likelihood(&target);
        let mut derivative = 0.0;
        for (i, &s) in self.demo_states.iter().enumerate() {
            for a in 0..actions {
                derivative += lambda[i * actions + a] * t.expect(s as usize, a, &dtarget);
            }
        }
        Ok((nll, derivative))
    }
}

/// `Q(s, a) = sum_s' P(s'|s,a) target(s')` into `q` `[actions]`, -inf for an action unavailable in
/// `s` (which [`Backup::apply_with_weights`] gives weight 0); false for a state with no available
/// action (a dead end: the episode ends, V = 0).
fn action_values(t: &Transitions, s: usize, target: &[f64], q: &mut [f64]) -> bool {
    if !t.all_available() && t.action_count(s) == 0 {
        return false;
    }
    for (a, qa) in q.iter_mut().enumerate() {
        *qa = if t.all_available() || t.available(s, a) {
            t.expect(s, a, target)
        } else {
            f64::NEG_INFINITY
        };
    }
    true
}

impl RewardObjective for Bgi<'_> {
    fn value_and_gradient(&mut self, reward: &[f64]) -> Result<(f64, Vec<f64>), SolveFailed> {
        let warm = self.warm_values.as_deref();
        let values = solve_values_from(&self.mdp, reward, warm, self.backup, self.tolerance)?;
        let target = self.target(reward, &values);
        let (nll, lambda) = self.likelihood(&target);
        let b = self.pull_back(&lambda);
        let grad = self.adjoint(&self.mixed(&target), b)?;
        self.warm_values = Some(values);
        self.warm_adjoint = Some(grad.clone());
        Ok((nll, grad))
    }

    fn warm_start(&self) -> Vec<f64> {
        match (&self.warm_values, &self.warm_adjoint) {
            (Some(v), Some(u)) => v.iter().chain(u).copied().collect(),
            _ => Vec::new(),
        }
    }

    fn set_warm_start(&mut self, state: &[f64]) {
        let n = self.mdp.states();
        if state.len() == 2 * n {
            self.warm_values = Some(state[..n].to_vec());
            self.warm_adjoint = Some(state[n..].to_vec());
        }
    }

    fn mdp(&self) -> &Mdp {
        &self.mdp
    }

    fn backup(&self) -> Backup {
        self.backup
    }

    fn confidence(&self) -> f64 {
        self.confidence
    }
}
