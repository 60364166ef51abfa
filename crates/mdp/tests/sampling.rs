//! The trajectory sampler.

use fairl_mdp::env::grid_transitions;
use fairl_mdp::sampling::{sample_trajectories, sample_trajectories_stochastic, SamplerConfig};
use fairl_mdp::Mdp;

fn grid(n: usize, wind: f64) -> Mdp {
    Mdp::new(0.9, grid_transitions(n, wind)).unwrap()
}

fn cfg(trajectories: usize, length: usize, w: f64, seed: u64) -> SamplerConfig {
    SamplerConfig {
        trajectories,
        length,
        random_action_prob: w,
        start_states: None,
        seed,
    }
}

#[test]
fn shapes_ids_and_determinism() {
    let mdp = grid(5, 0.3);
    let policy = vec![0u32; 25];
    let c = cfg(7, 11, 0.3, 42);
    let d = sample_trajectories(&mdp, &policy, &c);
    assert_eq!(d.len(), 7);
    assert_eq!(d.steps(), 77);
    assert!(d
        .trajectories
        .iter()
        .enumerate()
        .all(|(i, t)| t.id == i as u64 && t.steps.len() == 11));
    assert!(d.pairs().all(|s| s.state < 25 && s.action < 5));
    assert_eq!(d, sample_trajectories(&mdp, &policy, &c));
    assert_ne!(
        d,
        sample_trajectories(&mdp, &policy, &SamplerConfig { seed: 43, ..c })
    );
}

#[test]
fn deterministic_world_and_policy_give_exact_paths() {
    // No wind, no random actions, always "right" from the start cell 0 of the bottom row.
    let mdp = grid(4, 0.0);
    let policy = vec![0u32; 16];
    let c = SamplerConfig {
        start_states: Some(vec![0]),
        ..cfg(2, 6, 0.0, 1)
    };
    let d = sample_trajectories(&mdp, &policy, &c);
    for t in &d.trajectories {
        let states: Vec<u32> = t.steps.iter().map(|s| s.state).collect();
        assert_eq!(states, [0, 1, 2, 3, 3, 3]);
        assert!(t.steps.iter().all(|s| s.action == 0));
    }
}

#[test]
fn random_actions_and_successors_follow_their_probabilities() {
    let mdp = grid(6, 0.5);
    let policy = vec![4u32; 36]; // always "stay"
    let d = sample_trajectories(&mdp, &policy, &cfg(400, 50, 0.3, 5));
    let n = d.steps() as f64;
    // Non-policy actions appear with probability w * 4/5.
    let other = d.pairs().filter(|s| s.action != 4).count() as f64 / n;
    assert!((other - 0.24).abs() < 0.01, "{other}");
    // After "stay" in the interior, the cell is kept with probability 1 - w + w/5 = 0.6.
    let mut kept = 0;
    let mut total = 0;
    for t in &d.trajectories {
        for w in t.steps.windows(2) {
            let (x, y) = (w[0].state % 6, w[0].state / 6);
            if w[0].action == 4 && (1..5).contains(&x) && (1..5).contains(&y) {
                total += 1;
                kept += usize::from(w[1].state == w[0].state);
            }
        }
    }
    let frac = kept as f64 / total as f64;
    assert!((frac - 0.6).abs() < 0.02, "{frac} over {total}");
    // Uniform starts cover the grid.
    let mut seen = [false; 36];
    d.trajectories
        .iter()
        .for_each(|t| seen[t.steps[0].state as usize] = true);
    assert!(seen.iter().all(|&s| s));
}

#[test]
fn stochastic_policy() {
    let mdp = grid(3, 0.0);
    // Every state: action 1 ("up") with probability 1.
    let mut probs = vec![0.0; 9 * 5];
    (0..9).for_each(|s| probs[s * 5 + 1] = 1.0);
    let d = sample_trajectories_stochastic(&mdp, &probs, &cfg(5, 4, 0.0, 0));
    assert!(d.pairs().all(|s| s.action == 1));
    // Half "left", half "right".
    let mut probs = vec![0.0; 9 * 5];
    (0..9).for_each(|s| {
        probs[s * 5] = 0.5;
        probs[s * 5 + 2] = 0.5;
    });
    let d = sample_trajectories_stochastic(&mdp, &probs, &cfg(200, 10, 0.0, 0));
    let right = d.pairs().filter(|s| s.action == 0).count() as f64 / d.steps() as f64;
    assert!((right - 0.5).abs() < 0.05);
    assert!(d.pairs().all(|s| s.action == 0 || s.action == 2));
}
