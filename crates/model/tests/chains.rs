//! Exact single exits (`fairl_model::chains`): f on a successor unrolls the chain of single exits
//! after it, in the training batches and in the full-state pass alike, and a chain stops at the
//! trip's goal.

mod common;

use burn::tensor::{Device, Tensor, TensorData};
use fairl_mdp::{Backup, Features, Step, Transitions};
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::chains::SingleExits;
use fairl_model::extract::extract_toward;
use fairl_model::graph;
use fairl_model::vr::{SplitVrConfig, VrFunction, VrFunctionConfig};

const GAMMA: f64 = 0.9;

/// Eight states, two actions. 0 chooses between the chains 1 -> 2 -> 5 and 3 -> 4; 4 has one
/// action but an uncertain successor (5 or 0), so it is not a single exit; 5 chooses between 0
/// and 6; 6 -> 7 -> 6 is a cycle of single exits.
fn graph() -> Transitions {
    // (state, action) -> successors with probabilities; absent: unavailable.
    let rows: Vec<Vec<(u32, f32)>> = vec![
        vec![(1, 1.0)],           // 0, a0
        vec![(3, 1.0)],           // 0, a1
        vec![(2, 1.0)],           // 1, a0
        vec![],                   // 1, a1
        vec![(5, 1.0)],           // 2, a0
        vec![],                   // 2, a1
        vec![],                   // 3, a0
        vec![(4, 1.0)],           // 3, a1
        vec![(5, 0.5), (0, 0.5)], // 4, a0: uncertain
        vec![],                   // 4, a1
        vec![(0, 1.0)],           // 5, a0
        vec![(6, 1.0)],           // 5, a1
        vec![(7, 1.0)],           // 6, a0
        vec![],                   // 6, a1
        vec![(6, 1.0)],           // 7, a0
        vec![],                   // 7, a1
    ];
    let mut offsets = vec![0];
    let (mut next, mut probs) = (Vec::new(), Vec::new());
    for row in rows {
        for (t, p) in row {
            next.push(t);
            probs.push(p);
        }
        offsets.push(next.len());
    }
    Transitions::new(8, 2, offsets, next, probs).unwrap()
}

fn features() -> Features {
    let d = 3;
    let data: Vec<f32> = (0..8 * d)
        .map(|i| ((i * 37 % 11) as f32) / 5.0 - 1.0)
        .collect();
    Features::new((0..d).map(|j| format!("x{j}")).collect(), data).unwrap()
}

/// Each state's row beside `goal`'s: `[states, 2 d]`.
fn goal_table(features: &Features, goal: u32) -> Features {
    let mut data = Vec::new();
    for s in 0..features.states() {
        data.extend_from_slice(features.row(s));
        data.extend_from_slice(features.row(goal as usize));
    }
    let names = (0..2 * features.dim()).map(|j| format!("c{j}")).collect();
    Features::new(names, data).unwrap()
}

fn model(device: &Device, gamma: f64) -> VrFunction {
    device.seed(5);
    let split = SplitVrConfig::new(6)
        .with_hidden(vec![8])
        .with_reward_hidden(Some(vec![4]))
        .with_reward_inputs(Some(3))
        .with_gamma(gamma);
    VrFunctionConfig::Split(split).init(device)
}

fn to_vec(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap()
}

#[test]
fn single_exits_are_the_states_with_one_certain_successor_and_cycles_end() {
    let exits = SingleExits::new(&graph(), None);
    let next: Vec<Option<u32>> = (0..8).map(|s| exits.next(s)).collect();
    // 0 and 5 choose; 4's successor is uncertain; the cycle 6 -> 7 -> 6 is cut at 6.
    assert_eq!(
        next,
        vec![None, Some(2), Some(5), Some(4), None, None, None, Some(6)]
    );
    assert_eq!(exits.count(), 4);
    // A terminal state is never a single exit.
    let terminal = [false, false, true, false, false, false, false, false];
    assert_eq!(SingleExits::new(&graph(), Some(&terminal)).next(2), None);
    // A walk stops at the first choice, or at the goal.
    let mut seen = Vec::new();
    assert_eq!(exits.walk(1, None, |c, k| seen.push((c, k))), (5, 2));
    assert_eq!(seen, vec![(1, 0), (2, 1)]);
    assert_eq!(exits.walk(1, Some(2), |_, _| {}), (2, 1));
    assert_eq!(exits.walk(0, Some(2), |_, _| {}), (0, 0));
}

#[test]
fn the_batch_and_the_extraction_unroll_the_same_chains() {
    // At a discount of 0 too, where gamma^0 = 1 must not come out of 0 x ln 0.
    for gamma in [GAMMA, 0.0] {
        batch_and_extraction_agree(gamma);
    }
}

fn batch_and_extraction_agree(gamma: f64) {
    let device = Device::flex();
    let (t, x) = (graph(), features());
    let model = model(&device, gamma);
    let exits = SingleExits::new(&t, None);
    for goal in [2u32, 5, 6] {
        let table = goal_table(&x, goal);
        // The model's own f toward the goal, and its reward head, on every state.
        let rows = Tensor::<2>::from_data(TensorData::new(table.data().to_vec(), [8, 6]), &device);
        let f_model = to_vec(model.forward(rows.clone()));
        let r = to_vec(model.reward_head(rows).unwrap());
        let plain = extract_toward(
            &model,
            &table,
            &t,
            goal,
            None,
            gamma,
            Backup::LogSumExp,
            &device,
            3,
        )
        .unwrap();
        let exact = extract_toward(
            &model,
            &table,
            &t,
            goal,
            Some(&exits),
            gamma,
            Backup::LogSumExp,
            &device,
            3,
        )
        .unwrap();
        // By hand: f(s) = r(s) + gamma f(next(s)) at the single exits before a choice or the goal.
        let mut want = f_model.clone();
        want[goal as usize] = r[goal as usize];
        for s in [7u32, 2, 1, 4, 3] {
            if let Some(n) = exits.next(s).filter(|_| s != goal) {
                want[s as usize] = (r[s as usize] as f64 + gamma * want[n as usize] as f64) as f32;
            }
        }
        for (s, (got, want)) in exact.f.iter().zip(&want).enumerate() {
            assert!(
                (got - want).abs() < 1e-5,
                "goal {goal} state {s}: {got} vs {want}"
            );
        }
        // Without single exits the value head is read everywhere: f differs along the chains
        // (at a discount of 0 f is r either way).
        assert_eq!(plain.f[0], exact.f[0]);
        if gamma > 0.0 {
            assert_ne!(plain.f[1], exact.f[1]);
        }
        // The training batch of every (state, goal) gives the same Q as the extraction.
        let pairs: Vec<Step> = (0..8u32)
            .filter(|&s| s != goal)
            .map(|s| Step {
                state: s,
                action: t.actions_of(s as usize).next().unwrap() as u32,
                goal: Some(goal),
            })
            .collect();
        let data = BatchBuilder::new(8)
            .with_single_exits(exits.clone())
            .build(&t, &pairs);
        let batch = PairBatch::new(&data, &device);
        let features_table =
            Tensor::<2>::from_data(TensorData::new(x.data().to_vec(), [8, 3]), &device);
        let q: Vec<f32> = graph::q_values(&model, &features_table, &batch)
            .into_data()
            .try_into_vec_as::<f32>()
            .unwrap();
        for (row, p) in pairs.iter().enumerate() {
            for a in t.actions_of(p.state as usize) {
                let (qb, qe) = (q[row * 2 + a], exact.q[p.state as usize * 2 + a]);
                assert!(
                    (qb - qe).abs() < 1e-5,
                    "goal {goal} state {} action {a}: {qb} vs {qe}",
                    p.state
                );
            }
        }
    }
}

#[test]
fn stacked_members_unroll_their_own_chains() {
    let device = Device::flex();
    let t = graph();
    let exits = SingleExits::new(&t, None);
    let mut builder = BatchBuilder::new(8).with_single_exits(exits);
    let pair = |state, action, goal| Step {
        state,
        action,
        goal: Some(goal),
    };
    let a = builder.build(&t, &[pair(0, 0, 5), pair(5, 1, 6)]);
    let b = builder.build(&t, &[pair(5, 0, 2)]);
    let stacked = PairBatch::stacked(&[a.clone(), b.clone()], &device).unwrap();
    let chains = stacked.chains.as_ref().unwrap();
    let data = fairl_model::chains::ChainData::stacked(&[
        a.chains.as_ref().unwrap(),
        b.chains.as_ref().unwrap(),
    ]);
    assert_eq!(chains.slots, a.successors.len() + b.successors.len());
    // Member b's chain states follow member a's, and its entries point past them.
    let offset = a.chains.as_ref().unwrap().states.len() as i32;
    assert_eq!(stacked.member_chain_states().unwrap().len(), 2);
    let b_chains = b.chains.as_ref().unwrap();
    for (u, present) in b_chains.present.chunks(b_chains.width).enumerate() {
        for (j, &on) in present.iter().enumerate() {
            if on > 0.0 {
                let at = (a.successors.len() + u) * data.width + j;
                assert_eq!(
                    data.entries[at],
                    b_chains.entries[u * b_chains.width + j] + offset
                );
            }
        }
    }
}
