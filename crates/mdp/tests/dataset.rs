//! The dataset directory: exact round trips, validation, summary and split.

mod common;

use std::fs;

use common::{objectworld, read_lines, small, write_lines, written};
use fairl_mdp::env::gridworld::{GridFeatures, GridworldConfig};
use fairl_mdp::env::objectworld::FeatureKind;
use fairl_mdp::{Dataset, Demonstrations, Features, Step, Trajectory};

#[test]
fn round_trips_are_exact() {
    for data in [
        objectworld(FeatureKind::Continuous),
        objectworld(FeatureKind::Discrete),
        small(),
        GridworldConfig {
            grid: 4,
            random_rewards: Some(3),
            features: GridFeatures::Coordinates,
            ..Default::default()
        }
        .generate()
        .unwrap(),
    ] {
        let (_tmp, dir) = written(&data);
        assert_eq!(Dataset::read(&dir).unwrap(), data);
        // Writing again over the same directory works and leaves no temporary files.
        data.write(&dir).unwrap();
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(
            names.iter().all(|n| !n.to_string_lossy().starts_with('.')),
            "{names:?}"
        );
    }
}

#[test]
fn extreme_floats_round_trip_bit_exactly() {
    let mut data = small();
    let specials = [
        0.1f32,
        -0.0,
        1e-30,
        f32::MIN_POSITIVE,
        1e-45,
        3.4028235e38,
        -7.1e-6,
        123456.79,
        1e16,
        0.3333333,
    ];
    let n = data.mdp.states();
    let mut values = Vec::new();
    for s in 0..n {
        values.push(specials[s % specials.len()]);
        values.push(specials[(s * 7 + 3) % specials.len()] * 0.7);
    }
    data.features = Features::new(vec!["a, \"quoted\"".into(), "b".into()], values).unwrap();
    let rewards = [
        0.1,
        -1e-300,
        5e-324,
        1.7976931348623157e308,
        2.0 / 3.0,
        -0.0,
        1e22,
        1e-7,
        0.9,
    ];
    data.reward = Some((0..n).map(|s| rewards[s % rewards.len()]).collect());
    data.mdp.gamma = 0.123456789012345;
    data.mdp.name = Some("name with \"quotes\" and = signs".into());
    let (_tmp, dir) = written(&data);
    let back = Dataset::read(&dir).unwrap();
    assert_eq!(back, data);
    let bits = |f: &Features| f.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.features), bits(&data.features));
    let rbits = |d: &Dataset| {
        d.reward
            .as_ref()
            .unwrap()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(rbits(&back), rbits(&data));
}

#[test]
fn stale_optional_files_are_removed() {
    let data = objectworld(FeatureKind::Continuous);
    let (_tmp, dir) = written(&data);
    let mut bare = data.clone();
    bare.reward = None;
    bare.objects = None;
    bare.write(&dir).unwrap();
    assert!(!dir.join("reward.csv").exists() && !dir.join("objects.csv").exists());
    assert_eq!(Dataset::read(&dir).unwrap(), bare);
}

#[test]
fn transitions_in_any_order_are_accepted() {
    let data = small();
    let (_tmp, dir) = written(&data);
    let mut lines = read_lines(&dir, "transitions.csv");
    let header = lines.remove(0);
    lines.reverse();
    lines.insert(0, header);
    write_lines(&dir, "transitions.csv", &lines);
    assert_eq!(Dataset::read(&dir).unwrap(), data);
    // Columns may come in any order, with spaces, and blank lines at the end are fine.
    let mut lines = read_lines(&dir, "demos.csv");
    lines = lines
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{}, {} ,{},{}", f[3], f[2], f[1], f[0])
        })
        .collect();
    lines.push(String::new());
    write_lines(&dir, "demos.csv", &lines);
    assert_eq!(Dataset::read(&dir).unwrap(), data);
}

#[test]
fn validate_catches_unwritable_datasets() {
    let mut data = small();
    data.demos = Demonstrations::default();
    assert!(data.validate().is_err());
    assert!(data.write(tempfile::tempdir().unwrap().path()).is_err());
    let mut data = small();
    data.demos.trajectories.push(Trajectory {
        id: 0,
        steps: vec![Step {
            state: 0,
            action: 0,
            goal: None,
        }],
    });
    assert!(data.validate().unwrap_err().to_string().contains("twice"));
    let mut data = small();
    data.reward = Some(vec![0.0; 3]);
    assert!(data.validate().is_err());
}

#[test]
fn summary_reports_sizes() {
    let data = objectworld(FeatureKind::Continuous);
    let s = data.summary();
    assert_eq!((s.states, s.actions, s.feature_dim), (36, 5, 4));
    assert_eq!(s.nnz, data.mdp.transitions.nnz());
    assert_eq!((s.min_successors, s.max_successors), (3, 5));
    assert_eq!(
        (s.trajectories, s.steps, s.min_length, s.max_length),
        (20, 160, 8, 8)
    );
    let r = s.reward.as_ref().unwrap();
    assert!(r.min >= -1.0 && r.max <= 1.0 && r.distinct <= 3);
    assert_eq!(s.objects, Some(5));
    let text = s.to_string();
    for word in [
        "objectworld",
        "36",
        "6 x 6",
        "inner0_dist",
        "trajectories",
        "reward",
        "objects",
    ] {
        assert!(text.contains(word), "{text}");
    }
}

#[test]
fn split_is_deterministic_and_disjoint() {
    let data = GridworldConfig {
        trajectories: 30,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let (train, valid) = data.demos.split(0.2, 7);
    assert_eq!((train.len(), valid.len()), (24, 6));
    assert_eq!(data.demos.split(0.2, 7), (train.clone(), valid.clone()));
    assert_ne!(data.demos.split(0.2, 8).1, valid);
    let mut ids: Vec<u64> = train
        .trajectories
        .iter()
        .chain(&valid.trajectories)
        .map(|t| t.id)
        .collect();
    ids.sort_unstable();
    assert_eq!(ids, (0..30).collect::<Vec<_>>());
}

#[test]
fn folds_hold_out_every_trajectory_once() {
    let data = GridworldConfig {
        trajectories: 23,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let mut held_out: Vec<u64> = Vec::new();
    for fold in 0..5 {
        let (train, valid) = data.demos.fold(fold, 5, 3);
        assert_eq!(data.demos.fold(fold, 5, 3), (train.clone(), valid.clone()));
        assert!(
            [4, 5].contains(&valid.len()),
            "fold {fold}: {}",
            valid.len()
        );
        assert_eq!(train.len() + valid.len(), 23);
        // Both parts keep the dataset's order, and they are disjoint.
        let ids = |d: &Demonstrations| d.trajectories.iter().map(|t| t.id).collect::<Vec<_>>();
        assert!(ids(&train).windows(2).all(|w| w[0] < w[1]));
        assert!(ids(&valid).iter().all(|id| !ids(&train).contains(id)));
        held_out.extend(ids(&valid));
    }
    held_out.sort_unstable();
    assert_eq!(held_out, (0..23).collect::<Vec<_>>());
    assert_ne!(data.demos.fold(0, 5, 4).1, data.demos.fold(0, 5, 3).1);
}

#[test]
fn time_blocks_hold_out_every_pair_once_in_contiguous_blocks() {
    let data = GridworldConfig {
        trajectories: 3,
        length: 7,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let pairs: Vec<_> = data.demos.pairs().collect();
    assert_eq!(pairs.len(), 21);
    let mut held_out = Vec::new();
    for fold in 0..4 {
        let (train, valid) = data.demos.fold_time_blocks(fold, 4);
        assert_eq!(
            data.demos.fold_time_blocks(fold, 4),
            (train.clone(), valid.clone())
        );
        // One contiguous block, 5 or 6 of the 21 pairs, and the pairs around it for training.
        let block: Vec<_> = valid.pairs().collect();
        assert!(
            [5, 6].contains(&block.len()),
            "fold {fold}: {}",
            block.len()
        );
        assert!(valid.len() == 1 && train.len() <= 2);
        let rest: Vec<_> = train.pairs().collect();
        let start = held_out.len();
        assert_eq!(block, pairs[start..start + block.len()]);
        let mut around = pairs[..start].to_vec();
        around.extend_from_slice(&pairs[start + block.len()..]);
        assert_eq!(rest, around);
        held_out.extend(block);
    }
    assert_eq!(held_out, pairs);
}

#[test]
fn terminal_states_round_trip_and_are_checked() {
    let mut data = small();
    data.mdp.set_terminal(vec![8, 2, 8]).unwrap();
    assert_eq!(data.mdp.terminal(), &[2, 8]);
    let (_tmp, dir) = written(&data);
    let text = fs::read_to_string(dir.join("mdp.toml")).unwrap();
    assert!(text.contains("terminal = [2, 8]"), "{text}");
    let back = Dataset::read(&dir).unwrap();
    assert_eq!(back, data);
    // Out of range: refused when set, and when read, naming the key's line.
    let err = data.mdp.set_terminal(vec![9]).unwrap_err().to_string();
    assert!(err.contains("terminal state 9"), "{err}");
    fs::write(dir.join("mdp.toml"), text.replace("[2, 8]", "[2, 80]")).unwrap();
    let err = Dataset::read(&dir).unwrap_err().to_string();
    assert!(
        err.contains("mdp.toml") && err.contains("terminal state 80"),
        "{err}"
    );
}
