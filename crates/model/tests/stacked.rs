//! Members stacked on a member axis ([`StackedVr`], [`PairBatch::stacked`]) compute, member by
//! member, the bits of their separate computations: the loss, its gradient at every parameter
//! and Adam's steps, with each member on its own minibatch.

mod common;

use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use common::*;
use fairl_mdp::{Backup, MotionModel, Step, Transitions};
use fairl_model::batch::{BatchBuilder, PairBatch, PairBatchData};
use fairl_model::graph;
use fairl_model::params;
use fairl_model::vr::{
    Activation, Heads, MlpVrConfig, SplitVrConfig, StackedVr, VrFunction, VrFunctionConfig,
};

const STATES: usize = 30;
const ACTIONS: usize = 4;
const D: usize = 6;

/// The training loss of one model's batch (the likelihood, the consistency penalty on the
/// batch's states and the reward prior, the default step's terms): `[1]`, or `[M]` stacked.
fn loss(model: &(impl Heads + ?Sized), table: &Tensor<2>, batch: &PairBatch) -> Tensor<1> {
    let motion = MotionModel::BoltzmannQ { confidence: 1.0 };
    let f = graph::successor_values(model, table, batch);
    let (nll, _) = graph::loss_and_nll_of(model, f.clone(), batch, motion, 0.01);
    let mut loss = nll;
    if let Some(p) = graph::consistency_penalty_of(model, table, batch, f, Backup::LogSumExp, None)
    {
        loss = loss + p.mul_scalar(0.3);
    }
    if let Some(r) = graph::reward_square(model, table, batch) {
        loss = loss + r.mul_scalar(0.1);
    }
    loss
}

fn configs() -> Vec<(VrFunctionConfig, &'static str)> {
    let split = SplitVrConfig::new(D + 2)
        .with_hidden(vec![6, 4])
        .with_reward_hidden(Some(vec![3]))
        .with_reward_inputs(Some(D));
    // The D + 2 columns read as [x_s | x_g], the value head also reading the goal differences
    // of the last column of each half.
    let differences = SplitVrConfig::new(D + 2)
        .with_hidden(vec![5])
        .with_reward_hidden(Some(vec![]))
        .with_reward_inputs(Some(3))
        .with_goal_differences(Some(1));
    vec![
        (VrFunctionConfig::Split(split), "split heads"),
        (
            VrFunctionConfig::Split(differences),
            "split heads, goal differences",
        ),
        (
            VrFunctionConfig::Mlp(
                MlpVrConfig::new(D + 2)
                    .with_hidden(vec![8])
                    .with_activation(Activation::Relu),
            ),
            "mlp relu",
        ),
        (
            VrFunctionConfig::Mlp(
                MlpVrConfig::new(D + 2)
                    .with_hidden(vec![4, 3])
                    .with_activation(Activation::Elu),
            ),
            "mlp elu",
        ),
    ]
}

/// The gradient of each member as a module of its values, stacked: what the stacked model's
/// gradient must equal.
fn stacked_gradients(members: &[VrFunction], grads: &[Vec<f64>]) -> Vec<f64> {
    let as_values: Vec<VrFunction> = members
        .iter()
        .zip(grads)
        .map(|(m, g)| params::assign(m.clone(), g))
        .collect();
    params::flatten(&StackedVr::stack(&as_values).unwrap())
}

fn adam() -> ModuleOptimizer {
    AdamConfig::new()
        .with_weight_decay(Some(WeightDecayConfig::new(0.01)))
        .init()
}

/// Successors of (s, a): three for every state (`uneven` false), or 1 + s mod 3.
fn transitions(uneven: bool) -> Transitions {
    Transitions::from_fn(STATES, ACTIONS, |s, a, row| {
        let next = |i: usize| ((s * 7 + a * 3 + i * 11) % STATES) as u32;
        let p: &[f32] = match (uneven, s % 3) {
            (true, 0) => &[1.0],
            (true, 1) => &[0.6, 0.4],
            _ => &[0.5, 0.3, 0.2],
        };
        row.extend(p.iter().enumerate().map(|(i, &p)| (next(i), p)));
    })
    .unwrap()
}

/// Three members, three steps, each member on its own minibatch of `pairs(member, step)`: the
/// stacked losses, gradients and Adam steps are each member's own, to the bit.
fn check(transitions: &Transitions, pairs: impl Fn(u64, u64) -> Vec<Step>) {
    let ad = Device::flex().autodiff();
    let table = feature_table(&random_features(STATES, D + 2, 4), &ad);
    for (config, label) in configs() {
        let members: Vec<VrFunction> = (0..3)
            .map(|i| {
                ad.seed(100 + i);
                config.init(&ad)
            })
            .collect();
        let mut stacked = StackedVr::stack(&members).expect(label);
        let mut separate = members.clone();
        let mut optims: Vec<ModuleOptimizer> = (0..3).map(|_| adam()).collect();
        let mut stacked_optim = adam();
        for step in 0..3u64 {
            let datas: Vec<PairBatchData> = (0..3u64)
                .map(|i| BatchBuilder::new(STATES).build(transitions, &pairs(i, step)))
                .collect();
            let batch = PairBatch::stacked(&datas, &ad).expect("one MDP");
            let losses = loss(&stacked, &table, &batch);
            let stacked_grads = losses.clone().sum().backward();
            let got = params::gradient(&stacked, &stacked_grads);
            let mut member_grads = Vec::new();
            let mut expected_losses = Vec::new();
            for (i, m) in separate.iter().enumerate() {
                let l = loss(m, &table, &PairBatch::new(&datas[i], &ad));
                expected_losses.push(l.clone().into_scalar::<f32>().to_bits());
                member_grads.push(params::gradient(m, &l.backward()));
            }
            let losses: Vec<f32> = losses.into_data().try_to_vec().unwrap();
            let losses: Vec<u32> = losses.iter().map(|v| v.to_bits()).collect();
            assert_eq!(losses, expected_losses, "{label}, step {step}: losses");
            let expected = stacked_gradients(&separate, &member_grads);
            assert_eq!(got.len(), expected.len());
            for (j, (a, b)) in got.iter().zip(&expected).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{label}, step {step}, gradient {j}"
                );
            }
            // One Adam step over the stacked parameters, one per member apart.
            let grads = GradientsParams::from_grads(stacked_grads, &stacked);
            stacked = stacked_optim.step(0.05, stacked, grads);
            separate = separate
                .into_iter()
                .zip(&mut optims)
                .enumerate()
                .map(|(i, (m, optim))| {
                    let l = loss(&m, &table, &PairBatch::new(&datas[i], &ad));
                    let grads = GradientsParams::from_grads(l.backward(), &m);
                    optim.step(0.05, m, grads)
                })
                .collect();
        }
        let apart: Vec<Vec<f64>> = separate.iter().map(params::flatten).collect();
        let together: Vec<Vec<f64>> = stacked.unstack().iter().map(params::flatten).collect();
        for (i, (a, b)) in together.iter().zip(&apart).enumerate() {
            let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(
                same && a.len() == b.len(),
                "{label}: member {i} after three steps"
            );
        }
    }
}

#[test]
fn members_keep_their_bits_through_losses_gradients_and_adam_steps() {
    // Each member its own minibatch, of its own size.
    check(&transitions(false), |i, step| {
        random_pairs(STATES, ACTIONS, 9 + 4 * i as usize, 10 * step + i)
    });
}

/// A member whose minibatch has fewer successors per (state, action) than another's is padded
/// to the larger `k`: the same bits.
#[test]
fn members_with_fewer_successors_keep_their_bits() {
    check(&transitions(true), |i, step| {
        let pairs = random_pairs(STATES, ACTIONS, 12, 10 * step + i);
        // Member 0 sees states with one successor only (k = 1), the others every state.
        pairs
            .into_iter()
            .map(|p| match i {
                0 => Step {
                    state: p.state - p.state % 3,
                    ..p
                },
                _ => p,
            })
            .collect()
    });
}

/// Variable action sets (issue #34): members whose minibatches have masked rows and a member
/// whose minibatch has none (only states with every action) keep their bits when stacked.
#[test]
fn members_with_and_without_masks_keep_their_bits() {
    // States 0 mod 3 keep every action; the others lose actions (some all but one).
    let t = without_pairs(&transitions(true), |s, a| {
        s % 3 == 0 || a <= s % 3 || a == 3
    });
    let full_states: Vec<u32> = (0..STATES as u32).filter(|s| s % 3 == 0).collect();
    check(&t, |i, step| {
        let pairs = available_pairs(&t, 10 + 3 * i as usize, 10 * step + i);
        match i {
            0 => pairs
                .into_iter()
                .map(|p| Step {
                    state: full_states[p.state as usize % full_states.len()],
                    ..p
                })
                .collect(),
            _ => pairs,
        }
    });
    let only_full: Vec<Step> = full_states
        .iter()
        .map(|&s| Step {
            state: s,
            action: 1,
            goal: None,
        })
        .collect();
    assert!(BatchBuilder::new(STATES)
        .build(&t, &only_full)
        .unavailable
        .is_none());
    let some = available_pairs(&t, 10, 1);
    assert!(BatchBuilder::new(STATES)
        .build(&t, &some)
        .unavailable
        .is_some());
}

/// Stacking and taking apart gives back the members, and the stacked inference (no autodiff)
/// gives each member's f, reward and value to the bit.
#[test]
fn stack_and_unstack_round_trip() {
    let device = Device::flex();
    let table = feature_table(&random_features(STATES, D + 2, 5), &device);
    for (config, label) in configs() {
        let members: Vec<VrFunction> = (0..4)
            .map(|i| {
                device.seed(7 + i);
                config.init(&device)
            })
            .collect();
        let stacked = StackedVr::stack(&members).expect(label);
        assert_eq!(stacked.members(), 4);
        for (a, b) in stacked.unstack().iter().zip(&members) {
            assert_eq!(params::flatten(a), params::flatten(b), "{label}");
        }
        let blocks = [3, 9, 1, 17];
        let rows: Vec<i32> = (0..30).map(|i| (i * 13 % STATES) as i32).collect();
        let index = Tensor::<1, burn::tensor::Int>::from_data(TensorData::new(rows, [30]), &device);
        let x = table.clone().select(0, index);
        let f = stacked.forward(x.clone(), &blocks).into_data();
        let mut at = 0;
        let mut expected = Vec::new();
        for (m, &len) in members.iter().zip(&blocks) {
            expected.extend(
                m.forward(x.clone().narrow(0, at, len))
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap(),
            );
            at += len;
        }
        f.assert_eq(&TensorData::new(expected, [30]), true);
    }
    // Different shapes do not stack.
    device.seed(1);
    let a = MlpVrConfig::new(3).with_hidden(vec![4]).init(&device);
    let b = MlpVrConfig::new(3).with_hidden(vec![4, 4]).init(&device);
    assert!(StackedVr::stack(&[VrFunction::Mlp(a), VrFunction::Mlp(b)]).is_none());
}

/// The value head's goal-difference inputs: the rows, then max(0, v_g - v_s) and
/// max(0, v_s - v_g) of the last columns of each half.
#[test]
fn goal_difference_inputs_are_the_rectified_differences() {
    let device = Device::flex();
    let x = Tensor::<2>::from_data(
        TensorData::new(vec![1.0f32, 2.0, 5.0, 7.0, 0.5, 4.0], [1, 6]),
        &device,
    );
    let got: Vec<f32> = fairl_model::vr::goal_difference_inputs(x, 2)
        .into_data()
        .try_to_vec()
        .unwrap();
    // v_s = [2, 5], v_g = [0.5, 4]: ahead max(0, v_g - v_s) = [0, 0], behind [1.5, 1].
    assert_eq!(got, [1.0, 2.0, 5.0, 7.0, 0.5, 4.0, 0.0, 0.0, 1.5, 1.0]);
}
