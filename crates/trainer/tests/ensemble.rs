//! `train.ensemble` through the public training interface: the reported VR function is the mean
//! of members that are runs of one model with consecutive seeds; an ensemble resumes from a crash
//! inside a later member; evaluate and export read it back.

mod common;

use std::path::Path;

use fairl_trainer::ensemble::member_dir;
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;

use common::{config_error, copy_dir, crash, read, train, without_seconds, write_config};

/// [`common::SPLIT`] with a fixed epoch count on every trajectory (no validation split, so a
/// member is exactly a run of one model with its seed).
fn split() -> String {
    common::SPLIT
        .replace("epochs = 8\n", "epochs = 6\nvalidation_fraction = 0.0\n")
        .replace("[train.early_stopping]\npatience = 0\n", "")
}

/// The numbers of a CSV output (every field of every row after the header that parses).
fn numbers(path: &Path) -> Vec<f64> {
    read(path)
        .lines()
        .skip(1)
        .flat_map(|l| {
            l.split(',')
                .filter_map(|f| f.parse::<f64>().ok())
                .collect::<Vec<_>>()
        })
        .collect()
}

fn assert_mean_of(ensemble: &[f64], a: &[f64], b: &[f64]) {
    assert_eq!(ensemble.len(), a.len());
    assert_eq!(ensemble.len(), b.len());
    for (i, ((e, a), b)) in ensemble.iter().zip(a).zip(b).enumerate() {
        let mean = (a + b) / 2.0;
        assert!(
            (e - mean).abs() <= 1e-5 * (1.0 + mean.abs()),
            "entry {i}: ensemble {e}, members {a} and {b}"
        );
    }
}

#[test]
fn the_ensemble_reports_the_mean_of_runs_with_consecutive_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), &split());
    let (ens, first, second) = (
        tmp.path().join("ens"),
        tmp.path().join("s5"),
        tmp.path().join("s6"),
    );
    let summary = train(&config, &ens, &["train.ensemble=2"]);
    train(&config, &first, &[]);
    train(&config, &second, &["train.seed=6"]);
    assert_eq!(summary.ensemble, Some(2));
    // Member 1 is the run of seed 6, bit for bit; member 0 is the run directory itself.
    assert_eq!(
        read(&member_dir(&ens, 1).join("reward.csv")),
        read(&second.join("reward.csv"))
    );
    assert_eq!(
        without_seconds(&read(&ens.join("metrics.csv"))),
        without_seconds(&read(&first.join("metrics.csv")))
    );
    // Split heads: the reward is the mean of the reward heads.
    assert_mean_of(
        &numbers(&ens.join("reward.csv")),
        &numbers(&first.join("reward.csv")),
        &numbers(&second.join("reward.csv")),
    );
    // Q is linear in f, so the ensemble's Q is the mean of the members' Q.
    assert_mean_of(
        &numbers(&ens.join("q.csv")),
        &numbers(&first.join("q.csv")),
        &numbers(&second.join("q.csv")),
    );
    assert_ne!(
        read(&ens.join("reward.csv")),
        read(&first.join("reward.csv"))
    );

    // The paper's single network: Q of the mean f is again the mean of the members' Q.
    let joint = split()
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("consistency = 0.1\n", "");
    let config = write_config(tmp.path(), &joint);
    let (ens, first, second) = (
        tmp.path().join("jens"),
        tmp.path().join("j5"),
        tmp.path().join("j6"),
    );
    train(&config, &ens, &["train.ensemble=2"]);
    train(&config, &first, &[]);
    train(&config, &second, &["train.seed=6"]);
    assert_mean_of(
        &numbers(&ens.join("q.csv")),
        &numbers(&first.join("q.csv")),
        &numbers(&second.join("q.csv")),
    );
}

#[test]
fn an_ensemble_interrupted_in_a_later_member_resumes_to_the_same_result() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), &split());
    let full = tmp.path().join("full");
    // Members trained apart keep checkpoints of their own (stacked, they are the stack's:
    // tests/member_stack.rs).
    let summary = train(
        &config,
        &full,
        &["train.ensemble=3", "train.member_axis=false"],
    );
    // A crash after epoch 2 of member 2: members 0 and 1 finished, member 2's later checkpoints
    // and every output of it and of the ensemble gone.
    let cut = tmp.path().join("cut");
    copy_dir(&full, &cut);
    // Member 0 and the ensemble lose their outputs only; member 2 its epochs after 2 as well.
    crash(&cut, 6, 6);
    crash(&member_dir(&cut, 2), 2, 6);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => {
            assert_eq!(s.ensemble, Some(3));
            assert_eq!(s.pearson, summary.pearson);
        }
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(
        read(&cut.join("reward.csv")),
        read(&full.join("reward.csv"))
    );
}

#[test]
fn evaluate_and_export_read_an_ensemble_back() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), &split());
    let ens = tmp.path().join("ens");
    let summary = train(&config, &ens, &["train.ensemble=2"]);
    let evaluation = fairl_trainer::evaluate::evaluate(&ens, None).unwrap();
    // No validation split: every pair trained, so the NLL of all pairs is the training NLL.
    assert!((evaluation.nll - summary.train_nll).abs() < 1e-9);
    assert_eq!(evaluation.pearson, summary.pearson);
    let file = tmp.path().join("f.safetensors");
    fairl_trainer::export::export_safetensors(&ens, &file).unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let meta = meta.metadata().clone().unwrap();
    assert_eq!(meta["ensemble"], "2");
    let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let names = tensors.names();
    for member in ["member0.", "member1."] {
        for head in ["reward.layer0.weight", "value.layer2.bias"] {
            let name = format!("{member}{head}");
            assert!(names.iter().any(|n| **n == name), "{name} in {names:?}");
        }
    }
}

#[test]
fn an_ensemble_of_no_model_is_refused() {
    let e = config_error(&split(), &["train.ensemble=0"]);
    assert!(e.contains("train.ensemble"), "{e}");
}
