//! FAIRL with the sparse GP VR function through the trainer: reward recovery on a small
//! objectworld, bit-for-bit resume, evaluation on another MDP, and the `[model]` GP keys.

mod common;

use std::path::Path;

use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;
use fairl_trainer::ExperimentConfig;

use common::{crashed_copy, read, train, write_config};

/// A 10 x 10 objectworld with 60 trajectories of 20 steps and a GP on 48 random supporting states.
const GP: &str = r#"
[data.generate]
env = "objectworld"
grid = 10
objects = 12
trajectories = 60
length = 20
seed = 2

[model]
kind = "gp"
inducing = 48

[train]
checkpoint_every = 1
batch_size = 200
epochs = 40
learning_rate = 0.05
seed = 1

[train.early_stopping]
patience = 0
"#;

#[test]
fn the_gp_recovers_the_objectworld_reward() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP);
    let s = train(&config, &tmp.path().join("run"), &[]);
    let pearson = s.pearson.expect("objectworld has a ground truth");
    eprintln!("GP pearson {pearson:.3} after {} epochs", s.epochs);
    // Measured 0.655 (the MLP of `[model] kind = "mlp"` gets 0.651 here; with `whiten = false`
    // the same 40 epochs give -0.07).
    assert!(pearson > 0.55, "pearson {pearson}");
    // The training NLL must have fallen well below the uniform policy's log 5 (f = 0 at the start).
    assert!(s.train_nll < (5.0f64).ln(), "train nll {}", s.train_nll);
}

#[test]
fn every_inducing_method_trains_and_resume_is_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP);
    let short = [
        "train.epochs=4",
        "data.generate.trajectories=20",
        "model.inducing=16",
    ];
    for method in ["kmeans", "demonstrated"] {
        let over = format!("model.inducing_method={method}");
        let mut args = short.to_vec();
        args.push(&over);
        let s = train(&config, &tmp.path().join(method), &args);
        assert!(s.valid_nll.is_finite(), "{method}");
    }
    let mut args = short.to_vec();
    args.extend([
        "model.inducing_method=explicit",
        "model.inducing_states=[0, 11, 55, 99]",
    ]);
    train(&config, &tmp.path().join("explicit"), &args);

    let full = tmp.path().join("full");
    train(&config, &full, &short);
    let reference = read(&full.join("reward.csv"));
    // Emulate a crash after epoch 2: later checkpoints and the outputs are gone.
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 2, 4);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.epochs, 4),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(read(&cut.join("reward.csv")), reference);

    // The model transfers to another MDP with the same features: its supporting inputs come from
    // the checkpoint, even though the other MDP has fewer states than the explicit list needs.
    let other = fairl_mdp::env::objectworld::ObjectworldConfig {
        grid: 6,
        objects: 8,
        seed: 99,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let other_dir = tmp.path().join("other");
    other.write(&other_dir).unwrap();
    for run_name in ["full", "explicit"] {
        let e = fairl_trainer::evaluate::evaluate(&tmp.path().join(run_name), Some(&other_dir))
            .unwrap_or_else(|e| panic!("{run_name}: {e}"));
        assert_eq!(e.states, 36);
        assert!(e.nll.is_finite() && e.pearson.is_some(), "{run_name}");
    }
}

#[test]
fn the_gp_keys_are_checked_and_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP);
    let err = |over: &[&str]| {
        let over: Vec<String> = over.iter().map(|s| s.to_string()).collect();
        match ExperimentConfig::load(&config, &over) {
            Ok(_) => panic!("{over:?} was accepted"),
            Err(e) => e.to_string(),
        }
    };
    assert!(err(&["model.jitter=0.0"]).contains("model.jitter"));
    assert!(err(&["model.inducing=0"]).contains("model.inducing"));
    assert!(err(&["model.inducing_method=explicit"]).contains("inducing_states"));
    assert!(err(&["model.inducing_states=[1, 2]"]).contains("explicit"));
    assert!(err(&[
        "model.inducing_method=explicit",
        "model.inducing_states=[1, 1]"
    ])
    .contains("twice"));
    assert!(err(&["model.inducing_method=nearest"]).contains("inducing_method"));
    assert!(err(&[
        "model.lambda_prior.kind=gamma",
        "model.lambda_prior.shape=-1.0",
        "model.lambda_prior.rate=1.0"
    ])
    .contains("model.lambda_prior"));
    // An explicit state beyond the MDP is reported when the run starts.
    let over = vec![
        "model.inducing_method=explicit".to_string(),
        "model.inducing_states=[100]".to_string(),
    ];
    let prepared = run::prepare(&config, &over, None).unwrap();
    let Err(e) = run::train(prepared, &tmp.path().join("bad"), false, &mut Silent) else {
        panic!("state 100 of 100 accepted");
    };
    let e = e.to_string();
    assert!(e.contains("out of range"), "{e}");

    let over = vec![
        "model.beta_prior.kind=lognormal".to_string(),
        "model.beta_prior.mean=0.0".to_string(),
        "model.beta_prior.std=2.0".to_string(),
    ];
    let parsed = ExperimentConfig::load(&config, &over).unwrap();
    let again =
        ExperimentConfig::parse(&parsed.to_toml(), Path::new("resolved.toml"), &[]).unwrap();
    assert_eq!(parsed, again);
    let fairl_trainer::config::ModelConfig::Gp(gp) = &again.model else {
        panic!("a GP config: {:?}", again.model);
    };
    assert_eq!(
        gp.beta_prior,
        fairl_trainer::fairl_model::vr::KernelPrior::LogNormal {
            mean: 0.0,
            std: 2.0
        }
    );
}
