//! With enough demonstrations from a known reward, a few hundred Adam steps on the FAIRL
//! likelihood raise it and recover the reward.

mod common;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::Device;
use common::feature_table;
use fairl_mdp::env::gridworld::GridworldConfig;
use fairl_mdp::{metrics, Backup, MotionModel, Step};
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::extract::{extract, DEFAULT_CHUNK};
use fairl_model::graph;
use fairl_model::vr::{MlpVrConfig, VrFunctionConfig};

#[test]
fn adam_on_the_fairl_likelihood_recovers_a_gridworld_goal() {
    let data = GridworldConfig {
        grid: 6,
        goal: Some([4, 1]),
        trajectories: 300,
        length: 12,
        wind: 0.2,
        ..GridworldConfig::default()
    }
    .generate()
    .unwrap();
    let truth = data.reward.clone().unwrap();
    let base = Device::flex();
    let ad = base.clone().autodiff();
    ad.seed(1);
    let features = data.features.standardised(&data.features.column_stats());
    let table = feature_table(&features, &ad);
    let pairs: Vec<Step> = data.demos.pairs().collect();
    let batch = PairBatch::new(
        &BatchBuilder::new(data.mdp.states()).build(&data.mdp.transitions, &pairs),
        &ad,
    );
    let motion = MotionModel::BoltzmannQ { confidence: 1.0 };
    let mut model =
        VrFunctionConfig::Mlp(MlpVrConfig::new(features.dim()).with_hidden(vec![32])).init(&ad);
    let mut optim = AdamConfig::new().init();
    let mut losses = Vec::new();
    for _ in 0..300 {
        let loss = graph::loss(&model, &table, &batch, motion, 0.0);
        losses.push(loss.clone().into_scalar::<f64>());
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(0.01, model, grads);
    }
    let first = losses[0];
    let last = *losses.last().unwrap();
    assert!(last < first - 0.2, "the NLL went from {first} to {last}");
    let ex = extract(
        &model.valid(),
        &features,
        &data.mdp.transitions,
        data.mdp.gamma,
        Backup::Max,
        &base,
        DEFAULT_CHUNK,
    );
    let learned: Vec<f64> = ex.r.iter().map(|&r| r as f64).collect();
    let pearson = metrics::pearson(&truth, &learned);
    // The goal cell must carry the largest learned reward.
    let argmax = learned
        .iter()
        .enumerate()
        .fold(0, |b, (i, &r)| if r > learned[b] { i } else { b });
    assert_eq!(
        argmax,
        4 + 6,
        "the largest learned reward is at state {argmax}, pearson {pearson}"
    );
    // The reward is identified only up to shaping, so the correlation stays well below 1 (0.45
    // measured) while the policy it induces is the demonstrator's: the value difference is ~0.
    assert!(pearson > 0.35, "pearson {pearson}");
    let evd = metrics::expected_value_difference(&data.mdp, &truth, &learned);
    assert!(evd < 0.05, "expected value difference {evd}");
}
