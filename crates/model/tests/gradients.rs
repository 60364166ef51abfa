//! The gradient of the FAIRL objective with respect to the parameters matches central finite
//! differences, for every backup x motion model combination, on an f64 device: on an MDP where
//! every action is available, and on one with variable action sets (issue #34: masked Q, states
//! with one action, a dead end).

mod common;

use burn::module::Module;
use burn::tensor::{Device, FloatDType, Tensor, TensorData};
use common::*;
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::graph;
use fairl_model::params;
use fairl_model::vr::{Activation, LinearVrConfig, MlpVrConfig, VrFunction, VrFunctionConfig};

const STATES: usize = 9;
const ACTIONS: usize = 3;

/// log-likelihood of the batch plus a random weighting of the batch states' rewards, so that the
/// backup operator (which enters only through R = f - gamma V) is exercised too.
fn objective(
    model: &VrFunction,
    table: &Tensor<2>,
    batch: &PairBatch,
    weights: &Tensor<1>,
    backup: fairl_mdp::Backup,
    motion: fairl_mdp::MotionModel,
) -> Tensor<1> {
    let ll = graph::log_likelihood(model, table, batch, motion).sum();
    let r = graph::rewards(model, table, batch, backup, 0.9);
    ll + (r * weights.clone()).sum()
}

fn check(config: VrFunctionConfig, label: &str) {
    let transitions = random_transitions(STATES, ACTIONS, 3, 1);
    let pairs = random_pairs(STATES, ACTIONS, 12, 3);
    check_on(&transitions, &pairs, config, label);
}

fn check_masked(config: VrFunctionConfig, label: &str) {
    let transitions = masked_transitions(STATES, ACTIONS, 3, 1);
    assert!((0..STATES).any(|s| transitions.action_count(s) == 1));
    let mut pairs = available_pairs(&transitions, 12, 3);
    // The dead end's row is unmasked (Q = 0 throughout): finite, with finite gradients.
    pairs.push(fairl_mdp::Step::new(STATES as u32 - 1, 0));
    check_on(&transitions, &pairs, config, label);
}

fn check_on(
    transitions: &fairl_mdp::Transitions,
    pairs: &[fairl_mdp::Step],
    config: VrFunctionConfig,
    label: &str,
) {
    let mut base = Device::flex();
    // An f64 device makes the finite differences exact enough for a tight tolerance.
    let _ = base.configure(FloatDType::F64);
    let ad = base.clone().autodiff();
    let features = random_features(STATES, 3, 2);
    let data = BatchBuilder::new(STATES).build(transitions, pairs);
    assert_eq!(data.unavailable.is_some(), !transitions.all_available());
    let weights: Vec<f64> = (0..data.rows())
        .map(|i| ((i * 7919) % 13) as f64 / 13.0 - 0.5)
        .collect();
    let make = |dev: &Device| {
        (
            feature_table(&features, dev),
            PairBatch::new(&data, dev),
            Tensor::<1>::from_data(TensorData::new(weights.clone(), [weights.len()]), dev),
        )
    };
    base.seed(11);
    let model = config.init(&ad);
    let theta = params::flatten(&model);
    // Move away from the initial point (the linear family starts at zero) to a generic one.
    let theta: Vec<f64> = theta
        .iter()
        .enumerate()
        .map(|(i, v)| v + 0.3 * ((i as f64 * 1.3).sin()))
        .collect();
    let model = params::assign(model, &theta);
    let (t_ad, b_ad, w_ad) = make(&ad);
    let (t, b, w) = make(&base);
    for backup in all_backups() {
        for motion in all_motions() {
            let value = objective(&model, &t_ad, &b_ad, &w_ad, backup, motion);
            let analytic = params::gradient(&model, &value.backward());
            let eval = |th: &[f64]| -> f64 {
                let m = params::assign(model.valid(), th);
                objective(&m, &t, &b, &w, backup, motion).into_scalar::<f64>()
            };
            let eps = 1e-6;
            for i in 0..theta.len() {
                let mut plus = theta.clone();
                plus[i] += eps;
                let mut minus = theta.clone();
                minus[i] -= eps;
                let numeric = (eval(&plus) - eval(&minus)) / (2.0 * eps);
                let err = (numeric - analytic[i]).abs();
                assert!(
                    err <= 1e-6 + 1e-5 * numeric.abs(),
                    "{label} {backup} {motion}: d/dtheta[{i}] analytic {} vs numeric {numeric}",
                    analytic[i]
                );
            }
        }
    }
}

#[test]
fn mlp_gradients_match_finite_differences_for_every_combination() {
    let config = MlpVrConfig::new(3)
        .with_hidden(vec![4, 3])
        .with_activation(Activation::Tanh);
    check(VrFunctionConfig::Mlp(config), "mlp");
}

#[test]
fn linear_gradients_match_finite_differences_for_every_combination() {
    check(VrFunctionConfig::Linear(LinearVrConfig::new(3)), "linear");
}

#[test]
fn masked_mlp_gradients_match_finite_differences_for_every_combination() {
    let config = MlpVrConfig::new(3)
        .with_hidden(vec![4, 3])
        .with_activation(Activation::Tanh);
    check_masked(VrFunctionConfig::Mlp(config), "masked mlp");
}

#[test]
fn masked_linear_gradients_match_finite_differences_for_every_combination() {
    check_masked(
        VrFunctionConfig::Linear(LinearVrConfig::new(3)),
        "masked linear",
    );
}
