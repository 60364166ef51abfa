//! Motion models: the log-likelihood log p(a|s) of observed pairs (docs/method.md, "Backups and motion models").

use burn::tensor::activation::log_softmax;
use burn::tensor::{Int, Tensor};
use fairl_mdp::MotionModel;

use crate::backup::{log_sum_exp, log_sum_exp3};
use crate::mask::{fill, ActionMask};
use crate::successors::expected_successor_values;

/// log p(a|s) of each observed pair: `[batch]`.
///
/// - `succ_values`: f on the successors of each distinct state, `[rows, actions, k]`;
/// - `probs` / `log_probs`: P(s'|s,a) and its log (padding: 0 / [`crate::batch::LOG_ZERO`]);
/// - `pair_rows`: the row of each pair's state, `[batch]`;
/// - `actions`: the observed action of each pair, `[batch, 1]`;
/// - `mask`: the unavailable actions of the rows, which get probability exactly 0 (log p of
///   about [`crate::mask::MASKED`]) and take no share of the others' (`None`: every action of
///   every row is available).
pub fn log_likelihood(
    motion: MotionModel,
    succ_values: Tensor<3>,
    probs: Tensor<3>,
    log_probs: impl FnOnce() -> Tensor<3>,
    pair_rows: Tensor<1, Int>,
    actions: Tensor<2, Int>,
    mask: Option<&ActionMask>,
) -> Tensor<1> {
    let log_p = match motion {
        MotionModel::BoltzmannQ { confidence } => {
            let q = expected_successor_values(succ_values, probs);
            log_softmax(fill(q.mul_scalar(confidence), mask), 1)
        }
        MotionModel::NoisyBoltzmannQ { confidence, noise } => {
            let q = expected_successor_values(succ_values, probs);
            let actions = q.dims()[1];
            let boltzmann =
                log_softmax(fill(q.mul_scalar(confidence), mask), 1).add_scalar((1.0 - noise).ln());
            if noise == 0.0 {
                boltzmann
            } else if let Some(mask) = mask {
                // As below, with the uniform share noise / n of the n available actions of each
                // row (and none for the unavailable ones).
                let uniform = mask.log_uniform(noise, &boltzmann.device());
                let m = boltzmann.clone().max_pair(uniform.clone());
                let sum = (boltzmann - m.clone()).exp() + (uniform - m.clone()).exp();
                m + sum.log()
            } else {
                // log((1 - noise) p + noise / A) = log(exp(a) + exp(c)), shifted by m = max(a, c)
                // so that neither exponential overflows.
                let uniform = (noise / actions as f64).ln();
                let m = boltzmann.clone().clamp_min(uniform);
                let sum = (boltzmann - m.clone()).exp() + m.clone().neg().add_scalar(uniform).exp();
                m + sum.log()
            }
        }
        MotionModel::MaxEntReward => {
            let q = fill(expected_successor_values(succ_values, probs), mask);
            let v = log_sum_exp(q.clone(), 1).unsqueeze_dim::<2>(1);
            q - v
        }
        MotionModel::LmdpValue => {
            // log sum_s' P(s'|s,a) exp f(s'), then normalised over actions, all in log space.
            let log_z = fill(log_sum_exp3(succ_values + log_probs()), mask);
            let norm = log_sum_exp(log_z.clone(), 1).unsqueeze_dim::<2>(1);
            log_z - norm
        }
    };
    // Normalised once per distinct state, then picked per pair.
    log_p
        .select(0, pair_rows)
        .gather(1, actions)
        .squeeze_dim::<1>(1)
}
