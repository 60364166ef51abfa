//! Curve plots (`[[plot]] x = "seconds"`): a metric of every epoch against the training seconds
//! so far, through the library as a sweep writes them.

use std::fs;

use fairl_experiments::sweep::curves::read_curve;
use fairl_experiments::sweep::{self, Shard, Sweep};
use fairl_trainer::train::Silent;

const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 5
objects = 4
trajectories = 6
length = 5
seed = 1

[model]
kind = "linear"

[train]
epochs = 4
batch_size = 16
seed = 0
ground_truth_every = 1

[train.early_stopping]
patience = 0
"#;

const SWEEP: &str = r#"
base = "base.toml"
name = "curves"

[grid]
"train.seed" = [0, 1]
"irl.backup" = ["max", "gsoft"]

[[plot]]
x = "seconds"
y = "pearson"
series = ["irl.backup"]
file = "pearson-vs-seconds.svg"
"#;

#[test]
fn a_cell_holds_its_latest_epoch_and_after_its_end_what_it_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("metrics.csv");
    fs::write(
        &path,
        "epoch,train_nll,valid_nll,seconds,pearson,evd\n\
         1,1.6,NaN,0.5,0.1,\n2,1.5,NaN,0.5,,\n3,1.4,NaN,1.0,0.3,\n",
    )
    .unwrap();
    let curve = read_curve(&path, "pearson", Some(0.25), None).unwrap();
    // Epoch 2 recorded no pearson but its seconds still count.
    assert_eq!(curve.points, vec![(0.5, 0.1), (2.0, 0.3)]);
    assert_eq!(curve.end, 2.0);
    assert_eq!(curve.at(0.4), None);
    assert_eq!(curve.at(0.5), Some(0.1));
    assert_eq!(curve.at(1.9), Some(0.1));
    // From the end on, the run's reported value (its restored best epoch), not its last epoch's.
    assert_eq!(curve.at(2.0), Some(0.25));
    assert_eq!(curve.at(50.0), Some(0.25));
    let without = read_curve(&path, "pearson", None, None).unwrap();
    assert_eq!(without.at(50.0), Some(0.3));
    // The run's wall time beyond its epochs (data, folds, evaluation) comes before the first one.
    let wall = read_curve(&path, "pearson", Some(0.25), Some(5.0)).unwrap();
    assert_eq!(wall.points, vec![(3.5, 0.1), (5.0, 0.3)]);
    assert_eq!(
        (wall.end, wall.at(3.4), wall.at(5.0)),
        (5.0, None, Some(0.25))
    );

    // A run that recorded no ground truth: the error names the file, the column and the key.
    fs::write(&path, "epoch,train_nll,valid_nll,seconds\n1,1.6,NaN,0.5\n").unwrap();
    let e = read_curve(&path, "pearson", None, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("metrics.csv") && e.contains("`pearson`"), "{e}");
    assert!(e.contains("train.ground_truth_every"), "{e}");
}

#[test]
fn a_sweep_draws_the_mean_curve_of_each_series_and_tables_it() {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("base.toml"), BASE).unwrap();
    let path = tmp.path().join("sweep.toml");
    fs::write(&path, SWEEP).unwrap();
    let s = Sweep::load(&path, false).unwrap();
    let out = tmp.path().join("out");
    sweep::init_out(&s, &out).unwrap();
    for p in sweep::plan(&s, &out, Shard::ALL).unwrap() {
        sweep::run_cell(&s, &p, &mut Silent).unwrap();
    }
    let found = sweep::gather(&s, std::slice::from_ref(&out)).unwrap();
    assert_eq!(found.results.len(), 4);
    let written = sweep::write_reports(&s, &found.results, &out).unwrap();
    let svg_path = out.join("pearson-vs-seconds.svg");
    assert!(written.contains(&svg_path));
    let svg = fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("seconds"));
    assert!(svg.contains("max") && svg.contains("gsoft"));

    // The table's last row (the slowest cell's end) is each series' mean reported pearson.
    let md = fs::read_to_string(out.join("results.md")).unwrap();
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with("| seconds |"))
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert_eq!(table.len(), 12, "{md}");
    assert_eq!(table[0], "| seconds | max | gsoft |");
    let last: Vec<&str> = table[11]
        .trim_matches('|')
        .split('|')
        .map(str::trim)
        .collect();
    for (column, backup) in [(1, "max"), (2, "gsoft")] {
        let reported: Vec<f64> = found
            .results
            .iter()
            .filter(|r| r.cell.labels[1] == backup)
            .map(|r| r.summary.pearson.unwrap())
            .collect();
        let mean = reported.iter().sum::<f64>() / reported.len() as f64;
        assert_eq!(last[column], format!("{mean:.3}"), "{backup}: {md}");
    }
}

#[test]
fn a_curve_plot_of_a_metric_without_epochs_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("base.toml"), BASE).unwrap();
    let path = tmp.path().join("sweep.toml");
    fs::write(
        &path,
        SWEEP.replace("y = \"pearson\"", "y = \"wall_seconds\""),
    )
    .unwrap();
    let e = Sweep::load(&path, false).unwrap_err().to_string();
    assert!(
        e.contains("wall_seconds") && e.contains("metrics.csv"),
        "{e}"
    );
}
