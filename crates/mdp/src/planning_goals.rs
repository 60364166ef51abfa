//! Planning toward a destination (issue #34): value iteration with one extra absorbing state,
//! the trip's `goal`, and the policy of its values.
//!
//! A trip ends on *entering* its goal: it collects `r(goal)` on arrival, as every arrival does,
//! and nothing after (V(goal) = 0). That is exactly how [`crate::planning::value_iteration`]
//! treats a terminal state, so the goal is passed as an override of the MDP's own episode ends
//! ([`Mdp::episode_ends`]: terminal states and dead ends, which stay absorbing too) instead of a
//! copy of the MDP with one more terminal state: planning toward 50 destinations costs 50 value
//! iterations and no clone of the transitions. On the MDP with `goal` marked terminal, the
//! values have the same bits ([`goal_value_iteration`]'s test), because the sweeps below are
//! those of `value_iteration` (Gauss-Seidel, alternating direction, the available actions'
//! Q in action order).

use crate::error::MdpError;
use crate::mdp::Mdp;
use crate::operators::{log_sum_exp, Backup};
use crate::planning::{q_values, ValueIteration};

/// The flags of the states where a trip toward `goal` ends: the MDP's episode ends and `goal`.
/// An error when `goal` is out of range.
pub fn goal_episode_ends(mdp: &Mdp, goal: u32) -> Result<Vec<bool>, MdpError> {
    let states = mdp.states();
    if goal as usize >= states {
        return Err(MdpError::invalid(format!(
            "goal state {goal} is out of range (states = {states})"
        )));
    }
    let mut ends = mdp.episode_ends().unwrap_or_else(|| vec![false; states]);
    ends[goal as usize] = true;
    Ok(ends)
}

/// Value iteration toward `goal`: [`crate::planning::value_iteration`] with `goal` absorbing
/// (V(goal) = 0, `r(goal)` collected on entering it) besides the MDP's terminal states and dead
/// ends. `backup` is any operator: `Backup::LogSumExp` for soft value iteration, `Backup::Max`
/// for the optimal values. An error for a goal out of range or a reward of the wrong length.
pub fn goal_value_iteration(
    mdp: &Mdp,
    reward: &[f64],
    goal: u32,
    backup: Backup,
    tolerance: f64,
    max_iterations: usize,
) -> Result<ValueIteration, MdpError> {
    let states = mdp.states();
    if reward.len() != states {
        return Err(MdpError::invalid(format!(
            "the reward has {} values for {states} states",
            reward.len()
        )));
    }
    let ends = goal_episode_ends(mdp, goal)?;
    Ok(solve(mdp, reward, &ends, backup, tolerance, max_iterations))
}

/// The sweeps of `planning::solve` for a backup, with the episode ends given.
fn solve(
    mdp: &Mdp,
    reward: &[f64],
    ends: &[bool],
    backup: Backup,
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    let t = &mdp.transitions;
    let (states, actions, gamma) = (t.states(), t.actions(), mdp.gamma);
    let (offsets, next, probs) = (t.offsets(), t.next_states(), t.probs());
    let mut values = vec![0.0; states];
    // What arriving in s is worth: r(s) + gamma V(s), and r(s) alone where the trip ends.
    let mut target: Vec<f64> = reward.iter().map(|&r| r + gamma * 0.0).collect();
    for (s, _) in ends.iter().enumerate().filter(|(_, &e)| e) {
        target[s] = reward[s];
    }
    let all_available = t.all_available();
    let available = |row: usize| all_available || offsets[row] < offsets[row + 1];
    let expect = |row: usize, target: &[f64]| -> f64 {
        let r = offsets[row]..offsets[row + 1];
        next[r.clone()]
            .iter()
            .zip(&probs[r])
            .map(|(&n, &p)| p as f64 * target[n as usize])
            .sum()
    };
    let mut q = Vec::with_capacity(actions);
    let mut result = ValueIteration {
        values: Vec::new(),
        iterations: 0,
        residual: f64::INFINITY,
        converged: false,
    };
    for iteration in 1..=max_iterations {
        let mut residual = 0f64;
        for i in 0..states {
            let s = if iteration % 2 == 1 {
                i
            } else {
                states - 1 - i
            };
            if ends[s] {
                continue;
            }
            let base = s * actions;
            q.clear();
            q.extend(
                (base..base + actions)
                    .filter(|&row| available(row))
                    .map(|row| expect(row, &target)),
            );
            let v = backup.apply(&q);
            let change = (v - values[s]).abs();
            // Written so that a NaN change sticks instead of being dropped by max().
            if change > residual || change.is_nan() {
                residual = change;
            }
            values[s] = v;
            target[s] = reward[s] + gamma * v;
        }
        result.iterations = iteration;
        result.residual = residual;
        if residual <= tolerance {
            result.converged = true;
            break;
        }
        if !residual.is_finite() {
            break;
        }
    }
    result.values = values;
    result
}

/// The soft policy toward `goal` of `values` (from [`goal_value_iteration`] with
/// `Backup::LogSumExp`): `log pi(a|s) = Q(s, a) - log sum_a' exp Q(s, a')`, row-major
/// `[states * actions]`, with `Q` of [`q_values`]. `-inf` where `a` is unavailable, and on
/// every row where the trip ends (the goal, the MDP's terminal states and dead ends): no action
/// is taken there, so a route never leaves them. An error for a goal out of range or tables of
/// the wrong length.
pub fn goal_log_policy(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    goal: u32,
) -> Result<Vec<f64>, MdpError> {
    let states = mdp.states();
    if reward.len() != states || values.len() != states {
        return Err(MdpError::invalid(format!(
            "the reward and values need {states} entries each, got {} and {}",
            reward.len(),
            values.len()
        )));
    }
    let ends = goal_episode_ends(mdp, goal)?;
    // V = 0 where the trip ends, whatever `values` holds there, so that Q sees the goal as
    // absorbing even for values planned without it.
    let absorbing: Vec<f64> = values
        .iter()
        .zip(&ends)
        .map(|(&v, &e)| if e { 0.0 } else { v })
        .collect();
    let mut q = q_values(mdp, reward, &absorbing);
    let actions = mdp.actions();
    for (row, &end) in q.chunks_exact_mut(actions.max(1)).zip(&ends) {
        if end {
            row.iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
            continue;
        }
        let z = log_sum_exp(row, 1.0);
        row.iter_mut().for_each(|x| *x -= z);
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::Transitions;
    use crate::planning::value_iteration;

    /// A chain 0 - 1 - 2 - 3 with actions left (0) and right (1), slipping with probability 0.1.
    fn chain() -> Mdp {
        let t = Transitions::from_fn(4, 2, |s, a, row| {
            let left = s.saturating_sub(1) as u32;
            let right = (s + 1).min(3) as u32;
            let (go, slip) = if a == 0 { (left, right) } else { (right, left) };
            row.push((go, 0.9));
            row.push((slip, 0.1));
        })
        .unwrap();
        Mdp::new(0.9, t).unwrap()
    }

    #[test]
    fn the_goal_is_a_terminal_state_bit_for_bit() {
        let mdp = chain();
        let reward = [-1.0, -0.5, 0.3, -2.0];
        for backup in [Backup::LogSumExp, Backup::Max] {
            for goal in 0..4u32 {
                let mut terminal = mdp.clone();
                terminal.set_terminal(vec![goal]).unwrap();
                let want = value_iteration(&terminal, &reward, backup, 1e-12, 10_000);
                let got = goal_value_iteration(&mdp, &reward, goal, backup, 1e-12, 10_000);
                assert_eq!(got.unwrap(), want, "{backup} toward {goal}");
            }
        }
    }

    #[test]
    fn the_policy_is_normalised_and_absorbed_at_the_goal() {
        let mdp = chain();
        let reward = [-1.0, -1.0, -1.0, 0.0];
        let vi = goal_value_iteration(&mdp, &reward, 3, Backup::LogSumExp, 1e-12, 10_000).unwrap();
        let lp = goal_log_policy(&mdp, &reward, &vi.values, 3).unwrap();
        for s in 0..3 {
            let total: f64 = lp[2 * s..2 * s + 2].iter().map(|l| l.exp()).sum();
            assert!((total - 1.0).abs() < 1e-12, "state {s}: {total}");
            assert!(lp[2 * s + 1] > lp[2 * s], "state {s} heads for the goal");
        }
        assert!(lp[6..].iter().all(|&l| l == f64::NEG_INFINITY));
    }

    #[test]
    fn bad_input_is_an_error() {
        let mdp = chain();
        assert!(goal_value_iteration(&mdp, &[0.0; 4], 4, Backup::Max, 1e-9, 10).is_err());
        assert!(goal_value_iteration(&mdp, &[0.0; 3], 0, Backup::Max, 1e-9, 10).is_err());
        assert!(goal_log_policy(&mdp, &[0.0; 4], &[0.0; 2], 0).is_err());
    }
}
