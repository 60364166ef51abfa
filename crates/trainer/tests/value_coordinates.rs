//! `model.value_coordinates`: split heads whose value head also sees each state's grid cell,
//! through the public training interface.

mod common;

use std::collections::HashMap;

use fairl_trainer::evaluate;
use fairl_trainer::output::read_state_column;
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;

use common::{config_error, crashed_copy, read, train, write_config, SPLIT};

#[test]
fn the_value_head_sees_the_cell_and_the_reward_only_the_features() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), SPLIT);
    let with = tmp.path().join("with");
    let coordinates = [
        "model.value_coordinates=true",
        "train.validation_fraction=0.0",
    ];
    let summary = train(&config, &with, &coordinates);
    let without = tmp.path().join("without");
    train(&config, &without, &["train.validation_fraction=0.0"]);
    let features = run::prepare(&config, &[], None).unwrap().dataset.features;
    let column = |dir: &std::path::Path| {
        read_state_column(&dir.join("reward.csv"), features.states()).unwrap()
    };
    let reward = column(&with);
    // The coordinates change the model (the value head has two more inputs) ...
    assert_ne!(reward, column(&without));
    // ... but the reward head does not see them: cells whose features are equal get one reward.
    let mut first_of: HashMap<Vec<u32>, usize> = HashMap::new();
    let mut aliased = 0;
    for s in 0..features.states() {
        let key: Vec<u32> = features.row(s).iter().map(|v| v.to_bits()).collect();
        match first_of.get(&key) {
            Some(&t) => {
                assert_eq!(
                    reward[s], reward[t],
                    "cells {t} and {s} share their features"
                );
                aliased += 1;
            }
            None => {
                first_of.insert(key, s);
            }
        }
    }
    assert!(
        aliased > 0,
        "the test world needs cells with equal features"
    );
    // The resolved config and the saved scaling name the option and the two columns.
    assert!(read(&with.join("config.toml")).contains("value_coordinates = true"));
    let scaling = read(&with.join("scaling.json"));
    assert!(
        scaling.contains("grid_x") && scaling.contains("grid_y"),
        "{scaling}"
    );
    assert!(!read(&without.join("config.toml")).contains("value_coordinates"));
    // Evaluating the run on its data appends the columns again: no validation split, so the NLL
    // of every pair is the training NLL.
    let report = evaluate::evaluate(&with, None).unwrap();
    assert!(
        (report.nll - summary.train_nll).abs() < 1e-9,
        "{} {}",
        report.nll,
        summary.train_nll
    );
    assert_eq!(report.pearson, summary.pearson);
    // The export says which columns the reward head reads; its first layer has that many inputs.
    let file = tmp.path().join("f.safetensors");
    fairl_trainer::export::export_safetensors(&with, &file).unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let meta = meta.metadata().clone().unwrap();
    let d = features.dim();
    assert_eq!(meta["reward_inputs"], d.to_string());
    assert!(
        meta["features"].ends_with(",grid_x,grid_y"),
        "{}",
        meta["features"]
    );
    let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    assert_eq!(
        tensors.tensor("reward.layer0.weight").unwrap().shape()[0],
        d
    );
    assert_eq!(
        tensors.tensor("value.layer0.weight").unwrap().shape()[0],
        d + 2
    );
}

#[test]
fn a_run_with_coordinates_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), SPLIT);
    let full = tmp.path().join("full");
    train(&config, &full, &["model.value_coordinates=true"]);
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 3, 8);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.epochs, 8),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(
        read(&cut.join("reward.csv")),
        read(&full.join("reward.csv"))
    );
}

#[test]
fn coordinates_are_refused_without_split_heads_and_fall_back_without_a_grid() {
    let joint = SPLIT
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("consistency = 0.1\n", "");
    let e = config_error(&joint, &["model.value_coordinates=true"]);
    assert!(
        e.contains("model.value_coordinates") && e.contains("split"),
        "{e}"
    );
    // A dataset without `grid` in mdp.toml has no cells to give: the value head reads the
    // features alone, and the summary names the fallback; the run's columns are the dataset's.
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), SPLIT);
    let data = tmp.path().join("data");
    let dataset = run::prepare(&config, &[], None).unwrap().dataset;
    dataset.write(&data).unwrap();
    let header = read(&data.join("mdp.toml"));
    let without_grid: String = header
        .lines()
        .filter(|l| !l.starts_with("grid"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(header, without_grid, "{header}");
    std::fs::write(data.join("mdp.toml"), without_grid).unwrap();
    std::fs::remove_file(data.join("objects.csv")).ok();
    let overrides = vec!["model.value_coordinates=true".to_string()];
    let prepared = run::prepare(&config, &overrides, Some(&data)).unwrap();
    let out = tmp.path().join("run");
    let summary = run::train(prepared, &out, false, &mut Silent).unwrap();
    assert_eq!(summary.fallbacks.len(), 1, "{:?}", summary.fallbacks);
    assert_eq!(summary.fallbacks[0].key, "model.value_coordinates");
    assert!(!read(&out.join("scaling.json")).contains("grid_x"));
    // The same model as a run that turns the option off: the fallback is that setting.
    let off = vec!["model.value_coordinates=false".to_string()];
    let prepared = run::prepare(&config, &off, Some(&data)).unwrap();
    let plain = run::train(prepared, &tmp.path().join("off"), false, &mut Silent).unwrap();
    assert!(plain.fallbacks.is_empty());
    assert_eq!(
        read(&out.join("reward.csv")),
        read(&tmp.path().join("off/reward.csv"))
    );
}
