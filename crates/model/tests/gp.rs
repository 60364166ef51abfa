//! The sparse GP VR function: the tensor-op Cholesky, the posterior mean and prior against dense
//! host formulas, gradients against finite differences (through the factorisation), stability
//! with duplicated supporting inputs, padding rows and checkpoints.

mod common;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use common::*;
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::vr::cholesky::{cholesky_augmented, solve_lower_transposed};
use fairl_model::vr::{GpVrConfig, KernelPrior, VrFunction, VrFunctionConfig};
use fairl_model::{graph, params};

/// A random symmetric positive-definite `[m, m]` matrix M M' / m + I / 2, row-major.
fn spd(m: usize, seed: u64) -> Vec<f64> {
    let g = uniform(m * m, seed);
    let mut a = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            a[i * m + j] = (0..m).map(|k| g[i * m + k] * g[j * m + k]).sum::<f64>() / m as f64;
        }
        a[i * m + i] += 0.5;
    }
    a
}

/// Dense host reference: Cholesky of `a` `[m, m]` (row-major) in f64.
fn host_cholesky(a: &[f64], m: usize) -> Vec<f64> {
    let mut l = vec![0.0; m * m];
    for j in 0..m {
        for i in j..m {
            let s: f64 = a[i * m + j] - (0..j).map(|k| l[i * m + k] * l[j * m + k]).sum::<f64>();
            l[i * m + j] = if i == j { s.sqrt() } else { s / l[j * m + j] };
        }
    }
    l
}

/// Solves L y = b on the host.
fn host_forward(l: &[f64], b: &[f64], m: usize) -> Vec<f64> {
    let mut y = vec![0.0; m];
    for i in 0..m {
        y[i] = (b[i] - (0..i).map(|k| l[i * m + k] * y[k]).sum::<f64>()) / l[i * m + i];
    }
    y
}

#[test]
fn augmented_cholesky_factors_the_block_and_solves_the_extra_rows() {
    let dev = f64_device();
    let (m, r) = (7, 3);
    let a = spd(m, 1);
    let b = uniform(r * m, 2);
    let input = matrix(&[a.clone(), b.clone()].concat(), m + r, m, &dev);
    let factor = cholesky_augmented(input, 1e-12);
    let l = read(factor.lower.clone());
    let reference = host_cholesky(&a, m);
    for (i, (x, y)) in l.iter().zip(&reference).enumerate() {
        assert!((x - y).abs() < 1e-12, "L[{i}] = {x}, reference {y}");
    }
    let diag = read(factor.diag);
    for i in 0..m {
        assert_eq!(diag[i], l[i * m + i]);
    }
    // extra = B L^-T: row i is the solution of L y = b_i.
    let extra = read(factor.extra.unwrap());
    for i in 0..r {
        let y = host_forward(&reference, &b[i * m..(i + 1) * m], m);
        for k in 0..m {
            assert!((extra[i * m + k] - y[k]).abs() < 1e-12, "extra[{i}, {k}]");
        }
    }
    // Back substitution: L' X = C, checked by multiplying back.
    let c = uniform(m * 2, 6);
    let x = read(solve_lower_transposed(
        &factor.lower,
        matrix(&c, m, 2, &dev),
    ));
    for i in 0..m {
        for col in 0..2 {
            let lx: f64 = (0..m).map(|k| l[k * m + i] * x[k * 2 + col]).sum();
            assert!((lx - c[i * 2 + col]).abs() < 1e-12, "(L' X)[{i}, {col}]");
        }
    }
}

#[test]
fn cholesky_and_solve_gradients_match_finite_differences() {
    let base = f64_device();
    let ad = base.clone().autodiff();
    let (m, r) = (5, 2);
    let a = spd(m, 3);
    let b = uniform(r * m, 4);
    let weights = uniform((m + r) * m + m + m * r, 5);
    // A scalar that reads every output: L, its diagonal (through log, as log|A|), B L^-T and the
    // back substitution L^-T (L^-1 B') = A^-1 B'.
    let value = |input: Tensor<2>, dev: &Device| -> Tensor<1> {
        let f = cholesky_augmented(input, 1e-12);
        let extra = f.extra.unwrap();
        let solved = solve_lower_transposed(&f.lower, extra.clone().transpose()).reshape([m * r]);
        let full = Tensor::cat(vec![f.lower, extra], 0).reshape([(m + r) * m]);
        let w = Tensor::<1>::from_data(TensorData::new(weights.clone(), [weights.len()]), dev);
        let n_full = (m + r) * m;
        let w_full = w.clone().narrow(0, 0, n_full);
        let w_diag = w.clone().narrow(0, n_full, m);
        let w_solved = w.narrow(0, n_full + m, m * r);
        (full * w_full).sum() + (f.diag.log() * w_diag).sum() + (solved * w_solved).sum()
    };
    let x = [a.clone(), b.clone()].concat();
    let input = matrix(&x, m + r, m, &ad).require_grad();
    let grads = value(input.clone(), &ad).backward();
    let analytic = read(input.grad(&grads).unwrap());
    let eps = 1e-6;
    for idx in 0..x.len() {
        let (i, j) = (idx / m, idx % m);
        // The factor reads the lower triangle of A only (and all of B).
        if i < m && j > i {
            assert_eq!(
                analytic[idx], 0.0,
                "upper-triangle entry [{i}, {j}] has a gradient"
            );
            continue;
        }
        let eval = |delta: f64| {
            let mut y = x.clone();
            y[idx] += delta;
            value(matrix(&y, m + r, m, &base), &base).into_scalar::<f64>()
        };
        let numeric = (eval(eps) - eval(-eps)) / (2.0 * eps);
        assert!(
            (numeric - analytic[idx]).abs() < 1e-6 * (1.0 + numeric.abs()),
            "d/dA[{i}, {j}]: analytic {} vs numeric {numeric}",
            analytic[idx]
        );
    }
}

/// A GP with `active` of `m` rows in use, on `d` features, with non-trivial parameters, learning
/// f_u in whitened or raw coordinates.
fn gp_model(
    m: usize,
    active: usize,
    d: usize,
    dev: &Device,
    seed: u64,
    whiten: bool,
) -> VrFunction {
    let config = GpVrConfig::new(d)
        .with_inducing(m)
        .with_whiten(whiten)
        .with_inducing_features(
            uniform(active * d, seed)
                .iter()
                .map(|&v| v as f32)
                .collect(),
        )
        .with_jitter(1e-6)
        .with_beta_prior(KernelPrior::LogNormal {
            mean: 0.5,
            std: 2.0,
        })
        .with_lambda_prior(KernelPrior::Gamma {
            shape: 2.0,
            rate: 1.5,
        });
    let model = VrFunctionConfig::Gp(config).init(dev);
    let mut theta = params::flatten(&model);
    // f_u (or v) random, log beta 0.3, log lambda around 0 (a kernel neither flat nor spiky).
    let noise = uniform(m + 1 + d, seed + 100);
    for (i, v) in theta.iter_mut().take(m + 1 + d).enumerate() {
        *v = match i {
            i if i < m => noise[i],
            i if i == m => 0.3,
            i => 0.4 * noise[i] - 0.2,
        };
    }
    params::assign(model, &theta)
}

fn gp_of(model: &VrFunction) -> &fairl_model::vr::GpVr {
    match model {
        VrFunction::Gp(g) => g,
        _ => unreachable!(),
    }
}

/// Dense host reference of the posterior mean and the log prior without the kernel priors.
fn host_gp(model: &VrFunction, x: &[f64], n: usize) -> (Vec<f64>, f64) {
    let g = gp_of(model);
    let (u, f_u, beta, lambda) = (g.inducing_features(), g.f_u(), g.beta(), g.lambda());
    let (k, d) = (f_u.len(), lambda.len());
    let kern = |a: &[f64], b: &[f64]| {
        beta * (-(0..d)
            .map(|i| lambda[i] * (a[i] - b[i]).powi(2))
            .sum::<f64>())
        .exp()
    };
    let mut kuu = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            kuu[i * k + j] = kern(&u[i * d..(i + 1) * d], &u[j * d..(j + 1) * d]);
        }
        kuu[i * k + i] += 1e-6 * beta;
    }
    let l = host_cholesky(&kuu, k);
    let z = host_forward(&l, &f_u, k);
    // alpha = L^-T z by back substitution.
    let mut alpha = vec![0.0; k];
    for i in (0..k).rev() {
        alpha[i] = (z[i] - (i + 1..k).map(|j| l[j * k + i] * alpha[j]).sum::<f64>()) / l[i * k + i];
    }
    let f = (0..n)
        .map(|s| {
            (0..k)
                .map(|j| kern(&x[s * d..(s + 1) * d], &u[j * d..(j + 1) * d]) * alpha[j])
                .sum()
        })
        .collect();
    let logdet: f64 = 2.0 * (0..k).map(|i| l[i * k + i].ln()).sum::<f64>();
    let quad: f64 = z.iter().map(|v| v * v).sum();
    let prior = -0.5 * quad - 0.5 * logdet - 0.5 * k as f64 * (2.0 * std::f64::consts::PI).ln();
    (f, prior)
}

#[test]
fn posterior_mean_and_prior_match_the_dense_formulas() {
    for whiten in [true, false] {
        dense_check(whiten);
    }
}

fn dense_check(whiten: bool) {
    let dev = f64_device();
    let (m, active, d, n) = (9, 6, 3, 11);
    let model = gp_model(m, active, d, &dev, 7, whiten);
    let x = uniform(n * d, 8);
    let f = read(model.forward(matrix(&x, n, d, &dev)));
    let (f_ref, prior_ref) = host_gp(&model, &x, n);
    for s in 0..n {
        assert!(
            (f[s] - f_ref[s]).abs() < 1e-9,
            "f[{s}] = {} vs {}",
            f[s],
            f_ref[s]
        );
    }
    // The kernel priors of gp_model, computed by hand.
    let g = gp_of(&model);
    let log_beta = g.beta().ln();
    let lognormal =
        -(log_beta - 0.5).powi(2) / (2.0 * 4.0) - (2.0 * (2.0 * std::f64::consts::PI).sqrt()).ln();
    let gamma: f64 = g.lambda().iter().map(|l| l.ln() - 1.5 * l).sum();
    let prior = model.log_prior().unwrap().into_scalar::<f64>();
    let expected = prior_ref + lognormal + gamma;
    assert!(
        (prior - expected).abs() < 1e-8,
        "log prior {prior} vs {expected}"
    );
}

#[test]
fn the_mean_interpolates_f_u_and_scales_with_beta_and_the_prior_has_the_right_sign() {
    for whiten in [true, false] {
        interpolation_check(whiten);
    }
}

fn interpolation_check(whiten: bool) {
    let dev = f64_device();
    let (m, d) = (6, 2);
    let model = gp_model(m, m, d, &dev, 11, whiten);
    let g = gp_of(&model);
    let u = g.inducing_features();
    let f = read(model.forward(matrix(&u, m, d, &dev)));
    for (i, (a, b)) in f.iter().zip(g.f_u()).enumerate() {
        // K_uu K_uu^-1 f_u = f_u up to the jitter.
        assert!(
            (a - b).abs() < 1e-4 * (1.0 + b.abs()),
            "f(u_{i}) = {a}, f_u = {b}"
        );
    }
    // Raw f_u: beta cancels in K(s, S_u) K_uu^-1 (the jitter is relative to it). Whitened:
    // f_u = sqrt(beta) L v, so f scales with sqrt(beta).
    let mut theta = params::flatten(&model);
    theta[m] += 1.7;
    let scaled = params::assign(model.clone(), &theta);
    let x = uniform(5 * d, 12);
    let a = read(model.forward(matrix(&x, 5, d, &dev)));
    let b = read(scaled.forward(matrix(&x, 5, d, &dev)));
    let factor = if whiten { (0.85f64).exp() } else { 1.0 };
    for (p, q) in a.iter().zip(&b) {
        assert!(
            (p * factor - q).abs() < 1e-12 * (1.0 + q.abs()),
            "{p} -> {q}"
        );
    }
    // Larger VR values at the supporting states are less probable a priori: the quadratic form
    // enters with a minus sign (the author's code had it the other way round).
    let mut theta = params::flatten(&model);
    let prior = |t: &[f64]| {
        params::assign(model.clone(), t)
            .log_prior()
            .unwrap()
            .into_scalar::<f64>()
    };
    let p1 = prior(&theta);
    for v in theta.iter_mut().take(m) {
        *v *= 2.0;
    }
    assert!(prior(&theta) < p1, "doubling f_u raised the prior");
}

#[test]
fn gp_objective_gradients_match_finite_differences_for_every_combination() {
    let base = f64_device();
    let ad = base.clone().autodiff();
    for whiten in [true, false] {
        fd_check(whiten, &base, &ad);
    }
}

fn fd_check(whiten: bool, base: &Device, ad: &Device) {
    let (states, actions, d, m, active) = (9, 3, 3, 6, 5);
    let transitions = random_transitions(states, actions, 3, 1);
    let features = random_features(states, d, 2);
    let pairs = random_pairs(states, actions, 12, 3);
    let data = BatchBuilder::new(states).build(&transitions, &pairs);
    let model = gp_model(m, active, d, ad, 21, whiten);
    let theta = params::flatten(&model);
    let trainable = m + 1 + d;
    let make = |dev: &Device| (feature_table(&features, dev), PairBatch::new(&data, dev));
    // The training loss (likelihood + GP prior, prior_scale 0.3) plus the batch states' rewards,
    // so the backup operator is exercised as well.
    let objective = |model: &VrFunction, t: &Tensor<2>, b: &PairBatch, op, mm| {
        let loss = graph::loss(model, t, b, mm, 0.3);
        let r = graph::rewards(model, t, b, op, 0.9);
        loss + r.sum().mul_scalar(0.1)
    };
    let (t_ad, b_ad) = make(ad);
    let (t, b) = make(base);
    for backup in all_backups() {
        for motion in all_motions() {
            let value = objective(&model, &t_ad, &b_ad, backup, motion);
            let analytic = params::gradient(&model, &value.backward());
            // The supporting inputs and the mask are frozen: no gradient at all.
            assert!(analytic[trainable..].iter().all(|&g| g == 0.0));
            // Padding rows of f_u have no effect.
            assert!(analytic[active..m].iter().all(|&g| g == 0.0));
            let eval = |th: &[f64]| {
                let model = params::assign(model.valid(), th);
                objective(&model, &t, &b, backup, motion).into_scalar::<f64>()
            };
            let what = format!("whiten {whiten}, {backup} {motion}");
            assert_finite_differences(&theta, 0..trainable, &analytic, eval, &what);
        }
    }
}

/// Supporting inputs with exact and near duplicates (and a kernel so wide that every pair is
/// nearly identical) on an f32 model: the factorisation stays finite and every gradient is finite;
/// with the f64 algebra (the default) the mean matches the f64 model, with f32 algebra it stays
/// within a few percent.
#[test]
fn duplicate_and_near_duplicate_supporting_inputs_stay_stable() {
    let d = 2;
    let base_rows = uniform(4 * d, 31);
    let mut rows: Vec<f64> = Vec::new();
    for (i, r) in base_rows.chunks(d).enumerate() {
        rows.extend(r);
        rows.extend(r); // an exact duplicate
        rows.extend(r.iter().map(|v| v + 1e-4 * (i + 1) as f64)); // a near duplicate
    }
    let m = rows.len() / d;
    let x = uniform(7 * d, 32);
    for log_lambda in [0.0, -12.0] {
        let run = |dev: &Device, f64_algebra: bool, jitter: f64| {
            let config = GpVrConfig::new(d)
                .with_inducing(m)
                .with_inducing_features(rows.iter().map(|&v| v as f32).collect())
                .with_jitter(jitter)
                .with_f64_algebra(f64_algebra);
            let model = VrFunctionConfig::Gp(config).init(dev);
            let mut theta = params::flatten(&model);
            // Conflicting values at (nearly) identical inputs: the worst case for the solve.
            theta[..m].copy_from_slice(&uniform(m, 33));
            for v in &mut theta[m + 1..m + 1 + d] {
                *v = log_lambda;
            }
            let model = params::assign(model, &theta);
            let f = model.forward(matrix(&x, 7, d, dev));
            let prior = model.log_prior().unwrap();
            (model, f, prior)
        };
        let (_, f64_f, f64_prior) = run(&f64_device(), true, 1e-6);
        let reference = read(f64_f);
        let p64 = f64_prior.into_scalar::<f64>();
        let scale = reference.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        // flex is configured to f64 for this test binary (the setting is global), so the f32 model
        // uses the ndarray backend, whose default float type is f32.
        #[allow(deprecated)]
        let ad = Device::ndarray().autodiff();
        // A jitter at the level of f32 rounding (1e-7) lets rounding push pivots of the f32
        // algebra below zero: the pivot floor keeps them finite (without it this case gives NaN);
        // no accuracy is claimed there.
        let cases = [
            (true, 1e-6, 1e-4),
            (false, 1e-6, 0.2),
            (false, 1e-7, f64::INFINITY),
        ];
        for (f64_algebra, jitter, tolerance) in cases {
            let (model, f, prior) = run(&ad, f64_algebra, jitter);
            assert_eq!(f.dtype(), burn::tensor::DType::F32);
            let f32_f = read(f.clone());
            let p32 = read(prior.clone())[0];
            let label =
                format!("log lambda {log_lambda}, f64 algebra {f64_algebra}, jitter {jitter}");
            assert!(
                p32.is_finite() && p64.is_finite(),
                "{label}: log prior {p32}, {p64}"
            );
            assert!(f32_f.iter().all(|v| v.is_finite()), "{label}: {f32_f:?}");
            if tolerance.is_finite() {
                assert!(
                    (p32 - p64).abs() <= tolerance * p64.abs(),
                    "{label}: prior {p32} vs {p64}"
                );
                for (a, b) in f32_f.iter().zip(&reference) {
                    assert!(
                        (a - b).abs() <= tolerance * scale,
                        "{label}: mean {a} vs f64 {b}"
                    );
                }
            }
            let grads = (f.sum() + prior).backward();
            let g = params::gradient(&model, &grads);
            assert!(g.iter().all(|v| v.is_finite()), "{label}: {g:?}");
        }
    }
}

/// Padding rows (inactive supporting inputs) change neither the mean nor the prior.
#[test]
fn inactive_rows_drop_out_exactly() {
    let dev = f64_device();
    let (active, d) = (5, 3);
    let small = gp_model(active, active, d, &dev, 41, true);
    let theta_small = params::flatten(&small);
    let padded = gp_model(active + 4, active, d, &dev, 41, true);
    // Same f_u, beta, lambda and inputs; the padded model's extra rows keep random f_u values.
    let mut theta = params::flatten(&padded);
    let m = active + 4;
    theta[..active].copy_from_slice(&theta_small[..active]);
    theta[m..m + 1 + d].copy_from_slice(&theta_small[active..active + 1 + d]);
    let padded = params::assign(padded, &theta);
    let x = uniform(6 * d, 42);
    let a = read(small.forward(matrix(&x, 6, d, &dev)));
    let b = read(padded.forward(matrix(&x, 6, d, &dev)));
    for (p, q) in a.iter().zip(&b) {
        assert!((p - q).abs() < 1e-12, "{p} vs {q}");
    }
    let pa = small.log_prior().unwrap().into_scalar::<f64>();
    let pb = padded.log_prior().unwrap().into_scalar::<f64>();
    assert!((pa - pb).abs() < 1e-10, "{pa} vs {pb}");
}

/// The supporting inputs travel in the checkpoint: a model built for loading (no inputs given)
/// computes the same function after `try_load_file`, and the inputs stay frozen.
#[test]
fn checkpoints_keep_the_supporting_inputs() {
    // Every flex device of this binary is f64 (the dtype is a global setting, made by the first
    // test to touch it).
    let ad = f64_device().autodiff();
    let (m, d) = (8, 3);
    let model = gp_model(m, 6, d, &ad, 51, true);
    let tmp = std::env::temp_dir().join(format!("fairl-gp-{}.bpk", std::process::id()));
    model.clone().save_file(&tmp).unwrap();
    let shapes_only = VrFunctionConfig::Gp(GpVrConfig::new(d).with_inducing(m));
    // The loaded tensors may read the file lazily: remove it only at the end.
    let loaded = shapes_only.init(&ad).try_load_file(&tmp).unwrap();
    assert_eq!(params::flatten(&loaded), params::flatten(&model));
    assert_eq!(gp_of(&loaded).active_count(), 6);
    let x = uniform(4 * d, 52);
    let f = loaded.forward(matrix(&x, 4, d, &ad));
    assert_eq!(read(f.clone()), read(model.forward(matrix(&x, 4, d, &ad))));
    let g = params::gradient(&loaded, &(f.sum() + loaded.log_prior().unwrap()).backward());
    let trainable = m + 1 + d;
    assert!(g[..trainable].iter().any(|&v| v != 0.0));
    assert!(
        g[trainable..].iter().all(|&v| v == 0.0),
        "the inputs must stay frozen"
    );
    // A checkpoint of another shape is refused rather than silently truncated.
    let tmp2 = std::env::temp_dir().join(format!("fairl-gp2-{}.bpk", std::process::id()));
    model.save_file(&tmp2).unwrap();
    let other = VrFunctionConfig::Gp(GpVrConfig::new(d).with_inducing(m + 1));
    assert!(other.init(&ad).try_load_file(&tmp2).is_err());
    let _ = std::fs::remove_file(&tmp);
    let _ = std::fs::remove_file(&tmp2);
}
