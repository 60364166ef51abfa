//! A Cholesky factorisation written as burn tensor ops, so that autodiff differentiates through it.
//!
//! burn 0.22 has no Cholesky factor and no triangular solve (`burn-linalg` offers LU, QR and SVD,
//! none of them with a backward pass), so the factor is computed column by column (the
//! Cholesky-Banachiewicz recurrence): m small steps for an `[m, m]` matrix, each a slice, a
//! matrix-vector product and a division. Every step is an ordinary differentiable op, so the
//! gradient with respect to the matrix (and hence the kernel parameters) is exact up to rounding,
//! with no hand-written backward to get wrong.
//!
//! The factorisation is *augmented*: the matrix `a` may carry extra rows `B` below the
//! symmetric block, and the same recurrence then also yields `B L^-T`, i.e. the forward
//! substitution `L^-1 B'`, for free (the GP uses it for `z = L^-1 f_u`);
//! [`solve_lower_transposed`] is the back substitution `L^-T z`. No inverse is ever formed.
//!
//! [`Factorisation::Fused`] computes the same two things as one op each with an analytic backward
//! pass ([`crate::linalg`]); the functions here are the reference it is tested against, and the
//! default.
//!
//! Cost: the loops only ever touch `[m + r, m]` and `[m, r]` tensors, and the GP keeps r = 1, so a
//! FAIRL step of the split GP costs five loops of m tiny ops (three factorisations, two back
//! substitutions) whatever the batch, where op overhead, not arithmetic, dominates: 12-19 ms per
//! step at m = 32 on two shared CPU cores, against 1.6-1.8 ms with [`Factorisation::Fused`]
//! (docs/method.md, "Cost and stability").

use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::linalg;

/// How the factorisation and the back substitution are computed (`model.gp_factorisation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Factorisation {
    /// The op-by-op recurrences of this module: m small tensor ops each, differentiated by
    /// autodiff (every backend).
    #[default]
    Ops,
    /// One op each with an analytic backward ([`crate::linalg`]): the same factor and gradients up
    /// to rounding, at a fraction of the cost, on flex and ndarray; other devices take the
    /// recurrences.
    Fused,
}

impl Factorisation {
    /// The config spelling: `ops` or `fused`.
    pub fn name(&self) -> &'static str {
        match self {
            Factorisation::Ops => "ops",
            Factorisation::Fused => "fused",
        }
    }

    /// Whether the fused ops run for a tensor on `device`.
    fn fused_on(&self, device: &burn::tensor::Device) -> bool {
        *self == Factorisation::Fused && linalg::fused_supported(device)
    }
}

/// [`cholesky_augmented`] computed as `how` says (the fused op where the device has it).
pub fn cholesky_augmented_by(a: Tensor<2>, floor: f64, how: Factorisation) -> AugmentedFactor {
    if !how.fused_on(&a.device()) {
        return cholesky_augmented(a, floor);
    }
    let [rows, m] = a.dims();
    assert!(
        rows >= m && m > 0,
        "cholesky_augmented: {rows} rows for a {m} x {m} block"
    );
    let full = linalg::cholesky_fused(a, floor);
    let lower = full.clone().slice([0..m, 0..m]);
    let eye = Tensor::<2>::eye(m, &lower.device()).cast(lower.dtype());
    AugmentedFactor {
        diag: (lower.clone() * eye).sum_dim(1).reshape([m]),
        lower,
        extra: (rows > m).then(|| full.slice([m..rows, 0..m])),
    }
}

/// [`solve_lower_transposed`] computed as `how` says (the fused op where the device has it).
pub fn solve_lower_transposed_by(
    lower: &Tensor<2>,
    rhs: Tensor<2>,
    how: Factorisation,
) -> Tensor<2> {
    if !how.fused_on(&rhs.device()) {
        return solve_lower_transposed(lower, rhs);
    }
    let [m, _] = rhs.dims();
    assert_eq!(lower.dims(), [m, m], "solve_lower_transposed: shapes");
    linalg::solve_lower_transposed_fused(lower.clone(), rhs)
}

/// The Cholesky factor of the top `[m, m]` block of an augmented matrix, with the forward
/// substitution of its extra rows.
#[derive(Debug, Clone)]
pub struct AugmentedFactor {
    /// Lower-triangular L with L L' = A (the top block of the input): `[m, m]`.
    pub lower: Tensor<2>,
    /// The diagonal of L: `[m]` (log|A| = 2 sum log diag).
    pub diag: Tensor<1>,
    /// `B L^-T` for the extra rows B of the input: `[r, m]` (row i is `(L^-1 b_i)'`); `None`
    /// when r = 0.
    pub extra: Option<Tensor<2>>,
}

/// Factorises `a` = `[A; B]`, `[m + r, m]`: A `[m, m]` symmetric positive definite on top, r
/// extra rows B below (r may be 0).
///
/// `floor` > 0 is a lower bound on every squared pivot. The caller adds a jitter `j` to the
/// diagonal; in exact arithmetic every pivot of `A` is then at least `j` (the smallest eigenvalue
/// bounds the Schur complements), so clamping at `floor <= j` changes nothing except when rounding
/// makes a pivot of a nearly singular matrix collapse, and there it keeps the factor finite instead
/// of producing NaN. Only the lower triangle of A is read. Runs in the float type of `a`.
pub fn cholesky_augmented(a: Tensor<2>, floor: f64) -> AugmentedFactor {
    let [rows, m] = a.dims();
    assert!(
        rows >= m,
        "cholesky_augmented: {rows} rows for a {m} x {m} block"
    );
    assert!(m > 0, "cholesky_augmented: empty matrix");
    let (device, dtype) = (a.device(), a.dtype());
    // L grows in place (slice_assign), so the columns to the right of j are still zero and the
    // product below may run over the full width instead of a growing concatenation. Entries above
    // the diagonal are never written: exact zeros, whatever rounding leaves in v there.
    let mut full = Tensor::<2>::zeros([rows, m], &device).cast(dtype);
    let mut pivots: Vec<Tensor<2>> = Vec::with_capacity(m);
    for j in 0..m {
        let col = a.clone().slice([0..rows, j..j + 1]);
        // v = a_j - L[:, :j] L[j, :j]': the part of column j not yet explained by earlier columns.
        let v = if j == 0 {
            col
        } else {
            let row_j = full.clone().slice([j..j + 1, 0..m]);
            col - full.clone().matmul(row_j.transpose())
        };
        // The diagonal entry is the (floored) pivot itself, not v_j / pivot, which would differ
        // when clamped.
        let pivot = v.clone().slice([j..j + 1, 0..1]).clamp_min(floor).sqrt();
        full = full.slice_assign([j..j + 1, j..j + 1], pivot.clone());
        if j + 1 < rows {
            let below = v.slice([j + 1..rows, 0..1]) / pivot.clone();
            full = full.slice_assign([j + 1..rows, j..j + 1], below);
        }
        pivots.push(pivot);
    }
    AugmentedFactor {
        lower: full.clone().slice([0..m, 0..m]),
        diag: Tensor::cat(pivots, 0).reshape([m]),
        extra: (rows > m).then(|| full.slice([m..rows, 0..m])),
    }
}

/// `2 sum log diag(L)` = log|A| from the factor's diagonal `[m]`: a scalar `[1]`.
pub fn log_det(diag: Tensor<1>) -> Tensor<1> {
    diag.log().sum().mul_scalar(2.0)
}

/// Solves L' X = B by back substitution, for lower-triangular `lower` L `[m, m]` (a factor from
/// [`cholesky_augmented`]) and `rhs` B `[m, r]`: X `[m, r]`, without forming an inverse.
///
/// Row i is (b_i - sum_{k>i} L_ki x_k) / L_ii, from the last row up: m small differentiable
/// steps, like the factorisation.
pub fn solve_lower_transposed(lower: &Tensor<2>, rhs: Tensor<2>) -> Tensor<2> {
    let [m, r] = rhs.dims();
    assert_eq!(lower.dims(), [m, m], "solve_lower_transposed: shapes");
    // X fills from the bottom; rows not solved yet are zero, so the full column product below
    // sums exactly over the solved rows k > i (and L_ki = 0 above the diagonal anyway).
    let mut x = Tensor::<2>::zeros([m, r], &rhs.device()).cast(rhs.dtype());
    for i in (0..m).rev() {
        let column = lower.clone().slice([0..m, i..i + 1]);
        let done = column.clone().transpose().matmul(x.clone());
        let pivot = column.slice([i..i + 1, 0..1]);
        let row = (rhs.clone().slice([i..i + 1, 0..r]) - done) / pivot;
        x = x.slice_assign([i..i + 1, 0..r], row);
    }
    x
}
