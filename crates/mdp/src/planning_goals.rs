//! Planning toward a destination (issue #34): value iteration with one extra absorbing state,
//! the trip's `goal`, and the policy toward it.
//!
//! A trip ends on *entering* its goal: it collects `r(goal)` on arrival, as every arrival does,
//! and nothing after (V(goal) = 0). Two models of it:
//!
//! - [`goal_value_iteration`] and [`absorbing_log_policy`]: the goal is one more terminal state, exactly as
//!   [`crate::planning::value_iteration`] treats terminal states, with any backup (the optimal
//!   values toward the goal with `Backup::Max`). The goal is passed as an override of the MDP's
//!   own episode ends ([`Mdp::episode_ends`]: terminal states and dead ends, which stay
//!   absorbing too) instead of a copy of the MDP with one more terminal state, so planning toward
//!   50 destinations costs 50 value iterations and no clone of the transitions; on the MDP with
//!   `goal` marked terminal the values have the same bits (the sweeps are those of
//!   `value_iteration`).
//! - [`goal_soft_values`] and [`goal_log_policy`]: soft value iteration *conditioned on
//!   reaching* the goal (Ziebart et al. 2008's per-destination model): only paths that enter the
//!   goal count, the MDP's other episode ends are dead for the trip (V = -inf), and the policy
//!   gives no probability to an action that cannot lead to the goal. This is the model MaxEnt
//!   learns from trips with destinations and the one route metrics follow.

use crate::error::MdpError;
use crate::mdp::Mdp;
use crate::operators::{log_sum_exp, Backup};
use crate::planning::{backup_with_ends, q_values, ValueIteration};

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
    check_reward(mdp, reward)?;
    let ends = goal_episode_ends(mdp, goal)?;
    Ok(backup_with_ends(
        mdp,
        reward,
        backup,
        &ends,
        tolerance,
        max_iterations,
    ))
}

/// The soft policy of [`goal_value_iteration`]'s values with `Backup::LogSumExp` (the goal one
/// more terminal state): `log pi(a|s) = Q(s, a) - log sum_a' exp Q(s, a')` with `Q` of
/// [`crate::planning::q_values`] (V = 0 at the goal and every other episode end), row-major
/// `[states * actions]`; `-inf` where `a` is unavailable and on every row where the trip ends
/// (no action is taken there, so a route never leaves them). For the model conditioned on
/// reaching the goal use [`goal_log_policy`]. An error for a goal out of range or tables of the
/// wrong length.
pub fn absorbing_log_policy(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    goal: u32,
) -> Result<Vec<f64>, MdpError> {
    check_lengths(mdp, reward, values)?;
    let ends = goal_episode_ends(mdp, goal)?;
    // V = 0 where the trip ends, whatever `values` holds there.
    let absorbing: Vec<f64> = values
        .iter()
        .zip(&ends)
        .map(|(&v, &e)| if e { 0.0 } else { v })
        .collect();
    let mut q = q_values(mdp, reward, &absorbing);
    let actions = mdp.actions().max(1);
    for (row, &end) in q.chunks_exact_mut(actions).zip(&ends) {
        let z = log_sum_exp(row, 1.0);
        if end || !z.is_finite() {
            row.iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
        } else {
            row.iter_mut().for_each(|x| *x -= z);
        }
    }
    Ok(q)
}

/// The states from which a trip can enter `goal` with non-zero probability without passing
/// through another episode end, in breadth-first order from the goal over the reversed
/// transitions (nearest first; the goal itself excluded). `ends` flags the episode ends
/// ([`goal_episode_ends`]). Every other state has `V = -inf` in [`goal_soft_values`], which
/// sweeps these states only, nearest first and then farthest first: values flow outward from the
/// goal in one sweep instead of one step per sweep.
pub fn reaching_order(mdp: &Mdp, ends: &[bool], goal: u32) -> Vec<u32> {
    let t = &mdp.transitions;
    let (states, actions) = (t.states(), t.actions());
    let (offsets, next, probs) = (t.offsets(), t.next_states(), t.probs());
    // Predecessors in CSR: count, prefix sums, fill (in state order, so the order is fixed).
    let edges = |s: usize| {
        (offsets[s * actions]..offsets[(s + 1) * actions])
            .filter(move |&i| probs[i] > 0.0)
            .map(move |i| next[i] as usize)
    };
    let mut start = vec![0usize; states + 1];
    for s in (0..states).filter(|&s| !ends[s]) {
        for n in edges(s) {
            start[n + 1] += 1;
        }
    }
    for i in 0..states {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut pred = vec![0u32; start[states]];
    for s in (0..states).filter(|&s| !ends[s]) {
        for n in edges(s) {
            pred[fill[n]] = s as u32;
            fill[n] += 1;
        }
    }
    let mut seen = vec![false; states];
    seen[goal as usize] = true;
    let mut order = vec![goal];
    let mut head = 0;
    while head < order.len() {
        let n = order[head] as usize;
        head += 1;
        for &s in &pred[start[n]..start[n + 1]] {
            if !seen[s as usize] {
                seen[s as usize] = true;
                order.push(s);
            }
        }
    }
    order.remove(0);
    order
}

/// Soft value iteration *conditioned on reaching* `goal` (Ziebart et al. 2008's per-destination
/// model, discounted): `V(s)` is the log of the discounted partition of the paths from `s` that
/// enter `goal`, so that its policy ([`goal_log_policy`]) gives every action the probability of
/// the paths toward the goal that start with it, and none to an action from which the goal cannot
/// be reached:
///
/// ```text
/// V(goal) = 0, V(s) = -inf where another episode ends (a terminal state or dead end)
/// Q(s, a) = log sum_s' P(s'|s,a) exp(r(s') + gamma V(s'))   (V(goal) = 0: r(goal) on entering)
/// V(s)    = log sum_a exp Q(s, a)                           (the available actions)
/// ```
///
/// iterated from `V = -inf` by Gauss-Seidel sweeps over the states of [`reaching_order`]
/// (alternately nearest and farthest first) until no value changes by more than `tolerance`;
/// `V(s) = -inf` where the goal cannot be reached at all. The backup is 1-Lipschitz in the successors' values, so for `gamma < 1` this
/// is a contraction on the states that reach the goal. On deterministic transitions
/// `Q = r(s') + gamma V(s')`, the soft Bellman backup of [`goal_value_iteration`] with every
/// path that misses the goal left out.
///
/// An error for a goal out of range or a reward of the wrong length.
pub fn goal_soft_values(
    mdp: &Mdp,
    reward: &[f64],
    goal: u32,
    tolerance: f64,
    max_iterations: usize,
) -> Result<ValueIteration, MdpError> {
    let states = check_reward(mdp, reward)?;
    let ends = goal_episode_ends(mdp, goal)?;
    let t = &mdp.transitions;
    let (actions, gamma, g) = (t.actions(), mdp.gamma, goal as usize);
    let mut values = vec![f64::NEG_INFINITY; states];
    values[g] = 0.0;
    // What arriving in s is worth: r(s) + gamma V(s); -inf until s reaches the goal.
    let mut target = vec![f64::NEG_INFINITY; states];
    target[g] = reward[g];
    let mut q = vec![0.0; actions];
    let mut result = ValueIteration {
        values: Vec::new(),
        iterations: 0,
        residual: f64::INFINITY,
        converged: false,
    };
    let order = reaching_order(mdp, &ends, goal);
    let (offsets, next, probs) = (t.offsets(), t.next_states(), t.probs());
    let deterministic =
        probs.iter().all(|&p| p == 1.0) && offsets.windows(2).all(|w| w[1] - w[0] <= 1);
    for iteration in 1..=max_iterations {
        let mut residual = 0f64;
        for i in 0..order.len() {
            let s = if iteration % 2 == 1 {
                order[i]
            } else {
                order[order.len() - 1 - i]
            } as usize;
            let v = if deterministic {
                // One sure successor per available action, contiguous in the CSR: the same
                // terms as below in the same order, without the Q buffer.
                let succ = &next[offsets[s * actions]..offsets[(s + 1) * actions]];
                let m = succ
                    .iter()
                    .map(|&n| target[n as usize])
                    .fold(f64::NEG_INFINITY, f64::max);
                if m.is_finite() {
                    let sum: f64 = succ.iter().map(|&n| (target[n as usize] - m).exp()).sum();
                    m + sum.ln()
                } else {
                    m
                }
            } else {
                reaching_q(t, s, &target, &mut q);
                log_sum_exp(&q, 1.0)
            };
            let old = values[s];
            let change = if v == old {
                0.0
            } else if v.is_finite() && old.is_finite() {
                (v - old).abs()
            } else {
                // Newly reaching the goal (or a non-finite reward): not converged.
                f64::INFINITY
            };
            if change > residual || v.is_nan() {
                residual = if v.is_nan() { f64::NAN } else { change };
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
        if residual.is_nan() {
            break;
        }
    }
    result.values = values;
    Ok(result)
}

/// `Q(s, a) = log sum_s' P(s'|s,a) exp(target(s'))` into `q`, -inf for an unavailable action.
fn reaching_q(t: &crate::mdp::Transitions, s: usize, target: &[f64], q: &mut [f64]) {
    for (a, qa) in q.iter_mut().enumerate() {
        *qa = if t.all_available() || t.available(s, a) {
            log_expect_exp(t.successors(s, a), target)
        } else {
            f64::NEG_INFINITY
        };
    }
}

/// `log sum_s' P(s') exp(target(s'))` over one row's successors and probabilities (as
/// [`crate::Transitions::successors`] gives them), computed stably; `target(s')` itself for one
/// sure successor (a road network's every row), which needs no exp or log. -inf when no
/// successor of non-zero probability has a finite target.
#[inline]
pub fn log_expect_exp((next, probs): (&[u32], &[f32]), target: &[f64]) -> f64 {
    if let ([n], [p]) = (next, probs) {
        if *p == 1.0 {
            return target[*n as usize];
        }
    }
    let m = next
        .iter()
        .zip(probs)
        .filter(|(_, &p)| p > 0.0)
        .map(|(&n, _)| target[n as usize])
        .fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    let sum: f64 = next
        .iter()
        .zip(probs)
        .map(|(&n, &p)| p as f64 * (target[n as usize] - m).exp())
        .sum();
    m + sum.ln()
}

/// What arriving in each state is worth toward `goal`, `[states]`: `r(goal)` at the goal, `-inf`
/// where the trip ends otherwise (`ends`, from [`goal_episode_ends`]), `r(s) + gamma V(s)`
/// elsewhere. The targets of [`goal_log_policy`]'s `Q`.
pub fn goal_arrival_values(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    goal: u32,
    ends: &[bool],
) -> Vec<f64> {
    let (gamma, g) = (mdp.gamma, goal as usize);
    (0..mdp.states())
        .map(|s| match (s == g, ends[s]) {
            (true, _) => reward[s],
            (false, true) => f64::NEG_INFINITY,
            (false, false) => reward[s] + gamma * values[s],
        })
        .collect()
}

/// The soft policy toward `goal` of the values of [`goal_soft_values`]:
/// `log pi(a|s) = Q(s, a) - log sum_a' exp Q(s, a')` with its `Q`, row-major
/// `[states * actions]`. `-inf` where `a` is unavailable or cannot lead to the goal, on every
/// row where the goal cannot be reached, and on every row where the trip ends (the goal, the
/// MDP's terminal states and dead ends): no action is taken there, so a route never leaves
/// them. An error for a goal out of range or tables of the wrong length.
pub fn goal_log_policy(
    mdp: &Mdp,
    reward: &[f64],
    values: &[f64],
    goal: u32,
) -> Result<Vec<f64>, MdpError> {
    let states = check_lengths(mdp, reward, values)?;
    let ends = goal_episode_ends(mdp, goal)?;
    let t = &mdp.transitions;
    let target = goal_arrival_values(mdp, reward, values, goal, &ends);
    let actions = mdp.actions();
    let mut out = vec![f64::NEG_INFINITY; states * actions];
    if actions == 0 {
        return Ok(out);
    }
    for (s, row) in out.chunks_exact_mut(actions).enumerate() {
        if ends[s] {
            continue;
        }
        reaching_q(t, s, &target, row);
        let z = log_sum_exp(row, 1.0);
        if z.is_finite() {
            row.iter_mut().for_each(|x| *x -= z);
        } else {
            row.iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
        }
    }
    Ok(out)
}

/// The number of states, or an error when `reward` or `values` does not have one entry each.
/// The number of states, or an error for a reward of another length.
fn check_reward(mdp: &Mdp, reward: &[f64]) -> Result<usize, MdpError> {
    let states = mdp.states();
    if reward.len() != states {
        return Err(MdpError::invalid(format!(
            "the reward has {} values for {states} states",
            reward.len()
        )));
    }
    Ok(states)
}

fn check_lengths(mdp: &Mdp, reward: &[f64], values: &[f64]) -> Result<usize, MdpError> {
    let states = mdp.states();
    if reward.len() != states || values.len() != states {
        return Err(MdpError::invalid(format!(
            "the reward and values need {states} entries each, got {} and {}",
            reward.len(),
            values.len()
        )));
    }
    Ok(states)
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
        let vi = goal_soft_values(&mdp, &reward, 3, 1e-12, 10_000).unwrap();
        assert!(vi.converged);
        let lp = goal_log_policy(&mdp, &reward, &vi.values, 3).unwrap();
        for s in 0..3 {
            let total: f64 = lp[2 * s..2 * s + 2].iter().map(|l| l.exp()).sum();
            assert!((total - 1.0).abs() < 1e-12, "state {s}: {total}");
            assert!(lp[2 * s + 1] > lp[2 * s], "state {s} heads for the goal");
        }
        assert!(lp[6..].iter().all(|&l| l == f64::NEG_INFINITY));
    }

    #[test]
    fn reaching_values_on_a_deterministic_chain() {
        // 0 -> 1 -> 2 (goal) and back; state 3 is only reachable from itself.
        let t = Transitions::from_fn(4, 2, |s, a, row| match (s, a) {
            (3, _) => row.push((3, 1.0)),
            (_, 0) => row.push((s.saturating_sub(1) as u32, 1.0)),
            (_, _) => row.push(((s + 1).min(2) as u32, 1.0)),
        })
        .unwrap();
        let mdp = Mdp::new(0.5, t).unwrap();
        let reward = [-1.0, -1.0, 2.0, 0.0];
        let vi = goal_soft_values(&mdp, &reward, 2, 1e-13, 10_000).unwrap();
        assert!(vi.converged);
        assert_eq!(vi.values[3], f64::NEG_INFINITY);
        // V(1) = log(e^{r(2)} + e^{r(0) + gamma V(0)}), V(0) = log(e^{r(0) + gamma V(0)} +
        // e^{r(1) + gamma V(1)}): check the fixed point.
        let (v0, v1) = (vi.values[0], vi.values[1]);
        let lse = |a: f64, b: f64| a.max(b) + (-(a - b).abs()).exp().ln_1p();
        assert!((v1 - lse(2.0, -1.0 + 0.5 * v0)).abs() < 1e-10);
        assert!((v0 - lse(-1.0 + 0.5 * v0, -1.0 + 0.5 * v1)).abs() < 1e-10);
        let lp = goal_log_policy(&mdp, &reward, &vi.values, 2).unwrap();
        assert!(
            lp[6..].iter().all(|&l| l == f64::NEG_INFINITY),
            "no route from 3"
        );
        assert!(
            lp[4..6].iter().all(|&l| l == f64::NEG_INFINITY),
            "the goal's row"
        );
    }

    #[test]
    fn the_absorbing_policy_heads_for_a_rewarding_goal() {
        let mdp = chain();
        let reward = [-1.0, -1.0, -1.0, 0.0];
        let vi = goal_value_iteration(&mdp, &reward, 3, Backup::LogSumExp, 1e-12, 10_000).unwrap();
        let lp = absorbing_log_policy(&mdp, &reward, &vi.values, 3).unwrap();
        for s in 0..3 {
            let total: f64 = lp[2 * s..2 * s + 2].iter().map(|l| l.exp()).sum();
            assert!((total - 1.0).abs() < 1e-12, "state {s}: {total}");
            assert!(lp[2 * s + 1] > lp[2 * s], "state {s} heads for the goal");
        }
        assert!(lp[6..].iter().all(|&l| l == f64::NEG_INFINITY));
        assert!(absorbing_log_policy(&mdp, &reward, &vi.values, 9).is_err());
    }

    #[test]
    fn bad_input_is_an_error() {
        let mdp = chain();
        assert!(goal_value_iteration(&mdp, &[0.0; 4], 4, Backup::Max, 1e-9, 10).is_err());
        assert!(goal_value_iteration(&mdp, &[0.0; 3], 0, Backup::Max, 1e-9, 10).is_err());
        assert!(goal_soft_values(&mdp, &[0.0; 4], 4, 1e-9, 10).is_err());
        assert!(goal_log_policy(&mdp, &[0.0; 4], &[0.0; 2], 0).is_err());
    }
}
