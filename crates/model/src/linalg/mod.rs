//! The Cholesky factorisation of a small augmented matrix and the back substitution with its
//! factor, each as one backend extension op with an analytic backward pass: one autodiff node
//! each, where the op-by-op recurrence of [`crate::vr::cholesky`] builds m small nodes.
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! use fairl_model::linalg::{cholesky_fused, solve_lower_transposed_fused};
//! let device = Device::flex();
//! let a = Tensor::<2>::from_floats([[4.0, 0.0], [2.0, 5.0], [6.0, 1.0]], &device); // [A; b']
//! let f = cholesky_fused(a, 1e-9); // [[2, 0], [1, 2], [3, -1]]: L on top, b' L^-T below
//! let lower = f.slice([0..2, 0..2]);
//! let x = solve_lower_transposed_fused(lower, Tensor::<2>::from_floats([[3.0], [-2.0]], &device));
//! // L' x = [3, -2]: x = [2, -1].
//! assert_eq!(x.into_data().to_vec::<f32>().unwrap(), [2.0, -1.0]);
//! ```
//!
//! Why: the sparse GP's kernel matrix is m x m with m = 32 or 64, and a FAIRL step factorises it
//! three times and back-substitutes twice. Written as burn tensor ops (a slice, a matrix-vector
//! product and a slice assignment per column), that is about 5m tiny ops forward and as many
//! backward, each costing far more in dispatch and allocation than in arithmetic. Here each is a
//! loop on the host over the m^2 (or m^3 / 6) scalars: the input is read back, computed on in f64,
//! and written in the input's float type.
//!
//! The forward passes are the op recurrence's (the same floored pivots: a squared pivot below
//! `floor` is replaced by it, as `clamp_min` does); the backward passes are the adjoints of those
//! loops (Murray 2016, "Differentiation of the Cholesky decomposition", the unblocked reverse
//! sweeps), so the gradients are those autodiff gives through the recurrence, up to rounding: the
//! gradient at the augmented matrix is zero above the diagonal of its top block (the forward never
//! reads there), and a floored pivot passes none to the residual it replaced. Tested against the
//! recurrence and finite differences (`crates/model/tests/cholesky_fused.rs`).
//!
//! Backends: flex and ndarray (host loops are the natural form there: the data are in memory).
//! [`fused_supported`] says whether a device has them; [`crate::vr::cholesky`] falls back to the op
//! recurrence on the others (wgpu, CUDA), where a read-back per factorisation would stall the
//! device.

// NdArray is deprecated in burn but still selectable with `[backend] device = "ndarray"`.
#![allow(deprecated)]

mod autodiff;
mod host;

use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, Dispatch};
use burn::tensor::{Device, Tensor};

/// The fused factorisation and triangular solve, and their backward passes, per backend. The
/// default bodies compute on the host (see the module documentation).
#[backend_extension(Flex, NdArray, Autodiff)]
pub trait CholeskyOps: Backend {
    /// The augmented Cholesky factor: `a` `[m + r, m]` is `[A; B]` with A symmetric positive
    /// definite (its lower triangle is read) -> `[m + r, m]`, `[L; B L^-T]` with L L' = A, L
    /// lower-triangular, each squared pivot floored at `floor`.
    fn cholesky_fused(a: FloatTensor<Self>, floor: f64) -> FloatTensor<Self> {
        let a = host::read::<Self>(a);
        let f = host::factor(&a.values, a.rows, a.cols, floor);
        host::write::<Self>(f, [a.rows, a.cols], a.dtype, &a.device)
    }

    /// The gradient at `a` from the factor `factor` = [`CholeskyOps::cholesky_fused`]`(a, floor)`
    /// and the gradient `grad` at it: `[m + r, m]`.
    fn cholesky_fused_backward(
        a: FloatTensor<Self>,
        factor: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        floor: f64,
    ) -> FloatTensor<Self> {
        let (a, f, g) = (
            host::read::<Self>(a),
            host::read::<Self>(factor),
            host::read::<Self>(grad),
        );
        let ga = host::factor_backward(&a.values, &f.values, &g.values, a.rows, a.cols, floor);
        host::write::<Self>(ga, [a.rows, a.cols], g.dtype, &g.device)
    }

    /// X = L^-T B by back substitution: `lower` L `[m, m]` (its lower triangle is read), `rhs` B
    /// `[m, r]` -> `[m, r]`.
    fn solve_lower_transposed_fused(
        lower: FloatTensor<Self>,
        rhs: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let (l, b) = (host::read::<Self>(lower), host::read::<Self>(rhs));
        let x = host::solve_lt(&l.values, &b.values, b.rows, b.cols);
        host::write::<Self>(x, [b.rows, b.cols], b.dtype, &b.device)
    }

    /// The gradient at B of X = L^-T B from the gradient `grad` at X: L^-1 `grad`, `[m, r]`.
    fn solve_lower_transposed_rhs_grad(
        lower: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let (l, g) = (host::read::<Self>(lower), host::read::<Self>(grad));
        let y = host::solve_l(&l.values, &g.values, g.rows, g.cols);
        host::write::<Self>(y, [g.rows, g.cols], g.dtype, &g.device)
    }

    /// The gradient at L of X = L^-T B from X `x` and the gradient `grad_rhs` at B (both
    /// `[m, r]`): `-tril(X grad_rhs^T)`, `[m, m]`.
    fn solve_lower_transposed_lower_grad(
        x: FloatTensor<Self>,
        grad_rhs: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let (x, g) = (host::read::<Self>(x), host::read::<Self>(grad_rhs));
        let gl = host::solve_lt_lower_grad(&x.values, &g.values, x.rows, x.cols);
        host::write::<Self>(gl, [x.rows, x.rows], g.dtype, &g.device)
    }
}

impl CholeskyOps for burn::backend::Flex {}

impl CholeskyOps for burn::backend::NdArray {}

/// Whether `device` (with or without autodiff) runs the fused ops: flex and ndarray.
pub fn fused_supported(device: &Device) -> bool {
    let inner = device.clone().without_autodiff();
    inner == Device::flex() || inner == Device::ndarray()
}

/// The augmented Cholesky factor of `a` `[m + r, m]` (`[A; B]`, A symmetric positive definite,
/// read in its lower triangle) as one differentiable op: `[L; B L^-T]`, `[m + r, m]`, each squared
/// pivot floored at `floor`. On a device without the fused ops ([`fused_supported`]) it panics;
/// [`crate::vr::cholesky::cholesky_augmented_by`] chooses for the caller.
pub fn cholesky_fused(a: Tensor<2>, floor: f64) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as CholeskyOps>::cholesky_fused(
        a.into_dispatch(),
        floor,
    ))
}

/// X = L^-T B as one differentiable op: `lower` L `[m, m]` (its lower triangle is read), `rhs` B
/// `[m, r]` -> `[m, r]`. On a device without the fused ops ([`fused_supported`]) it panics;
/// [`crate::vr::cholesky::solve_lower_transposed_by`] chooses for the caller.
pub fn solve_lower_transposed_fused(lower: Tensor<2>, rhs: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as CholeskyOps>::solve_lower_transposed_fused(
        lower.into_dispatch(),
        rhs.into_dispatch(),
    ))
}
