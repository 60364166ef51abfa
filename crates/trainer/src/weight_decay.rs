//! `train.weight_decay_pairs`: weight decay as a prior over a fixed number of pairs.
//!
//! Every method's loss is a mean over its training pairs (FAIRL's NLL per pair, MaxEnt's
//! feature-expectation gap per trajectory step), and `train.weight_decay` adds an L2 penalty of
//! fixed weight beside it. Against the summed likelihood of N pairs that penalty weighs N times
//! `weight_decay`: the more data, the stronger the prior, the opposite of a posterior. With
//! `weight_decay_pairs = P` the penalty is `weight_decay * P / N` on a training set of N > P
//! pairs, so it weighs what it weighs at P pairs against every N from there; at N <= P it is
//! `weight_decay` unchanged (a rule by the dataset's size: the datasets the default was tuned on
//! keep their penalty). Tuning round 17 (docs/results.md). With `train.weight_decay_rule =
//! "every-size"` the penalty is `weight_decay * P / N` at every N, stronger below P: one prior
//! whatever the dataset's size (tuning round 18, few demonstrations). `irl.consistency_pairs`
//! applies the same reading to the split heads' consistency penalty, below its reference only
//! ([`below`]).

use crate::config::WeightDecayRule;

/// The L2 penalty for a training set of `train_pairs` pairs: `weight_decay`, scaled by
/// `reference_pairs / train_pairs` when `reference_pairs` (0: never) is smaller, or at every size
/// under [`WeightDecayRule::EverySize`].
pub fn scaled(
    weight_decay: f64,
    reference_pairs: usize,
    rule: WeightDecayRule,
    train_pairs: usize,
) -> f64 {
    let scales = match rule {
        WeightDecayRule::PastPairs => train_pairs > reference_pairs,
        WeightDecayRule::EverySize => train_pairs > 0,
    };
    if reference_pairs == 0 || !scales {
        weight_decay
    } else {
        weight_decay * reference_pairs as f64 / train_pairs as f64
    }
}

/// The weight `weight` of a prior over `reference_pairs` pairs on a training set of
/// `train_pairs`: scaled by `reference_pairs / train_pairs` below the reference (0: never), and
/// `weight` from there (`irl.consistency_pairs`).
pub fn below(weight: f64, reference_pairs: usize, train_pairs: usize) -> f64 {
    if train_pairs == 0 || train_pairs >= reference_pairs {
        weight
    } else {
        weight * reference_pairs as f64 / train_pairs as f64
    }
}

#[cfg(test)]
mod tests {
    use super::{below, scaled};

    #[test]
    fn below_the_reference_the_weight_grows_as_one_over_the_pairs() {
        assert_eq!(below(0.3, 0, 16), 0.3);
        assert_eq!(below(0.3, 160, 160), 0.3);
        assert_eq!(below(0.3, 160, 1600), 0.3);
        assert!((below(0.3, 160, 16) - 3.0).abs() < 1e-12);
    }
    use crate::config::WeightDecayRule::{EverySize, PastPairs};

    #[test]
    fn the_penalty_falls_as_one_over_the_pairs_past_the_reference() {
        assert_eq!(scaled(0.01, 0, PastPairs, 100_000), 0.01);
        assert_eq!(scaled(0.01, 1600, PastPairs, 1600), 0.01);
        assert_eq!(scaled(0.01, 1600, PastPairs, 160), 0.01);
        assert!((scaled(0.01, 1600, PastPairs, 6400) - 0.0025).abs() < 1e-15);
        assert!((scaled(0.01, 1600, PastPairs, 16_000) - 0.001).abs() < 1e-15);
    }

    #[test]
    fn every_size_scales_below_the_reference_too() {
        assert_eq!(scaled(0.01, 0, EverySize, 16), 0.01);
        assert!((scaled(0.01, 1600, EverySize, 16) - 1.0).abs() < 1e-15);
        assert_eq!(scaled(0.01, 1600, EverySize, 1600), 0.01);
        assert!((scaled(0.01, 1600, EverySize, 6400) - 0.0025).abs() < 1e-15);
    }
}
