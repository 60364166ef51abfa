//! The sparse GP's linear mean (`GpVrConfig::linear_mean`): f is the zero-mean GP's posterior
//! mean plus x w + b, the log prior does not see w and b, and the gradients of the training
//! objective, the mean's included, match finite differences.

mod common;

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use common::*;
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::vr::{GpVrConfig, VrFunction, VrFunctionConfig};
use fairl_model::{graph, params};

/// A GP of `m` rows (`active` in use) on `d` features with the given mean, its kernel parameters
/// and values random and, with the linear mean, w and b random too. The flattened parameters are
/// v `[m]`, log beta, log lambda `[d]`, the frozen inputs and mask, then w `[d]` and b.
fn model(m: usize, active: usize, d: usize, linear_mean: bool, dev: &Device) -> VrFunction {
    let config = GpVrConfig::new(d)
        .with_inducing(m)
        .with_inducing_features(uniform(active * d, 3).iter().map(|&v| v as f32).collect())
        .with_linear_mean(linear_mean);
    let model = VrFunctionConfig::Gp(config).init(dev);
    let mut theta = params::flatten(&model);
    let noise = uniform(m + 1 + d, 4);
    for (i, v) in theta.iter_mut().take(m + 1 + d).enumerate() {
        *v = match i {
            i if i < m => noise[i],
            i if i == m => 0.3,
            i => 0.4 * noise[i] - 0.2,
        };
    }
    if linear_mean {
        let n = theta.len();
        let mean = uniform(d + 1, 5);
        theta[n - d - 1..].copy_from_slice(&mean);
    }
    params::assign(model, &theta)
}

fn gp(model: &VrFunction) -> &fairl_model::vr::GpVr {
    match model {
        VrFunction::Gp(g) => g,
        _ => unreachable!(),
    }
}

#[test]
fn the_linear_mean_adds_x_w_plus_b_and_leaves_the_log_prior_alone() {
    let dev = f64_device();
    let (m, active, d, n) = (7, 5, 3, 9);
    let with_mean = model(m, active, d, true, &dev);
    let zero_mean = model(m, active, d, false, &dev);
    // The same kernel expansion: the mean's parameters are the only difference.
    assert_eq!(gp(&with_mean).f_u(), gp(&zero_mean).f_u());
    assert!(gp(&zero_mean).linear_mean().is_none());
    let (w, b) = gp(&with_mean).linear_mean().expect("the linear mean");
    assert_eq!(w.len(), d);
    assert!(w.iter().all(|&v| v != 0.0) && b != 0.0);
    let x = uniform(n * d, 6);
    let f = read(with_mean.forward(matrix(&x, n, d, &dev)));
    let f0 = read(zero_mean.forward(matrix(&x, n, d, &dev)));
    for s in 0..n {
        let trend: f64 = (0..d).map(|i| x[s * d + i] * w[i]).sum::<f64>() + b;
        assert!(
            (f[s] - (f0[s] + trend)).abs() < 1e-12,
            "f[{s}] = {} against {} + {trend}",
            f[s],
            f0[s]
        );
    }
    let prior = with_mean.log_prior().unwrap().into_scalar::<f64>();
    let prior0 = zero_mean.log_prior().unwrap().into_scalar::<f64>();
    assert_eq!(prior, prior0, "w and b have flat priors");
}

#[test]
fn objective_gradients_with_the_linear_mean_match_finite_differences() {
    let base = f64_device();
    let ad = base.clone().autodiff();
    let (states, actions, d, m, active) = (9, 3, 3, 6, 5);
    let transitions = random_transitions(states, actions, 3, 1);
    let features = random_features(states, d, 2);
    let pairs = random_pairs(states, actions, 12, 3);
    let data = BatchBuilder::new(states).build(&transitions, &pairs);
    let model = model(m, active, d, true, &ad);
    let theta = params::flatten(&model);
    let n = theta.len();
    let kernel_part = m + 1 + d;
    let trainable: Vec<usize> = (0..kernel_part).chain(n - d - 1..n).collect();
    let objective = |model: &VrFunction, t: &Tensor<2>, b: &PairBatch| {
        let motion = all_motions()[0];
        let loss = graph::loss(model, t, b, motion, 0.3);
        let r = graph::rewards(model, t, b, all_backups()[0], 0.9);
        loss + r.sum().mul_scalar(0.1)
    };
    let (t_ad, b_ad) = (feature_table(&features, &ad), PairBatch::new(&data, &ad));
    let (t, b) = (
        feature_table(&features, &base),
        PairBatch::new(&data, &base),
    );
    let analytic = params::gradient(&model, &objective(&model, &t_ad, &b_ad).backward());
    // The frozen inputs and mask get no gradient; the mean's weights and bias get one.
    assert!(analytic[kernel_part..n - d - 1].iter().all(|&g| g == 0.0));
    assert!(analytic[n - d - 1..].iter().all(|&g| g != 0.0));
    let eval = |th: &[f64]| {
        let model = params::assign(model.valid(), th);
        objective(&model, &t, &b).into_scalar::<f64>()
    };
    assert_finite_differences(&theta, trainable, &analytic, eval, "linear mean");
}
