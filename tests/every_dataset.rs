//! The shipped default (`configs/objectworld.toml`) trains, unchanged, on every kind of dataset
//! the format accepts: without a grid, from one long trajectory, with terminal states. Where one
//! of its settings cannot apply, `summary.json` names the fallback and the summary line says it.
//! (Python's pairs, FrozenLake and Taxi: crates/python/tests/test_every_dataset.py.)

mod common;

use common::{ok, s};
use std::fs;
use std::path::Path;

const DEFAULT: &str = "configs/objectworld.toml";

/// `fairl generate objectworld` into `dir` with `flags`.
fn objectworld(dir: &Path, flags: &[&str]) {
    let mut args = vec!["generate", "objectworld", "--out", s(dir)];
    args.extend_from_slice(flags);
    ok(&args);
}

/// Rewrites `dir/mdp.toml` by `edit`.
fn edit_mdp(dir: &Path, edit: impl FnOnce(String) -> String) {
    let path = dir.join("mdp.toml");
    let text = fs::read_to_string(&path).unwrap();
    fs::write(&path, edit(text)).unwrap();
}

/// Trains the default on `data` into `run`: the summary line and `summary.json`.
fn train_default(data: &Path, run: &Path) -> (String, serde_json::Value) {
    let line = ok(&[
        "train",
        "--config",
        DEFAULT,
        "--data",
        s(data),
        "--out",
        s(run),
        "--quiet",
    ]);
    let summary = serde_json::from_str(&fs::read_to_string(run.join("summary.json")).unwrap())
        .expect("summary.json is JSON");
    (line, summary)
}

/// The keys of the fallbacks that `summary` names.
fn fallback_keys(summary: &serde_json::Value) -> Vec<String> {
    summary["fallbacks"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|f| f["key"].as_str().unwrap().to_string())
                .collect()
        })
        .unwrap_or_default()
}

/// A finite pearson in [-1, 1] and a finite, non-negative evd.
fn assert_scored(summary: &serde_json::Value) {
    let pearson = summary["pearson"]
        .as_f64()
        .expect("a ground truth: pearson");
    let evd = summary["evd"].as_f64().expect("a ground truth: evd");
    assert!((-1.0..=1.0).contains(&pearson), "pearson {pearson}");
    assert!(evd.is_finite() && evd >= 0.0, "evd {evd}");
}

#[test]
fn a_grid_dataset_takes_no_fallback() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ow");
    objectworld(&data, &["--seed", "4"]);
    let (line, summary) = train_default(&data, &tmp.path().join("run"));
    assert_scored(&summary);
    assert!(fallback_keys(&summary).is_empty(), "{summary}");
    assert!(!line.contains("fallback"), "{line}");
    // The summary line gives the run's wall time besides the time per epoch.
    assert!(line.contains(" in all ("), "{line}");
    assert!(summary["wall_seconds"].as_f64().unwrap() > 0.0);
    // Split heads report how far their reward head is from f - gamma V.
    let (mean, max) = (
        summary["bellman_residual"]["mean"].as_f64().unwrap(),
        summary["bellman_residual"]["max"].as_f64().unwrap(),
    );
    assert!(mean.is_finite() && 0.0 <= mean && mean <= max, "{summary}");
    assert!(line.contains("bellman residual"), "{line}");
}

#[test]
fn an_epoch_count_that_only_hit_the_cap_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ow");
    objectworld(&data, &["--seed", "4"]);
    // Two epochs: the folds' held-out NLL is still falling at the last one.
    let run = tmp.path().join("run");
    let line = ok(&[
        "train",
        "--config",
        DEFAULT,
        "--data",
        s(&data),
        "--out",
        s(&run),
        "--quiet",
        "--set",
        "train.epochs=2",
        "--set",
        "train.ensemble=1",
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let cv = &summary["cross_validation"];
    assert_eq!(
        (cv["epochs"].as_u64(), cv["fold_epochs"].as_u64()),
        (Some(2), Some(2))
    );
    assert!(
        line.contains("the cap") && !line.contains("chosen by"),
        "{line}"
    );
    // A joint network's reward is f - gamma V by definition: no residual to report.
    let maxent = tmp.path().join("maxent");
    ok(&[
        "train",
        "--config",
        "configs/maxent.toml",
        "--data",
        s(&data),
        "--out",
        s(&maxent),
        "--quiet",
        "--set",
        "train.epochs=2",
    ]);
    let summary = fs::read_to_string(maxent.join("summary.json")).unwrap();
    assert!(!summary.contains("bellman_residual"), "{summary}");
}

#[test]
fn without_a_grid_the_value_head_reads_the_features_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("gridless");
    objectworld(&data, &["--seed", "4"]);
    edit_mdp(&data, |text| {
        let kept: Vec<&str> = text.lines().filter(|l| !l.starts_with("grid")).collect();
        assert!(
            kept.len() < text.lines().count(),
            "mdp.toml had a grid line"
        );
        kept.join("\n") + "\n"
    });
    // Objects are placed on a grid: a dataset without one has none.
    fs::remove_file(data.join("objects.csv")).unwrap();
    let run = tmp.path().join("run");
    let (line, summary) = train_default(&data, &run);
    assert_scored(&summary);
    assert_eq!(fallback_keys(&summary), ["model.value_coordinates"]);
    assert!(
        line.contains("fallback: model.value_coordinates") && line.contains("no grid"),
        "{line}"
    );
    // The run's columns are the dataset's own: evaluate and export read it as trained.
    let scaling = fs::read_to_string(run.join("scaling.json")).unwrap();
    assert!(!scaling.contains("grid_x"), "{scaling}");
    let evaluated = ok(&["evaluate", s(&run), "--json"]);
    let evaluated: serde_json::Value = serde_json::from_str(&evaluated).unwrap();
    assert_eq!(evaluated["pearson"], summary["pearson"]);
    ok(&[
        "export",
        s(&run),
        "--out",
        s(&tmp.path().join("f.safetensors")),
    ]);
}

#[test]
fn one_long_trajectory_is_cross_validated_over_time_blocks() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("one");
    objectworld(
        &data,
        &["--seed", "4", "--trajectories", "1", "--length", "160"],
    );
    let (line, summary) = train_default(&data, &tmp.path().join("run"));
    assert_scored(&summary);
    assert_eq!(fallback_keys(&summary), ["train.early_stopping.folds"]);
    let cv = &summary["cross_validation"];
    assert_eq!(
        (cv["folds"].as_u64(), cv["unit"].as_str()),
        (Some(5), Some("time-blocks"))
    );
    assert!(line.contains("time blocks of the 160 pairs"), "{line}");
}

#[test]
fn terminal_states_train_and_are_scored() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("terminal");
    objectworld(&data, &["--seed", "4"]);
    edit_mdp(&data, |text| text + "terminal = [0, 99]\n");
    let (_, summary) = train_default(&data, &tmp.path().join("run"));
    assert_scored(&summary);
    assert!(
        summary["f_shift"].as_f64().unwrap().is_finite(),
        "{summary}"
    );
    assert!(fallback_keys(&summary).is_empty(), "{summary}");
}
