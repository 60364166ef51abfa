//! Bellman backup operators as tensor functions: V = backup_a Q (docs/method.md, "Backups and motion models").
//!
//! They mirror [`fairl_mdp::Backup::apply`] exactly (including the p-norm guard), so the planner
//! of the mdp crate and these graphs agree on V for every operator.

use burn::tensor::Tensor;
use fairl_mdp::Backup;

/// `q`: `[n, actions]` -> V `[n]`.
pub fn backup(q: Tensor<2>, op: Backup) -> Tensor<1> {
    match op {
        Backup::Max => q.max_dim(1).squeeze_dim::<1>(1),
        Backup::LogSumExp => log_sum_exp(q, 1),
        Backup::GSoft { k } => log_sum_exp(q.mul_scalar(k), 1).div_scalar(k),
        Backup::PNorm { k } => pnorm(q, k),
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
/// shifted so it becomes 1, normed, and shifted back; computed as `m (sum (x/m)^k)^(1/k)`.
fn pnorm(q: Tensor<2>, k: f64) -> Tensor<1> {
    // c = min(0, min_a q - 1): zero (the plain p-norm) when every entry is at least 1.
    let shift = q.clone().min_dim(1).sub_scalar(1.0).clamp_max(0.0);
    let x = q - shift.clone();
    // x >= 1 everywhere, so m >= 1 and the ratios lie in (0, 1]: no overflow for large k.
    let m = x.clone().detach().max_dim(1);
    let norm = (x / m.clone())
        .powf_scalar(k)
        .sum_dim(1)
        .powf_scalar(1.0 / k)
        * m;
    (norm + shift).squeeze_dim::<1>(1)
}
