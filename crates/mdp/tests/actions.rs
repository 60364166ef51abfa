//! Variable action sets (issue #34) in planning: an unavailable action is never chosen and never
//! gets probability, a backup over one available action equals that action's Q, a dead end ends
//! the episode, and padding an MDP with an action that is nowhere available changes no bit.

use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::metrics::expected_value_difference;
use fairl_mdp::planning::{
    boltzmann_policy, greedy_policy, greedy_policy_from_values, policy_evaluation, q_values,
    value_iteration, Policy,
};
use fairl_mdp::{Backup, Mdp, Transitions};

const NEG: f64 = f64::NEG_INFINITY;

const BACKUPS: [Backup; 4] = [
    Backup::Max,
    Backup::LogSumExp,
    Backup::GSoft { k: 10.0 },
    Backup::PNorm { k: 10.0 },
];

/// Four states, three action indices. State 0: action 0 to state 1, action 1 to state 2.
/// State 1: action 2 alone, to state 3. State 2: action 1 alone, a self-loop. State 3: a dead
/// end (no action), marked terminal.
fn road() -> Mdp {
    let t = Transitions::from_fn(4, 3, |s, a, out| match (s, a) {
        (0, 0) => out.push((1, 1.0)),
        (0, 1) | (2, 1) => out.push((2, 1.0)),
        (1, 2) => out.push((3, 1.0)),
        _ => {}
    })
    .unwrap();
    let mut mdp = Mdp::new(0.9, t).unwrap();
    mdp.set_terminal(vec![3]).unwrap();
    mdp
}

const REWARD: [f64; 4] = [0.0, 1.0, 0.2, 5.0];

#[test]
fn availability_queries() {
    let t = road().transitions;
    assert!(!t.all_available());
    assert_eq!(t.unavailable_pairs(), 12 - 4);
    assert!(t.available(0, 1) && !t.available(0, 2) && !t.available(3, 0));
    assert_eq!(t.actions_of(0).collect::<Vec<_>>(), [0, 1]);
    assert_eq!(t.actions_of(1).collect::<Vec<_>>(), [2]);
    assert_eq!(t.action_count(3), 0);
    let mask = t.availability().unwrap();
    assert_eq!(mask.iter().filter(|&&m| m).count(), 4);
    assert!(mask[5] && !mask[3]);
    // Unavailable rows have nothing to sum.
    assert_eq!(t.check_rows_sum_to_one(0.0), Ok(()));
}

#[test]
fn a_backup_over_one_action_is_its_q_and_a_dead_end_is_worth_zero() {
    let mdp = road();
    for backup in BACKUPS {
        let vi = value_iteration(&mdp, &REWARD, backup, 1e-13, 10_000);
        assert!(vi.converged, "{backup}");
        let v = &vi.values;
        // State 1's one action reaches the terminal state 3: Q = r(3) + gamma * 0, exactly.
        assert_eq!(v[1], 5.0, "{backup}");
        // State 2's one action loops: V = 0.2 + 0.9 V, so V = 2.
        assert!((v[2] - 2.0).abs() < 1e-11, "{backup}: {}", v[2]);
        assert_eq!(v[3], 0.0, "{backup}");
        // State 0 backs up its two available actions only.
        let expected = backup.apply(&[1.0 + 0.9 * v[1], 0.2 + 0.9 * v[2]]);
        assert!(
            (v[0] - expected).abs() < 1e-11,
            "{backup}: {} {expected}",
            v[0]
        );
    }
}

#[test]
fn unavailable_actions_are_never_chosen_and_never_get_probability() {
    let mdp = road();
    let vi = value_iteration(&mdp, &REWARD, Backup::Max, 1e-12, 10_000);
    let q = q_values(&mdp, &REWARD, &vi.values);
    for (i, &x) in q.iter().enumerate() {
        let (s, a) = (i / 3, i % 3);
        assert_eq!(
            x == NEG,
            !mdp.transitions.available(s, a),
            "Q({s}, {a}) = {x}"
        );
    }
    let greedy = greedy_policy(&q, 3);
    assert_eq!(greedy, [0, 2, 1, 0]);
    assert_eq!(greedy, greedy_policy_from_values(&mdp, &REWARD, &vi.values));
    for beta in [0.0, 1.0, 50.0] {
        let pi = boltzmann_policy(&q, 3, beta);
        for (i, &p) in pi.iter().enumerate() {
            if q[i] == NEG {
                assert_eq!(p, 0.0, "beta {beta}: pi[{i}]");
            }
        }
        // Rows of a state with actions sum to 1; the dead end's row is all 0.
        for s in 0..3 {
            let sum: f64 = pi[s * 3..s * 3 + 3].iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "beta {beta} state {s}: {sum}");
        }
        assert_eq!(&pi[9..], &[0.0; 3]);
    }
    assert_eq!(&boltzmann_policy(&q, 3, 0.0)[..3], &[0.5, 0.5, 0.0]);
}

#[test]
fn policy_evaluation_and_evd_over_the_available_actions() {
    let mdp = road();
    let vi = value_iteration(&mdp, &REWARD, Backup::Max, 1e-12, 10_000);
    let greedy = greedy_policy_from_values(&mdp, &REWARD, &vi.values);
    let pe = policy_evaluation(&mdp, &REWARD, Policy::Deterministic(&greedy), 1e-12, 10_000);
    for (a, b) in pe.values.iter().zip(&vi.values) {
        assert!((a - b).abs() < 1e-10, "{a} {b}");
    }
    let pi = boltzmann_policy(&q_values(&mdp, &REWARD, &vi.values), 3, 1.0);
    let pe = policy_evaluation(&mdp, &REWARD, Policy::Stochastic(&pi), 1e-12, 10_000);
    assert!(pe.converged && pe.values.iter().all(|v| v.is_finite()));
    assert_eq!(expected_value_difference(&mdp, &REWARD, &REWARD), 0.0);
    // A learned reward that prefers state 2 sends state 0 there: V*(0) = 5.5 against 2.
    let evd = expected_value_difference(&mdp, &REWARD, &[0.0, 0.0, 10.0, 0.0]);
    assert!((evd - 3.5 / 4.0).abs() < 1e-7, "{evd}");
}

#[test]
#[should_panic(expected = "action 0 in state 1")]
fn evaluating_a_policy_that_takes_an_unavailable_action_panics() {
    let mdp = road();
    policy_evaluation(
        &mdp,
        &REWARD,
        Policy::Deterministic(&[0, 0, 1, 0]),
        1e-9,
        100,
    );
}

#[test]
fn a_non_terminal_dead_end_ends_the_episode() {
    // The same road without `terminal`: planning still gives the dead end V = 0.
    let mdp = Mdp::new(0.9, road().transitions).unwrap();
    assert_eq!(mdp.episode_ends().unwrap(), [false, false, false, true]);
    let vi = value_iteration(&mdp, &REWARD, Backup::LogSumExp, 1e-12, 10_000);
    assert_eq!((vi.values[3], vi.values[1]), (0.0, 5.0));
}

#[test]
fn backups_of_padded_rows_equal_those_of_the_available_entries() {
    for backup in BACKUPS {
        for q in [[0.3, -1.7, 2.5], [4.0, 1.5, 9.0]] {
            let padded = [NEG, q[0], q[1], NEG, q[2]];
            assert_eq!(backup.apply(&padded), backup.apply(&q), "{backup}");
            let (mut w, mut wp) = ([0.0; 3], [0.0; 5]);
            let v = backup.apply_with_weights(&q, &mut w);
            assert_eq!(backup.apply_with_weights(&padded, &mut wp), v, "{backup}");
            assert_eq!([wp[1], wp[2], wp[4]], w, "{backup}");
            assert_eq!((wp[0], wp[3]), (0.0, 0.0), "{backup}");
            // Finite differences of the padded row on its available entries.
            for (i, wi) in [(1, wp[1]), (2, wp[2]), (4, wp[4])] {
                let h = 1e-6;
                let (mut up, mut down) = (padded, padded);
                up[i] += h;
                down[i] -= h;
                let fd = (backup.apply(&up) - backup.apply(&down)) / (2.0 * h);
                assert!((fd - wi).abs() < 1e-5, "{backup} entry {i}: {fd} {wi}");
            }
        }
        // One available action: the backup is its Q (pnorm: exactly when q >= 1, else within
        // a rounding of the shift).
        for q in [-3.25, 0.3, 1.0, 7.5] {
            let v = backup.apply(&[NEG, q, NEG]);
            if matches!(backup, Backup::PNorm { .. }) && q < 1.0 {
                assert!(
                    (v - q).abs() <= 4.0 * f64::EPSILON * (1.0 + q.abs()),
                    "{v} {q}"
                );
            } else {
                assert_eq!(v, q, "{backup}");
            }
        }
        assert_eq!(backup.apply(&[NEG, NEG]), NEG, "{backup}");
    }
}

#[test]
fn padding_with_an_action_nowhere_available_changes_no_bit() {
    let data = ObjectworldConfig::default().generate().unwrap();
    let (mdp, reward) = (&data.mdp, data.reward.as_ref().unwrap());
    let (states, actions) = (mdp.states(), mdp.actions());
    // The same MDP with one more action index, unavailable everywhere, in the middle (index 2).
    let t = Transitions::from_fn(states, actions + 1, |s, a, out| {
        if a != 2 {
            let (next, p) = mdp.transitions.successors(s, a - usize::from(a > 2));
            out.extend(next.iter().copied().zip(p.iter().copied()));
        }
    })
    .unwrap();
    let padded = Mdp::new(mdp.gamma, t).unwrap();
    let strip = |table: &[f64]| -> Vec<f64> {
        table
            .chunks_exact(actions + 1)
            .flat_map(|row| {
                assert!(row[2] == NEG || row[2] == 0.0, "{}", row[2]);
                [&row[..2], &row[3..]].concat()
            })
            .collect()
    };
    let unpad = |a: u32| if a > 2 { a - 1 } else { a };
    for backup in BACKUPS {
        let (vi, vp) = (
            value_iteration(mdp, reward, backup, 1e-10, 5_000),
            value_iteration(&padded, reward, backup, 1e-10, 5_000),
        );
        assert_eq!(vi, vp, "{backup}");
        let (q, qp) = (
            q_values(mdp, reward, &vi.values),
            q_values(&padded, reward, &vi.values),
        );
        assert_eq!(strip(&qp), q, "{backup}");
        let greedy: Vec<u32> = greedy_policy(&qp, actions + 1)
            .into_iter()
            .map(unpad)
            .collect();
        assert_eq!(greedy, greedy_policy(&q, actions), "{backup}");
        for beta in [0.0, 2.0] {
            let (pi, pp) = (
                boltzmann_policy(&q, actions, beta),
                boltzmann_policy(&qp, actions + 1, beta),
            );
            assert_eq!(strip(&pp), pi, "{backup} beta {beta}");
            let (e, ep) = (
                policy_evaluation(mdp, reward, Policy::Stochastic(&pi), 1e-10, 5_000),
                policy_evaluation(&padded, reward, Policy::Stochastic(&pp), 1e-10, 5_000),
            );
            assert_eq!(e, ep, "{backup} beta {beta}");
        }
    }
    let learned: Vec<f64> = reward.iter().map(|r| -r).collect();
    assert_eq!(
        expected_value_difference(&padded, reward, &learned),
        expected_value_difference(mdp, reward, &learned)
    );
}

#[test]
fn sampling_takes_available_actions_only_and_stops_at_a_dead_end() {
    use fairl_mdp::sampling::{sample_trajectories, SamplerConfig};
    let mdp = road();
    let cfg = SamplerConfig {
        trajectories: 50,
        length: 6,
        random_action_prob: 0.5,
        start_states: Some(vec![0, 1, 2]),
        seed: 3,
    };
    let demos = sample_trajectories(&mdp, &[0, 2, 1, 0], &cfg);
    let mut ended = 0;
    for traj in &demos.trajectories {
        for step in &traj.steps {
            let (s, a) = (step.state as usize, step.action as usize);
            assert!(mdp.transitions.available(s, a), "state {s} action {a}");
        }
        // The road reaches the dead end 3 through state 1 and stops there.
        let last = traj.steps.last().unwrap().state;
        if traj.steps.len() < 6 {
            ended += 1;
            assert_eq!(last, 1);
        }
    }
    assert!(ended > 0);
}
