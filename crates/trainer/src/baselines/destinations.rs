//! MaxEnt toward destinations (issue #34): Ziebart et al. (2008)'s per-destination model, in
//! which a trip is a path from its origin that ends on entering its goal.
//!
//! For a destination `g` the model is the soft policy of
//! [`fairl_mdp::planning_goals::goal_soft_values`] with the session's discount: `V(s)` is the log
//! of the (discounted) partition of the paths from `s` that enter `g`, `V(g) = 0` (absorbing,
//! `r(g)` collected on entering it), `V = -inf` at the MDP's other terminal states and dead ends,
//! and `pi(a|s, g) = exp(Q(s, a) - V(s))` with `Q(s, a) = log sum_s' P(s'|s,a) exp(r(s') +
//! gamma V(s'))`. Ziebart's Algorithm 1 with the goal as the one terminal state (`Z_goal = 1`,
//! every other `Z = 0` at the start of the recursion): only paths that reach the goal count, so
//! a road that leads away from it gets little probability, and a loop costs the rewards along
//! it, which pins the level of the reward (a finite horizon of each trip's own length would
//! not: its paths would gain from any constant added to the reward whenever the trip is not the
//! shortest one). On deterministic transitions and with `gamma -> 1`, the likelihood of a trip is
//! `exp(sum of its arrivals' rewards) / Z(origin)`, Ziebart's path likelihood.
//!
//! The objective of a destination is the negative log-likelihood of its trips' recorded pairs,
//! `-sum log pi(a_t | s_t, g)` (the last action enters the goal), which is also what
//! [`crate::method::Method::nll`] scores pairs with goals by: MaxEnt with destinations trains,
//! selects its model and is evaluated on one quantity. Its gradient is exact (the adjoint of the
//! soft Bellman equation): with `M(s, s') = sum_a pi(a|s) w(s'|s,a)` the chain of the policy and
//! the successor weights `w(s'|s,a) = P(s'|s,a) exp(r(s') + gamma V(s') - Q(s, a))`, and `M~` its
//! part into states where the trip goes on,
//!
//! ```text
//! dV/dr = (I - gamma M~)^-1 M
//! dNLL/dr = -(u + z^T M),  z = y + gamma M~^T z,  y = gamma u~ - v
//! ```
//!
//! where `v` counts the pairs' states and `u = sum_pairs w(.|s_t, a_t)` their expected arrivals
//! (`u~` without those in an end state). `z` is a fixed point of the same kind as value
//! iteration, solved by Gauss-Seidel sweeps in the order of the states' distance to the goal.
//!
//! Cost per destination: one soft value iteration and one adjoint solve, `O(S x A x successors)`
//! per sweep, memory `O(S x A x successors)`, whatever the trips' lengths.

use fairl_mdp::error::SolveFailed;
use fairl_mdp::planning_goals::{
    goal_arrival_values, goal_episode_ends, goal_log_policy, reaching_order,
};
use fairl_mdp::{Mdp, Step};

use super::goal_policy::solve_goal_values_to;
use super::MAX_SWEEPS;

/// One destination's share of the objective: the sum of `-log pi(a|s, g)` over its pairs and,
/// when asked for, its gradient `[states]` (not yet divided by the number of pairs).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalShare {
    /// `-sum log pi(a_t | s_t, g)` over the destination's pairs.
    pub nll: f64,
    /// `d nll / dr(x)` for every state `x`; empty when only the value was asked for.
    pub gradient: Vec<f64>,
}

/// The policy toward `goal` and what its pairs need: the soft values to `tolerance` (relative to
/// `1 + max |r|`), the log-policy, and the pairs' NLL (an error names a pair whose action cannot
/// lead to the goal, or values that do not converge).
fn policy(
    mdp: &Mdp,
    reward: &[f64],
    goal: u32,
    pairs: &[Step],
    tolerance: f64,
) -> Result<(Vec<f64>, Vec<f64>, f64), SolveFailed> {
    let values = solve_goal_values_to(mdp, reward, goal, tolerance)
        .map_err(|e| SolveFailed::from(format!("maxent: {e}")))?;
    let lp = goal_log_policy(mdp, reward, &values, goal)
        .map_err(|e| SolveFailed::from(format!("maxent: {e}")))?;
    let actions = mdp.actions();
    let mut nll = 0.0;
    for p in pairs {
        let l = lp[p.state as usize * actions + p.action as usize];
        if l == f64::NEG_INFINITY {
            return Err(format!(
                "maxent: action {} in state {} cannot lead to the trip's goal {goal} under the \
                 transitions (without passing through a terminal state)",
                p.action, p.state
            )
            .into());
        }
        nll -= l;
    }
    Ok((values, lp, nll))
}

/// The NLL of `pairs` (all toward `goal`) alone.
pub fn goal_value(
    mdp: &Mdp,
    reward: &[f64],
    goal: u32,
    pairs: &[Step],
    tolerance: f64,
) -> Result<f64, SolveFailed> {
    Ok(policy(mdp, reward, goal, pairs, tolerance)?.2)
}

/// The NLL of `pairs` (all toward `goal`) and its gradient by the adjoint of the module docs.
pub fn goal_value_and_gradient(
    mdp: &Mdp,
    reward: &[f64],
    goal: u32,
    pairs: &[Step],
    tolerance: f64,
) -> Result<GoalShare, SolveFailed> {
    let (values, lp, nll) = policy(mdp, reward, goal, pairs, tolerance)?;
    let t = &mdp.transitions;
    let (states, actions, gamma) = (t.states(), t.actions(), mdp.gamma);
    let ends = goal_episode_ends(mdp, goal).map_err(|e| SolveFailed::from(e.to_string()))?;
    // What arriving in s' is worth, as goal_log_policy reads it.
    let target = goal_arrival_values(mdp, reward, &values, goal, &ends);
    // Q(s, a) = lp(s, a) + V(s); w(s'|s,a) = P exp(target(s') - Q(s, a)).
    let weights = |s: usize, a: usize, out: &mut Vec<(u32, f64)>| {
        out.clear();
        let q = lp[s * actions + a] + values[s];
        let (next, probs) = t.successors(s, a);
        if let ([n], [p]) = (next, probs) {
            if *p == 1.0 {
                out.push((*n, 1.0));
                return;
            }
        }
        for (&n, &p) in next.iter().zip(probs) {
            let w = p as f64 * (target[n as usize] - q).exp();
            if w > 0.0 {
                out.push((n, w));
            }
        }
    };
    // The chain M as CSR rows over the states where the trip goes on.
    let mut offsets = Vec::with_capacity(states + 1);
    let mut chain: Vec<(u32, f64)> = Vec::new();
    let mut row = Vec::new();
    offsets.push(0);
    for s in 0..states {
        if !ends[s] && values[s].is_finite() {
            for a in t.actions_of(s) {
                let l = lp[s * actions + a];
                if l == f64::NEG_INFINITY {
                    continue;
                }
                let pi = l.exp();
                weights(s, a, &mut row);
                chain.extend(row.iter().map(|&(n, w)| (n, pi * w)));
            }
        }
        offsets.push(chain.len());
    }
    // u: the pairs' expected arrivals; v: their states.
    let mut u = vec![0.0; states];
    let mut y = vec![0.0; states];
    for p in pairs {
        weights(p.state as usize, p.action as usize, &mut row);
        for &(n, w) in &row {
            u[n as usize] += w;
        }
        y[p.state as usize] -= 1.0;
    }
    for (s, (yv, &uv)) in y.iter_mut().zip(&u).enumerate() {
        if !ends[s] {
            *yv += gamma * uv;
        }
    }
    let order = reaching_order(mdp, &ends, goal);
    let z = adjoint(&offsets, &chain, &ends, &order, &y, gamma, tolerance)
        .ok_or_else(|| format!("maxent: the adjoint toward goal {goal} did not converge"))?;
    // gradient = -(u + z^T M).
    let mut gradient: Vec<f64> = u.iter().map(|&x| -x).collect();
    for (s, &zs) in z.iter().enumerate() {
        if zs == 0.0 {
            continue;
        }
        for &(n, m) in &chain[offsets[s]..offsets[s + 1]] {
            gradient[n as usize] -= zs * m;
        }
    }
    Ok(GoalShare { nll, gradient })
}

/// The fixed point `z = y + gamma M~^T z` (`M~`: the chain's entries into states where the trip
/// goes on) by Gauss-Seidel sweeps over `order` (the states that reach the goal, nearest first;
/// the sweeps alternate farthest and nearest first, since mass flows from a state toward the
/// goal), to `tolerance` relative to `1 + max |z|`; `None` when it does not converge within
/// [`MAX_SWEEPS`]. `z` is 0 off `order`, where `y` is.
fn adjoint(
    offsets: &[usize],
    chain: &[(u32, f64)],
    ends: &[bool],
    order: &[u32],
    y: &[f64],
    gamma: f64,
    tolerance: f64,
) -> Option<Vec<f64>> {
    let states = y.len();
    // The transpose of M~ in CSR: into[n] = (s, M(s, n)) for the states s that flow into n.
    let mut start = vec![0usize; states + 1];
    for &(n, _) in chain {
        if !ends[n as usize] {
            start[n as usize + 1] += 1;
        }
    }
    for i in 0..states {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut into = vec![(0u32, 0.0); start[states]];
    for s in 0..states {
        for &(n, m) in &chain[offsets[s]..offsets[s + 1]] {
            if !ends[n as usize] {
                into[fill[n as usize]] = (s as u32, m);
                fill[n as usize] += 1;
            }
        }
    }
    let mut z = y.to_vec();
    for sweep in 0..MAX_SWEEPS {
        let (mut change, mut size) = (0f64, 0f64);
        for i in 0..order.len() {
            let n = if sweep % 2 == 0 {
                order[order.len() - 1 - i]
            } else {
                order[i]
            } as usize;
            let pulled: f64 = into[start[n]..start[n + 1]]
                .iter()
                .map(|&(s, m)| z[s as usize] * m)
                .sum();
            let v = y[n] + gamma * pulled;
            change = change.max((v - z[n]).abs());
            size = size.max(v.abs());
            z[n] = v;
        }
        if !change.is_finite() {
            return None;
        }
        if change <= tolerance * (1.0 + size) {
            return Some(z);
        }
    }
    None
}
