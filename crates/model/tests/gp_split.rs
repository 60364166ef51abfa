//! Split heads with a sparse-GP reward head (`SplitVrConfig::reward_gp`): f joins the heads, the
//! reward head is the GP on the leading columns alone, the log prior is the GP's, gradients through
//! the Cholesky path match finite differences, and checkpoints round-trip bit for bit.

mod common;

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use common::*;
use fairl_mdp::{Backup, MotionModel};
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::vr::{GpVrConfig, KernelPrior, SplitVrConfig, VrFunction, VrFunctionConfig};
use fairl_model::{graph, params};

/// Split heads on `d` columns whose GP reward head reads the first `k` (`m` supporting rows,
/// `active` of them in use), with a value head of one layer of 4, discount 0.9; every trainable
/// parameter set to non-trivial values (seeded).
fn split_gp(d: usize, k: usize, m: usize, active: usize, dev: &Device, seed: u64) -> VrFunction {
    let gp = GpVrConfig::new(k)
        .with_inducing(m)
        .with_inducing_features(
            uniform(active * k, seed)
                .iter()
                .map(|&v| v as f32)
                .collect(),
        )
        .with_beta_prior(KernelPrior::LogNormal {
            mean: 0.0,
            std: 1.0,
        })
        .with_lambda_prior(KernelPrior::Gamma {
            shape: 2.0,
            rate: 1.0,
        });
    let config = SplitVrConfig::new(d)
        .with_hidden(vec![4])
        .with_gamma(0.9)
        .with_reward_inputs((k < d).then_some(k))
        .with_reward_gp(Some(gp));
    dev.seed(seed);
    let model = VrFunctionConfig::Split(config).init(dev);
    let mut theta = params::flatten(&model);
    // The GP's values v, log beta and log lambda come first (the reward head's parameters, in
    // module order), then its frozen inputs and mask, then the value head's weights.
    let noise = uniform(m + 1 + k, seed + 1);
    for (i, v) in theta.iter_mut().take(m + 1 + k).enumerate() {
        *v = match i {
            i if i < m => noise[i],
            i if i == m => 0.2,
            i => 0.3 * noise[i] - 0.1,
        };
    }
    params::assign(model, &theta)
}

fn split_of(model: &VrFunction) -> &fairl_model::vr::SplitVr {
    match model {
        VrFunction::Split(s) => s,
        _ => panic!("not split heads"),
    }
}

#[test]
fn the_reward_head_is_the_gp_on_the_leading_columns_and_f_joins_the_heads() {
    let dev = f64_device();
    let (d, k, n) = (4, 2, 7);
    let model = split_gp(d, k, 6, 5, &dev, 3);
    let split = split_of(&model);
    let gp = split.reward_gp().expect("a GP reward head");
    assert_eq!((gp.size(), gp.active_count()), (6, 5));
    let x = uniform(n * d, 4);
    let features = matrix(&x, n, d, &dev);
    let r = read(model.reward_head(features.clone()).unwrap());
    let v = read(model.value_head(features.clone()).unwrap());
    let f = read(model.forward(features.clone()));
    for i in 0..n {
        assert!((f[i] - (r[i] + 0.9 * v[i])).abs() < 1e-12, "row {i}");
    }
    // The reward is the GP's posterior mean of the first k columns ...
    let leading = read(gp.forward(features.clone().narrow(1, 0, k)));
    assert_eq!(r, leading);
    // ... so the value head's columns move f but not r.
    let mut moved = x.clone();
    for row in moved.chunks_mut(d) {
        row[k] += 0.5;
        row[k + 1] -= 0.7;
    }
    let moved = matrix(&moved, n, d, &dev);
    assert_eq!(read(model.reward_head(moved.clone()).unwrap()), r);
    assert_ne!(read(model.forward(moved)), f);
    // The split function's log prior is the GP head's, and the MLP split has none.
    let prior = read(model.log_prior().expect("the GP prior term"));
    assert_eq!(prior, read(gp.log_prior()));
    assert!(prior[0].is_finite());
    let mlp = VrFunctionConfig::Split(SplitVrConfig::new(d)).init(&dev);
    assert!(mlp.log_prior().is_none());
    // A GP head has no dense (layer) form to export.
    assert!(model.dense().is_none());
}

#[test]
fn gradients_through_the_cholesky_path_match_finite_differences() {
    let base = f64_device();
    let ad = base.clone().autodiff();
    let (states, actions, d, k, m, active) = (9, 3, 3, 2, 5, 4);
    let transitions = random_transitions(states, actions, 3, 7);
    let features = random_features(states, d, 8);
    let pairs = random_pairs(states, actions, 12, 9);
    let data = BatchBuilder::new(states).build(&transitions, &pairs);
    let model = split_gp(d, k, m, active, &ad, 11);
    let theta = params::flatten(&model);
    let make = |dev: &Device| (feature_table(&features, dev), PairBatch::new(&data, dev));
    // What a FAIRL step minimises: the likelihood with the GP prior term (prior_scale 0.3), the
    // consistency penalty and the reward head's square.
    let objective = |model: &VrFunction, t: &Tensor<2>, b: &PairBatch| {
        let loss = graph::loss(
            model,
            t,
            b,
            MotionModel::BoltzmannQ { confidence: 1.3 },
            0.3,
        );
        let penalty = graph::consistency_penalty(model, t, b, Backup::LogSumExp, None).unwrap();
        let square = graph::reward_square(model, t, b).unwrap();
        loss + penalty.mul_scalar(0.5) + square.mul_scalar(0.1)
    };
    let (t_ad, b_ad) = make(&ad);
    let (t, b) = make(&base);
    let value = objective(&model, &t_ad, &b_ad);
    let analytic = params::gradient(&model, &value.backward());
    assert!(analytic.iter().all(|g| g.is_finite()));
    // Trainable: v, log beta, log lambda, then (after the frozen inputs and mask) the value head.
    let trainable = m + 1 + k;
    let frozen = trainable..trainable + m * k + m;
    assert!(analytic[frozen.clone()].iter().all(|&g| g == 0.0));
    assert!(
        analytic[active..m].iter().all(|&g| g == 0.0),
        "padding rows"
    );
    assert!(analytic[..trainable].iter().any(|&g| g != 0.0));
    let eval = |th: &[f64]| {
        let model = params::assign(model.valid(), th);
        objective(&model, &t, &b).into_scalar::<f64>()
    };
    let trainable = (0..theta.len()).filter(|i| !frozen.contains(i));
    assert_finite_differences(&theta, trainable, &analytic, eval, "split GP");
}

#[test]
fn a_checkpoint_round_trips_bit_for_bit() {
    let ad = f64_device().autodiff();
    let (d, k, m) = (4, 2, 6);
    let model = split_gp(d, k, m, 5, &ad, 21);
    let tmp = std::env::temp_dir().join(format!("fairl-gp-split-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let file = tmp.join("model.bpk");
    model.clone().save_file(&file).unwrap();
    // A model built for loading knows the shapes only: the supporting inputs come from the file.
    let shapes = SplitVrConfig::new(d)
        .with_hidden(vec![4])
        .with_reward_inputs(Some(k))
        .with_reward_gp(Some(GpVrConfig::new(k).with_inducing(m)));
    let loaded = VrFunctionConfig::Split(shapes)
        .init(&ad)
        .try_load_file(&file)
        .unwrap();
    let bits =
        |m: &VrFunction| -> Vec<u64> { params::flatten(m).iter().map(|v| v.to_bits()).collect() };
    assert_eq!(bits(&loaded), bits(&model));
    assert_eq!(split_of(&loaded).reward_gp().unwrap().active_count(), 5);
    let x = matrix(&uniform(5 * d, 22), 5, d, &ad);
    assert_eq!(read(loaded.forward(x.clone())), read(model.forward(x)));
    // An MLP split's checkpoint is not a GP split's: refused, not silently half loaded.
    let mlp_file = tmp.join("mlp.bpk");
    let mlp = SplitVrConfig::new(d)
        .with_hidden(vec![4])
        .with_reward_inputs(Some(k));
    VrFunctionConfig::Split(mlp.clone())
        .init(&ad)
        .save_file(&mlp_file)
        .unwrap();
    let shapes =
        VrFunctionConfig::Split(mlp.with_reward_gp(Some(GpVrConfig::new(k).with_inducing(m))));
    assert!(shapes.init(&ad).try_load_file(&mlp_file).is_err());
    // The loaded tensors may read their file lazily: remove it only at the end.
    drop(loaded);
    let _ = std::fs::remove_dir_all(&tmp);
}
