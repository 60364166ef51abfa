//! `irl.exact_single_exits` (issue #34): on a road network the value of a segment without a
//! junction is its successor's f exactly, in the outputs as in training; the option is refused,
//! naming the key, where it cannot apply.

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use fairl_mdp::env::road::city::CityConfig;

use common::{read, train, write_config};
use fairl_trainer::run;
use fairl_trainer::train::Silent;

const CONFIG: &str = r#"
[data]
dir = "data"

[model]
kind = "mlp"
heads = "split"
hidden = [16, 16]
reward_hidden = [8]

[irl]
backup = "logsumexp"
consistency = 0.1
consistency_states = 256
exact_single_exits = true

[train]
epochs = 15
learning_rate = 0.02
validation_fraction = 0.2
seed = 4

[train.early_stopping]
patience = 0
"#;

/// A small synthetic city with trips toward three destinations, written to `dir/data`.
fn city(dir: &Path) {
    let city = CityConfig {
        blocks: 4,
        trips: 40,
        heldout: 10,
        destinations: 3,
        landmarks: 0,
        seed: 7,
        ..CityConfig::default()
    };
    city.build().unwrap().write(&dir.join("data")).unwrap();
}

/// Column `col` of a CSV file with a header, as numbers.
fn column(text: &str, col: usize) -> Vec<f64> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

/// The largest |V(s) - (r(n) + gamma V(n))| over the single exits s whose successor n is itself
/// a single exit, neither of them a destination: 0 when V at single exits is f of the successor.
fn worst_chain_gap(run: &Path, data: &Path) -> f64 {
    let v = column(&read(&run.join("value.csv")), 1);
    let r = column(&read(&run.join("reward.csv")), 1);
    let q = read(&run.join("q.csv"));
    let goals: BTreeSet<u32> = read(&data.join("demos.csv"))
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    let dataset = fairl_mdp::Dataset::read(data).unwrap();
    let t = &dataset.mdp.transitions;
    let exits = fairl_model::chains::SingleExits::new(t, None);
    assert!(exits.count() > 0, "the city has single exits");
    let gamma = dataset.mdp.gamma;
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for s in 0..t.states() as u32 {
        let Some(n) = exits.next(s) else { continue };
        if exits.next(n).is_none() || goals.contains(&s) || goals.contains(&n) {
            continue;
        }
        worst = worst.max((v[s as usize] - (r[n as usize] + gamma * v[n as usize])).abs());
        checked += 1;
    }
    assert!(checked > 0, "some single exit follows another");
    assert!(q.lines().count() > 1);
    worst
}

#[test]
fn single_exits_take_their_successors_value_and_the_option_changes_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    city(tmp.path());
    let config = write_config(tmp.path(), CONFIG);
    let data = tmp.path().join("data");
    let exact = train(&config, &tmp.path().join("exact"), &[]);
    assert!(
        exact.routes.is_some(),
        "route metrics of the held-out trips"
    );
    let gap = worst_chain_gap(&tmp.path().join("exact"), &data);
    assert!(
        gap < 1e-4,
        "V at a single exit is f of its successor (gap {gap})"
    );
    // The same config and seed: the same reward.
    train(&config, &tmp.path().join("again"), &[]);
    assert_eq!(
        read(&tmp.path().join("exact/reward.csv")),
        read(&tmp.path().join("again/reward.csv"))
    );
    // Without the option the value head is read at single exits too, and the gap is not 0.
    train(
        &config,
        &tmp.path().join("head"),
        &["irl.exact_single_exits=false"],
    );
    let gap = worst_chain_gap(&tmp.path().join("head"), &data);
    assert!(
        gap > 1e-3,
        "the value head's own V at single exits (gap {gap})"
    );
    assert_ne!(
        read(&tmp.path().join("exact/reward.csv")),
        read(&tmp.path().join("head/reward.csv"))
    );
}

/// The error that preparing or training `text` with `overrides` gives (one of them must fail).
fn run_error(text: &str, overrides: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), text);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let prepared = match run::prepare(&config, &overrides, None) {
        Ok(prepared) => prepared,
        Err(e) => return e.to_string(),
    };
    match run::train(prepared, &tmp.path().join("run"), false, &mut Silent) {
        Ok(_) => panic!("expected an error for {text} {overrides:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_option_is_refused_where_it_cannot_apply() {
    // No destinations: an objectworld.
    let objectworld = format!(
        "{}\n[data.generate]\nenv = \"objectworld\"\ngrid = 5\ntrajectories = 4\nlength = 5\n",
        CONFIG.replace("[data]\ndir = \"data\"\n", "")
    );
    let err = run_error(&objectworld, &[]);
    assert!(
        err.contains("irl.exact_single_exits") && err.contains("destinations"),
        "{err}"
    );
    // One network for f has no value head to replace.
    let joint = CONFIG
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("reward_hidden = [8]\n", "")
        .replace("consistency = 0.1", "consistency = 0.0");
    let err = run_error(&joint, &[]);
    assert!(
        err.contains("irl.exact_single_exits") && err.contains("split"),
        "{err}"
    );
    // A baseline plans exactly.
    let maxent = format!("{joint}\n[method]\nname = \"maxent\"\n");
    let err = run_error(&maxent, &["model.kind=linear"]);
    assert!(err.contains("irl.exact_single_exits"), "{err}");
}
