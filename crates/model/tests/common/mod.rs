//! Small random MDPs, features and demonstrations for the model tests.
#![allow(dead_code)]

use burn::tensor::{Device, Tensor, TensorData};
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
