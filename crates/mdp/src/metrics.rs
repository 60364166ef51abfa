//! Evaluation metrics (docs/method.md, "Metrics"): Pearson correlation and expected value difference.

use crate::mdp::Mdp;
use crate::operators::Backup;
use crate::planning::{greedy_policy_from_values, policy_evaluation, value_iteration, Policy};

/// Convergence tolerance (sup norm) of the planning inside [`expected_value_difference`].
pub const EVD_TOLERANCE: f64 = 1e-8;

/// Iteration cap of the planning inside [`expected_value_difference`].
pub const EVD_MAX_ITERATIONS: usize = 10_000;

/// Pearson correlation of two equally long vectors, computed in two passes in f64.
///
/// Returns 0.0 when either vector is constant (including when it has fewer than two entries),
/// where the correlation is undefined: a learned reward that does not vary carries no
/// information about the true one. NaN inputs give NaN. The result is clamped to [-1, 1].
///
/// # Panics
/// If the lengths differ.
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "pearson needs vectors of equal length");
    if a.len() < 2 {
        return 0.0;
    }
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if saa.is_nan() || sbb.is_nan() || sab.is_nan() {
        return f64::NAN;
    }
    if saa == 0.0 || sbb == 0.0 {
        return 0.0;
    }
    (sab / (saa.sqrt() * sbb.sqrt())).clamp(-1.0, 1.0)
}

/// Expected value difference (docs/method.md, "Metrics"): the mean over uniform start states of
/// `V_true^{pi*}(s) - V_true^{pi_hat}(s)`.
///
/// `pi*` is greedy for max-backup value iteration on `true_reward`, `pi_hat` greedy for
/// max-backup value iteration on `learned_reward` (first maximiser on ties); both are evaluated
/// under the true reward by [`policy_evaluation`]. Planning uses [`EVD_TOLERANCE`] and
/// [`EVD_MAX_ITERATIONS`]. The result is exactly 0 when the two greedy policies agree, and can
/// otherwise be negative only by about the planning tolerance. With variable action sets both
/// policies choose among the available actions only, and a dead end counts as a start state of
/// value 0 under both ([`crate::planning`]).
///
/// # Panics
/// If either reward does not have one value per state.
pub fn expected_value_difference(mdp: &Mdp, true_reward: &[f64], learned_reward: &[f64]) -> f64 {
    assert_eq!(
        learned_reward.len(),
        mdp.states(),
        "learned reward needs one value per state"
    );
    let greedy = |reward: &[f64]| {
        let vi = value_iteration(mdp, reward, Backup::Max, EVD_TOLERANCE, EVD_MAX_ITERATIONS);
        greedy_policy_from_values(mdp, reward, &vi.values)
    };
    let pi_star = greedy(true_reward);
    let pi_hat = greedy(learned_reward);
    if pi_star == pi_hat {
        return 0.0;
    }
    let evaluate = |policy: &[u32]| {
        policy_evaluation(
            mdp,
            true_reward,
            Policy::Deterministic(policy),
            EVD_TOLERANCE,
            EVD_MAX_ITERATIONS,
        )
        .values
    };
    let (v_star, v_hat) = (evaluate(&pi_star), evaluate(&pi_hat));
    v_star.iter().zip(&v_hat).map(|(a, b)| a - b).sum::<f64>() / mdp.states() as f64
}

/// Mean and sample standard deviation (divisor n - 1) of `xs`: `(NaN, NaN)` when empty, a
/// standard deviation of 0 for a single value.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (mean, 0.0);
    }
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}
