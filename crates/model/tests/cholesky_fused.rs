//! The fused factorisation and back substitution (`fairl_model::linalg`, chosen by
//! `Factorisation::Fused`) against the op-by-op recurrences (`Factorisation::Ops`): the same
//! factor, extra rows and solution, the same gradients, gradients that match finite differences,
//! and a floored (singular) matrix that stays finite both ways.

// ndarray is deprecated in burn but still a selectable backend with the fused ops.
#![allow(deprecated)]

use burn::tensor::{DType, Device, Tensor, TensorData};
use fairl_model::vr::cholesky::{
    cholesky_augmented_by, solve_lower_transposed_by, AugmentedFactor, Factorisation,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIZES: [usize; 4] = [1, 2, 7, 32];

fn uniform(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// `[A; B]` with A = M M' / m + 0.3 I (symmetric positive definite, condition number in the tens)
/// and r rows B of uniform entries, row-major `[m + r, m]`; the upper triangle of A holds noise
/// (never read).
fn augmented(m: usize, r: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = uniform(m * m, &mut rng);
    let mut a = vec![0.0; (m + r) * m];
    for i in 0..m {
        for j in 0..m {
            let dot: f64 = (0..m).map(|k| g[i * m + k] * g[j * m + k]).sum();
            a[i * m + j] = dot / m as f64 + if i == j { 0.3 } else { 0.0 };
        }
    }
    for i in 0..m {
        for j in i + 1..m {
            a[i * m + j] = 7.0 + i as f64;
        }
    }
    a[m * m..].copy_from_slice(&uniform(r * m, &mut rng));
    a
}

fn tensor(values: &[f64], shape: [usize; 2], dtype: DType, dev: &Device) -> Tensor<2> {
    let t = Tensor::<2>::from_data(TensorData::new(values.to_vec(), shape), (dev, dtype));
    assert_eq!(t.dtype(), dtype, "the test tensor's dtype");
    t
}

fn read<const D: usize>(t: Tensor<D>) -> Vec<f64> {
    t.into_data().iter::<f64>().collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// L, diag and the extra rows of a factor.
fn parts(f: AugmentedFactor) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    (
        read(f.lower),
        read(f.diag),
        f.extra.map(read).unwrap_or_default(),
    )
}

#[test]
fn forward_matches_the_op_recurrence() {
    for dev in [Device::flex(), Device::ndarray()] {
        for (dtype, tolerance) in [(DType::F64, 1e-12), (DType::F32, 2e-5)] {
            for m in SIZES {
                for r in [0, 1, 3] {
                    let a = augmented(m, r, (m * 10 + r) as u64);
                    let t = tensor(&a, [m + r, m], dtype, &dev);
                    let ops = parts(cholesky_augmented_by(t.clone(), 1e-9, Factorisation::Ops));
                    let fused = parts(cholesky_augmented_by(t, 1e-9, Factorisation::Fused));
                    let what = format!("{dev:?} {dtype:?} m {m} r {r}");
                    assert!(max_diff(&ops.0, &fused.0) < tolerance, "{what}: L");
                    assert!(max_diff(&ops.1, &fused.1) < tolerance, "{what}: diag");
                    assert!(max_diff(&ops.2, &fused.2) < tolerance, "{what}: extra");
                    // The upper triangle of L is exactly zero.
                    for i in 0..m {
                        for j in i + 1..m {
                            assert_eq!(fused.0[i * m + j], 0.0, "{what}: L above the diagonal");
                        }
                    }
                    // The back substitution of 2 columns with the factor.
                    let b = tensor(
                        &uniform(2 * m, &mut ChaCha8Rng::seed_from_u64(5)),
                        [m, 2],
                        dtype,
                        &dev,
                    );
                    let lower = tensor(&fused.0, [m, m], dtype, &dev);
                    let x_ops = read(solve_lower_transposed_by(
                        &lower,
                        b.clone(),
                        Factorisation::Ops,
                    ));
                    let x_fused = read(solve_lower_transposed_by(&lower, b, Factorisation::Fused));
                    let scale = x_ops.iter().fold(1.0f64, |s, x| s.max(x.abs()));
                    assert!(
                        max_diff(&x_ops, &x_fused) < tolerance * scale,
                        "{what}: solve"
                    );
                }
            }
        }
    }
}

/// A scalar of everything the GP reads from a factorisation: weighted sums of L, of the extra
/// rows, of the back substitution L^-T [B', c] (c a second leaf) and the log determinant.
fn objective(a: Tensor<2>, c: Tensor<2>, m: usize, r: usize, how: Factorisation) -> Tensor<1> {
    let dev = a.device();
    let dtype = a.dtype();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut weights = |rows: usize, cols: usize| {
        tensor(&uniform(rows * cols, &mut rng), [rows, cols], dtype, &dev)
    };
    let (w_lower, w_extra, w_x) = (weights(m, m), weights(r.max(1), m), weights(m, r + 1));
    let f = cholesky_augmented_by(a, 1e-9, how);
    let mut total = (f.lower.clone() * w_lower).sum() + f.diag.clone().log().sum().mul_scalar(0.7);
    let mut rhs = vec![c];
    if let Some(extra) = f.extra {
        total = total + (extra.clone() * w_extra).sum();
        rhs.insert(0, extra.transpose());
    }
    let x = solve_lower_transposed_by(&f.lower, Tensor::cat(rhs, 1), how);
    let w_x = w_x.slice([0..m, 0..x.dims()[1]]);
    total + (x.clone() * x * w_x).sum()
}

/// The value and the gradients at the augmented matrix and at c.
fn gradients(
    a: &[f64],
    c: &[f64],
    m: usize,
    r: usize,
    how: Factorisation,
    dtype: DType,
) -> (f64, Vec<f64>, Vec<f64>) {
    let dev = Device::flex().autodiff();
    let at = tensor(a, [m + r, m], dtype, &dev).require_grad();
    let ct = tensor(c, [m, 1], dtype, &dev).require_grad();
    let value = objective(at.clone(), ct.clone(), m, r, how);
    let grads = value.backward();
    let ga = read(at.grad(&grads).expect("a gradient at a"));
    let gc = read(ct.grad(&grads).expect("a gradient at c"));
    (read(value)[0], ga, gc)
}

#[test]
fn gradients_match_the_op_recurrence_and_finite_differences() {
    for m in SIZES {
        for r in [0, 1, 2] {
            let a = augmented(m, r, (m + 100 * r) as u64);
            let c = uniform(m, &mut ChaCha8Rng::seed_from_u64(m as u64));
            let (v_ops, ga_ops, gc_ops) = gradients(&a, &c, m, r, Factorisation::Ops, DType::F64);
            let (v, ga, gc) = gradients(&a, &c, m, r, Factorisation::Fused, DType::F64);
            let what = format!("m {m} r {r}");
            let scale = ga_ops.iter().fold(1.0f64, |s, x| s.max(x.abs()));
            assert!(
                (v - v_ops).abs() < 1e-10 * v.abs().max(1.0),
                "{what}: value"
            );
            assert!(
                max_diff(&ga, &ga_ops) < 1e-10 * scale,
                "{what}: da {:e}",
                max_diff(&ga, &ga_ops)
            );
            assert!(max_diff(&gc, &gc_ops) < 1e-10 * scale, "{what}: dc");
            // Nothing reaches the upper triangle of the top block.
            for i in 0..m {
                for j in i + 1..m {
                    assert_eq!(ga[i * m + j], 0.0, "{what}: da above the diagonal");
                }
            }
            // Central differences on a few entries (all of them for small m).
            let h = 1e-6;
            let entries: Vec<usize> = (0..(m + r) * m)
                .filter(|e| e % m <= e / m)
                .step_by(if m > 7 { 37 } else { 1 })
                .collect();
            for e in entries {
                let at = |d: f64| {
                    let mut b = a.clone();
                    b[e] += d;
                    gradients(&b, &c, m, r, Factorisation::Fused, DType::F64).0
                };
                let numeric = (at(h) - at(-h)) / (2.0 * h);
                assert!(
                    (numeric - ga[e]).abs() < 1e-6 * scale,
                    "{what}: d/da[{e}] analytic {} vs numeric {numeric}",
                    ga[e]
                );
            }
            // In f32 the gradients agree to f32 rounding.
            let (_, ga32, _) = gradients(&a, &c, m, r, Factorisation::Fused, DType::F32);
            assert!(max_diff(&ga32, &ga_ops) < 1e-3 * scale, "{what}: f32 da");
        }
    }
}

/// A rank-one matrix (every entry 1) with extra rows: every pivot after the first collapses to
/// the floor; both factorisations stay finite forward and backward, and agree.
#[test]
fn a_floored_matrix_stays_finite_and_agrees() {
    for m in [2, 7, 32] {
        let r = 1;
        let mut a = vec![1.0; (m + r) * m];
        a[m * m..].copy_from_slice(&uniform(m, &mut ChaCha8Rng::seed_from_u64(3)));
        let c = uniform(m, &mut ChaCha8Rng::seed_from_u64(4));
        let (v_ops, ga_ops, gc_ops) = gradients(&a, &c, m, r, Factorisation::Ops, DType::F64);
        let (v, ga, gc) = gradients(&a, &c, m, r, Factorisation::Fused, DType::F64);
        assert!(v.is_finite(), "m {m}: value {v}");
        assert!(
            ga.iter().chain(&gc).all(|g| g.is_finite()),
            "m {m}: gradients finite"
        );
        let scale = ga_ops
            .iter()
            .chain(&gc_ops)
            .fold(1.0f64, |s, x| s.max(x.abs()));
        assert!(
            (v - v_ops).abs() < 1e-9 * v.abs().max(1.0),
            "m {m}: value {v} vs {v_ops}"
        );
        assert!(
            max_diff(&ga, &ga_ops) < 1e-9 * scale,
            "m {m}: da {:e}",
            max_diff(&ga, &ga_ops)
        );
        assert!(max_diff(&gc, &gc_ops) < 1e-9 * scale, "m {m}: dc");
        // The floored pivots are sqrt(floor) exactly.
        let dev = Device::flex();
        let f = cholesky_augmented_by(
            tensor(&a, [m + r, m], DType::F64, &dev),
            1e-9,
            Factorisation::Fused,
        );
        let diag = read(f.diag);
        assert!((diag[0] - 1.0).abs() < 1e-15, "m {m}: first pivot");
        assert!(
            diag[1..].iter().all(|&p| p == 1e-9f64.sqrt()),
            "m {m}: floored pivots {diag:?}"
        );
    }
}
