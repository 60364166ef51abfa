//! The expected value difference of trips with destinations (issue #34).
//!
//! Without destinations the EVD ([`crate::metrics::expected_value_difference`]) compares, at
//! every state, the true value of the policy optimal for the true reward with that of the policy
//! optimal for the learned one. A trip toward g ends on entering g, so its policies are those of
//! the MDP with g absorbing: per destination g, at every state s other than g,
//!
//! ```text
//! EVD_g = mean_s [ V*_true(s | g) - V_true^{pi_hat_g}(s | g) ]
//! ```
//!
//! with `pi_hat_g` greedy for max-backup value iteration on the learned reward toward g. The
//! trip EVD is the mean of EVD_g over the trips' destinations, each weighted by its trips. A
//! learned policy that never reaches g keeps collecting the true reward (negative on roads):
//! the gap is finite and large. Planning uses the EVD's tolerance and iteration cap.

use rayon::prelude::*;

use crate::error::MdpError;
use crate::mdp::Mdp;
use crate::metrics::{EVD_MAX_ITERATIONS, EVD_TOLERANCE};
use crate::operators::Backup;
use crate::planning_goals::{goal_episode_ends, goal_value_iteration};

/// The trip EVD (module docs) of `learned` against `true_reward` over `goals`, (destination,
/// number of trips) pairs. An error for a reward of the wrong length or a goal out of range;
/// NaN without goals.
pub fn trip_value_difference(
    mdp: &Mdp,
    true_reward: &[f64],
    learned: &[f64],
    goals: &[(u32, usize)],
) -> Result<f64, MdpError> {
    let per_goal: Vec<Result<(f64, usize), MdpError>> = goals
        .par_iter()
        .map(|&(goal, trips)| Ok((goal_gap(mdp, true_reward, learned, goal)?, trips)))
        .collect();
    let (mut sum, mut weight) = (0.0, 0usize);
    for gap in per_goal {
        let (gap, trips) = gap?;
        sum += gap * trips as f64;
        weight += trips;
    }
    Ok(sum / weight as f64)
}

/// EVD_g of the module docs.
fn goal_gap(mdp: &Mdp, true_reward: &[f64], learned: &[f64], goal: u32) -> Result<f64, MdpError> {
    let ends = goal_episode_ends(mdp, goal)?;
    let solve = |r: &[f64]| {
        goal_value_iteration(mdp, r, goal, Backup::Max, EVD_TOLERANCE, EVD_MAX_ITERATIONS)
    };
    let v_star = solve(true_reward)?.values;
    let v_hat = solve(learned)?.values;
    let policy = greedy(mdp, learned, &v_hat, &ends);
    let v_pi = evaluate(mdp, true_reward, &policy, &ends);
    let starts: Vec<usize> = (0..mdp.states()).filter(|&s| !ends[s]).collect();
    if starts.is_empty() {
        return Ok(0.0);
    }
    let gap: f64 = starts.iter().map(|&s| v_star[s] - v_pi[s]).sum();
    Ok(gap / starts.len() as f64)
}

/// What arriving in each state is worth under `reward` and `values`: r + gamma V, and r alone
/// where the trip ends.
fn arrival(mdp: &Mdp, reward: &[f64], values: &[f64], ends: &[bool]) -> Vec<f64> {
    (0..mdp.states())
        .map(|s| reward[s] + if ends[s] { 0.0 } else { mdp.gamma * values[s] })
        .collect()
}

/// The expected arrival value of (state, action) `row` of the transitions.
fn expect(mdp: &Mdp, row: usize, target: &[f64]) -> f64 {
    let t = &mdp.transitions;
    let r = t.offsets()[row]..t.offsets()[row + 1];
    t.next_states()[r.clone()]
        .iter()
        .zip(&t.probs()[r])
        .map(|(&n, &p)| p as f64 * target[n as usize])
        .sum()
}

/// The greedy action of every state toward the goal (the first maximiser among the available
/// actions; `u32::MAX` where the trip ends or no action exists).
fn greedy(mdp: &Mdp, reward: &[f64], values: &[f64], ends: &[bool]) -> Vec<u32> {
    let t = &mdp.transitions;
    let actions = t.actions();
    let target = arrival(mdp, reward, values, ends);
    (0..mdp.states())
        .map(|s| {
            if ends[s] {
                return u32::MAX;
            }
            let mut best = (u32::MAX, f64::NEG_INFINITY);
            for a in 0..actions {
                let row = s * actions + a;
                if t.offsets()[row] == t.offsets()[row + 1] {
                    continue;
                }
                let q = expect(mdp, row, &target);
                if q > best.1 {
                    best = (a as u32, q);
                }
            }
            best.0
        })
        .collect()
}

/// The values of `policy` under `reward` toward the goal (Gauss-Seidel sweeps, alternating in
/// direction, as value iteration sweeps).
fn evaluate(mdp: &Mdp, reward: &[f64], policy: &[u32], ends: &[bool]) -> Vec<f64> {
    let (states, actions, gamma) = (mdp.states(), mdp.actions(), mdp.gamma);
    let mut values = vec![0.0; states];
    let mut target = arrival(mdp, reward, &values, ends);
    for iteration in 0..EVD_MAX_ITERATIONS {
        let mut residual = 0f64;
        for i in 0..states {
            let s = if iteration % 2 == 0 {
                i
            } else {
                states - 1 - i
            };
            if ends[s] || policy[s] == u32::MAX {
                continue;
            }
            let v = expect(mdp, s * actions + policy[s] as usize, &target);
            residual = residual.max((v - values[s]).abs());
            values[s] = v;
            target[s] = reward[s] + gamma * v;
        }
        if residual <= EVD_TOLERANCE || !residual.is_finite() {
            break;
        }
    }
    values
}
