//! Planning on a known MDP: value iteration with any backup operator, policy evaluation, and
//! the greedy and Boltzmann policies of a Q table.
//!
//! The reward is on states and collected on arrival, so
//! `Q(s, a) = sum_s' P(s'|s,a) (r(s') + gamma V(s'))` and `V(s) = backup_a Q(s, a)`.
//!
//! Both solvers sweep the states in place (Gauss-Seidel), alternating the sweep direction. They
//! converge to the same fixed point as synchronous (Jacobi) iteration, need one value vector less,
//! and carry information across the whole grid in a couple of sweeps instead of one cell per
//! sweep; on a 1000 x 1000 grid with a single goal the latter would leave far cells at exactly 0
//! (and their greedy action arbitrary) long after the residual is below any tolerance. Each sweep
//! costs O(S x A x successors) and allocates nothing beyond a per-state Q buffer.
//!
//! Variable action sets (the docs of [`crate::mdp`]): every backup and policy runs over the
//! available actions of a state only, so a backup over one available action is that action's
//! Q, and a state with none ends the episode (V = 0, like a terminal state). Q tables keep the
//! S x A layout with `f64::NEG_INFINITY` for an unavailable pair, which no greedy policy
//! chooses and no Boltzmann policy gives probability. On a fully-available MDP every result
//! has the same bits as before availability existed (`tests/same_bits.rs`).

use crate::mdp::Mdp;
use crate::operators::Backup;

/// The result of [`value_iteration`] or [`policy_evaluation`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValueIteration {
    /// V(s), one per state.
    pub values: Vec<f64>,
    /// Number of sweeps done.
    pub iterations: usize,
    /// Largest change of any V(s) in the last sweep (sup norm); infinite when no sweep ran. For a
    /// gamma-contraction, the distance to the fixed point is at most
    /// `gamma / (1 - gamma) * residual`.
    pub residual: f64,
    /// Whether `residual <= tolerance` was reached within the iteration cap.
    pub converged: bool,
}

/// A policy to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Policy<'a> {
    /// One action per state.
    Deterministic(&'a [u32]),
    /// Row-major S x A action probabilities.
    Stochastic(&'a [f64]),
}

/// How a sweep turns one state's action values into its value.
#[derive(Clone, Copy)]
enum Rule<'a> {
    Backup(Backup),
    Policy(Policy<'a>),
}

/// Value iteration: iterates `V(s) = backup_a sum_s' P(s'|s,a) (r(s') + gamma V(s'))` from V = 0
/// until the sup-norm change of a sweep is at most `tolerance` or `max_iterations` sweeps ran.
/// Terminal states ([`Mdp::terminal`]) keep V = 0.
///
/// Computed in f64. Sweeps stop early when the values stop being finite (a diverging `pnorm`
/// with `gamma * A^(1/k) >= 1`); `converged` is then false.
///
/// # Panics
/// If `reward.len()` is not the number of states.
pub fn value_iteration(
    mdp: &Mdp,
    reward: &[f64],
    backup: Backup,
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    solve(
        mdp,
        reward,
        None,
        Rule::Backup(backup),
        tolerance,
        max_iterations,
    )
}

/// [`value_iteration`] started from `initial` `[states]` instead of V = 0: a warm start from the
/// values of a nearby reward (an optimiser's previous step) needs a few sweeps instead of the
/// `log(tolerance) / log(gamma)` from scratch. The fixed point is the same.
///
/// # Panics
/// If `reward` or `initial` is not one value per state.
pub fn value_iteration_from(
    mdp: &Mdp,
    reward: &[f64],
    initial: &[f64],
    backup: Backup,
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    assert_eq!(
        initial.len(),
        mdp.states(),
        "initial needs one value per state"
    );
    let rule = Rule::Backup(backup);
    solve(mdp, reward, Some(initial), rule, tolerance, max_iterations)
}

/// Evaluates a fixed policy under `reward`:
/// `V(s) = sum_a pi(a|s) sum_s' P(s'|s,a) (r(s') + gamma V(s'))`, iterated like
/// [`value_iteration`].
///
/// # Panics
/// If `reward` or the policy has the wrong length, a deterministic action is out of range, or
/// the policy chooses (gives probability to) an unavailable action in a state where the episode
/// goes on.
pub fn policy_evaluation(
    mdp: &Mdp,
    reward: &[f64],
    policy: Policy,
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    let (states, actions) = (mdp.states(), mdp.actions());
    match policy {
        Policy::Deterministic(p) => {
            assert_eq!(
                p.len(),
                states,
                "deterministic policy needs one action per state"
            );
            assert!(
                p.iter().all(|&a| (a as usize) < actions),
                "policy action out of range"
            );
        }
        Policy::Stochastic(p) => {
            assert_eq!(
                p.len(),
                states * actions,
                "stochastic policy needs S x A probabilities"
            )
        }
    }
    check_available(mdp, policy);
    solve(
        mdp,
        reward,
        None,
        Rule::Policy(policy),
        tolerance,
        max_iterations,
    )
}

/// Panics where `policy` uses an unavailable action of a state whose episode goes on (where it
/// ends, the policy is never read).
fn check_available(mdp: &Mdp, policy: Policy) {
    let t = &mdp.transitions;
    let Some(ends) = mdp.episode_ends().filter(|_| !t.all_available()) else {
        return;
    };
    let actions = t.actions();
    for s in (0..t.states()).filter(|&s| !ends[s]) {
        let bad = match policy {
            Policy::Deterministic(p) => (!t.available(s, p[s] as usize)).then_some(p[s] as usize),
            Policy::Stochastic(p) => {
                (0..actions).find(|&a| p[s * actions + a] != 0.0 && !t.available(s, a))
            }
        };
        if let Some(a) = bad {
            panic!("the policy uses action {a} in state {s}, where it is not available");
        }
    }
}

fn solve(
    mdp: &Mdp,
    reward: &[f64],
    initial: Option<&[f64]>,
    rule: Rule,
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    let ends = mdp.episode_ends();
    solve_with_ends(
        mdp,
        reward,
        initial,
        rule,
        ends.as_deref(),
        tolerance,
        max_iterations,
    )
}

/// [`value_iteration`] with the states where an episode ends given (`None`: nowhere), rather
/// than the MDP's own: planning toward a destination ([`crate::planning_goals`]) adds the goal.
pub(crate) fn backup_with_ends(
    mdp: &Mdp,
    reward: &[f64],
    backup: Backup,
    ends: &[bool],
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    let rule = Rule::Backup(backup);
    solve_with_ends(
        mdp,
        reward,
        None,
        rule,
        Some(ends),
        tolerance,
        max_iterations,
    )
}

/// [`policy_evaluation`] of a deterministic policy with the episode ends given, as
/// [`backup_with_ends`]: `policy` is read only where the episode goes on.
pub(crate) fn evaluate_with_ends(
    mdp: &Mdp,
    reward: &[f64],
    policy: &[u32],
    ends: &[bool],
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    let rule = Rule::Policy(Policy::Deterministic(policy));
    solve_with_ends(
        mdp,
        reward,
        None,
        rule,
        Some(ends),
        tolerance,
        max_iterations,
    )
}

#[allow(clippy::too_many_arguments)] // solve's six, and the episode ends.
fn solve_with_ends(
    mdp: &Mdp,
    reward: &[f64],
    initial: Option<&[f64]>,
    rule: Rule,
    terminal: Option<&[bool]>,
    tolerance: f64,
    max_iterations: usize,
) -> ValueIteration {
    let t = &mdp.transitions;
    let (states, actions, gamma) = (t.states(), t.actions(), mdp.gamma);
    assert_eq!(reward.len(), states, "reward needs one value per state");
    let (offsets, next, probs) = (t.offsets(), t.next_states(), t.probs());
    let mut values = initial.map_or_else(|| vec![0.0; states], <[f64]>::to_vec);
    // target[s] = r(s) + gamma V(s): what arriving in s is worth, kept in step with `values` so
    // that the inner loop reads one array.
    let mut target: Vec<f64> = reward
        .iter()
        .zip(&values)
        .map(|(&r, &v)| r + gamma * v)
        .collect();
    // An episode ends on arriving in a terminal state or a dead end (`terminal`): its value is
    // 0 (and what arriving there is worth, its reward alone).
    // Read once: the per-row test below is then a well-predicted branch on a constant.
    let all_available = t.all_available();
    if let Some(mask) = terminal {
        for (s, _) in mask.iter().enumerate().filter(|(_, &t)| t) {
            values[s] = 0.0;
            target[s] = reward[s];
        }
    }
    let mut q = Vec::with_capacity(actions);
    let available = |row: usize| all_available || offsets[row] < offsets[row + 1];
    let expect = |row: usize, target: &[f64]| -> f64 {
        let r = offsets[row]..offsets[row + 1];
        next[r.clone()]
            .iter()
            .zip(&probs[r])
            .map(|(&n, &p)| p as f64 * target[n as usize])
            .sum()
    };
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
            if terminal.is_some_and(|m| m[s]) {
                continue;
            }
            let base = s * actions;
            let v = match rule {
                Rule::Backup(backup) => {
                    // The available actions' Q only, in action order: with all of them available
                    // this is the same slice, and so the same bits, as before issue #34.
                    q.clear();
                    q.extend(
                        (base..base + actions)
                            .filter(|&row| available(row))
                            .map(|row| expect(row, &target)),
                    );
                    backup.apply(&q)
                }
                Rule::Policy(Policy::Deterministic(p)) => expect(base + p[s] as usize, &target),
                Rule::Policy(Policy::Stochastic(p)) => (0..actions)
                    .filter(|&a| p[base + a] != 0.0)
                    .map(|a| p[base + a] * expect(base + a, &target))
                    .sum(),
            };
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

/// The Q table of `values` under `reward`: row-major S x A,
/// `Q(s, a) = sum_s' P(s'|s,a) (r(s') + gamma V(s'))`, and `f64::NEG_INFINITY` where `a` is
/// not available in `s`.
pub fn q_values(mdp: &Mdp, reward: &[f64], values: &[f64]) -> Vec<f64> {
    let target = arrival_values(mdp, reward, values);
    let (states, actions) = (mdp.states(), mdp.actions());
    let mut q = Vec::with_capacity(states * actions);
    for s in 0..states {
        for a in 0..actions {
            q.push(q_entry(mdp, s, a, &target));
        }
    }
    q
}

/// One entry of the Q table: -inf for an unavailable pair (the module docs).
#[inline]
fn q_entry(mdp: &Mdp, s: usize, a: usize, target: &[f64]) -> f64 {
    let t = &mdp.transitions;
    if t.all_available() || t.available(s, a) {
        t.expect(s, a, target)
    } else {
        f64::NEG_INFINITY
    }
}

/// The first maximiser of each row of a row-major Q table with `actions` columns (NaN entries
/// never win, nor do the -inf of unavailable actions unless the whole row is -inf: a state
/// with no available action, which ends the episode, gets action 0).
pub fn greedy_policy(q: &[f64], actions: usize) -> Vec<u32> {
    q.chunks_exact(actions)
        .map(|row| argmax(row) as u32)
        .collect()
}

/// The greedy policy of `values` under `reward` without materialising the S x A Q table (the
/// same actions as `greedy_policy(&q_values(..), A)`).
pub fn greedy_policy_from_values(mdp: &Mdp, reward: &[f64], values: &[f64]) -> Vec<u32> {
    let target = arrival_values(mdp, reward, values);
    let mut q = vec![0.0; mdp.actions()];
    (0..mdp.states())
        .map(|s| {
            for (a, qa) in q.iter_mut().enumerate() {
                *qa = q_entry(mdp, s, a, &target);
            }
            argmax(&q) as u32
        })
        .collect()
}

/// Boltzmann (softmax) policy `pi(a|s) ∝ exp(beta Q(s, a))`, row-major S x A, computed with the
/// row maximum subtracted so that large `beta Q` never overflows. `beta = 0` gives the uniform
/// policy over the available actions. An entry of -inf (an unavailable action, [`q_values`])
/// gets probability exactly 0 whatever `beta`, and a row of -inf only (a state with no
/// available action) gets all zeros.
pub fn boltzmann_policy(q: &[f64], actions: usize, beta: f64) -> Vec<f64> {
    // Tested apart from `beta * v`, because 0 * -inf is NaN.
    let unavailable = |v: f64| v == f64::NEG_INFINITY;
    let mut out = Vec::with_capacity(q.len());
    for row in q.chunks_exact(actions) {
        let m = row
            .iter()
            .filter(|&&v| !unavailable(v))
            .map(|&v| beta * v)
            .fold(f64::NEG_INFINITY, f64::max);
        let start = out.len();
        out.extend(row.iter().map(|&v| {
            if unavailable(v) {
                0.0
            } else {
                (beta * v - m).exp()
            }
        }));
        let z: f64 = out[start..].iter().sum();
        // z is 0 only for a row without available actions (and NaN stays NaN, as before).
        if z != 0.0 {
            out[start..].iter_mut().for_each(|p| *p /= z);
        }
    }
    out
}

/// r(s) + gamma V(s) for every state.
fn arrival_values(mdp: &Mdp, reward: &[f64], values: &[f64]) -> Vec<f64> {
    assert_eq!(
        reward.len(),
        mdp.states(),
        "reward needs one value per state"
    );
    assert_eq!(
        values.len(),
        mdp.states(),
        "values need one value per state"
    );
    reward
        .iter()
        .zip(values)
        .map(|(&r, &v)| r + mdp.gamma * v)
        .collect()
}

fn argmax(row: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in row.iter().enumerate() {
        if v > row[best] || (row[best].is_nan() && !v.is_nan()) {
            best = i;
        }
    }
    best
}
