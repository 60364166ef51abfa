//! `train.member_axis`: the fold models trained as one batched computation give every fold the
//! bits of its separate training, so a run's outputs are byte for byte those of `member_axis =
//! false`, for the default's split heads (every state penalised, or drawn states, or the batch's
//! states; one full batch, or minibatches whose last one differs in size between folds) and for
//! one network.

mod common;

use std::path::Path;

use fairl_trainer::run;
use fairl_trainer::train::Observer;

use common::{read, write_config};

/// Keeps the run's notes.
struct Notes(Vec<String>);

impl Observer for Notes {
    fn note(&mut self, message: &str) {
        self.0.push(message.to_string());
    }
}

/// Trains `config` with `overrides` into `out`; whether its folds trained stacked.
fn train(config: &Path, out: &Path, overrides: &[&str]) -> bool {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let prepared = run::prepare(config, &overrides, None).unwrap();
    let mut notes = Notes(Vec::new());
    run::train(prepared, out, false, &mut notes).unwrap();
    notes.0.iter().any(|n| n.contains("batched computation"))
}

/// A small default-like run: split heads reading the cell, 3 folds of unequal size (10
/// trajectories), an ensemble of 2.
const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 8
objects = 10
trajectories = 10
length = 7
seed = 4

[model]
heads = "split"
hidden = [12, 12]
reward_hidden = [4]
value_coordinates = true
coordinate_span = 15.0

[irl]
consistency = 0.3

[train]
learning_rate = 0.03
batch_size = 1600
epochs = 12
validation_fraction = 0.0
weight_decay = 0.01
ground_truth_every = 0
ensemble = 2
seed = 3

[train.early_stopping]
patience = 4
folds = 3
"#;

/// The files of a run that its outcome is: the fold curves, the ensemble's and a member's
/// outputs.
const OUTPUTS: [&str; 4] = [
    "cross-validation.csv",
    "reward.csv",
    "value.csv",
    "members/1/reward.csv",
];

/// Trains `base` with `overrides` stacked and apart: the same outputs, byte for byte; whether
/// the first trained stacked must be `stacks`.
fn same_outputs(label: &str, base: &str, overrides: &[&str], stacks: bool) {
    let dir = tempfile::tempdir().unwrap();
    let config = write_config(dir.path(), base);
    let run = |name: &str, axis: &str| {
        let out = dir.path().join(name);
        let mut all = overrides.to_vec();
        all.push(axis);
        let stacked = train(&config, &out, &all);
        (out, stacked)
    };
    let (stacked, did_stack) = run("stacked", "train.member_axis=true");
    let (apart, stacked_apart) = run("apart", "train.member_axis=false");
    assert_eq!(did_stack, stacks, "{label}: whether the folds stacked");
    assert!(
        !stacked_apart,
        "{label}: member_axis = false stacks nothing"
    );
    for file in OUTPUTS {
        let (a, b) = (read(&stacked.join(file)), read(&apart.join(file)));
        assert!(a == b, "{label}: {file} differs");
    }
    assert!(rows(&stacked) >= 2, "{label}: the fold phase ran");
}

fn rows(run: &Path) -> usize {
    read(&run.join("cross-validation.csv")).lines().count() - 1
}

#[test]
fn every_state_penalised_one_full_batch() {
    same_outputs("every state", BASE, &[], true);
    // One thread: the three folds in one stack (two threads: stacks of two and one).
    same_outputs("one stack", BASE, &["backend.threads=1"], true);
}

#[test]
fn drawn_states_and_minibatches_of_unequal_last_size() {
    // 49 or 42 training pairs a fold, in minibatches of 20: the last holds 9 or 2.
    same_outputs(
        "drawn states",
        BASE,
        &["irl.consistency_states=16", "train.batch_size=20"],
        true,
    );
}

#[test]
fn the_batch_states_penalised() {
    same_outputs(
        "batch states",
        BASE,
        &[
            "irl.consistency_states=16",
            "irl.consistency_at=\"batch\"",
            "train.batch_size=20",
        ],
        true,
    );
}

#[test]
fn one_network_and_a_fallback() {
    let joint = BASE
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("reward_hidden = [4]\n", "")
        .replace("value_coordinates = true", "value_coordinates = false")
        .replace("consistency = 0.3", "consistency = 0.0");
    same_outputs("one network", &joint, &["model.activation=\"relu\""], true);
    // Batch and drawn states: the folds train apart, to the same outcome.
    same_outputs(
        "batch and drawn",
        BASE,
        &[
            "irl.consistency_states=16",
            "irl.consistency_at=\"batch-and-drawn\"",
            "train.batch_size=20",
        ],
        false,
    );
    // Weight decay over 10 pairs: the folds' 42 and 49 training pairs scale it apart, so they
    // train apart, to the same outcome.
    same_outputs(
        "unequal weight decay",
        BASE,
        &["train.weight_decay_pairs=10"],
        false,
    );
}

/// Trips with destinations on a small synthetic city (24 segments, 4 destinations): with
/// `irl.consistency_states` above the states but below the (state, goal) pairs, the penalty draws
/// anew every step, stacked as apart (the stacked path once kept its first draw: it counted
/// states, not (state, goal) pairs).
#[test]
fn destinations_with_drawn_state_goal_pairs() {
    let dir = tempfile::tempdir().unwrap();
    let city = fairl_mdp::env::road::city::CityConfig {
        blocks: 3,
        trips: 40,
        heldout: 5,
        destinations: 4,
        landmarks: 0,
        seed: 7,
        ..Default::default()
    };
    city.build()
        .unwrap()
        .write(&dir.path().join("data"))
        .unwrap();
    let base = BASE
        .replace(
            "[data.generate]\nenv = \"objectworld\"\ngrid = 8\nobjects = 10\ntrajectories = 10\nlength = 7\nseed = 4\n",
            "[data]\ndir = \"data\"\n",
        )
        .replace("value_coordinates = true\ncoordinate_span = 15.0\n", "");
    let config = write_config(dir.path(), &base);
    let overrides = ["irl.consistency_states=60", "irl.consistency_at=drawn"];
    let run = |name: &str, axis: &str| {
        let out = dir.path().join(name);
        let mut all = overrides.to_vec();
        all.push(axis);
        train(&config, &out, &all);
        out
    };
    let (stacked, apart) = (
        run("stacked", "train.member_axis=true"),
        run("apart", "train.member_axis=false"),
    );
    for file in ["cross-validation.csv", "reward.csv"] {
        assert!(
            read(&stacked.join(file)) == read(&apart.join(file)),
            "{file} differs"
        );
    }
}
