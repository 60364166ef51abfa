//! The baselines in the harness: parameter gradients, held-out likelihoods, reward recovery,
//! run directories, resume and config checks.

mod common;

use std::path::Path;

use fairl_mdp::env::gridworld::grid_transitions;
use fairl_mdp::planning::{boltzmann_policy, greedy_policy_from_values, q_values, value_iteration};
use fairl_mdp::sampling::{sample_trajectories, SamplerConfig};
use fairl_mdp::{Backup, Dataset, Features, Mdp};
use fairl_model::params;
use fairl_trainer::baselines::Baseline;
use fairl_trainer::method::Method;
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;
use fairl_trainer::ExperimentConfig;

use common::{config, crashed_copy, read, session, train, write_config};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const GRID: &str = r#"
[data.generate]
env = "gridworld"
grid = 4
trajectories = 10
length = 6
seed = 1
"#;

/// `[method]`, `[model]` and `[irl]` of each baseline.
const METHODS: [(&str, &str); 4] = [
    (
        "maxent",
        "[method]\nname = \"maxent\"\n[model]\nkind = \"linear\"\n\
         [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n",
    ),
    (
        "deep-maxent",
        "[method]\nname = \"deep-maxent\"\n[model]\nkind = \"mlp\"\nhidden = [8, 8]\n\
         [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n",
    ),
    (
        "bgi-gsoft",
        "[method]\nname = \"bgi\"\n[model]\nkind = \"linear\"\n\
         [irl]\nbackup = \"gsoft\"\nk = 5.0\nconfidence = 2.0\n",
    ),
    (
        "bgi-pnorm-mlp",
        "[method]\nname = \"bgi\"\n[model]\nkind = \"mlp\"\nhidden = [8]\n\
         [irl]\nbackup = \"pnorm\"\nk = 40.0\n",
    ),
];

fn random_params(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(-0.5..0.5)).collect()
}

#[test]
fn every_parameter_gradient_matches_finite_differences() {
    for (name, method) in METHODS {
        let config = config(&format!("{GRID}{method}"));
        let s = session(&config);
        let mut baseline = Baseline::new(&s).unwrap();
        let model = s.vr_config.init(&s.ad);
        let theta = random_params(params::flatten(&model).len(), 3);
        let model = params::assign(model, &theta);
        let (_, grads) = baseline.objective_and_gradients(&model).unwrap();
        let grad = params::gradient(&model, &grads);
        let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(scale > 1e-3, "{name}: a vanishing gradient tests nothing");
        // Parameters are f32 on the device: a wide step keeps rounding out of the difference.
        let h = 1e-2;
        for i in (0..theta.len()).step_by(theta.len().div_ceil(10)) {
            let mut objective = |delta: f64| {
                let mut t = theta.clone();
                t[i] += delta;
                let m = params::assign(s.vr_config.init(&s.ad), &t);
                baseline.objective_and_gradients(&m).unwrap().0
            };
            let fd = (objective(h) - objective(-h)) / (2.0 * h);
            assert!(
                (fd - grad[i]).abs() <= 2e-3 * scale + 1e-3 * fd.abs(),
                "{name}: parameter {i}: analytic {} vs finite difference {fd}",
                grad[i]
            );
        }
    }
}

#[test]
fn held_out_likelihoods_are_the_methods_own_policies() {
    for (name, method) in [METHODS[0], METHODS[2]] {
        let config = config(&format!("{GRID}{method}"));
        let s = session(&config);
        let mut baseline = Baseline::new(&s).unwrap();
        let init = s.vr_config.init(&s.device);
        let theta = random_params(params::flatten(&init).len(), 4);
        let model = params::assign(init, &theta);
        let ex = baseline.extract(&model);
        let reward: Vec<f64> = ex.r.iter().map(|&r| r as f64).collect();
        // Independently: value iteration with the method's backup, then the Boltzmann policy.
        let (backup, b) = if name == "maxent" {
            (Backup::LogSumExp, 1.0)
        } else {
            (Backup::GSoft { k: 5.0 }, 2.0)
        };
        let mdp = &s.dataset.mdp;
        let vi = value_iteration(mdp, &reward, backup, 1e-12, 100_000);
        let q = q_values(mdp, &reward, &vi.values);
        let pi = boltzmann_policy(&q, mdp.actions(), b);
        let expected = -s
            .valid_pairs
            .iter()
            .map(|p| pi[p.state as usize * mdp.actions() + p.action as usize].ln())
            .sum::<f64>()
            / s.valid_pairs.len() as f64;
        let nll = baseline.nll(&model, &s.valid_pairs);
        assert!((nll - expected).abs() < 1e-4, "{name}: {nll} vs {expected}");
        for (v, w) in ex.v.iter().zip(&vi.values) {
            assert!(
                (*v as f64 - w).abs() < 1e-4,
                "{name}: extracted V {v} vs {w}"
            );
        }
        assert!(baseline.nll(&model, &[]).is_nan());
    }
}

#[test]
fn the_reward_alone_is_the_extractions_reward_to_the_bit() {
    // `reward` (what the per-epoch pearson reads) skips the value iteration of `extract`.
    for (name, method) in METHODS {
        let config = config(&format!("{GRID}{method}"));
        let s = session(&config);
        let mut baseline = Baseline::new(&s).unwrap();
        let init = s.vr_config.init(&s.device);
        let theta = random_params(params::flatten(&init).len(), 5);
        let model = params::assign(init, &theta);
        let alone: Vec<u32> = baseline
            .reward(&model)
            .iter()
            .map(|r| r.to_bits())
            .collect();
        let full: Vec<u32> = baseline
            .extract(&model)
            .r
            .iter()
            .map(|r| r.to_bits())
            .collect();
        assert_eq!(alone, full, "{name}");
    }
}

/// A 6 x 6 windy grid whose reward grows to the right, r = x / 5, with features (x, y) / 5, and
/// demonstrations of its optimal policy with 20% random actions.
fn rightward_dataset(dir: &Path) {
    let n = 6;
    let mut mdp = Mdp::new(0.9, grid_transitions(n, 0.2)).unwrap();
    mdp.grid = Some([n, n]);
    let reward: Vec<f64> = (0..n * n).map(|s| (s % n) as f64 / 5.0).collect();
    let data: Vec<f32> = (0..n * n)
        .flat_map(|s| [(s % n) as f32 / 5.0, (s / n) as f32 / 5.0])
        .collect();
    let features = Features::new(vec!["x".into(), "y".into()], data).unwrap();
    let vi = value_iteration(&mdp, &reward, Backup::Max, 1e-10, 10_000);
    let policy = greedy_policy_from_values(&mdp, &reward, &vi.values);
    let cfg = SamplerConfig {
        trajectories: 80,
        length: 10,
        random_action_prob: 0.1,
        start_states: None,
        seed: 11,
    };
    let demos = sample_trajectories(&mdp, &policy, &cfg);
    Dataset::new(mdp, features, demos, Some(reward), None)
        .unwrap()
        .write(dir)
        .unwrap();
}

/// Trains baseline `METHODS[index]` on the rightward dataset and checks the learned reward.
fn recovers(index: usize, min_pearson: f64) {
    let (name, method) = METHODS[index];
    let tmp = tempfile::tempdir().unwrap();
    rightward_dataset(&tmp.path().join("data"));
    let text = format!(
        "[data]\ndir = \"data\"\n{method}\n[train]\nlearning_rate = 0.05\nepochs = 150\n\
         ground_truth_every = 0\ncheckpoint_every = 50\n[train.early_stopping]\npatience = 0\n"
    );
    let config = write_config(tmp.path(), &text);
    let out = tmp.path().join(name);
    let summary = train(&config, &out, &[]);
    let pearson = summary.pearson.unwrap();
    assert!(pearson > min_pearson, "{name}: pearson {pearson}");
    for f in [
        "reward.csv",
        "value.csv",
        "q.csv",
        "metrics.csv",
        "model.bpk",
    ] {
        assert!(out.join(f).is_file(), "{name}: no {f}");
    }
    assert!(
        method.contains(&format!("name = \"{}\"", summary.method)),
        "{name}"
    );
    assert!(
        summary.valid_nll < (5f64).ln(),
        "{name}: no better than uniform"
    );
}

#[test]
fn maxent_recovers_a_rightward_reward_on_a_small_gridworld() {
    recovers(0, 0.9);
}

#[test]
fn deep_maxent_recovers_a_rightward_reward_on_a_small_gridworld() {
    recovers(1, 0.85);
}

#[test]
fn bgi_gsoft_recovers_a_rightward_reward_on_a_small_gridworld() {
    recovers(2, 0.9);
}

#[test]
fn bgi_pnorm_mlp_recovers_a_rightward_reward_on_a_small_gridworld() {
    recovers(3, 0.85);
}

#[test]
fn a_resumed_baseline_run_equals_the_uninterrupted_one_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, method) in METHODS {
        let text = format!(
            "{GRID}{method}\n[train]\nepochs = 6\nkeep_checkpoints = 100\ncheckpoint_every = 1\nseed = 2\n\
             [train.early_stopping]\npatience = 0\n"
        );
        let config = write_config(tmp.path(), &text);
        let full = tmp.path().join(format!("{name}-full"));
        let again = tmp.path().join(format!("{name}-again"));
        train(&config, &full, &[]);
        train(&config, &again, &[]);
        let files = ["reward.csv", "value.csv", "q.csv"];
        for f in files {
            assert_eq!(
                read(&full.join(f)),
                read(&again.join(f)),
                "{name}: {f} differs"
            );
        }
        // Emulate a crash after epoch 3: later checkpoints and every output gone.
        let cut = tmp.path().join(format!("{name}-cut"));
        crashed_copy(&full, &cut, 3, 6);
        match run::resume(&cut, &mut Silent).unwrap() {
            Resumed::Finished(s) => assert_eq!(s.epochs, 6),
            Resumed::AlreadyFinished(_) => panic!("{name}: the cut run was not finished"),
        }
        for f in files {
            assert_eq!(
                read(&full.join(f)),
                read(&cut.join(f)),
                "{name}: resumed {f} differs"
            );
        }
    }
}

fn config_error(text: &str) -> String {
    ExperimentConfig::parse(text, Path::new("bad.toml"), &[])
        .expect_err("refused")
        .to_string()
}

#[test]
fn configs_that_do_not_fit_the_method_are_refused_with_the_key() {
    let maxent_mlp = "[method]\nname = \"maxent\"\n[irl]\nbackup = \"logsumexp\"\n\
                      motion = \"maxent-reward\"\n";
    assert!(config_error(&format!("{GRID}{maxent_mlp}")).contains("model.kind = \"linear\""));
    let maxent_max = "[method]\nname = \"maxent\"\n[model]\nkind = \"linear\"\n";
    assert!(config_error(&format!("{GRID}{maxent_max}")).contains("irl.backup = \"logsumexp\""));
    let deep_linear = "[method]\nname = \"deep-maxent\"\n[model]\nkind = \"linear\"\n\
                       [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n";
    assert!(config_error(&format!("{GRID}{deep_linear}")).contains("model.kind = \"mlp\""));
    let bgi_max = "[method]\nname = \"bgi\"\n";
    assert!(config_error(&format!("{GRID}{bgi_max}")).contains("irl.backup"));
    let bgi_lmdp = "[method]\nname = \"bgi\"\n[irl]\nbackup = \"gsoft\"\nmotion = \"lmdp-value\"\n";
    assert!(config_error(&format!("{GRID}{bgi_lmdp}")).contains("irl.motion = \"boltzmann-q\""));
    // A pnorm that would diverge is refused when the data (and so the action count) is known.
    let tmp = tempfile::tempdir().unwrap();
    let text = format!("{GRID}[method]\nname = \"bgi\"\n[irl]\nbackup = \"pnorm\"\nk = 10.0\n");
    let prepared = run::prepare(&write_config(tmp.path(), &text), &[], None).unwrap();
    let err =
        run::train(prepared, &tmp.path().join("run"), false, &mut Silent).expect_err("refused");
    assert!(err.to_string().contains("irl.k"), "{err}");
}
