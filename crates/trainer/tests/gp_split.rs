//! Split heads with a sparse-GP reward head (`model.kind = "gp"`, `model.heads = "split"`) through
//! the public training interface: the reported reward is the reward head, runs are reproducible
//! and resume bit for bit, folds, ensembles and evaluation work, and bad keys name themselves.

mod common;

use fairl_trainer::config::{ModelConfig, VrHeads};
use fairl_trainer::evaluate;
use fairl_trainer::output::read_state_column;
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;
use fairl_trainer::ExperimentConfig;

use common::{config_error, crashed_copy, read, train, write_config, GP_SPLIT};

#[test]
fn the_split_gp_trains_and_reports_its_reward_head() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP_SPLIT);
    let dir = tmp.path().join("run");
    let s = train(&config, &dir, &["train.epochs=30"]);
    assert!(s.train_nll < (5.0f64).ln(), "train nll {}", s.train_nll);
    let pearson = s.pearson.expect("objectworld has a ground truth");
    // Measured 0.60 on this world; a reward head that learnt nothing would be near 0.
    assert!(pearson > 0.3, "pearson {pearson}");
    // reward.csv is the reward head at each state's features (the cell columns not read).
    let features = run::prepare(&config, &[], None).unwrap().dataset.features;
    let reported = read_state_column(&dir.join("reward.csv"), features.states()).unwrap();
    let head = evaluate::reward_values(&dir, features.data().to_vec(), features.dim()).unwrap();
    for (s, (a, b)) in reported.iter().zip(&head).enumerate() {
        assert!(
            (a - *b as f64).abs() <= 1e-5 * (1.0 + a.abs()),
            "state {s}: reward.csv {a}, reward head {b}"
        );
    }
    // The resolved config names the family and the heads, and reads back the same.
    let resolved = read(&dir.join("config.toml"));
    assert!(resolved.contains("heads = \"split\""), "{resolved}");
    let again = ExperimentConfig::parse(&resolved, std::path::Path::new("r.toml"), &[]).unwrap();
    let ModelConfig::Gp(gp) = &again.model else {
        panic!("a GP config: {:?}", again.model);
    };
    assert_eq!((gp.heads, gp.value_coordinates), (VrHeads::Split, true));
    // Evaluation on the run's own data (the cell columns appended again) and on another world
    // with the same features.
    assert!(evaluate::evaluate(&dir, None).unwrap().nll.is_finite());
    let other = fairl_mdp::env::objectworld::ObjectworldConfig {
        grid: 8,
        objects: 6,
        seed: 99,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let other_dir = tmp.path().join("other");
    other.write(&other_dir).unwrap();
    let e = evaluate::evaluate(&dir, Some(&other_dir)).unwrap();
    assert!(e.nll.is_finite() && e.pearson.is_some());
    // Export writes layers, which a kernel expansion has not: refused with a reason.
    let e = fairl_trainer::export::export_safetensors(&dir, &tmp.path().join("f.st"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("GP"), "{e}");
}

#[test]
fn a_split_gp_run_is_reproducible_and_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP_SPLIT);
    let full = tmp.path().join("full");
    train(&config, &full, &[]);
    let again = tmp.path().join("again");
    train(&config, &again, &[]);
    let reference = read(&full.join("reward.csv"));
    assert_eq!(read(&again.join("reward.csv")), reference);
    // The values print in their shortest exact form, so equal files are equal bits (the
    // checkpoint files differ in burn's random parameter ids, not in their values).
    assert_eq!(
        read(&again.join("value.csv")),
        read(&full.join("value.csv"))
    );
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 2, 6);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.epochs, 6),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(read(&cut.join("reward.csv")), reference);
    assert_eq!(read(&cut.join("value.csv")), read(&full.join("value.csv")));
    // Another seed is another run (another draw of the supporting states and the value head).
    let other = tmp.path().join("other");
    train(&config, &other, &["train.seed=6"]);
    assert_ne!(read(&other.join("reward.csv")), reference);
}

#[test]
fn folds_and_an_ensemble_of_split_gps_train() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP_SPLIT);
    let dir = tmp.path().join("run");
    let s = train(
        &config,
        &dir,
        &[
            "train.epochs=4",
            "train.validation_fraction=0.0",
            "train.early_stopping.folds=2",
            "train.early_stopping.patience=2",
            "train.ensemble=2",
        ],
    );
    assert!(s.pearson.is_some_and(f64::is_finite));
    // The ensemble's reward is its members' mean reward head, read back the same way.
    let features = run::prepare(&config, &[], None).unwrap().dataset.features;
    let reported = read_state_column(&dir.join("reward.csv"), features.states()).unwrap();
    let head = evaluate::reward_values(&dir, features.data().to_vec(), features.dim()).unwrap();
    for (a, b) in reported.iter().zip(&head) {
        assert!(
            (a - *b as f64).abs() <= 1e-5 * (1.0 + a.abs()),
            "{a} vs {b}"
        );
    }
}

#[test]
fn bad_split_gp_keys_are_refused_naming_the_key() {
    // The value head's keys need split heads; the paper's GP (the default) has none.
    for key in [
        "model.hidden=[8]",
        "model.activation=relu",
        "model.value_coordinates=true",
        "model.coordinate_span=3.0",
    ] {
        let joint = [
            "model.heads=joint",
            "model.hidden=",
            "model.value_coordinates=",
            "model.coordinate_span=",
            "irl.consistency=0.0",
            key,
        ];
        let e = config_error(GP_SPLIT, &joint);
        let name = key.split('=').next().unwrap();
        assert!(e.contains(name) && e.contains("split"), "{key}: {e}");
    }
    let e = config_error(GP_SPLIT, &["model.hidden=[8, 0]"]);
    assert!(e.contains("model.hidden"), "{e}");
    let e = config_error(GP_SPLIT, &["model.coordinate_span=-1.0"]);
    assert!(e.contains("model.coordinate_span"), "{e}");
    let e = config_error(GP_SPLIT, &["model.heads=both"]);
    assert!(e.contains("heads") && e.contains("both"), "{e}");
    // The MLP's reward head size is not the GP's: named with the family that owns it.
    let e = config_error(GP_SPLIT, &["model.reward_hidden=[4]"]);
    assert!(e.contains("reward_hidden") && e.contains("mlp"), "{e}");
    // A baseline learns a reward directly, with no split heads.
    let e = config_error(
        GP_SPLIT,
        &["method.name=deep-maxent", "irl.motion=maxent-reward"],
    );
    assert!(e.contains("model.heads"), "{e}");
}

#[test]
fn switching_the_family_to_gp_keeps_the_heads_it_was_given() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP_SPLIT);
    let load = |over: &[&str]| {
        let over: Vec<String> = over.iter().map(|s| s.to_string()).collect();
        ExperimentConfig::load(&config, &over).unwrap().model
    };
    // From a joint MLP, `hidden` and `activation` were the MLP's network: the switch drops them
    // and gives the paper's GP.
    let model = load(&[
        "model.kind=mlp",
        "model.heads=joint",
        "model.value_coordinates=",
        "model.coordinate_span=",
        "irl.consistency=0.0",
        "model.kind=gp",
    ]);
    let ModelConfig::Gp(gp) = model else {
        panic!("{model:?}")
    };
    assert_eq!((gp.heads, gp.hidden), (VrHeads::Joint, None));
    // From a split MLP, the value head's keys carry over to the split GP.
    let model = load(&["model.kind=mlp", "model.kind=gp"]);
    let ModelConfig::Gp(gp) = model else {
        panic!("{model:?}")
    };
    assert_eq!(gp.heads, VrHeads::Split);
    assert_eq!(gp.hidden, Some(vec![8]));
    assert!(gp.value_coordinates);
}
