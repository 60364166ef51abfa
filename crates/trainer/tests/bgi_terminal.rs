//! Terminal states that have actions: value iteration holds V = 0 there (the episode ends on
//! arriving), so BGI's gradient must not flow through their backups. On a 4 x 4 windy grid whose
//! far corner is terminal but keeps its five moves, BGI's gradient matches finite differences
//! of its own objective for `gsoft` and `pnorm`, its forward mode computes the same NLL and
//! agrees with the adjoint; MaxEnt (and so Deep MaxEnt, the same objective through another
//! module) is checked on the same data.

mod common;

use std::borrow::Cow;

use common::{assert_close, check_bgi_gradients, finite_differences};
use fairl_mdp::demos::Demonstrations;
use fairl_mdp::env::grid_transitions;
use fairl_mdp::planning::{greedy_policy_from_values, value_iteration};
use fairl_mdp::sampling::{sample_trajectories, SamplerConfig};
use fairl_mdp::{Backup, Mdp, Step};
use fairl_trainer::baselines::{MaxEnt, RewardObjective};

const N: usize = 4;
const GOAL: usize = N * N - 1;

/// The grid, its terminal goal (with every action available) and 30 demonstrations of the
/// optimal policy for the reward (x + y) / (2 (N - 1)) with 20% random actions.
fn terminal_grid() -> (Mdp, Demonstrations) {
    let mut mdp = Mdp::new(0.9, grid_transitions(N, 0.2)).unwrap();
    mdp.grid = Some([N, N]);
    mdp.set_terminal(vec![GOAL as u32]).unwrap();
    assert!(mdp.transitions.all_available());
    let reward: Vec<f64> = (0..N * N)
        .map(|s| ((s % N) + (s / N)) as f64 / (2.0 * (N - 1) as f64))
        .collect();
    let vi = value_iteration(&mdp, &reward, Backup::Max, 1e-10, 10_000);
    let policy = greedy_policy_from_values(&mdp, &reward, &vi.values);
    let cfg = SamplerConfig {
        trajectories: 30,
        length: 8,
        random_action_prob: 0.2,
        start_states: Some((0..GOAL as u32).collect()),
        seed: 5,
    };
    (mdp.clone(), sample_trajectories(&mdp, &policy, &cfg))
}

fn random_reward(seed: u64) -> Vec<f64> {
    (0..N * N)
        .map(|s| ((s as f64 + 0.5) * (seed as f64 + 1.7)).sin())
        .collect()
}

#[test]
fn bgi_gradient_matches_finite_differences_with_a_terminal_state_that_has_actions() {
    let (mdp, demos) = terminal_grid();
    let pairs: Vec<Step> = demos.pairs().collect();
    // The demonstrations arrive in the goal, so its value enters their likelihood.
    assert!(pairs
        .iter()
        .any(|p| [GOAL - 1, GOAL - N].contains(&(p.state as usize))));
    let reward = random_reward(1);
    let direction = random_reward(7);
    // The forward mode solves the same values (V = 0 at the goal) as the adjoint.
    for (backup, nll, forward_nll) in check_bgi_gradients(&mdp, &pairs, &reward, &direction) {
        let what = format!("{backup}: forward NLL");
        assert_close(forward_nll, nll, 1e-9, 1e-7, &what);
    }
}

#[test]
fn maxent_gradient_matches_finite_differences_with_a_terminal_state_that_has_actions() {
    let (mdp, demos) = terminal_grid();
    let reward = random_reward(2);
    let mut maxent = MaxEnt::new(Cow::Borrowed(&mdp), &demos.trajectories);
    let (nll, grad) = maxent.value_and_gradient(&reward).unwrap();
    assert!(nll.is_finite() && grad.iter().all(|g| g.is_finite()));
    let fd = finite_differences(&reward, 1e-5, |r| maxent.value_and_gradient(r).unwrap().0);
    for (s, (g, f)) in grad.iter().zip(&fd).enumerate() {
        assert_close(*g, *f, 1e-8, 1e-6, &format!("maxent dNLL/dr({s})"));
    }
}
