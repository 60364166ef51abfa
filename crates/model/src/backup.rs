//! Bellman backup operators as tensor functions: V = backup_a Q (docs/method.md, "Backups and motion models").
//!
//! They mirror [`fairl_mdp::Backup::apply`] exactly (including the p-norm guard), so the planner
//! of the mdp crate and these graphs agree on V for every operator. With an [`ActionMask`] they
//! back up the available actions of each row only, as the planner does with its -inf entries
//! ([`crate::mask`]).

use burn::tensor::{Bool, Tensor};
use fairl_mdp::Backup;

use crate::mask::{fill, ActionMask, MASKED};

/// `q`: `[n, actions]` -> V `[n]`.
pub fn backup(q: Tensor<2>, op: Backup) -> Tensor<1> {
    masked_backup(q, op, None)
}

/// [`backup`] over the available actions of each row of `q` (`[n, actions]`) when `mask` marks
/// unavailable ones: V `[n]`. Masked entries get no gradient. Without a mask, [`backup`] itself.
pub fn masked_backup(q: Tensor<2>, op: Backup, mask: Option<&ActionMask>) -> Tensor<1> {
    match op {
        Backup::Max => fill(q, mask).max_dim(1).squeeze_dim::<1>(1),
        Backup::LogSumExp => log_sum_exp(fill(q, mask), 1),
        // Masked after the scaling, so that a large k cannot push MASKED to -inf.
        Backup::GSoft { k } => log_sum_exp(fill(q.mul_scalar(k), mask), 1).div_scalar(k),
        Backup::PNorm { k } => pnorm(q, k, mask.map(|m| &m.unavailable)),
    }
}

/// log sum exp over `dim` of a rank-2 tensor, stabilised by the detached maximum: `[n, m]` -> `[n]`
/// (dim 1) or `[m]` (dim 0).
pub fn log_sum_exp(x: Tensor<2>, dim: usize) -> Tensor<1> {
    let max = x.clone().detach().max_dim(dim);
    let lse = (x - max.clone()).exp().sum_dim(dim).log() + max;
    lse.squeeze_dim::<1>(dim)
}

/// log sum exp over the last dim of a rank-3 tensor: `[n, a, k]` -> `[n, a]`.
pub fn log_sum_exp3(x: Tensor<3>) -> Tensor<2> {
    let max = x.clone().detach().max_dim(2);
    ((x - max.clone()).exp().sum_dim(2).log() + max).squeeze_dim::<2>(2)
}

/// The guarded p-norm of [`fairl_mdp::operators::pnorm`]: rows whose smallest entry is below 1 are
/// shifted so it becomes 1, normed, and shifted back; computed as `m (sum (x/m)^k)^(1/k)`. The
/// `unavailable` entries (`true`) are left out of the shift and the sum.
fn pnorm(q: Tensor<2>, k: f64, unavailable: Option<&Tensor<2, Bool>>) -> Tensor<1> {
    // c = min(0, min_a q - 1): zero (the plain p-norm) when every entry is at least 1.
    let lowest = match unavailable {
        Some(u) => q.clone().mask_fill(u.clone(), -MASKED).min_dim(1),
        None => q.clone().min_dim(1),
    };
    let shift = lowest.sub_scalar(1.0).clamp_max(0.0);
    let mut x = q - shift.clone();
    if let Some(u) = unavailable {
        // 0 adds nothing to the sum of (x/m)^k (k >= 1), and never wins the maximum m >= 1.
        x = x.mask_fill(u.clone(), 0.0);
    }
    // x >= 1 everywhere, so m >= 1 and the ratios lie in (0, 1]: no overflow for large k.
    let m = x.clone().detach().max_dim(1);
    let norm = (x / m.clone())
        .powf_scalar(k)
        .sum_dim(1)
        .powf_scalar(1.0 / k)
        * m;
    (norm + shift).squeeze_dim::<1>(1)
}
