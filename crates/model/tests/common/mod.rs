//! Small random MDPs, features and demonstrations for the model tests.
#![allow(dead_code)]

use burn::tensor::{Device, FloatDType, Tensor, TensorData};
use fairl_mdp::{Features, Step, Transitions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random MDP: every (s, a) has 1..=max_succ distinct successors with random probabilities.
pub fn random_transitions(
    states: usize,
    actions: usize,
    max_succ: usize,
    seed: u64,
) -> Transitions {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Transitions::from_fn(states, actions, |_, _, row| {
        let n = rng.random_range(1..=max_succ);
        let mut weights = Vec::new();
        let mut chosen = Vec::new();
        while chosen.len() < n {
            let s = rng.random_range(0..states) as u32;
            if !chosen.contains(&s) {
                chosen.push(s);
                weights.push(rng.random_range(0.1..1.0f64));
            }
        }
        let total: f64 = weights.iter().sum();
        row.extend(
            chosen
                .into_iter()
                .zip(weights)
                .map(|(s, w)| (s, (w / total) as f32)),
        );
    })
    .unwrap()
}

pub fn random_features(states: usize, dim: usize, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = (0..states * dim)
        .map(|_| rng.random_range(-1.0..1.0f32))
        .collect();
    Features::new((0..dim).map(|i| format!("x{i}")).collect(), data).unwrap()
}

pub fn random_pairs(states: usize, actions: usize, n: usize, seed: u64) -> Vec<Step> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| Step {
            state: rng.random_range(0..states) as u32,
            action: rng.random_range(0..actions) as u32,
            goal: None,
        })
        .collect()
}

pub fn feature_table(features: &Features, device: &Device) -> Tensor<2> {
    Tensor::from_data(
        TensorData::new(
            features.data().to_vec(),
            [features.states(), features.dim()],
        ),
        device,
    )
}

pub fn all_backups() -> Vec<fairl_mdp::Backup> {
    use fairl_mdp::Backup;
    vec![
        Backup::Max,
        Backup::LogSumExp,
        Backup::GSoft { k: 3.0 },
        Backup::PNorm { k: 4.0 },
    ]
}

pub fn all_motions() -> Vec<fairl_mdp::MotionModel> {
    use fairl_mdp::MotionModel;
    vec![
        MotionModel::BoltzmannQ { confidence: 1.7 },
        MotionModel::NoisyBoltzmannQ {
            confidence: 1.3,
            noise: 0.25,
        },
        MotionModel::MaxEntReward,
        MotionModel::LmdpValue,
    ]
}

/// `t` without the (state, action) pairs where `keep` is false: those actions become
/// unavailable (empty rows), and a state that keeps none is a dead end.
pub fn without_pairs(t: &Transitions, keep: impl Fn(usize, usize) -> bool) -> Transitions {
    Transitions::from_fn(t.states(), t.actions(), |s, a, row| {
        if keep(s, a) {
            let (next, p) = t.successors(s, a);
            row.extend(next.iter().copied().zip(p.iter().copied()));
        }
    })
    .unwrap()
}

/// A random MDP with variable action sets: state s keeps action a unless (s + 2a) % 5 < 2 (every
/// state keeps at least one, some keep exactly one), and the last state is a dead end (no
/// action at all).
pub fn masked_transitions(
    states: usize,
    actions: usize,
    max_succ: usize,
    seed: u64,
) -> Transitions {
    let full = random_transitions(states, actions, max_succ, seed);
    without_pairs(&full, |s, a| {
        s + 1 < states && (a == s % actions || (s + 2 * a) % 5 >= 2)
    })
}

/// Random pairs of available actions only (none at a dead end).
pub fn available_pairs(t: &Transitions, n: usize, seed: u64) -> Vec<Step> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pairs = Vec::with_capacity(n);
    while pairs.len() < n {
        let s = rng.random_range(0..t.states());
        let a = rng.random_range(0..t.actions());
        if t.available(s, a) {
            pairs.push(Step {
                state: s as u32,
                action: a as u32,
                goal: None,
            });
        }
    }
    pairs
}

/// A flex device computing in f64, so that comparisons and finite differences hold to tight
/// tolerances. The float type is a global setting that fails once the device is in use (by
/// another test of the same binary in f32): the probe checks that it holds.
pub fn f64_device() -> Device {
    let mut base = Device::flex();
    let _ = base.configure(FloatDType::F64);
    let probe = Tensor::<1>::zeros([1], &base);
    assert_eq!(
        probe.dtype(),
        burn::tensor::DType::F64,
        "flex was initialised in f32 first"
    );
    base
}

/// `n` values uniform in [-1, 1), seeded.
pub fn uniform(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// A row-major `[rows, cols]` tensor of `values`.
pub fn matrix(values: &[f64], rows: usize, cols: usize, dev: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values.to_vec(), [rows, cols]), dev)
}

/// A tensor's values as f64.
pub fn read<const D: usize>(t: Tensor<D>) -> Vec<f64> {
    t.into_data().iter::<f64>().collect()
}

/// Asserts that `analytic[i]` matches the central difference of `eval` at `theta` (step 1e-6,
/// within 1e-6 + 1e-5 |numeric|) for every `i` of `indices`; `what` names the case.
pub fn assert_finite_differences(
    theta: &[f64],
    indices: impl IntoIterator<Item = usize>,
    analytic: &[f64],
    eval: impl Fn(&[f64]) -> f64,
    what: &str,
) {
    let eps = 1e-6;
    for i in indices {
        let mut plus = theta.to_vec();
        plus[i] += eps;
        let mut minus = theta.to_vec();
        minus[i] -= eps;
        let numeric = (eval(&plus) - eval(&minus)) / (2.0 * eps);
        assert!(
            (numeric - analytic[i]).abs() <= 1e-6 + 1e-5 * numeric.abs(),
            "{what}: d/dtheta[{i}] analytic {} vs numeric {numeric}",
            analytic[i]
        );
    }
}
