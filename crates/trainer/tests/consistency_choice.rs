//! `irl.consistency_choices`: the consistency weight chosen by the planned policy's held-out NLL
//! over folds; the run then trains as with the chosen `irl.consistency`, says so in
//! `summary.json`, reads its choice back on resume, and falls back where it cannot plan.

mod common;

use std::fs;

use common::{config_error, read, train, write_config};
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;

/// A small split-head FAIRL run (36 states, 5 epochs, every candidate's folds included).
const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 6
objects = 6
trajectories = 6
length = 6
seed = 1

[model]
kind = "mlp"
heads = "split"
hidden = [8]

[irl]
backup = "logsumexp"
motion = "boltzmann-q"
consistency = 0.3

[train]
epochs = 5
seed = 2
validation_fraction = 0.0

[train.early_stopping]
patience = 0
folds = 3
"#;

const CHOICES: &str = "irl.consistency_choices=[0.3, 3.0, 30.0]";

/// The `consistency-choice.csv` table: (candidate, its mean) per row.
fn table(run: &std::path::Path) -> Vec<(f64, f64)> {
    read(&run.join("consistency-choice.csv"))
        .lines()
        .skip(1)
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 5, "candidate, 3 folds, mean: {line}");
            let mean = (v[1] + v[2] + v[3]) / 3.0;
            assert!((mean - v[4]).abs() < 1e-12, "{line}");
            (v[0], v[4])
        })
        .collect()
}

#[test]
fn the_lowest_planned_nll_chooses_and_the_run_is_that_weights_run() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let chosen_run = tmp.path().join("choice");
    let summary = train(&config, &chosen_run, &[CHOICES]);
    let rows = table(&chosen_run);
    assert_eq!(
        rows.iter().map(|r| r.0).collect::<Vec<_>>(),
        [0.3, 3.0, 30.0]
    );
    let best = rows
        .iter()
        .copied()
        .fold(rows[0], |b, r| if r.1 < b.1 { r } else { b });
    let choice = summary.consistency_choice.clone().expect("a choice");
    assert_eq!(choice.chosen, best.0);
    assert_eq!(choice.candidates, [0.3, 3.0, 30.0]);
    assert_eq!(choice.scores, rows.iter().map(|r| r.1).collect::<Vec<_>>());
    assert_eq!((choice.folds, summary.consistency), (3, Some(best.0)));
    assert!(
        read(&chosen_run.join("config.toml")).contains("consistency_choices = [0.3, 3.0, 30.0]")
    );

    // After the choice the run is the run of the chosen weight: the same reward, bit for bit.
    let plain = tmp.path().join("plain");
    let weight = format!("irl.consistency={}", best.0);
    let plain_summary = train(&config, &plain, &[&weight]);
    assert_eq!(
        read(&plain.join("reward.csv")),
        read(&chosen_run.join("reward.csv"))
    );
    assert_eq!(plain_summary.consistency_choice, None);
    assert!(!read(&plain.join("config.toml")).contains("consistency_choices"));

    // The candidates' scores differ (the weight changes the folds' rewards), so the choice is
    // not a tie broken by order.
    assert!(
        rows.iter().any(|r| (r.1 - rows[0].1).abs() > 1e-9),
        "{rows:?}"
    );
}

#[test]
fn a_resumed_run_reads_its_choice_back_and_a_damaged_one_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let run_dir = tmp.path().join("run");
    let summary = train(&config, &run_dir, &[CHOICES]);
    let chosen = summary.consistency_choice.unwrap().chosen;
    // Rewrite the table so that another candidate wins: a resumed run must take the file's word.
    let other = if chosen == 30.0 { 0.3 } else { 30.0 };
    let rigged: String = std::iter::once("consistency,fold_1,fold_2,fold_3,mean".to_string())
        .chain([0.3, 3.0, 30.0].iter().map(|&c| {
            let s = if c == other { 0.5 } else { 2.0 };
            format!("{c},{s},{s},{s},{s}")
        }))
        .map(|l| l + "\n")
        .collect();
    fs::write(run_dir.join("consistency-choice.csv"), &rigged).unwrap();
    fs::remove_file(run_dir.join("summary.json")).unwrap();
    fs::remove_dir_all(run_dir.join("checkpoints")).unwrap();
    match run::resume(&run_dir, &mut Silent).unwrap() {
        Resumed::Finished(s) => {
            assert_eq!(s.consistency_choice.unwrap().chosen, other);
            assert_eq!(s.consistency, Some(other));
        }
        Resumed::AlreadyFinished(_) => panic!("the run was not finished"),
    }

    fs::write(
        run_dir.join("consistency-choice.csv"),
        "consistency,fold_1,fold_2,fold_3,mean\n0.3,1,1,1,1\n3,x,1,1,1\n",
    )
    .unwrap();
    fs::remove_file(run_dir.join("summary.json")).unwrap();
    fs::remove_dir_all(run_dir.join("checkpoints")).unwrap();
    let Err(e) = run::resume(&run_dir, &mut Silent) else {
        panic!("a damaged consistency-choice.csv was accepted");
    };
    let e = e.to_string();
    assert!(
        e.contains("consistency-choice.csv:3") && e.contains("delete the file"),
        "{e}"
    );
}

#[test]
fn the_planned_temperature_applies_to_the_choice() {
    // "fitted" scores each candidate's planned policy at the temperature that fits its training
    // pairs best: accepted with the choice alone (no planned objective), and it scores otherwise.
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let fixed = train(&config, &tmp.path().join("fixed"), &[CHOICES]);
    let fitted = train(
        &config,
        &tmp.path().join("fitted"),
        &[CHOICES, "train.early_stopping.planned_temperature=fitted"],
    );
    let (a, b) = (
        fixed.consistency_choice.unwrap(),
        fitted.consistency_choice.unwrap(),
    );
    assert_eq!(a.candidates, b.candidates);
    assert!(a
        .scores
        .iter()
        .zip(&b.scores)
        .any(|(x, y)| (x - y).abs() > 1e-9));
}

#[test]
fn an_mdp_too_large_to_plan_keeps_irl_consistency_and_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let run_dir = tmp.path().join("large");
    let summary = train(
        &config,
        &run_dir,
        &[CHOICES, "train.early_stopping.planned_max_states=10"],
    );
    assert_eq!(summary.consistency_choice, None);
    assert!(!run_dir.join("consistency-choice.csv").exists());
    let fallback = summary
        .fallbacks
        .iter()
        .find(|f| f.key == "irl.consistency_choices")
        .expect("the fallback is named");
    assert!(
        fallback.instead.contains("irl.consistency = 0.3"),
        "{fallback:?}"
    );
    assert!(fallback.because.contains("36 states"), "{fallback:?}");
    let plain = tmp.path().join("plain");
    train(&config, &plain, &[]);
    assert_eq!(
        read(&plain.join("reward.csv")),
        read(&run_dir.join("reward.csv"))
    );
}

#[test]
fn bad_choices_are_refused_naming_the_key() {
    let e = config_error(BASE, &["irl.consistency_choices=[0.3, 0.0]"]);
    assert!(
        e.contains("irl.consistency_choices") && e.contains("> 0"),
        "{e}"
    );
    let joint = BASE
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("consistency = 0.3", "");
    let e = config_error(&joint, &[CHOICES]);
    assert!(
        e.contains("irl.consistency_choices") && e.contains("split"),
        "{e}"
    );
    let e = config_error(BASE, &[CHOICES, "irl.motion=maxent-reward"]);
    assert!(
        e.contains("irl.consistency_choices") && e.contains("boltzmann-q"),
        "{e}"
    );
    let maxent = format!(
        "[method]\nname = \"maxent\"\n{}",
        BASE.replace(
            "kind = \"mlp\"\nheads = \"split\"\nhidden = [8]",
            "kind = \"linear\""
        )
        .replace("consistency = 0.3", "")
    );
    let e = config_error(&maxent, &[CHOICES]);
    assert!(
        e.contains("irl.consistency_choices") && e.contains("maxent"),
        "{e}"
    );
}
