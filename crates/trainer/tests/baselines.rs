//! The baselines' host-side mathematics: visitation frequencies against brute force, and every
//! gradient against finite differences.

mod common;

use std::borrow::Cow;

use common::{assert_close, finite_differences};
use fairl_mdp::env::gridworld::{grid_transitions, GridworldConfig};
use fairl_mdp::{Backup, Mdp, Step, Trajectory, Transitions};
use fairl_trainer::baselines::visitation::{forward_backward, Starts};
use fairl_trainer::baselines::{Bgi, MaxEnt, RewardObjective};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_vec(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// A random MDP with `succ` distinct successors per (s, a) (1: deterministic).
fn random_mdp(states: usize, actions: usize, succ: usize, seed: u64) -> Mdp {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t = Transitions::from_fn(states, actions, |_, _, row| {
        let picks = rand::seq::index::sample(&mut rng, states, succ);
        let weights: Vec<f32> = (0..succ).map(|_| rng.random_range(0.1f32..1.0)).collect();
        let total: f32 = weights.iter().sum();
        row.extend(
            picks
                .into_iter()
                .zip(&weights)
                .map(|(s, &w)| (s as u32, w / total)),
        );
    })
    .unwrap();
    Mdp::new(0.9, t).unwrap()
}

fn trajectory(states: &[u32], actions: usize) -> Trajectory {
    Trajectory {
        id: 0,
        steps: states
            .iter()
            .enumerate()
            .map(|(i, &s)| Step {
                state: s,
                action: (i % actions) as u32,
                goal: None,
            })
            .collect(),
    }
}

/// A small windy gridworld with demonstrations of its goal.
fn small_grid() -> fairl_mdp::Dataset {
    GridworldConfig {
        grid: 4,
        trajectories: 12,
        length: 6,
        seed: 2,
        ..Default::default()
    }
    .generate()
    .unwrap()
}

#[test]
fn expected_visitation_sums_to_the_horizon() {
    let mdp = Mdp::new(0.9, grid_transitions(6, 0.3)).unwrap();
    let reward = random_vec(36, -1.0, 1.0, 1);
    for horizon in [1usize, 2, 7, 25] {
        let v = forward_backward(&mdp.transitions, &reward, &Starts::new([(8, horizon)]));
        let total: f64 = v.counts.iter().sum();
        assert_close(total, horizon as f64, 0.0, 1e-6, "one trajectory's visits");
        assert!(v.counts.iter().all(|&c| c >= 0.0));
        assert!(v.counts[8] >= 1.0, "the start state is always visited");
    }
    // Trajectories of different lengths share one pass aligned on their ends.
    let starts = Starts::new([(0, 5), (7, 5), (7, 3), (35, 1), (12, 9)]);
    assert_eq!(starts.total_states(), 23.0);
    let v = forward_backward(&mdp.transitions, &reward, &starts);
    assert_close(v.counts.iter().sum(), 23.0, 0.0, 1e-6, "all visits");
}

#[test]
fn expected_visitation_matches_the_exp_return_distribution_on_a_deterministic_mdp() {
    // With deterministic transitions the maximum-entropy distribution is P(path) ∝ exp(return)
    // over the action sequences: enumerate every one of them.
    let (states, actions, horizon) = (5usize, 3usize, 5usize);
    let mdp = random_mdp(states, actions, 1, 3);
    let reward = random_vec(states, -1.5, 1.5, 4);
    let start = 2u32;
    let mut weights = Vec::new();
    let mut visits = Vec::new();
    for code in 0..actions.pow(horizon as u32 - 1) {
        let (mut s, mut c, mut ret) = (start as usize, code, 0.0);
        let mut path = vec![s];
        for _ in 1..horizon {
            let (next, _) = mdp.transitions.successors(s, c % actions);
            c /= actions;
            s = next[0] as usize;
            ret += reward[s];
            path.push(s);
        }
        weights.push(ret);
        visits.push(path);
    }
    let log_z = fairl_mdp::operators::log_sum_exp(&weights, 1.0);
    let mut expected = vec![0.0; states];
    for (w, path) in weights.iter().zip(&visits) {
        for &s in path {
            expected[s] += (w - log_z).exp();
        }
    }
    let v = forward_backward(&mdp.transitions, &reward, &Starts::new([(start, horizon)]));
    for (s, (&got, &want)) in v.counts.iter().zip(&expected).enumerate() {
        assert_close(got, want, 1e-12, 1e-9, &format!("state {s}"));
    }
    assert_close(v.start_value, log_z, 1e-12, 1e-12, "log partition");
}

/// Soft value with `k` actions to go, by plain recursion (exponential, for tiny MDPs only).
fn soft_value(mdp: &Mdp, reward: &[f64], k: usize, s: usize) -> f64 {
    if k == 0 {
        return 0.0;
    }
    let q: Vec<f64> = (0..mdp.actions())
        .map(|a| soft_q(mdp, reward, k, s, a))
        .collect();
    fairl_mdp::operators::log_sum_exp(&q, 1.0)
}

fn soft_q(mdp: &Mdp, reward: &[f64], k: usize, s: usize, a: usize) -> f64 {
    let (next, probs) = mdp.transitions.successors(s, a);
    next.iter()
        .zip(probs)
        .map(|(&n, &p)| {
            p as f64 * (reward[n as usize] + soft_value(mdp, reward, k - 1, n as usize))
        })
        .sum()
}

/// Enumerates every (action, successor) path of `k` more steps from `s`.
fn enumerate(mdp: &Mdp, reward: &[f64], k: usize, s: usize, prob: f64, counts: &mut [f64]) {
    counts[s] += prob;
    if k == 0 {
        return;
    }
    let u = soft_value(mdp, reward, k, s);
    for a in 0..mdp.actions() {
        let pi = (soft_q(mdp, reward, k, s, a) - u).exp();
        let (next, probs) = mdp.transitions.successors(s, a);
        for (&n, &p) in next.iter().zip(probs) {
            enumerate(mdp, reward, k - 1, n as usize, prob * pi * p as f64, counts);
        }
    }
}

#[test]
fn expected_visitation_matches_path_enumeration_on_a_stochastic_mdp() {
    let (states, actions) = (4usize, 2usize);
    let mdp = random_mdp(states, actions, 2, 5);
    let reward = random_vec(states, -1.0, 1.0, 6);
    // Two lengths, so the end-aligned sharing of the policy is exercised too.
    let starts = [(1u32, 5usize), (3, 3), (1, 4)];
    let mut expected = vec![0.0; states];
    for &(s, horizon) in &starts {
        enumerate(&mdp, &reward, horizon - 1, s as usize, 1.0, &mut expected);
    }
    let v = forward_backward(&mdp.transitions, &reward, &Starts::new(starts));
    for (s, (&got, &want)) in v.counts.iter().zip(&expected).enumerate() {
        assert_close(got, want, 1e-12, 1e-9, &format!("state {s}"));
    }
    let start_value: f64 = starts
        .iter()
        .map(|&(s, h)| soft_value(&mdp, &reward, h - 1, s as usize))
        .sum();
    assert_close(v.start_value, start_value, 1e-12, 1e-12, "start values");
}

#[test]
fn maxent_gradient_matches_finite_differences() {
    let data = small_grid();
    let mut me = MaxEnt::new(Cow::Borrowed(&data.mdp), &data.demos.trajectories);
    let reward = random_vec(data.mdp.states(), -1.0, 1.0, 7);
    let (nll, grad) = me.value_and_gradient(&reward).unwrap();
    assert!(nll.is_finite() && nll > 0.0, "nll {nll}");
    let fd = finite_differences(&reward, 1e-5, |r| me.value_and_gradient(r).unwrap().0);
    let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
    assert!(scale > 1e-3, "a gradient that vanishes tests nothing");
    for (s, (g, f)) in grad.iter().zip(&fd).enumerate() {
        assert_close(*g, *f, 1e-8, 1e-6, &format!("dNLL/dr({s})"));
    }
    // Empirical minus expected counts: their sum vanishes (both count every recorded state), up
    // to the f32 rounding of the transition rows.
    assert_close(grad.iter().sum(), 0.0, 1e-6, 0.0, "sum of the gradient");
}

fn bgi_objective(data: &fairl_mdp::Dataset, backup: Backup) -> Bgi<'_> {
    let pairs: Vec<Step> = data.demos.pairs().collect();
    Bgi::new(Cow::Borrowed(&data.mdp), backup, 1.5, &pairs).unwrap()
}

#[test]
fn bgi_gradient_matches_finite_differences_for_both_operators() {
    let data = small_grid();
    // Rewards of both signs: the pnorm guard (the shift of rows below 1) is active in places.
    let reward = random_vec(data.mdp.states(), -1.0, 1.0, 8);
    for backup in [Backup::GSoft { k: 5.0 }, Backup::PNorm { k: 50.0 }] {
        let mut bgi = bgi_objective(&data, backup);
        let (nll, grad) = bgi.value_and_gradient(&reward).unwrap();
        assert!(nll.is_finite() && nll > 0.0, "{backup}: nll {nll}");
        let fd = finite_differences(&reward, 1e-4, |r| bgi.value_and_gradient(r).unwrap().0);
        let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(
            scale > 1e-3,
            "{backup}: a gradient that vanishes tests nothing"
        );
        for (s, (g, f)) in grad.iter().zip(&fd).enumerate() {
            assert_close(
                *g,
                *f,
                1e-6 * scale,
                1e-4,
                &format!("{backup}: dNLL/dr({s})"),
            );
        }
    }
}

#[test]
fn bgi_adjoint_equals_the_jointly_iterated_forward_mode() {
    let data = small_grid();
    let reward = random_vec(data.mdp.states(), -1.0, 2.0, 9);
    for backup in [Backup::GSoft { k: 10.0 }, Backup::PNorm { k: 30.0 }] {
        let mut bgi = bgi_objective(&data, backup);
        let (nll, grad) = bgi.value_and_gradient(&reward).unwrap();
        for seed in 0..3 {
            let direction = random_vec(reward.len(), -1.0, 1.0, 100 + seed);
            let (nll_forward, derivative) =
                bgi.forward_mode_derivative(&reward, &direction).unwrap();
            let adjoint: f64 = grad.iter().zip(&direction).map(|(g, d)| g * d).sum();
            assert_close(nll_forward, nll, 1e-9, 1e-9, &format!("{backup}: nll"));
            assert_close(
                derivative,
                adjoint,
                1e-9,
                1e-6,
                &format!("{backup}: derivative"),
            );
        }
    }
}

#[test]
fn bgi_refuses_a_pnorm_whose_value_iteration_diverges() {
    let data = small_grid();
    let pairs: Vec<Step> = data.demos.pairs().collect();
    let err = Bgi::new(
        Cow::Borrowed(&data.mdp),
        Backup::PNorm { k: 10.0 },
        1.0,
        &pairs,
    )
    .err()
    .expect("gamma 0.9 * 5^(1/10) > 1");
    assert!(err.contains("irl.k"), "{err}");
    let err = Bgi::new(Cow::Borrowed(&data.mdp), Backup::Max, 1.0, &pairs)
        .err()
        .expect("max is not differentiable");
    assert!(err.contains("gsoft or pnorm"), "{err}");
}

#[test]
fn maxent_on_a_deterministic_chain_prefers_the_demonstrated_direction() {
    // Three states in a row, actions left/right; the demonstrations always go right. Raising the
    // reward of the right end must lower the NLL: the gradient there is negative.
    let t = Transitions::from_fn(3, 2, |s, a, row| {
        let next = if a == 0 {
            s.saturating_sub(1)
        } else {
            (s + 1).min(2)
        };
        row.push((next as u32, 1.0));
    })
    .unwrap();
    let mdp = Mdp::new(0.9, t).unwrap();
    let trajs = vec![trajectory(&[0, 1, 2, 2], 2); 3];
    let mut me = MaxEnt::new(Cow::Borrowed(&mdp), &trajs);
    let (_, grad) = me.value_and_gradient(&[0.0; 3]).unwrap();
    assert!(grad[2] < 0.0 && grad[0] > 0.0, "{grad:?}");
}
