//! The Bellman identity: for any VR function, value iteration on the extracted R gives back the
//! extracted V, for every backup operator.

mod common;

use burn::tensor::Device;
use common::*;
use fairl_mdp::planning::value_iteration;
use fairl_mdp::{Backup, Mdp};
use fairl_model::extract::extract;
use fairl_model::vr::{MlpVrConfig, VrFunctionConfig};

#[test]
fn value_iteration_on_extracted_reward_gives_back_v() {
    let dev = Device::flex();
    let (states, actions) = (60, 4);
    // gamma * A^(1/k) < 1 for the p-norm (k = 4 here: 0.7 * 4^(1/4) = 0.99), so value iteration
    // contracts for every operator.
    let gamma = 0.7;
    let mdp = Mdp::new(gamma, random_transitions(states, actions, 3, 21)).unwrap();
    let features = random_features(states, 4, 22);
    dev.seed(3);
    let model = VrFunctionConfig::Mlp(MlpVrConfig::new(4).with_hidden(vec![16])).init(&dev);
    for backup in all_backups().into_iter().chain([Backup::GSoft { k: 10.0 }]) {
        let ex = extract(&model, &features, &mdp.transitions, gamma, backup, &dev, 17);
        let reward: Vec<f64> = ex.r.iter().map(|&r| r as f64).collect();
        let vi = value_iteration(&mdp, &reward, backup, 1e-10, 100_000);
        assert!(
            vi.converged,
            "{backup}: value iteration did not converge ({})",
            vi.residual
        );
        let worst = vi
            .values
            .iter()
            .zip(&ex.v)
            .map(|(a, &b)| (a - b as f64).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-4,
            "{backup}: |V_vi - V_extracted| reaches {worst}"
        );
        // R + gamma V = f holds by construction; check the bookkeeping of the pass itself.
        for s in 0..states {
            let f = ex.r[s] + gamma as f32 * ex.v[s];
            assert!(
                (f - ex.f[s]).abs() < 1e-5,
                "state {s}: r + gamma v = {f}, f = {}",
                ex.f[s]
            );
        }
    }
}
