//! Value iteration, policy evaluation, policies and metrics against closed forms.

use fairl_mdp::env::gridworld::{GridFeatures, GridworldConfig};
use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::metrics::{expected_value_difference, mean_std, pearson};
use fairl_mdp::planning::{
    boltzmann_policy, greedy_policy, greedy_policy_from_values, policy_evaluation, q_values,
    value_iteration, Policy,
};
use fairl_mdp::{Backup, Mdp, Transitions};
use rand::{RngExt, SeedableRng};

/// One state, `actions` identical self-loops.
fn single_state(actions: usize, gamma: f64) -> Mdp {
    let t = Transitions::from_fn(1, actions, |_, _, out| out.push((0, 1.0))).unwrap();
    Mdp::new(gamma, t).unwrap()
}

/// State 0: action 0 stays (reward 0), action 1 moves to state 1, which is absorbing.
fn two_state(gamma: f64) -> Mdp {
    let t = Transitions::from_fn(2, 2, |s, a, out| {
        out.push(if s == 0 && a == 0 { (0, 1.0) } else { (1, 1.0) })
    })
    .unwrap();
    Mdp::new(gamma, t).unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn absorbing_state_closed_forms_for_every_backup() {
    // Reward on arrival: V = backup(r + gamma V) with A identical actions.
    let (r, gamma, a) = (0.7, 0.9, 4usize);
    let mdp = single_state(a, gamma);
    let la = (a as f64).ln();
    let cases = [
        (Backup::Max, r / (1.0 - gamma)),
        (Backup::LogSumExp, (r + la) / (1.0 - gamma)),
        (Backup::GSoft { k: 10.0 }, (r + la / 10.0) / (1.0 - gamma)),
    ];
    for (backup, expected) in cases {
        let vi = value_iteration(&mdp, &[r], backup, 1e-12, 100_000);
        assert!(vi.converged, "{backup}");
        assert!(
            close(vi.values[0], expected, 1e-9),
            "{backup}: {} vs {expected}",
            vi.values[0]
        );
    }
    // pnorm with every Q >= 1: V = A^(1/k) (r + gamma V), contracting when gamma A^(1/k) < 1.
    let (r, gamma, a, k) = (1.0, 0.5, 2usize, 10.0);
    let c = (a as f64).powf(1.0 / k);
    let vi = value_iteration(
        &single_state(a, gamma),
        &[r],
        Backup::PNorm { k },
        1e-12,
        100_000,
    );
    assert!(vi.converged);
    assert!(
        close(vi.values[0], c * r / (1.0 - gamma * c), 1e-9),
        "{}",
        vi.values[0]
    );
}

#[test]
fn value_iteration_reports_progress() {
    let mdp = single_state(1, 0.5);
    let vi = value_iteration(&mdp, &[1.0], Backup::Max, 0.0, 3);
    assert_eq!(vi.iterations, 3);
    assert!(!vi.converged);
    // V_k = 1 + 1/2 + 1/4 after three sweeps; the last change is 1/4.
    assert_eq!(vi.values[0], 1.75);
    assert_eq!(vi.residual, 0.25);
    let none = value_iteration(&mdp, &[1.0], Backup::Max, 1e-9, 0);
    assert_eq!(
        (none.iterations, none.converged, none.values[0]),
        (0, false, 0.0)
    );
    // pnorm that cannot contract (gamma A^(1/k) > 1) stops without converging.
    let div = value_iteration(
        &single_state(5, 0.95),
        &[1.0],
        Backup::PNorm { k: 1.0 },
        1e-9,
        10_000,
    );
    assert!(!div.converged);
}

#[test]
fn two_state_choice() {
    let gamma = 0.8;
    let mdp = two_state(gamma);
    let reward = [0.0, 1.0];
    let vi = value_iteration(&mdp, &reward, Backup::Max, 1e-12, 10_000);
    let v1 = 1.0 / (1.0 - gamma);
    assert!(close(vi.values[1], v1, 1e-10));
    assert!(close(vi.values[0], v1, 1e-10));
    let q = q_values(&mdp, &reward, &vi.values);
    assert!(close(q[0], gamma * v1, 1e-10));
    assert!(close(q[1], 1.0 + gamma * v1, 1e-10));
    assert_eq!(greedy_policy(&q, 2), vec![1, 0]);
    assert_eq!(
        greedy_policy_from_values(&mdp, &reward, &vi.values),
        vec![1, 0]
    );
}

#[test]
fn policy_evaluation_closed_form() {
    let (gamma, p) = (0.9, 0.25);
    let mdp = two_state(gamma);
    let reward = [0.0, 1.0];
    // Stay with probability p: V0 = (1 - p) / ((1 - gamma)(1 - p gamma)).
    let probs = [p, 1.0 - p, 0.5, 0.5];
    let v = policy_evaluation(&mdp, &reward, Policy::Stochastic(&probs), 1e-13, 100_000);
    assert!(v.converged);
    assert!(close(
        v.values[0],
        (1.0 - p) / ((1.0 - gamma) * (1.0 - p * gamma)),
        1e-9
    ));
    assert!(close(v.values[1], 1.0 / (1.0 - gamma), 1e-9));
    // Always staying in state 0 earns nothing.
    let v = policy_evaluation(
        &mdp,
        &reward,
        Policy::Deterministic(&[0, 0]),
        1e-13,
        100_000,
    );
    assert_eq!(v.values[0], 0.0);
    assert!(close(v.values[1], 10.0, 1e-9));
}

#[test]
fn bellman_consistency_of_an_extracted_reward() {
    // The FAIRL identity: from any f, Q = P f, V = backup Q, R = f - gamma V; value iteration on R
    // must give back V, for every backup operator.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for backup in [
        Backup::Max,
        Backup::LogSumExp,
        Backup::GSoft { k: 10.0 },
        Backup::PNorm { k: 10.0 },
    ] {
        // pnorm exceeds the max by up to A^(1/k) = 1.17, so it needs gamma < 0.85 to contract.
        let gamma = if matches!(backup, Backup::PNorm { .. }) {
            0.5
        } else {
            0.9
        };
        let cfg = GridworldConfig {
            grid: 5,
            gamma,
            features: GridFeatures::Coordinates,
            ..Default::default()
        };
        let mdp = cfg.generate().unwrap().mdp;
        let f: Vec<f64> = (0..25).map(|_| rng.random::<f64>() * 4.0 - 2.0).collect();
        let v: Vec<f64> = (0..25)
            .map(|s| {
                let q: Vec<f64> = (0..5).map(|a| mdp.transitions.expect(s, a, &f)).collect();
                backup.apply(&q)
            })
            .collect();
        let r: Vec<f64> = f.iter().zip(&v).map(|(f, v)| f - gamma * v).collect();
        let vi = value_iteration(&mdp, &r, backup, 1e-12, 100_000);
        assert!(vi.converged, "{backup}");
        for (a, b) in vi.values.iter().zip(&v) {
            assert!((a - b).abs() < 1e-9, "{backup}: {a} vs {b}");
        }
    }
}

#[test]
fn boltzmann_policy_is_stable_and_normalised() {
    let q = [1000.0, 1000.0, 0.0, -5.0, 1.0, 2.0];
    let p = boltzmann_policy(&q, 3, 1.0);
    assert!(close(p[0], 0.5, 1e-12) && close(p[1], 0.5, 1e-12) && p[2] == 0.0);
    assert!(p.chunks(3).all(|row| close(row.iter().sum(), 1.0, 1e-12)));
    let z: f64 = [-5f64, 1.0, 2.0].iter().map(|v| v.exp()).sum();
    assert!(close(p[5], 2f64.exp() / z, 1e-12));
    assert!(boltzmann_policy(&q, 3, 0.0)
        .iter()
        .all(|&v| close(v, 1.0 / 3.0, 1e-12)));
    assert_eq!(
        greedy_policy(&[1.0, 3.0, 3.0, f64::NAN, 0.0, -1.0], 3),
        vec![1, 1]
    );
}

#[test]
fn evd_zero_for_truth_positive_for_bad_rewards() {
    let data = ObjectworldConfig {
        grid: 8,
        objects: 12,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let truth = data.reward.as_deref().unwrap();
    assert_eq!(expected_value_difference(&data.mdp, truth, truth), 0.0);
    // A positive affine transform keeps the optimal policy.
    let scaled: Vec<f64> = truth.iter().map(|r| 3.0 * r + 1.0).collect();
    assert!(expected_value_difference(&data.mdp, truth, &scaled).abs() < 1e-6);
    let negated: Vec<f64> = truth.iter().map(|r| -r).collect();
    assert!(expected_value_difference(&data.mdp, truth, &negated) > 0.1);
}

#[test]
fn pearson_basics() {
    let a = [1.0, 2.0, 3.0, 4.0];
    assert!(close(pearson(&a, &[2.0, 4.0, 6.0, 8.0]), 1.0, 1e-12));
    assert!(close(pearson(&a, &[-1.0, -2.0, -3.0, -4.0]), -1.0, 1e-12));
    assert!(pearson(&a, &[1.0, -1.0, -1.0, 1.0]).abs() < 1e-12);
    assert_eq!(pearson(&a, &[5.0; 4]), 0.0);
    assert_eq!(pearson(&[], &[]), 0.0);
    assert!(pearson(&a, &[1.0, f64::NAN, 0.0, 1.0]).is_nan());
    let b = [0.3, -1.0, 2.5, 0.0];
    let expected = {
        let (ma, mb) = (2.5, 0.45);
        let sab: f64 = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let saa: f64 = a.iter().map(|x| (x - ma) * (x - ma)).sum();
        let sbb: f64 = b.iter().map(|y| (y - mb) * (y - mb)).sum();
        sab / (saa * sbb).sqrt()
    };
    assert!(close(pearson(&a, &b), expected, 1e-12));
}

#[test]
fn mean_std_basics() {
    let (m, s) = mean_std(&[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(m, 2.5);
    assert!(close(s, (5.0f64 / 3.0).sqrt(), 1e-12));
    assert_eq!(mean_std(&[7.0]), (7.0, 0.0));
    assert!(mean_std(&[]).0.is_nan());
}

#[test]
fn terminal_states_keep_value_zero() {
    // A chain 0 -> 1 -> 2 (every action moves right; 2 loops on itself), reward 1 on arriving
    // in 2. Continuing, the loop collects the reward forever; with 2 terminal the episode ends.
    let t = Transitions::from_fn(3, 2, |s, _, out| out.push(((s + 1).min(2) as u32, 1.0))).unwrap();
    let gamma = 0.9;
    let reward = [0.0, 0.0, 1.0];
    let mut mdp = Mdp::new(gamma, t).unwrap();
    let continuing = value_iteration(&mdp, &reward, Backup::Max, 1e-12, 10_000).values;
    assert!(close(continuing[2], 1.0 / (1.0 - gamma), 1e-9));
    mdp.set_terminal(vec![2]).unwrap();
    for backup in [Backup::Max, Backup::LogSumExp] {
        let v = value_iteration(&mdp, &reward, backup, 1e-12, 10_000).values;
        assert_eq!(v[2], 0.0);
        // V(1) = backup over two actions of r(2) + gamma V(2) = 1 (+ ln 2 for logsumexp).
        let bonus = if backup == Backup::Max {
            0.0
        } else {
            2f64.ln()
        };
        assert!(close(v[1], 1.0 + bonus, 1e-9), "{backup:?}: {v:?}");
        assert!(close(v[0], bonus + gamma * v[1], 1e-9), "{backup:?}: {v:?}");
    }
    let policy = vec![0u32; 3];
    let v = policy_evaluation(&mdp, &reward, Policy::Deterministic(&policy), 1e-12, 10_000);
    assert_eq!(v.values, vec![gamma, 1.0, 0.0]);
}
