//! The shipped default config against MaxEnt's on the same objectworlds: FAIRL must recover the
//! reward at least as well. A statistical benchmark, so it is not part of the default `cargo test`:
//! `cargo test --release --test defaults -- --ignored` (about a minute).
//! configs/sweeps/defaults.toml measures the same over 20 seeds and five world families; this test
//! runs on tuning seeds (1000-1004), which no reported table uses.

mod common;

use common::{ok, s};
use std::fs;
use std::path::Path;

/// Mean pearson of `config` over data/training seeds 1000..1005 at `trajectories`.
fn mean_pearson(config: &str, trajectories: u32, tmp: &Path) -> f64 {
    let seeds = 1000..1005;
    let mut sum = 0.0;
    for seed in seeds.clone() {
        let run = tmp.join(format!(
            "{}-{trajectories}-{seed}",
            config.replace('/', "_")
        ));
        let (data_seed, train_seed, traj) = (
            format!("data.generate.seed={seed}"),
            format!("train.seed={seed}"),
            format!("data.generate.trajectories={trajectories}"),
        );
        ok(&[
            "train",
            "--config",
            config,
            "--out",
            s(&run),
            "--quiet",
            "--set",
            &data_seed,
            "--set",
            &train_seed,
            "--set",
            &traj,
        ]);
        let summary: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
        sum += summary["pearson"]
            .as_f64()
            .expect("objectworld has a ground truth");
    }
    sum / seeds.len() as f64
}

#[test]
#[ignore = "statistical benchmark: cargo test --release --test defaults -- --ignored"]
fn default_config_recovers_objectworld_rewards_at_least_as_well_as_maxent() {
    let tmp = tempfile::tempdir().unwrap();
    for trajectories in [20, 100] {
        let fairl = mean_pearson("configs/objectworld.toml", trajectories, tmp.path());
        let maxent = mean_pearson("configs/maxent.toml", trajectories, tmp.path());
        assert!(
            fairl >= maxent,
            "{trajectories} trajectories: FAIRL {fairl:.3} < MaxEnt {maxent:.3}"
        );
        assert!(fairl > 0.5, "{trajectories} trajectories: FAIRL {fairl:.3}");
    }
}
