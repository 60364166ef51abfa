//! `train.early_stopping.folds`: the epoch count chosen by k-fold cross-validation, the reported
//! model trained on every trajectory, resume, and the refusals.

mod common;

use std::fs;
use std::path::Path;

use fairl_trainer::cross_validation::FoldUnit;
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;

use common::{config_error, copy_dir, read, train, write_config};

const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 8
objects = 10
trajectories = 9
length = 10
seed = 3

[model]
heads = "split"
hidden = [16, 16]

[irl]
consistency = 0.1

[train]
batch_size = 400
epochs = 15
learning_rate = 0.03
validation_fraction = 0.0
keep_checkpoints = 100
checkpoint_every = 1
ground_truth_every = 0
seed = 5

[train.early_stopping]
patience = 0
folds = 3
"#;

/// The rows of `cross-validation.csv`: (epoch, per-fold values, mean).
fn curves(run: &Path) -> Vec<(usize, Vec<f64>, f64)> {
    let text = read(&run.join("cross-validation.csv"));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("epoch,fold_1,fold_2,fold_3,mean"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            (v[0] as usize, v[1..4].to_vec(), v[4])
        })
        .collect()
}

#[test]
fn the_epoch_count_minimises_the_mean_over_folds_and_the_model_trains_on_every_trajectory() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    let summary = train(&config, &out, &[]);
    let rows = curves(&out);
    assert_eq!(rows.len(), 15, "patience 0: the folds run every epoch");
    for (i, (epoch, folds, mean)) in rows.iter().enumerate() {
        assert_eq!(*epoch, i + 1);
        let expected = folds.iter().sum::<f64>() / 3.0;
        assert!((mean - expected).abs() < 1e-12, "epoch {epoch}");
        // The folds hold out different trajectories, so they disagree.
        assert!(
            folds[0] != folds[1] && folds[1] != folds[2],
            "epoch {epoch}"
        );
    }
    let (best, _, best_mean) = rows
        .iter()
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .cloned()
        .unwrap();
    let cv = summary
        .cross_validation
        .clone()
        .expect("a cross-validated run");
    assert_eq!((cv.folds, cv.fold_epochs, cv.epochs), (3, 15, best));
    assert!(!cv.stopped_early && !summary.stopped_early);
    assert_eq!(cv.nll, best_mean);
    assert_eq!(summary.valid_nll, best_mean);
    // The reported model: every pair, exactly the chosen number of epochs.
    assert_eq!((summary.train_pairs, summary.valid_pairs), (90, 0));
    assert_eq!((summary.epochs, summary.best_epoch), (best, best));
    assert_eq!(read(&out.join("metrics.csv")).lines().count(), best + 1);
    // The same config and seed give the same run.
    let again = train(&config, &tmp.path().join("again"), &[]);
    assert_eq!(
        read(&tmp.path().join("again/reward.csv")),
        read(&out.join("reward.csv"))
    );
    assert_eq!(again.cross_validation, summary.cross_validation);
}

#[test]
fn patience_acts_on_the_mean_over_folds() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    let summary = train(
        &config,
        &out,
        &["train.epochs=200", "train.early_stopping.patience=3"],
    );
    let rows = curves(&out);
    let cv = summary.cross_validation.unwrap();
    assert!(cv.stopped_early && summary.stopped_early);
    assert_eq!(rows.len(), cv.fold_epochs);
    assert_eq!(
        cv.fold_epochs,
        cv.epochs + 3,
        "stops 3 epochs after the best mean"
    );
    assert!(rows[..cv.epochs - 1].iter().all(|r| r.2 > cv.nll));
    assert!(rows[cv.epochs..].iter().all(|r| r.2 >= cv.nll));
    assert_eq!(summary.epochs, cv.epochs);
}

#[test]
fn a_run_interrupted_in_either_phase_resumes_to_the_same_result() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let full = tmp.path().join("full");
    let summary = train(&config, &full, &[]);
    let epochs = summary.epochs;
    let reference = read(&full.join("reward.csv"));
    let outputs = [
        "summary.json",
        "reward.csv",
        "value.csv",
        "q.csv",
        "model.bpk",
    ];
    // During the fold phase: nothing but the config was written yet.
    let early = tmp.path().join("early");
    copy_dir(&full, &early);
    fs::remove_dir_all(early.join("checkpoints")).unwrap();
    for f in outputs
        .iter()
        .chain(&["cross-validation.csv", "metrics.csv"])
    {
        fs::remove_file(early.join(f)).unwrap();
    }
    // During the final training, after its first epoch.
    let late = tmp.path().join("late");
    copy_dir(&full, &late);
    for e in 2..=epochs {
        fs::remove_dir_all(late.join(format!("checkpoints/epoch-{e:06}"))).unwrap();
    }
    for f in outputs {
        fs::remove_file(late.join(f)).unwrap();
    }
    for run in [early, late] {
        match run::resume(&run, &mut Silent).unwrap() {
            Resumed::Finished(s) => {
                assert_eq!(s.cross_validation, summary.cross_validation);
                assert_eq!((s.epochs, s.valid_nll), (epochs, summary.valid_nll));
            }
            Resumed::AlreadyFinished(_) => panic!("{}: was not finished", run.display()),
        }
        assert_eq!(
            read(&run.join("reward.csv")),
            reference,
            "{}",
            run.display()
        );
        assert_eq!(
            read(&run.join("cross-validation.csv")),
            read(&full.join("cross-validation.csv"))
        );
    }
}

#[test]
fn a_damaged_cross_validation_file_is_named_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let run = tmp.path().join("run");
    train(&config, &run, &["train.epochs=4"]);
    fs::remove_file(run.join("summary.json")).unwrap();
    fs::remove_dir_all(run.join("checkpoints")).unwrap();
    fs::write(
        run.join("cross-validation.csv"),
        "epoch,fold_1,fold_2,fold_3,mean\n1,0.5,0.5,x,0.5\n",
    )
    .unwrap();
    let Err(e) = run::resume(&run, &mut Silent) else {
        panic!("a damaged cross-validation.csv was accepted");
    };
    let e = e.to_string();
    assert!(
        e.contains("cross-validation.csv:2") && e.contains("delete the file"),
        "{e}"
    );
}

#[test]
fn folds_adapt_to_small_datasets_and_bad_settings_are_refused() {
    let e = config_error(BASE, &["train.early_stopping.folds=1"]);
    assert!(e.contains("train.early_stopping.folds = 1"), "{e}");
    let e = config_error(BASE, &["train.validation_fraction=0.2"]);
    assert!(
        e.contains("train.early_stopping.folds = 3") && e.contains("train.validation_fraction"),
        "{e}"
    );
    // More folds than trajectories: one per trajectory (leave-one-out).
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let summary = train(
        &config,
        &tmp.path().join("loo"),
        &["train.early_stopping.folds=20"],
    );
    assert_eq!(summary.cross_validation.unwrap().folds, 9);
    let header = read(&tmp.path().join("loo/cross-validation.csv"));
    assert!(
        header.starts_with("epoch,fold_1,")
            && header.lines().next().unwrap().contains("fold_9,mean")
    );
    // One trajectory cannot be dealt into folds: the folds hold out time blocks of its pairs
    // instead, and the summary names the fallback.
    let one = train(
        &config,
        &tmp.path().join("one"),
        &["data.generate.trajectories=1"],
    );
    let cv = one.cross_validation.unwrap();
    assert_eq!((cv.folds, cv.unit), (3, FoldUnit::TimeBlocks));
    assert_eq!(one.fallbacks.len(), 1, "{:?}", one.fallbacks);
    assert_eq!(one.fallbacks[0].key, "train.early_stopping.folds");
    assert!(one.fallbacks[0].instead.contains("time blocks"));
    // Asked for by name, folds over trajectories are refused on one trajectory, before any
    // training.
    let overrides = vec![
        "data.generate.trajectories=1".to_string(),
        "train.early_stopping.fold_by=\"trajectories\"".to_string(),
    ];
    let prepared = run::prepare(&config, &overrides, None).unwrap();
    let e = run::train(prepared, &tmp.path().join("refused"), false, &mut Silent)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("folds = 3") && e.contains("at least 2 trajectories"),
        "{e}"
    );
    // Time blocks on many trajectories, by name: no fallback to report.
    let blocks = train(
        &config,
        &tmp.path().join("blocks"),
        &["train.early_stopping.fold_by=\"time-blocks\""],
    );
    assert_eq!(blocks.cross_validation.unwrap().unit, FoldUnit::TimeBlocks);
    assert!(blocks.fallbacks.is_empty());
}

#[test]
fn the_folds_train_side_by_side_to_the_bits_of_one_thread() {
    // The fold models train in parallel on the session's threads: the curves, the chosen epoch
    // count and the reward must not depend on how many there are.
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let outputs: Vec<(String, String)> = [1, 2, 3]
        .iter()
        .map(|threads| {
            let out = tmp.path().join(format!("threads-{threads}"));
            train(&config, &out, &[&format!("backend.threads={threads}")]);
            (
                read(&out.join("cross-validation.csv")),
                read(&out.join("reward.csv")),
            )
        })
        .collect();
    assert_eq!(outputs[0], outputs[1], "1 and 2 threads");
    assert_eq!(outputs[0], outputs[2], "1 and 3 threads");
}
