//! The scalar algorithms of the fused factorisation and triangular solve, and their adjoints, in
//! f64 on row-major buffers; and the copies between a backend's tensors and the host.
//!
//! The adjoints are the reverse sweeps of the forward loops themselves (Murray 2016, section 3's
//! unblocked algorithms), not the blocked matrix formula, so that a floored pivot is handled where
//! it arises, exactly as autodiff through the op-by-op recurrence handles it: the clamp passes no
//! gradient to the residual it replaced, and the floored pivot still divides the rest of its column.

use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, TensorMetadata};
use burn::tensor::{DType, TensorData};

/// A 2-D float tensor read back to the host: its values as f64, row-major, and its shape, dtype and
/// device.
pub(crate) struct Host<B: Backend> {
    pub values: Vec<f64>,
    pub rows: usize,
    pub cols: usize,
    pub dtype: DType,
    pub device: B::Device,
}

/// Reads a 2-D float tensor of any backend back to the host (a sync on a device that runs ahead).
pub(crate) fn read<B: Backend>(t: FloatTensor<B>) -> Host<B> {
    let shape = t.shape();
    assert_eq!(shape.num_dims(), 2, "fused factorisation: a 2-D tensor");
    let (rows, cols) = (shape[0], shape[1]);
    let (dtype, device) = (t.dtype(), t.device());
    let data = burn::tensor::read_sync(B::float_into_data(t))
        .expect("fused factorisation: reading a tensor back to the host");
    Host {
        values: data.iter::<f64>().collect(),
        rows,
        cols,
        dtype,
        device,
    }
}

/// A `[rows, cols]` tensor of `dtype` on `device` from f64 values, row-major.
pub(crate) fn write<B: Backend>(
    values: Vec<f64>,
    [rows, cols]: [usize; 2],
    dtype: DType,
    device: &B::Device,
) -> FloatTensor<B> {
    let data = TensorData::new(values, [rows, cols]).convert_dtype(dtype);
    B::float_from_data(data, device)
}

/// `a[i][j] - sum_{k<j} f[i][k] f[j][k]`: the part of entry (i, j) of the augmented matrix not yet
/// explained by the first j columns of the factor (both `[rows, m]`, row-major, width `m`).
fn residual(a: &[f64], f: &[f64], m: usize, i: usize, j: usize) -> f64 {
    let (fi, fj) = (&f[i * m..i * m + j], &f[j * m..j * m + j]);
    a[i * m + j] - fi.iter().zip(fj).map(|(x, y)| x * y).sum::<f64>()
}

/// Whether the squared pivot of column j is floored: its residual is below `floor` (where
/// `clamp_min` replaces it, and passes no gradient).
fn floored(a: &[f64], f: &[f64], m: usize, j: usize, floor: f64) -> bool {
    residual(a, f, m, j, j) < floor
}

/// The Cholesky-Banachiewicz recurrence on `a` `[rows, m]` (the symmetric block on top, read in
/// its lower triangle; extra rows below): the factor `[rows, m]`, L on top (zeros above its
/// diagonal) and `B L^-T` below, each squared pivot floored at `floor`.
pub(crate) fn factor(a: &[f64], rows: usize, m: usize, floor: f64) -> Vec<f64> {
    let mut f = vec![0.0; rows * m];
    for j in 0..m {
        // As `clamp_min`: only a residual below the floor is replaced (a NaN stays NaN).
        let v = residual(a, &f, m, j, j);
        let pivot = if v < floor { floor } else { v }.sqrt();
        f[j * m + j] = pivot;
        for i in j + 1..rows {
            f[i * m + j] = residual(a, &f, m, i, j) / pivot;
        }
    }
    f
}

/// The gradient at `a` `[rows, m]` of a function of the factor `f = factor(a, ..)`, from its
/// gradient `grad` at `f` (entries above L's diagonal are ignored: the factor's zeros there are
/// constants): `[rows, m]`, zero above the diagonal of the top block, as the forward reads.
pub(crate) fn factor_backward(
    a: &[f64],
    f: &[f64],
    grad: &[f64],
    rows: usize,
    m: usize,
    floor: f64,
) -> Vec<f64> {
    let mut gf = grad.to_vec();
    let mut ga = vec![0.0; rows * m];
    // Column j's entries depend on columns k < j only, so once the sweep reaches column j every
    // gradient at it is complete.
    let mut vbar = vec![0.0; rows];
    for j in (0..m).rev() {
        let pivot = f[j * m + j];
        // f[i][j] = v_i / pivot below the diagonal.
        let mut pbar = gf[j * m + j];
        for i in j + 1..rows {
            vbar[i] = gf[i * m + j] / pivot;
            pbar -= gf[i * m + j] * f[i * m + j] / pivot;
        }
        // pivot = sqrt(max(v_j, floor)).
        vbar[j] = if floored(a, f, m, j, floor) {
            0.0
        } else {
            pbar / (2.0 * pivot)
        };
        // v_i = a[i][j] - sum_{k<j} f[i][k] f[j][k].
        for i in j..rows {
            let g = vbar[i];
            ga[i * m + j] += g;
            if g == 0.0 {
                continue;
            }
            for k in 0..j {
                gf[i * m + k] -= g * f[j * m + k];
                gf[j * m + k] -= g * f[i * m + k];
            }
        }
    }
    ga
}

/// X = L^-T B by back substitution: `lower` L `[m, m]` (read in its lower triangle), `rhs` B
/// `[m, r]` -> `[m, r]`.
pub(crate) fn solve_lt(lower: &[f64], rhs: &[f64], m: usize, r: usize) -> Vec<f64> {
    let mut x = vec![0.0; m * r];
    for i in (0..m).rev() {
        for c in 0..r {
            let done: f64 = (i + 1..m).map(|k| lower[k * m + i] * x[k * r + c]).sum();
            x[i * r + c] = (rhs[i * r + c] - done) / lower[i * m + i];
        }
    }
    x
}

/// L^-1 G by forward substitution (the gradient at B of X = L^-T B, from the gradient G at X):
/// `lower` `[m, m]`, `grad` `[m, r]` -> `[m, r]`.
pub(crate) fn solve_l(lower: &[f64], grad: &[f64], m: usize, r: usize) -> Vec<f64> {
    let mut y = vec![0.0; m * r];
    for i in 0..m {
        for c in 0..r {
            let done: f64 = (0..i).map(|k| lower[i * m + k] * y[k * r + c]).sum();
            y[i * r + c] = (grad[i * r + c] - done) / lower[i * m + i];
        }
    }
    y
}

/// The gradient at L of X = L^-T B: `-tril(X Bbar^T)` from the solution `x` and the gradient
/// `grad_rhs` at B (both `[m, r]`) -> `[m, m]`, zero above the diagonal (never read).
pub(crate) fn solve_lt_lower_grad(x: &[f64], grad_rhs: &[f64], m: usize, r: usize) -> Vec<f64> {
    let mut g = vec![0.0; m * m];
    for k in 0..m {
        for i in 0..=k {
            let dot: f64 = (0..r).map(|c| x[k * r + c] * grad_rhs[i * r + c]).sum();
            g[k * m + i] = -dot;
        }
    }
    g
}
