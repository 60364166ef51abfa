//! Evaluating f once per distinct successor gives the same Q and gradients as evaluating it once
//! per (state, action, successor) triple.

mod common;

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use common::*;
use fairl_mdp::MotionModel;
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::graph;
use fairl_model::params;
use fairl_model::vr::{MlpVrConfig, VrFunction, VrFunctionConfig};

/// The naive graph: one forward row per (pair, action, successor) triple.
fn naive_q(
    model: &VrFunction,
    table: &Tensor<2>,
    data: &fairl_model::batch::PairBatchData,
    dev: &Device,
) -> Tensor<2> {
    let states: Vec<i32> = data
        .slots
        .iter()
        .map(|&slot| data.successors[slot as usize])
        .collect();
    let idx = Tensor::<1, Int>::from_data(TensorData::new(states.clone(), [states.len()]), dev);
    let f =
        model
            .forward(table.clone().select(0, idx))
            .reshape([data.rows(), data.n_actions, data.k]);
    let p = Tensor::<3>::from_data(
        TensorData::new(data.probs.clone(), [data.rows(), data.n_actions, data.k]),
        dev,
    );
    (f * p).sum_dim(2).squeeze_dim::<2>(2)
}

#[test]
fn distinct_successors_give_the_naive_q_and_gradients() {
    let dev = Device::flex().autodiff();
    let (states, actions) = (40, 4);
    let transitions = random_transitions(states, actions, 4, 5);
    let features = random_features(states, 5, 6);
    let pairs = random_pairs(states, actions, 64, 7);
    let data = BatchBuilder::new(states).build(&transitions, &pairs);
    assert!(
        data.successors.len() < pairs.len() * actions,
        "the batch must share successors"
    );
    let batch = PairBatch::new(&data, &dev);
    let table = feature_table(&features, &dev);
    let model = VrFunctionConfig::Mlp(MlpVrConfig::new(5).with_hidden(vec![8, 8])).init(&dev);

    let q_distinct = graph::q_values(&model, &table, &batch);
    let q_naive = naive_q(&model, &table, &data, &dev);
    let a: Vec<f32> = q_distinct
        .clone()
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    let b: Vec<f32> = q_naive
        .clone()
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert!(
            (x - y).abs() <= 1e-6 * (1.0 + x.abs()),
            "Q differs: {x} vs {y}"
        );
    }

    // Same objective through both graphs: the Boltzmann log-likelihood of the observed actions.
    let motion = MotionModel::BoltzmannQ { confidence: 1.0 };
    let ll_distinct = graph::log_likelihood(&model, &table, &batch, motion).sum();
    let ll_naive = burn::tensor::activation::log_softmax(q_naive, 1)
        .select(0, batch.pair_rows.clone())
        .gather(1, batch.actions.clone())
        .sum();
    let g1 = params::gradient(&model, &ll_distinct.backward());
    let g2 = params::gradient(&model, &ll_naive.backward());
    assert_eq!(g1.len(), g2.len());
    for (i, (x, y)) in g1.iter().zip(&g2).enumerate() {
        assert!(
            (x - y).abs() <= 1e-5 * (1.0 + x.abs()),
            "gradient {i} differs: {x} vs {y}"
        );
    }
    // The distinct graph also agrees with Q computed on the host from f on every state.
    let f_all = fairl_model::extract::vr_values(&model.valid(), &features, &Device::flex(), 7);
    let f_all: Vec<f32> = f_all.into_data().try_into_vec_as::<f32>().unwrap();
    assert_eq!(data.pair_rows.len(), pairs.len());
    for (i, pair) in pairs.iter().enumerate() {
        let row = data.pair_rows[i] as usize;
        assert_eq!(data.states[row], pair.state as i32);
        for act in 0..actions {
            let (next, p) = transitions.successors(pair.state as usize, act);
            let q: f32 = next
                .iter()
                .zip(p)
                .map(|(&n, &p)| p * f_all[n as usize])
                .sum();
            let got = a[row * actions + act];
            assert!(
                (q - got).abs() <= 1e-5 * (1.0 + q.abs()),
                "pair {i} action {act}: {got} vs {q}"
            );
        }
    }
}
