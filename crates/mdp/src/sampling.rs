//! Seeded trajectory sampling from a policy on a known MDP.

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::demos::{Demonstrations, Step, Trajectory};
use crate::mdp::Mdp;

/// How to sample demonstrations.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplerConfig {
    /// Number of trajectories (ids 0..trajectories).
    pub trajectories: usize,
    /// Steps per trajectory.
    pub length: usize,
    /// Probability of replacing the policy's action by a uniformly random one at each step (the
    /// demonstrator's "w").
    pub random_action_prob: f64,
    /// Start states, one drawn uniformly per trajectory; `None` means all states.
    pub start_states: Option<Vec<u32>>,
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
}

/// Samples trajectories of a deterministic policy (one greedy action per state).
///
/// At each step the action is `policy[s]`, or with probability `random_action_prob` a uniformly
/// random action among those available in `s` (which may coincide with it); the recorded action
/// is the one taken, and the next state is drawn from P(. | s, that action). Each trajectory has
/// exactly `length` steps, except that one ends early on reaching a state with no available
/// action (a dead end, [`crate::mdp`]), where no step can be taken (one that starts there is
/// empty).
///
/// # Panics
/// If `policy` does not have one in-range action per state, `random_action_prob` is outside
/// [0, 1], `start_states` is empty or out of range, or the policy chooses an unavailable action
/// in a state that has others.
pub fn sample_trajectories(mdp: &Mdp, policy: &[u32], cfg: &SamplerConfig) -> Demonstrations {
    sample_trajectories_with_rng(mdp, policy, cfg, &mut ChaCha8Rng::seed_from_u64(cfg.seed))
}

/// [`sample_trajectories`] drawing from the given generator instead of one seeded with
/// `cfg.seed` (which is then ignored).
pub fn sample_trajectories_with_rng<R: Rng>(
    mdp: &Mdp,
    policy: &[u32],
    cfg: &SamplerConfig,
    rng: &mut R,
) -> Demonstrations {
    let actions = mdp.actions();
    assert_eq!(
        policy.len(),
        mdp.states(),
        "policy needs one action per state"
    );
    assert!(
        policy.iter().all(|&a| (a as usize) < actions),
        "policy action out of range"
    );
    sample_with(mdp, cfg, rng, |s, _| policy[s] as usize)
}

/// Samples trajectories of a stochastic policy given as row-major S x A probabilities (rows
/// need not be normalised; an all-zero row picks action 0). `random_action_prob` applies on top,
/// as in [`sample_trajectories`].
///
/// # Panics
/// As [`sample_trajectories`], and if `probs` does not have S x A entries.
pub fn sample_trajectories_stochastic(
    mdp: &Mdp,
    probs: &[f64],
    cfg: &SamplerConfig,
) -> Demonstrations {
    let actions = mdp.actions();
    assert_eq!(
        probs.len(),
        mdp.states() * actions,
        "policy needs S x A probabilities"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    sample_with(mdp, cfg, &mut rng, |s, rng| {
        let row = &probs[s * actions..(s + 1) * actions];
        let total: f64 = row.iter().sum();
        let u = rng.random::<f64>() * total;
        let mut acc = 0.0;
        for (a, &p) in row.iter().enumerate() {
            acc += p;
            if u < acc {
                return a;
            }
        }
        // Rounding left u at the top: take the last action with positive probability.
        row.iter().rposition(|&p| p > 0.0).unwrap_or(0)
    })
}

fn sample_with<R: Rng>(
    mdp: &Mdp,
    cfg: &SamplerConfig,
    rng: &mut R,
    mut choose: impl FnMut(usize, &mut R) -> usize,
) -> Demonstrations {
    let (states, actions) = (mdp.states(), mdp.actions());
    let w = cfg.random_action_prob;
    assert!(
        (0.0..=1.0).contains(&w),
        "random_action_prob = {w} must lie in [0, 1]"
    );
    if let Some(starts) = &cfg.start_states {
        assert!(!starts.is_empty(), "start_states must not be empty");
        assert!(
            starts.iter().all(|&s| (s as usize) < states),
            "start state out of range"
        );
    }
    let t = &mdp.transitions;
    let trajectories = (0..cfg.trajectories)
        .map(|id| {
            let mut s = match &cfg.start_states {
                Some(starts) => starts[rng.random_range(0..starts.len())] as usize,
                None => rng.random_range(0..states),
            };
            let mut steps = Vec::with_capacity(cfg.length);
            for _ in 0..cfg.length {
                if !t.all_available() && t.action_count(s) == 0 {
                    break;
                }
                let policy_action = choose(s, rng);
                let a = if w > 0.0 && rng.random::<f64>() < w {
                    if t.all_available() {
                        // The draw of every MDP before variable action sets: the same samples.
                        rng.random_range(0..actions)
                    } else {
                        let k = rng.random_range(0..t.action_count(s));
                        t.actions_of(s).nth(k).expect("k is below the action count")
                    }
                } else {
                    policy_action
                };
                steps.push(Step {
                    state: s as u32,
                    action: a as u32,
                    goal: None,
                });
                let (next, probs) = t.successors(s, a);
                assert!(
                    !next.is_empty(),
                    "state {s} action {a} has no successor: the action is not available there"
                );
                let u = rng.random::<f64>();
                let mut acc = 0.0;
                // The last successor takes whatever f32 rounding leaves above the cumulative sum.
                let mut chosen = next[next.len() - 1];
                for (&n, &p) in next.iter().zip(probs) {
                    acc += p as f64;
                    if u < acc {
                        chosen = n;
                        break;
                    }
                }
                s = chosen as usize;
            }
            Trajectory {
                id: id as u64,
                steps,
            }
        })
        .collect();
    Demonstrations::new(trajectories)
}
