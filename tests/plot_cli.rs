//! `reward.svg`: drawn by `fairl train` on a grid dataset, redrawn by `fairl plot`.

mod common;
use common::{fails, ok, s};

use std::fs;
use std::path::Path;

/// `fairl train` of the default config on `data` for a few epochs, into `out`.
fn train(data: &Path, out: &Path) -> String {
    let data = s(data);
    let out = s(out);
    ok(&[
        "train",
        "--config",
        "configs/objectworld.toml",
        "--data",
        data,
        "--set",
        "train.epochs=3",
        "--set",
        "train.early_stopping.folds=0",
        "--out",
        out,
        "--quiet",
    ])
}

/// The default for 3 epochs without cross-validation.
fn train_briefly(data: &Path, out: &Path) -> String {
    ok(&[
        "train",
        "--config",
        "configs/objectworld.toml",
        "--data",
        s(data),
        "--set",
        "train.epochs=3",
        "--set",
        "train.early_stopping.folds=0",
        "--out",
        s(out),
        "--quiet",
    ])
}

#[test]
fn train_draws_the_reward_and_plot_redraws_it() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ow");
    ok(&["generate", "objectworld", "--grid", "6", "--out", s(&data)]);
    let run = tmp.path().join("run");
    let printed = train(&data, &run);
    assert!(printed.contains("reward.svg"), "{printed}");
    let svg = fs::read_to_string(run.join("reward.svg")).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let pearson = format!("pearson {:.3}", summary["pearson"].as_f64().unwrap());
    for text in [
        "learned reward",
        "true reward",
        pearson.as_str(),
        "x (column)",
    ] {
        assert!(svg.contains(text), "reward.svg lacks {text:?}");
    }
    // One cell per state in each of the two panels, plus the colour bars' 64 steps.
    assert!(svg.matches("<rect").count() >= 2 * 36 + 2 * 64);
    fs::remove_file(run.join("reward.svg")).unwrap();
    let printed = ok(&["plot", s(&run)]);
    assert!(printed.trim_end().ends_with("reward.svg"), "{printed}");
    assert_eq!(fs::read_to_string(run.join("reward.svg")).unwrap(), svg);

    // A dataset without a grid trains without a picture, and `fairl plot` says why.
    let header = fs::read_to_string(data.join("mdp.toml")).unwrap();
    let no_grid: String = header
        .lines()
        .filter(|l| !l.starts_with("grid") && !l.starts_with("name"))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(data.join("mdp.toml"), no_grid).unwrap();
    fs::remove_file(data.join("objects.csv")).ok();
    let plain = tmp.path().join("plain");
    let printed = train_briefly(&data, &plain);
    assert!(!printed.contains("reward.svg"), "{printed}");
    assert!(!plain.join("reward.svg").exists());
    let err = fails(&["plot", s(&plain)]);
    assert!(err.contains("no grid"), "{err}");
    let err = fails(&["plot", s(&tmp.path().join("nowhere"))]);
    assert!(err.contains("not a fairl run directory"), "{err}");
}
