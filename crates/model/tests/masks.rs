//! Variable action sets (issue #34) in the FAIRL graphs: an unavailable action never gets
//! probability, a backup over one available action is that action's Q, the full-state pass
//! agrees with the planner of the mdp crate, and an action index that is nowhere available
//! changes no bit of anything else.

mod common;

use burn::tensor::{Device, Tensor, TensorData};
use common::*;
use fairl_mdp::planning::value_iteration;
use fairl_mdp::{Backup, Mdp, Step, Transitions};
use fairl_model::backup::masked_backup;
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::extract::{end_episodes, extract};
use fairl_model::graph;
use fairl_model::mask::{unavailable_flags, ActionMask};
use fairl_model::vr::{MlpVrConfig, VrFunction, VrFunctionConfig};

const STATES: usize = 24;
const ACTIONS: usize = 3;

fn model(dim: usize, device: &Device) -> VrFunction {
    device.seed(5);
    VrFunctionConfig::Mlp(MlpVrConfig::new(dim).with_hidden(vec![8])).init(device)
}

/// Every (state, action) pair of the states that have an action.
fn every_pair(t: &Transitions) -> Vec<Step> {
    (0..t.states())
        .filter(|&s| t.action_count(s) > 0)
        .flat_map(|s| {
            (0..t.actions()).map(move |a| Step {
                state: s as u32,
                action: a as u32,
                goal: None,
            })
        })
        .collect()
}

#[test]
fn the_test_mdp_has_one_action_states_full_states_and_a_dead_end() {
    let t = masked_transitions(STATES, ACTIONS, 3, 1);
    let counts: Vec<usize> = (0..STATES).map(|s| t.action_count(s)).collect();
    assert!(
        counts.contains(&1) && counts.contains(&ACTIONS),
        "{counts:?}"
    );
    assert_eq!(counts[STATES - 1], 0);
    assert_eq!(counts.iter().filter(|&&c| c == 0).count(), 1);
}

#[test]
fn unavailable_actions_get_probability_exactly_zero_under_every_motion_model() {
    let device = Device::flex();
    let t = masked_transitions(STATES, ACTIONS, 3, 1);
    let features = random_features(STATES, 4, 2);
    let table = feature_table(&features, &device);
    let model = model(4, &device);
    let pairs = every_pair(&t);
    let batch = PairBatch::new(&BatchBuilder::new(STATES).build(&t, &pairs), &device);
    assert!(batch.mask.is_some());
    for motion in all_motions() {
        let ll: Vec<f32> = graph::log_likelihood(&model, &table, &batch, motion)
            .into_data()
            .try_to_vec()
            .unwrap();
        for (pairs, ll) in pairs.chunks(ACTIONS).zip(ll.chunks(ACTIONS)) {
            let s = pairs[0].state as usize;
            let mut total = 0.0f64;
            for (a, &l) in ll.iter().enumerate() {
                let p = l.exp();
                if t.available(s, a) {
                    assert!(
                        p > 0.0 && l.is_finite(),
                        "{motion} state {s} action {a}: {l}"
                    );
                } else {
                    assert_eq!(p, 0.0, "{motion} state {s} action {a}: log p = {l}");
                    assert!(l.is_finite(), "{motion} state {s} action {a}: {l}");
                }
                total += p as f64;
            }
            assert!((total - 1.0).abs() < 1e-5, "{motion} state {s}: {total}");
        }
    }
}

#[test]
fn a_backup_over_one_available_action_is_that_actions_q() {
    let device = Device::flex();
    // Row i keeps action i % 4 alone; the values cover both sides of the p-norm's guard (1).
    let rows = 8;
    let q: Vec<f32> = (0..rows * 4)
        .map(|i| (i as f32 * 0.37).sin() * 3.0)
        .collect();
    let flags: Vec<bool> = (0..rows * 4).map(|i| i % 4 != (i / 4) % 4).collect();
    let mask = ActionMask::new(&flags, 4, &device);
    assert_eq!(mask.counts, vec![1; rows]);
    let tensor = Tensor::<2>::from_data(TensorData::new(q.clone(), [rows, 4]), &device);
    for backup in all_backups().into_iter().chain([Backup::GSoft { k: 50.0 }]) {
        let v: Vec<f32> = masked_backup(tensor.clone(), backup, Some(&mask))
            .into_data()
            .try_to_vec()
            .unwrap();
        for (i, &v) in v.iter().enumerate() {
            let own = q[i * 4 + i % 4];
            match backup {
                Backup::Max | Backup::LogSumExp => assert_eq!(v, own, "{backup} row {i}"),
                // (q k) / k, and (q - c) + c below the guard: one rounding of q.
                _ => assert!(
                    (v - own).abs() <= 2.0 * f32::EPSILON * own.abs().max(1.0),
                    "{backup} row {i}: {v} against {own}"
                ),
            }
            if matches!(backup, Backup::PNorm { .. }) && own >= 1.0 {
                assert_eq!(v, own, "{backup} row {i}");
            }
        }
    }
}

#[test]
fn masked_backups_equal_the_planners_over_the_available_actions() {
    let device = Device::flex();
    let t = masked_transitions(STATES, ACTIONS, 3, 7);
    let q: Vec<f32> = (0..STATES * ACTIONS)
        .map(|i| (i as f32 * 0.91).cos() * 2.0 + 0.5)
        .collect();
    let flags = unavailable_flags(&t, 0..STATES).expect("some pairs are unavailable");
    let mask = ActionMask::new(&flags, ACTIONS, &device);
    let tensor = Tensor::<2>::from_data(TensorData::new(q.clone(), [STATES, ACTIONS]), &device);
    for backup in all_backups() {
        let v: Vec<f32> = masked_backup(tensor.clone(), backup, Some(&mask))
            .into_data()
            .try_to_vec()
            .unwrap();
        // The dead end (the last state) has no row to compare: it backs up zeros, unmasked.
        for (s, &v) in v.iter().enumerate().take(STATES - 1) {
            let row: Vec<f64> = (0..ACTIONS)
                .map(|a| match t.available(s, a) {
                    true => q[s * ACTIONS + a] as f64,
                    false => f64::NEG_INFINITY,
                })
                .collect();
            let planned = backup.apply(&row);
            assert!(
                (v as f64 - planned).abs() < 1e-5 * (1.0 + planned.abs()),
                "{backup} state {s}: {v} against {planned}"
            );
        }
        assert!(v[STATES - 1].is_finite(), "{backup}: the dead end");
    }
}

#[test]
fn value_iteration_on_the_extracted_reward_gives_back_v_with_variable_action_sets() {
    let device = Device::flex();
    // 0.7 * 3^(1/4) < 1: value iteration contracts under the p-norm too.
    let gamma = 0.7;
    let t = masked_transitions(STATES, ACTIONS, 3, 11);
    let dead_end = STATES as u32 - 1;
    let mut mdp = Mdp::new(gamma, t).unwrap();
    mdp.set_terminal(vec![dead_end]).unwrap();
    let features = random_features(STATES, 4, 12);
    let model = model(4, &device);
    for backup in all_backups() {
        let mut ex = extract(
            &model,
            &features,
            &mdp.transitions,
            gamma,
            backup,
            &device,
            7,
        );
        end_episodes(&mut ex, mdp.terminal(), gamma, backup);
        for (i, &q) in ex.q.iter().enumerate() {
            let available = mdp.transitions.available(i / ACTIONS, i % ACTIONS);
            assert_eq!(q == f32::NEG_INFINITY, !available, "{backup} Q entry {i}");
        }
        assert!(ex.v.iter().chain(&ex.r).chain(&ex.f).all(|x| x.is_finite()));
        let reward: Vec<f64> = ex.r.iter().map(|&r| r as f64).collect();
        let vi = value_iteration(&mdp, &reward, backup, 1e-10, 100_000);
        assert!(vi.converged, "{backup}");
        for (s, (&a, &b)) in vi.values.iter().zip(&ex.v).enumerate() {
            assert!(
                (a - b as f64).abs() < 1e-4,
                "{backup} state {s}: {a} against {b}"
            );
        }
    }
}

/// `t` with one more action index, `at`, available nowhere.
fn padded(t: &Transitions, at: usize) -> Transitions {
    Transitions::from_fn(t.states(), t.actions() + 1, |s, a, row| {
        if a != at {
            let (next, p) = t.successors(s, if a < at { a } else { a - 1 });
            row.extend(next.iter().copied().zip(p.iter().copied()));
        }
    })
    .unwrap()
}

fn bits(t: Tensor<1>) -> Vec<u32> {
    let v: Vec<f32> = t.into_data().try_to_vec().unwrap();
    v.iter().map(|x| x.to_bits()).collect()
}

/// A padded action that no state has changes no bit of the likelihood of the others, of R and
/// of the full-state pass, for every backup and motion model, wherever the index sits.
#[test]
fn an_action_index_available_nowhere_changes_no_bit() {
    let device = Device::flex();
    let t = random_transitions(STATES, ACTIONS, 3, 3);
    let features = random_features(STATES, 4, 4);
    let table = feature_table(&features, &device);
    let model = model(4, &device);
    let pairs = random_pairs(STATES, ACTIONS, 40, 5);
    let plain = PairBatch::new(&BatchBuilder::new(STATES).build(&t, &pairs), &device);
    assert!(plain.mask.is_none());
    for at in 0..=ACTIONS {
        let wide = padded(&t, at);
        let shifted: Vec<Step> = pairs
            .iter()
            .map(|p| Step {
                action: p.action + (p.action as usize >= at) as u32,
                ..*p
            })
            .collect();
        let batch = PairBatch::new(&BatchBuilder::new(STATES).build(&wide, &shifted), &device);
        assert!(batch.mask.is_some());
        for motion in all_motions() {
            let a = graph::log_likelihood(&model, &table, &plain, motion);
            let b = graph::log_likelihood(&model, &table, &batch, motion);
            assert_eq!(bits(a), bits(b), "{motion}, padded at {at}");
        }
        for backup in all_backups() {
            let a = graph::rewards(&model, &table, &plain, backup, 0.9);
            let b = graph::rewards(&model, &table, &batch, backup, 0.9);
            assert_eq!(bits(a), bits(b), "{backup}, padded at {at}");
            let a = extract(&model, &features, &t, 0.9, backup, &device, 10);
            let b = extract(&model, &features, &wide, 0.9, backup, &device, 10);
            assert_eq!((&a.v, &a.r, &a.f), (&b.v, &b.r, &b.f), "{backup} at {at}");
            let without: Vec<f32> =
                b.q.chunks(ACTIONS + 1)
                    .flat_map(|row| {
                        assert_eq!(row[at], f32::NEG_INFINITY);
                        row.iter()
                            .enumerate()
                            .filter(|&(a, _)| a != at)
                            .map(|(_, &q)| q)
                    })
                    .collect();
            assert_eq!(a.q, without, "{backup} at {at}");
        }
    }
}
