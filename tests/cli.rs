//! End-to-end tests of the `fairl` binary.

mod common;
use common::{fails, ok, s};

use std::fs;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn generate_then_inspect_a_default_objectworld() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ow");
    ok(&["generate", "objectworld", "--out", s(&dir)]);
    for f in [
        "mdp.toml",
        "features.csv",
        "transitions.csv",
        "demos.csv",
        "reward.csv",
        "objects.csv",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let summary = ok(&["inspect", s(&dir)]);
    assert!(summary.contains("100"), "{summary}");
    assert!(summary.contains("20 trajectories"), "{summary}");
    // Generating again over it is refused unless forced.
    let err = fails(&["generate", "objectworld", "--out", s(&dir)]);
    assert!(err.contains("--force"), "{err}");
    ok(&[
        "generate",
        "gridworld",
        "--grid",
        "6",
        "--goal",
        "1,2",
        "--out",
        s(&dir),
        "--force",
    ]);
    assert!(ok(&["inspect", s(&dir)]).contains("36"));
}

#[test]
fn inspect_names_the_transition_row_that_does_not_sum_to_one() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ow");
    ok(&["generate", "gridworld", "--grid", "4", "--out", s(&dir)]);
    let path = dir.join("transitions.csv");
    let text = fs::read_to_string(&path).unwrap();
    // Scale the probability of the first entry of state 5, action 2.
    let mut done = false;
    let edited: Vec<String> = text
        .lines()
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            if !done && f.len() == 4 && f[0] == "5" && f[1] == "2" {
                done = true;
                let p: f64 = f[3].parse().unwrap();
                format!("5,2,{},{}", f[2], p * 0.5)
            } else {
                line.to_string()
            }
        })
        .collect();
    assert!(done);
    fs::write(&path, edited.join("\n") + "\n").unwrap();
    let err = fails(&["inspect", s(&dir)]);
    assert!(err.contains("transitions.csv"), "{err}");
    assert!(err.contains("state 5") && err.contains("action 2"), "{err}");
    assert!(err.contains("sum"), "{err}");
}

#[test]
fn train_evaluate_and_transfer_to_another_mdp() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("exp.toml");
    fs::write(
        &config,
        "[data.generate]\nenv = \"objectworld\"\ngrid = 8\n\n[train]\nepochs = 5\n",
    )
    .unwrap();
    let run = tmp.path().join("run");
    let printed = ok(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    assert!(printed.contains("pearson"), "{printed}");
    for f in [
        "config.toml",
        "metrics.csv",
        "reward.csv",
        "value.csv",
        "q.csv",
        "summary.json",
    ] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    for key in [
        "pearson",
        "evd",
        "valid_nll",
        "best_epoch",
        "epochs",
        "train_seconds",
        "seconds_per_epoch",
        "device",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    // Another objectworld (other map, other size) with the same feature columns.
    let other = tmp.path().join("other");
    ok(&[
        "generate",
        "objectworld",
        "--grid",
        "12",
        "--seed",
        "9",
        "--out",
        s(&other),
    ]);
    let json = ok(&["evaluate", s(&run), "--data", s(&other), "--json"]);
    let e: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(e["states"], 144);
    assert!(e["pearson"].as_f64().unwrap().is_finite());
    assert!(e["nll"].as_f64().unwrap() > 0.0);
    // Training into the same directory again is refused; evaluate on a non-run fails clearly.
    let err = fails(&["train", "--config", s(&config), "--out", s(&run)]);
    assert!(err.contains("--force"), "{err}");
    let err = fails(&["evaluate", s(&other)]);
    assert!(err.contains("not a fairl run directory"), "{err}");
}

/// Starts `fairl train --config config --out cut` and kills it (SIGKILL) a moment after `marker`
/// (a path inside `cut`, a checkpoint) appears, mid-epoch; the run must not have finished.
fn train_and_kill_after(config: &Path, cut: &Path, marker: &str) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fairl"))
        .args(["train", "--config", s(config), "--out", s(cut), "--quiet"])
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !cut.join(marker).exists() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "{marker} did not appear"
        );
        if child.try_wait().unwrap().is_some() {
            panic!("training finished before it could be interrupted");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(15));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !cut.join("summary.json").exists(),
        "the run must have been interrupted"
    );
}

#[test]
fn a_run_killed_mid_epoch_and_resumed_equals_the_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("exp.toml");
    // Epochs of many small minibatches, so that a kill lands inside an epoch.
    fs::write(
        &config,
        "[data.generate]\nenv = \"objectworld\"\ngrid = 16\ntrajectories = 200\nlength = 20\n\n\
         [train]\nepochs = 8\nbatch_size = 16\nkeep_checkpoints = 2\ncheckpoint_every = 1\nground_truth_every = 0\n\n\
         [train.early_stopping]\npatience = 0\n",
    )
    .unwrap();
    let full = tmp.path().join("full");
    ok(&[
        "train",
        "--config",
        s(&config),
        "--out",
        s(&full),
        "--quiet",
    ]);

    let cut = tmp.path().join("cut");
    train_and_kill_after(&config, &cut, "checkpoints/epoch-000002");
    // A damaged newest checkpoint (a bad copy, a disk fault): resume warns, names it, keeps it
    // aside and continues from the one before, to the same result.
    let mut epochs: Vec<_> = fs::read_dir(cut.join("checkpoints"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("epoch-"))
        .collect();
    epochs.sort();
    let newest = epochs.last().unwrap().clone();
    assert!(epochs.len() >= 2, "{epochs:?}");
    let model = cut.join("checkpoints").join(&newest).join("model.bpk");
    let bytes = fs::read(&model).unwrap();
    fs::write(&model, &bytes[..bytes.len() / 2]).unwrap();
    let out = common::fairl(&["resume", s(&cut), "--quiet"]);
    let (printed, warned) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{printed}{warned}");
    assert!(printed.contains("8 epochs"), "{printed}");
    assert!(
        warned.contains("warning") && warned.contains(&newest) && warned.contains("model.bpk"),
        "{warned}"
    );
    assert!(cut
        .join("checkpoints")
        .join(format!("{newest}.corrupt"))
        .is_dir());
    assert_eq!(
        fs::read(full.join("reward.csv")).unwrap(),
        fs::read(cut.join("reward.csv")).unwrap(),
        "the resumed reward differs from the uninterrupted one"
    );
    let again = ok(&["resume", s(&cut)]);
    assert!(again.contains("already finished"), "{again}");
}

#[test]
fn an_ensemble_killed_while_its_stacked_members_train_resumes_to_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("exp.toml");
    // Three members on two threads: member 0 alone, members 1 and 2 as one stack
    // (train.member_axis; no validation split, with which each member stops on its own and they
    // train apart), checkpoints every epoch; many small minibatches, so that the kill lands inside
    // an epoch of the stack.
    fs::write(
        &config,
        "[data.generate]\nenv = \"objectworld\"\ngrid = 12\ntrajectories = 120\nlength = 20\n\n\
         [model]\nheads = \"split\"\nhidden = [16]\n\n\
         [train]\nepochs = 12\nbatch_size = 16\nensemble = 3\nvalidation_fraction = 0.0\ncheckpoint_every = 1\n\
         ground_truth_every = 0\n\n[train.early_stopping]\npatience = 0\n\n[backend]\nthreads = 2\n",
    )
    .unwrap();
    let full = tmp.path().join("full");
    ok(&[
        "train",
        "--config",
        s(&config),
        "--out",
        s(&full),
        "--quiet",
    ]);
    let stack = full.join("members/stack-1-2");
    assert!(stack.is_dir(), "members 1 and 2 trained as one stack");

    let cut = tmp.path().join("cut");
    train_and_kill_after(&config, &cut, "members/stack-1-2/checkpoints/epoch-000003");
    ok(&["resume", s(&cut), "--quiet"]);
    for file in [
        "reward.csv",
        "members/1/reward.csv",
        "members/2/reward.csv",
        "members/2/q.csv",
    ] {
        assert_eq!(
            fs::read(full.join(file)).unwrap(),
            fs::read(cut.join(file)).unwrap(),
            "{file} of the resumed run differs from the uninterrupted one"
        );
    }
}

#[test]
fn a_dataset_with_an_unavailable_action_trains_and_never_takes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("grid");
    ok(&["generate", "gridworld", "--grid", "4", "--out", s(&data)]);
    // Leave out every row of state 5's action 2: that action is unavailable there (issue #34).
    let path = data.join("transitions.csv");
    let text = fs::read_to_string(&path).unwrap();
    let kept: Vec<&str> = text.lines().filter(|l| !l.starts_with("5,2,")).collect();
    assert!(kept.len() < text.lines().count());
    fs::write(&path, kept.join("\n") + "\n").unwrap();
    ok(&["inspect", s(&data)]);
    let run = tmp.path().join("run");
    ok(&[
        "train",
        "--config",
        "configs/objectworld.toml",
        "--data",
        s(&data),
        "--out",
        s(&run),
        "--quiet",
    ]);
    // The learned Q is -inf there and only there: no policy of it takes that action.
    let q = fs::read_to_string(run.join("q.csv")).unwrap();
    for line in q.lines().skip(1) {
        let value: f64 = line.rsplit(',').next().unwrap().parse().unwrap();
        let unavailable = line.starts_with("5,2,");
        assert_eq!(value == f64::NEG_INFINITY, unavailable, "{line}");
        assert!(unavailable || value.is_finite(), "{line}");
    }
    let reward = fs::read_to_string(run.join("reward.csv")).unwrap();
    assert_eq!(reward.lines().count(), 17);
    assert!(
        !reward.contains("NaN") && !reward.contains("inf"),
        "{reward}"
    );
    let json = ok(&["evaluate", s(&run), "--json"]);
    let eval: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(eval["nll"].as_f64().unwrap().is_finite(), "{json}");
}

#[test]
fn write_q_false_skips_the_q_table() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("exp.toml");
    fs::write(
        &config,
        "[data.generate]\nenv = \"gridworld\"\ngrid = 5\n\n[train]\nepochs = 2\nwrite_q = false\n",
    )
    .unwrap();
    let run = tmp.path().join("run");
    ok(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    assert!(run.join("reward.csv").is_file() && run.join("value.csv").is_file());
    assert!(!run.join("q.csv").exists());
}

#[test]
fn config_mistakes_say_what_to_do() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("nope.toml");
    let err = fails(&["train", "--config", s(&missing)]);
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    let sweep = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sweeps/defaults.toml");
    let err = fails(&[
        "train",
        "--config",
        s(&sweep),
        "--out",
        s(&tmp.path().join("run")),
    ]);
    assert!(
        err.contains("sweep file") && err.contains("fairl sweep --config"),
        "{err}"
    );
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/objectworld.toml");
    let out = tmp.path().join("typo");
    let err = fails(&[
        "train",
        "--config",
        s(&config),
        "--out",
        s(&out),
        "--set",
        "train.epoch=5",
    ]);
    assert!(err.contains("did you mean train.epochs?"), "{err}");
}

#[test]
fn evaluating_on_other_features_gives_the_counts_and_the_first_differences() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = (tmp.path().join("ow"), tmp.path().join("run"));
    ok(&["generate", "objectworld", "--grid", "5", "--out", s(&data)]);
    let config = tmp.path().join("exp.toml");
    fs::write(
        &config,
        format!(
            "[data]\ndir = \"{}\"\n[train]\nepochs = 2\n",
            data.display()
        ),
    )
    .unwrap();
    ok(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    let other = tmp.path().join("discrete");
    ok(&[
        "generate",
        "objectworld",
        "--grid",
        "5",
        "--features",
        "discrete",
        "--out",
        s(&other),
    ]);
    let err = fails(&["evaluate", s(&run), "--data", s(&other)]);
    assert!(
        err.contains("the dataset has 20 feature columns, the model was trained on 4"),
        "{err}"
    );
    assert!(err.contains("column 1:") && err.contains("more"), "{err}");
    assert!(!err.contains("outer1_lt5"), "every name listed: {err}");
}

#[test]
fn a_live_run_is_locked_and_a_killed_one_is_not() {
    let tmp = tempfile::tempdir().unwrap();
    let (long, short) = (tmp.path().join("long.toml"), tmp.path().join("short.toml"));
    let world = "[data.generate]\nenv = \"objectworld\"\ngrid = 6\nobjects = 4\ntrajectories = 8\n\
                 length = 5\n\n[model]\nhidden = [8]\n\n";
    fs::write(
        &long,
        format!(
            "{world}[train]\nepochs = 1000000\ncheckpoint_every = 1000\nground_truth_every = 0\n\n\
             [train.early_stopping]\npatience = 0\n"
        ),
    )
    .unwrap();
    fs::write(&short, format!("{world}[train]\nepochs = 2\n")).unwrap();
    let run = tmp.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_fairl"))
        .args(["train", "--config", s(&long), "--out", s(&run), "--quiet"])
        .spawn()
        .unwrap();
    let started = Instant::now();
    // The lock is taken before config.toml is written.
    while !run.join("scaling.json").exists() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the run did not start"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(5));
    }
    let holder = format!("is in use by another fairl process (pid {})", child.id());
    let err = fails(&["resume", s(&run)]);
    assert!(err.contains(&holder), "{err}");
    let err = fails(&["train", "--config", s(&short), "--out", s(&run), "--force"]);
    assert!(err.contains(&holder), "{err}");
    assert!(
        child.try_wait().unwrap().is_none(),
        "the live run must go on"
    );
    assert!(
        run.join("config.toml").is_file(),
        "the refused --force removed nothing"
    );
    child.kill().unwrap(); // SIGKILL: the OS releases the lock with the process
    child.wait().unwrap();
    let printed = ok(&[
        "train",
        "--config",
        s(&short),
        "--out",
        s(&run),
        "--force",
        "--quiet",
    ]);
    assert!(printed.contains("2 epochs"), "{printed}");
}

#[test]
fn export_writes_safetensors_and_refuses_a_gp() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("exp.toml");
    fs::write(
        &config,
        "[data.generate]\nenv = \"objectworld\"\ngrid = 5\nobjects = 3\ntrajectories = 6\nlength = 4\n\n\
         [model]\nhidden = [4]\n\n[train]\nepochs = 2\n",
    )
    .unwrap();
    let run = tmp.path().join("run");
    ok(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    let file = tmp.path().join("f.safetensors");
    ok(&["export", s(&run), "--out", s(&file)]);
    // safetensors: an 8-byte little-endian header length, then a JSON header naming the tensors.
    let bytes = fs::read(&file).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + n]).unwrap();
    for name in [
        "layer0.weight",
        "layer1.bias",
        "feature_mean",
        "\"activation\"",
    ] {
        assert!(header.contains(name), "{name} not in {header}");
    }
    let gp = tmp.path().join("gp");
    ok(&[
        "train",
        "--config",
        s(&config),
        "--out",
        s(&gp),
        "--quiet",
        "--set",
        "model.kind=gp",
        "--set",
        "model.inducing=4",
    ]);
    let err = fails(&[
        "export",
        s(&gp),
        "--out",
        s(&tmp.path().join("gp.safetensors")),
    ]);
    assert!(err.contains("GP run cannot be exported"), "{err}");
}

#[test]
fn generate_then_inspect_a_terrain_world() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("terrain");
    let printed = ok(&[
        "generate",
        "terrain",
        "--grid",
        "12",
        "--fields",
        "5",
        "--smoothness",
        "2",
        "--trajectories",
        "6",
        "--length",
        "5",
        "--out",
        s(&dir),
    ]);
    assert!(printed.contains("144 states"), "{printed}");
    assert!(!dir.join("objects.csv").exists());
    let summary = ok(&["inspect", s(&dir)]);
    for want in [
        "terrain",
        "12 x 12 grid",
        "field0, field1",
        "field4",
        "6 trajectories",
    ] {
        assert!(summary.contains(want), "{want} not in {summary}");
    }
    let err = fails(&[
        "generate",
        "terrain",
        "--fields",
        "3",
        "--out",
        s(&tmp.path().join("bad")),
    ]);
    assert!(err.contains("fields = 3"), "{err}");
    // configs/terrain.toml is configs/objectworld.toml on a 64 x 64 terrain world.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let load = |name: &str| fairl_trainer::ExperimentConfig::load(&root.join(name), &[]).unwrap();
    let (default, terrain) = (load("objectworld.toml"), load("terrain.toml"));
    assert_eq!(terrain.model, default.model, "[model]");
    assert_eq!(terrain.irl, default.irl, "[irl]");
    assert_eq!(terrain.train, default.train, "[train]");
    match terrain.data.generate {
        Some(fairl_trainer::config::GenerateConfig::Terrain(c)) => {
            assert_eq!((c.grid, c.trajectories, c.length), (64, 200, 40))
        }
        other => panic!("{other:?}"),
    }
}
