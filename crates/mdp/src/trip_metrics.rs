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
use crate::planning::{evaluate_with_ends, greedy_policy_from_values};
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
    // The goal's V is 0 in `v_hat`, so the MDP's Q of these values is the Q toward the goal.
    let policy = greedy_policy_from_values(mdp, learned, &v_hat);
    let v_pi = evaluate_with_ends(
        mdp,
        true_reward,
        &policy,
        &ends,
        EVD_TOLERANCE,
        EVD_MAX_ITERATIONS,
    )
    .values;
    let starts: Vec<usize> = (0..mdp.states()).filter(|&s| !ends[s]).collect();
    if starts.is_empty() {
        return Ok(0.0);
    }
    let gap: f64 = starts.iter().map(|&s| v_star[s] - v_pi[s]).sum();
    Ok(gap / starts.len() as f64)
}
