//! The learned policy toward a destination (issue #34) for MaxEnt and Deep MaxEnt: the soft
//! policy of [`goal_soft_values`] with the session's discount, conditioned on reaching the goal
//! (Ziebart et al. 2008's per-destination model, infinite-horizon), which
//! [`crate::method::Method::goal_log_policy`] returns and [`crate::method::Method::nll`] scores
//! pairs with goals by.

use std::collections::BTreeMap;

use fairl_mdp::error::SolveFailed;
use fairl_mdp::planning_goals::{goal_log_policy, goal_soft_values};
use fairl_mdp::solve_failed;
use fairl_mdp::{Mdp, Step};

use super::{MAX_SWEEPS, VALUE_TOLERANCE};

/// The values toward each destination for one reward vector.
#[derive(Default)]
pub(crate) struct GoalCache {
    /// The rewards the values were planned for.
    pub reward: Vec<f64>,
    /// The values `[states]` by goal.
    pub values: BTreeMap<u32, Vec<f64>>,
}

impl GoalCache {
    /// An empty cache for `reward`.
    pub fn new(reward: &[f64]) -> Self {
        Self {
            reward: reward.to_vec(),
            values: BTreeMap::new(),
        }
    }
}

/// [`goal_soft_values`] toward `goal` (the discount of `mdp`) to [`VALUE_TOLERANCE`], or an error
/// when it does not converge.
pub fn solve_goal_values(mdp: &Mdp, reward: &[f64], goal: u32) -> Result<Vec<f64>, SolveFailed> {
    solve_goal_values_to(mdp, reward, goal, VALUE_TOLERANCE)
}

/// [`solve_goal_values`] to `tolerance`, relative to `1 + max |r|`.
pub(crate) fn solve_goal_values_to(
    mdp: &Mdp,
    reward: &[f64],
    goal: u32,
    tolerance: f64,
) -> Result<Vec<f64>, SolveFailed> {
    let tolerance = super::absolute_tolerance(reward, tolerance);
    let vi = goal_soft_values(mdp, reward, goal, tolerance, MAX_SWEEPS)
        .map_err(|e| solve_failed!("{e}"))?;
    if vi.converged {
        Ok(vi.values)
    } else {
        Err(solve_failed!(
            "soft value iteration toward goal {goal} did not converge ({} sweeps, residual {:e})",
            vi.iterations,
            vi.residual
        ))
    }
}

/// `sum -log pi(a | s, goal)` over `pairs` (all toward `goal`) under the soft policy of `values`
/// (from [`solve_goal_values`]); +inf for a pair whose action cannot lead to the goal.
pub(crate) fn goal_nll_sum(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    goal: u32,
    pairs: &[Step],
) -> f64 {
    let Ok(lp) = goal_log_policy(mdp, reward, values, goal) else {
        return f64::NAN;
    };
    let actions = mdp.actions();
    pairs
        .iter()
        .map(|p| -lp[p.state as usize * actions + p.action as usize])
        .sum()
}
