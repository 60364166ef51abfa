//! The motion models' log p(a|s) against a hand computation on a three-state MDP, and the split
//! VR function's heads, penalty and extraction.
//!
//! The finite-difference tests (gradients.rs) compare autodiff with the same forward pass, so a
//! wrong formula would pass them; these values are written out from docs/method.md ("Backups and motion models") instead.

mod common;

use burn::tensor::Device;
use common::feature_table;
use fairl_mdp::{Backup, Features, MotionModel, Step, Transitions};
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::vr::{LinearVrConfig, SplitVrConfig, VrFunctionConfig};
use fairl_model::{extract, graph, params};

/// f = (0.5, -1, 2) on states 0, 1, 2.
const F: [f64; 3] = [0.5, -1.0, 2.0];

/// Three states, two actions:
/// s0: a0 -> s1; a1 -> s1 (0.5), s2 (0.5)
/// s1: a0 -> s0 (0.25), s2 (0.75); a1 -> s1
/// s2: a0 -> s2; a1 -> s0
fn transitions() -> Transitions {
    let rows: [&[(u32, f32)]; 6] = [
        &[(1, 1.0)],
        &[(1, 0.5), (2, 0.5)],
        &[(0, 0.25), (2, 0.75)],
        &[(1, 1.0)],
        &[(2, 1.0)],
        &[(0, 1.0)],
    ];
    Transitions::from_fn(3, 2, |s, a, row| row.extend_from_slice(rows[s * 2 + a])).unwrap()
}

/// One-hot features: a linear VR function then has f(s) = w_s + bias.
fn one_hot() -> Features {
    let data = vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    Features::new(vec!["s0".into(), "s1".into(), "s2".into()], data).unwrap()
}

fn pairs() -> Vec<Step> {
    [(0, 1), (1, 0), (2, 1), (0, 0)]
        .into_iter()
        .map(|(state, action)| Step {
            state,
            action,
            goal: None,
        })
        .collect()
}

/// Q(s, a) = sum_s' P(s'|s,a) f(s'), by hand.
fn q_by_hand() -> [[f64; 2]; 3] {
    [
        [F[1], 0.5 * F[1] + 0.5 * F[2]],
        [0.25 * F[0] + 0.75 * F[2], F[1]],
        [F[2], F[0]],
    ]
}

fn log_likelihood(motion: MotionModel) -> Vec<f64> {
    let dev = Device::flex();
    let features = one_hot();
    let model = VrFunctionConfig::Linear(LinearVrConfig::new(3)).init(&dev);
    // The linear layer's weight [3, 1], then its bias.
    let model = params::assign(model, &[F[0], F[1], F[2], 0.0]);
    let data = BatchBuilder::new(3).build(&transitions(), &pairs());
    let batch = PairBatch::new(&data, &dev);
    graph::log_likelihood(&model, &feature_table(&features, &dev), &batch, motion)
        .into_data()
        .try_into_vec_as::<f64>()
        .unwrap()
}

fn assert_close(got: &[f64], want: &[f64], what: &str) {
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-5, "{what}: pair {i}: {g} against {w}");
    }
}

#[test]
fn maxent_reward_log_p_is_q_minus_logsumexp_q() {
    let q = q_by_hand();
    let want: Vec<f64> = pairs()
        .iter()
        .map(|p| {
            let row = q[p.state as usize];
            row[p.action as usize] - (row[0].exp() + row[1].exp()).ln()
        })
        .collect();
    assert_close(
        &log_likelihood(MotionModel::MaxEntReward),
        &want,
        "maxent-reward",
    );
    // Spot check of one value written out: s0, a1: Q = (0.5, -1) -> 0.5 - ln(e^0.5 + e^-1).
    let s0a1 = 0.5 - (0.5f64.exp() + (-1.0f64).exp()).ln();
    assert!((want[0] - s0a1).abs() < 1e-12);
}

#[test]
fn lmdp_value_log_p_normalises_the_desirability_over_actions() {
    let z: Vec<f64> = F.iter().map(|f| f.exp()).collect();
    // sum_s' P(s'|s,a) z(s') for every (s, a).
    let pz = [
        [z[1], 0.5 * z[1] + 0.5 * z[2]],
        [0.25 * z[0] + 0.75 * z[2], z[1]],
        [z[2], z[0]],
    ];
    let want: Vec<f64> = pairs()
        .iter()
        .map(|p| {
            let row = pz[p.state as usize];
            (row[p.action as usize] / (row[0] + row[1])).ln()
        })
        .collect();
    assert_close(&log_likelihood(MotionModel::LmdpValue), &want, "lmdp-value");
}

#[test]
fn boltzmann_q_log_p_is_a_softmax_of_b_q() {
    let (q, b) = (q_by_hand(), 1.7);
    let want: Vec<f64> = pairs()
        .iter()
        .map(|p| {
            let row = q[p.state as usize];
            b * row[p.action as usize] - ((b * row[0]).exp() + (b * row[1]).exp()).ln()
        })
        .collect();
    let got = log_likelihood(MotionModel::BoltzmannQ { confidence: b });
    assert_close(&got, &want, "boltzmann-q");
}

#[test]
fn noisy_boltzmann_q_mixes_the_softmax_with_a_uniform_choice() {
    let (q, b, noise) = (q_by_hand(), 1.7, 0.3);
    let want: Vec<f64> = pairs()
        .iter()
        .map(|p| {
            let row = q[p.state as usize];
            let softmax =
                (b * row[p.action as usize]).exp() / ((b * row[0]).exp() + (b * row[1]).exp());
            ((1.0 - noise) * softmax + noise / 2.0).ln()
        })
        .collect();
    let got = log_likelihood(MotionModel::NoisyBoltzmannQ {
        confidence: b,
        noise,
    });
    assert_close(&got, &want, "noisy-boltzmann-q");
    // No noise is plain Boltzmann.
    let plain = log_likelihood(MotionModel::BoltzmannQ { confidence: b });
    let zero = log_likelihood(MotionModel::NoisyBoltzmannQ {
        confidence: b,
        noise: 0.0,
    });
    assert_close(&zero, &plain, "noisy-boltzmann-q with noise 0");
}

#[test]
fn noisy_boltzmann_q_stays_finite_where_the_softmax_underflows() {
    // A Q gap of 2000 underflows exp in f32: the mixture keeps log(noise / A) for the
    // dispreferred action instead of -inf.
    let dev = Device::flex();
    let model = VrFunctionConfig::Linear(LinearVrConfig::new(3)).init(&dev);
    let model = params::assign(model, &[0.0, -1000.0, 1000.0, 0.0]);
    let data = BatchBuilder::new(3).build(&transitions(), &pairs());
    let batch = PairBatch::new(&data, &dev);
    let motion = MotionModel::NoisyBoltzmannQ {
        confidence: 1.0,
        noise: 0.2,
    };
    let got: Vec<f64> =
        graph::log_likelihood(&model, &feature_table(&one_hot(), &dev), &batch, motion)
            .into_data()
            .try_into_vec_as::<f64>()
            .unwrap();
    // s0, a1: Q = (-1000, 0): the preferred action, log(0.8 + 0.1).
    assert!((got[0] - 0.9f64.ln()).abs() < 1e-5, "{got:?}");
    // s1, a0: Q = (750, -1000): preferred; s2, a1: Q = (1000, 0): dispreferred, log(0.1).
    assert!((got[1] - 0.9f64.ln()).abs() < 1e-5, "{got:?}");
    assert!((got[2] - 0.1f64.ln()).abs() < 1e-5, "{got:?}");
}

#[test]
fn split_heads_join_as_r_plus_gamma_v_and_report_r() {
    let dev = Device::flex();
    let features = common::random_features(3, 3, 5);
    let table = feature_table(&features, &dev);
    let gamma = 0.8;
    dev.seed(1);
    let model =
        VrFunctionConfig::Split(SplitVrConfig::new(3).with_hidden(vec![8]).with_gamma(gamma))
            .init(&dev);
    let host = |t: burn::tensor::Tensor<1>| t.into_data().try_into_vec_as::<f64>().unwrap();
    let f = host(model.forward(table.clone()));
    let r = host(model.reward_head(table.clone()).unwrap());
    let v = host(model.value_head(table.clone()).unwrap());
    for s in 0..3 {
        assert!((f[s] - (r[s] + gamma * v[s])).abs() < 1e-5, "state {s}");
    }
    // The extraction reports the reward head, with Q and V of f as for every family.
    let ex = extract(
        &model,
        &features,
        &transitions(),
        gamma,
        Backup::LogSumExp,
        &dev,
        2,
    );
    for s in 0..3 {
        assert!(
            (ex.r[s] as f64 - r[s]).abs() < 1e-5,
            "state {s}: reported reward"
        );
        assert!((ex.f[s] as f64 - f[s]).abs() < 1e-5, "state {s}: f");
    }
    // The penalty, by hand: mean over the states of (V_head - logsumexp_a Q)^2.
    let all: Vec<Step> = (0..3)
        .map(|state| Step {
            state,
            action: 0,
            goal: None,
        })
        .collect();
    let batch = PairBatch::new(&BatchBuilder::new(3).build(&transitions(), &all), &dev);
    let penalty = graph::consistency_penalty(&model, &table, &batch, Backup::LogSumExp, None)
        .unwrap()
        .into_scalar::<f64>();
    let t = transitions();
    let mut want = 0.0;
    for (s, v_head) in v.iter().enumerate() {
        let q: Vec<f64> = (0..2).map(|a| t.expect(s, a, &f)).collect();
        let lse = q.iter().map(|x| x.exp()).sum::<f64>().ln();
        want += (v_head - lse).powi(2) / 3.0;
    }
    assert!(
        (penalty - want).abs() < 1e-5,
        "penalty {penalty} against {want}"
    );
    // A family without a value head has no penalty and reports f - gamma V.
    let linear = VrFunctionConfig::Linear(LinearVrConfig::new(3)).init(&dev);
    assert!(graph::consistency_penalty(&linear, &table, &batch, Backup::Max, None).is_none());
}
