//! `train.member_axis` for the ensemble: members 1.. trained as one batched computation give
//! every member the bits of its separate training (its reward, value, Q, metrics and parameters),
//! so a run's outputs are those of `member_axis = false`; a run interrupted or killed in the
//! stacked phase resumes from the stack's checkpoints to the same bits; a run directory whose
//! members kept checkpoints of their own (from before stacking) resumes them as their own.

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use fairl_trainer::ensemble::member_dir;
use fairl_trainer::error::TrainError;
use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::{Observer, Silent};

use common::{copy_dir, crash, read, without_seconds, write_config};

/// [`common::SPLIT`] without a validation split (a stack's precondition): 240 training pairs in
/// minibatches of 32 (the last of 16), the penalty over 20 drawn states per step, a checkpoint
/// every epoch.
fn split() -> String {
    common::SPLIT
        .replace("epochs = 8\n", "epochs = 6\nvalidation_fraction = 0.0\n")
        .replace("[train.early_stopping]\npatience = 0\n", "")
}

/// Keeps the run's notes; interrupts the run from the `stop_at`-th question on.
struct Notes {
    notes: Vec<String>,
    asked: usize,
    stop_at: usize,
}

impl Notes {
    fn new() -> Self {
        Self {
            notes: Vec::new(),
            asked: 0,
            stop_at: usize::MAX,
        }
    }

    fn stacked(&self) -> bool {
        self.notes
            .iter()
            .any(|n| n.contains("ensemble members") && n.contains("batched computation"))
    }
}

impl Observer for Notes {
    fn note(&mut self, message: &str) {
        self.notes.push(message.to_string());
    }
    fn interrupted(&mut self) -> bool {
        self.asked += 1;
        self.asked >= self.stop_at
    }
}

/// Trains `config` with `overrides` into `out`; whether its members trained stacked.
fn train(config: &Path, out: &Path, overrides: &[&str]) -> bool {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let prepared = run::prepare(config, &overrides, None).unwrap();
    let mut notes = Notes::new();
    run::train(prepared, out, false, &mut notes).unwrap();
    notes.stacked()
}

/// Every member's parameters by name, exported (`fairl export`; `model.bpk` also holds the
/// parameters' ids, which differ between runs).
fn parameters(run: &Path) -> BTreeMap<String, Vec<u8>> {
    let file = run.join("f.safetensors");
    fairl_trainer::export::export_safetensors(run, &file).unwrap();
    let bytes = fs::read(&file).unwrap();
    let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let params: BTreeMap<String, Vec<u8>> = tensors
        .tensors()
        .into_iter()
        .map(|(name, view)| (name, view.data().to_vec()))
        .collect();
    assert!(
        params.keys().any(|n| n.starts_with("member1.")),
        "{params:?}"
    );
    params
}

/// The outputs of `a` and `b`, runs of an ensemble of `members`, are the same: the ensemble's
/// and every member's reward, value and Q, metrics.csv but for its seconds, and every member's
/// parameters.
fn assert_same_outputs(label: &str, a: &Path, b: &Path, members: usize) {
    for i in 0..members {
        let dir = |run: &Path| match i {
            0 => run.to_path_buf(),
            i => member_dir(run, i),
        };
        for file in ["reward.csv", "value.csv", "q.csv"] {
            let (x, y) = (read(&dir(a).join(file)), read(&dir(b).join(file)));
            assert!(x == y, "{label}: member {i}'s {file} differs");
        }
        let (x, y) = (dir(a).join("metrics.csv"), dir(b).join("metrics.csv"));
        assert_eq!(
            without_seconds(&read(&x)),
            without_seconds(&read(&y)),
            "{label}: member {i}'s metrics.csv"
        );
    }
    assert!(
        parameters(a) == parameters(b),
        "{label}: the members' parameters differ"
    );
}

/// Trains `base` with `overrides` stacked and apart: the same outputs; whether the first
/// trained stacked must be `stacks`.
fn same_outputs(label: &str, base: &str, overrides: &[&str], members: usize, stacks: bool) {
    let dir = tempfile::tempdir().unwrap();
    let config = write_config(dir.path(), base);
    let ensemble = format!("train.ensemble={members}");
    let run = |name: &str, axis: &str| {
        let out = dir.path().join(name);
        let mut all = overrides.to_vec();
        all.extend([axis, ensemble.as_str()]);
        let stacked = train(&config, &out, &all);
        (out, stacked)
    };
    let (stacked, did_stack) = run("stacked", "train.member_axis=true");
    let (apart, stacked_apart) = run("apart", "train.member_axis=false");
    assert_eq!(did_stack, stacks, "{label}: whether the members stacked");
    assert!(
        !stacked_apart,
        "{label}: member_axis = false stacks nothing"
    );
    // Stacked, the members' checkpoints are the stack's; apart, each member's own.
    let own = member_dir(&stacked, 1).join("checkpoints");
    assert_eq!(!own.exists(), stacks, "{label}: {}", own.display());
    assert!(member_dir(&apart, 1).join("checkpoints").is_dir());
    assert_same_outputs(label, &stacked, &apart, members);
}

#[test]
fn stacked_members_are_their_separate_trainings() {
    // Minibatches whose last one is smaller, drawn penalty states, split heads.
    same_outputs("split heads", &split(), &[], 3, true);
    // One thread: members 1-4 in one stack beside member 0, all on the same thread.
    same_outputs("one thread", &split(), &["backend.threads=1"], 5, true);
}

#[test]
fn one_network_and_the_fallbacks() {
    let joint = split()
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("consistency = 0.1\n", "");
    same_outputs(
        "one network, one batch",
        &joint,
        &["train.batch_size=1000"],
        3,
        true,
    );
    // A validation split: each member's early stopping and best epoch are its own, so the
    // members train apart, to the same outcome.
    same_outputs(
        "validation split",
        &split(),
        &[
            "train.validation_fraction=0.25",
            "train.early_stopping.patience=2",
        ],
        3,
        false,
    );
    // An ensemble of two: one member after the first is no stack.
    same_outputs("two members", &split(), &[], 2, false);
}

/// The run of `config` into `dir`, interrupted by its observer's `stop_at`-th question.
fn interrupted(config: &Path, dir: &Path, stop_at: usize) {
    let prepared = run::prepare(config, &["train.ensemble=4".to_string()], None).unwrap();
    let mut notes = Notes::new();
    notes.stop_at = stop_at;
    match run::train(prepared, dir, false, &mut notes) {
        Err(TrainError::Interrupted { .. }) => {}
        other => panic!("expected an interruption, got {other:?}"),
    }
    assert!(notes.stacked(), "the members trained stacked");
}

#[test]
fn a_stack_interrupted_or_killed_resumes_to_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), &split());
    let full = tmp.path().join("full");
    assert!(train(&config, &full, &["train.ensemble=4"]));
    let stack = full.join("members/stack-1-3/checkpoints");
    assert!(stack.join("epoch-000006").is_dir(), "{}", stack.display());

    // Interrupted (Ctrl-C) in the stacked phase: the stack checkpoints that epoch and stops.
    let stopped = tmp.path().join("stopped");
    interrupted(&config, &stopped, 4);
    assert!(!stopped.join("summary.json").exists());
    assert!(!member_dir(&stopped, 1).join("summary.json").exists());
    match run::resume(&stopped, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.ensemble, Some(4)),
        Resumed::AlreadyFinished(_) => panic!("the interrupted run was not finished"),
    }
    assert_same_outputs("interrupted", &stopped, &full, 4);

    // Killed after epoch 2 of the stack and while member 2 wrote its outputs: the stack's later
    // checkpoints gone, members 1 and 3 without outputs, member 2 finished, member 0 about to
    // write the ensemble's outputs; metrics.csv keeps the rows past the checkpoint.
    let cut = tmp.path().join("cut");
    copy_dir(&full, &cut);
    let stack = cut.join("members/stack-1-3/checkpoints");
    crash(&cut, 6, 6);
    for e in 3..=6 {
        fs::remove_dir_all(stack.join(format!("epoch-{e:06}"))).unwrap();
    }
    for i in [1, 3] {
        for f in [
            "summary.json",
            "reward.csv",
            "value.csv",
            "q.csv",
            "model.bpk",
        ] {
            fs::remove_file(member_dir(&cut, i).join(f)).unwrap();
        }
    }
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.ensemble, Some(4)),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_same_outputs("killed", &cut, &full, 4);
}

#[test]
fn members_with_checkpoints_of_their_own_resume_as_their_own() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), &split());
    let full = tmp.path().join("full");
    train(&config, &full, &["train.ensemble=3"]);
    // A run from before stacking: its members kept their own checkpoints. Killed after epoch
    // 2 of members 1 and 2, with a config that now stacks.
    let old = tmp.path().join("old");
    let overrides = ["train.ensemble=3", "train.member_axis=false"];
    assert!(!train(&config, &old, &overrides));
    let saved = old.join("config.toml");
    let text = read(&saved);
    assert!(text.contains("member_axis = false"), "{text}");
    fs::write(
        &saved,
        text.replace("member_axis = false", "member_axis = true"),
    )
    .unwrap();
    crash(&old, 6, 6);
    for i in [1, 2] {
        crash(&member_dir(&old, i), 2, 6);
    }
    match run::resume(&old, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.ensemble, Some(3)),
        Resumed::AlreadyFinished(_) => panic!("the old run was not finished"),
    }
    assert!(!old.join("members/stack-1-2").exists(), "resumed as own");
    assert_same_outputs("own checkpoints", &old, &full, 3);

    // A stack folder that does not fit the ensemble is named, with what to do.
    let odd = tmp.path().join("odd");
    copy_dir(&full, &odd);
    crash(&odd, 6, 6);
    fs::rename(odd.join("members/stack-1-2"), odd.join("members/stack-1-7")).unwrap();
    let Err(e) = run::resume(&odd, &mut Silent) else {
        panic!("a stack folder outside the ensemble was accepted");
    };
    let e = e.to_string();
    assert!(
        e.contains("stack-1-7") && e.contains("remove the folder"),
        "{e}"
    );
}
