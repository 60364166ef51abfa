//! Split heads (`model.heads = "split"`) through the public training interface: reproducible and
//! resumable with the sampled consistency penalty, and refused where they do not apply; and the
//! p-norm backup refused where its Bellman equation does not contract.

mod common;

use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;

use common::{config_error, crashed_copy, read, train, write_config, SPLIT};

#[test]
fn a_split_head_run_is_reproducible_and_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), SPLIT);
    let full = tmp.path().join("full");
    train(&config, &full, &[]);
    let again = tmp.path().join("again");
    train(&config, &again, &[]);
    let reference = read(&full.join("reward.csv"));
    assert_eq!(read(&again.join("reward.csv")), reference);
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 3, 8);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.epochs, 8),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(read(&cut.join("reward.csv")), reference);
    // The resolved config names the heads and the penalty, and no discount besides the data's.
    let resolved = read(&full.join("config.toml"));
    assert!(resolved.contains("heads = \"split\""), "{resolved}");
    assert!(!resolved.contains("gamma = 0.5"), "{resolved}");
}

#[test]
fn the_consistency_penalty_changes_the_learned_reward() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), SPLIT);
    let with = tmp.path().join("with");
    let without = tmp.path().join("without");
    let a = train(&config, &with, &[]);
    let b = train(&config, &without, &["irl.consistency=0.0"]);
    assert_ne!(
        read(&with.join("reward.csv")),
        read(&without.join("reward.csv"))
    );
    // The likelihood alone is reported: both are finite per-pair NLLs of the same pairs.
    assert!(a.valid_nll.is_finite() && b.valid_nll.is_finite());
}

#[test]
fn the_penalty_at_the_batch_states_resumes_and_leaves_small_worlds_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), SPLIT);
    // 64 states, more than the 20 drawn per step: the batch's own states are another penalty.
    let drawn = tmp.path().join("drawn");
    train(&config, &drawn, &[]);
    let at_batch = ["irl.consistency_at=batch"];
    let batch = tmp.path().join("batch");
    let summary = train(&config, &batch, &at_batch);
    assert!(summary.valid_nll.is_finite());
    let reference = read(&batch.join("reward.csv"));
    assert_ne!(read(&drawn.join("reward.csv")), reference);
    let both = tmp.path().join("both");
    train(&config, &both, &["irl.consistency_at=batch-and-drawn"]);
    assert_ne!(read(&both.join("reward.csv")), reference);
    assert_ne!(
        read(&both.join("reward.csv")),
        read(&drawn.join("reward.csv"))
    );
    // Resumed from a checkpoint, the run is the uninterrupted one bit for bit.
    let cut = tmp.path().join("cut");
    crashed_copy(&batch, &cut, 3, 8);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.epochs, 8),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(read(&cut.join("reward.csv")), reference);
    // With at most irl.consistency_states states every state is penalised whatever the key says.
    let every = ["irl.consistency_states=64"];
    let all_drawn = tmp.path().join("all-drawn");
    train(&config, &all_drawn, &every);
    let all_batch = tmp.path().join("all-batch");
    train(&config, &all_batch, &[every[0], at_batch[0]]);
    assert_eq!(
        read(&all_batch.join("reward.csv")),
        read(&all_drawn.join("reward.csv"))
    );
    let e = config_error(SPLIT, &["irl.consistency_at=everywhere"]);
    assert!(e.contains("consistency_at"), "{e}");
}

#[test]
fn split_heads_and_the_penalty_are_refused_where_they_do_not_apply() {
    // A linear model has no heads: switching the family drops them, and the penalty that needs
    // them is refused.
    let e = config_error(SPLIT, &["model.kind=linear"]);
    assert!(
        e.contains("model.heads") && e.contains("irl.consistency"),
        "{e}"
    );
    let e = config_error(SPLIT, &["model.kind=linear", "model.heads=split"]);
    assert!(e.contains("model.heads") && e.contains("model.kind"), "{e}");
    let e = config_error(
        SPLIT,
        &["method.name=deep-maxent", "irl.motion=maxent-reward"],
    );
    assert!(
        e.contains("model.heads") && e.contains("deep-maxent"),
        "{e}"
    );
    let e = config_error(SPLIT, &["model.heads=joint"]);
    assert!(e.contains("irl.consistency") && e.contains("split"), "{e}");
    // A baseline has no penalty of split heads to weigh.
    let e = config_error(
        SPLIT,
        &[
            "method.name=maxent",
            "model.kind=linear",
            "irl.motion=maxent-reward",
        ],
    );
    assert!(e.contains("irl.consistency") && e.contains("maxent"), "{e}");
    let e = config_error(SPLIT, &["irl.consistency=-1.0"]);
    assert!(e.contains("irl.consistency"), "{e}");
    let e = config_error(SPLIT, &["irl.consistency_states=0"]);
    assert!(e.contains("irl.consistency_states"), "{e}");
}

/// The error of training `text` with `overrides`; no run directory is left behind.
fn train_error(text: &str, overrides: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), text);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let prepared = run::prepare(&config, &overrides, None).unwrap();
    let out = tmp.path().join("run");
    let e = match run::train(prepared, &out, false, &mut Silent) {
        Ok(_) => panic!("expected an error for {overrides:?}"),
        Err(e) => e.to_string(),
    };
    assert!(!out.exists(), "a refused run left {}", out.display());
    e
}

#[test]
fn a_pnorm_backup_that_does_not_contract_is_refused_naming_k_and_gamma() {
    // 5 actions and the data's discount 0.9: gamma * 5^(1/10) = 1.05 >= 1.
    let joint = SPLIT.replace("heads = \"split\"", "heads = \"joint\"");
    let joint = joint.replace("consistency = 0.1\n", "");
    let e = train_error(&joint, &["irl.backup=pnorm", "irl.k=10.0"]);
    assert!(
        e.contains("irl.k") && e.contains("irl.gamma") && e.contains("15.3"),
        "{e}"
    );
    // k = 20 contracts (0.9 * 5^(1/20) = 0.98), and so does a shorter discount with k = 10.
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), &joint);
    train(
        &config,
        &tmp.path().join("k20"),
        &["irl.backup=pnorm", "irl.k=20.0"],
    );
    let shorter = ["irl.backup=pnorm", "irl.k=10.0", "irl.gamma=0.8"];
    train(&config, &tmp.path().join("short"), &shorter);
}

#[test]
fn a_reward_head_of_its_own_size_trains_and_is_refused_without_split_heads() {
    let tmp = tempfile::tempdir().unwrap();
    let with_small_head = SPLIT.replace("hidden = [8, 8]", "hidden = [8, 8]\nreward_hidden = [4]");
    let config = write_config(tmp.path(), &with_small_head);
    let out = tmp.path().join("run");
    let small = train(&config, &out, &[]);
    let resolved = read(&out.join("config.toml"));
    assert!(resolved.contains("reward_hidden = [4]"), "{resolved}");
    // A different reward head is a different model.
    let same = train(
        &config,
        &tmp.path().join("same"),
        &["model.reward_hidden=[8, 8]"],
    );
    assert_ne!(small.train_nll, same.train_nll);
    // Without split heads there is no reward head: the key is refused, naming it ...
    let err = config_error(&with_small_head, &["model.heads=joint"]);
    assert!(err.contains("model.reward_hidden"), "{err}");
    // ... unless an empty override takes it out of the base config.
    let joint = train(
        &config,
        &tmp.path().join("joint"),
        &[
            "model.heads=joint",
            "irl.consistency=0.0",
            "model.reward_hidden=",
        ],
    );
    assert!(joint.train_nll.is_finite());
    assert!(!read(&tmp.path().join("joint/config.toml")).contains("reward_hidden"));
}
