//! Helpers of the trainer's integration tests: configs on disk, training through the library,
//! and emulated crashes of a run directory.
#![allow(dead_code)]

use std::borrow::Cow;
use std::fs;
use std::path::{Path, PathBuf};

use fairl_mdp::{Backup, Mdp, Step};
use fairl_trainer::baselines::{Bgi, RewardObjective};
use fairl_trainer::output::Summary;
use fairl_trainer::run;
use fairl_trainer::session::Session;
use fairl_trainer::train::Silent;
use fairl_trainer::ExperimentConfig;

/// 64 states, minibatches of 32 pairs, the penalty over 20 states drawn per step.
pub const SPLIT: &str = r#"
[data.generate]
env = "objectworld"
grid = 8
objects = 10
trajectories = 24
length = 10
seed = 3

[model]
heads = "split"
hidden = [8, 8]
activation = "tanh"

[irl]
backup = "logsumexp"
consistency = 0.1
consistency_states = 20

[train]
batch_size = 32
epochs = 8
keep_checkpoints = 100
checkpoint_every = 1
seed = 5

[train.early_stopping]
patience = 0
"#;

/// 64 states, a GP reward head on 12 random supporting states, a value head of [8] on the
/// features and the cell, the consistency penalty over 20 states per step.
pub const GP_SPLIT: &str = r#"
[data.generate]
env = "objectworld"
grid = 8
objects = 10
trajectories = 24
length = 10
seed = 3

[model]
kind = "gp"
heads = "split"
hidden = [8]
value_coordinates = true
coordinate_span = 7.0
normalize_features = "except-indicators"
inducing = 12

[irl]
backup = "logsumexp"
consistency = 0.3
consistency_states = 20

[train]
batch_size = 64
epochs = 6
learning_rate = 0.05
keep_checkpoints = 100
checkpoint_every = 1
seed = 5

[train.early_stopping]
patience = 0
"#;

/// 36 states, an MLP of one layer of 8, three epochs: a config to vary by overrides.
pub const SMALL_MLP: &str = r#"
[data.generate]
env = "objectworld"
grid = 6
objects = 6
trajectories = 8
length = 6
seed = 1

[model]
kind = "mlp"
hidden = [8]

[train]
epochs = 3
seed = 2

[train.early_stopping]
patience = 0
"#;

/// Writes `text` to `dir/exp.toml` and returns its path.
pub fn write_config(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("exp.toml");
    fs::write(&path, text).unwrap();
    path
}

/// The config of `text`, which must be valid.
pub fn config(text: &str) -> ExperimentConfig {
    ExperimentConfig::parse(text, Path::new("test.toml"), &[]).unwrap()
}

/// A session on the data of `config`.
pub fn session(config: &ExperimentConfig) -> Session {
    let data = fairl_trainer::data::load(&config.data, Path::new("."), None).unwrap();
    Session::new(config, data, None).unwrap()
}

/// Trains `config` with `overrides` into `out`, silently.
pub fn train(config: &Path, out: &Path, overrides: &[&str]) -> Summary {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let prepared = run::prepare(config, &overrides, None).unwrap();
    run::train(prepared, out, false, &mut Silent).unwrap()
}

/// The text of `path`, naming it when it cannot be read.
pub fn read(path: &Path) -> String {
    fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Copies the tree at `from` to `to`.
pub fn copy_dir(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for entry in fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// A copy of the finished run `full` at `cut` as a crash after epoch `keep_until` leaves it: the
/// checkpoints of later epochs (up to `epochs`) and every output of the finished run are gone.
pub fn crashed_copy(full: &Path, cut: &Path, keep_until: usize, epochs: usize) {
    copy_dir(full, cut);
    crash(cut, keep_until, epochs);
}

/// The run directory `dir` as a crash after epoch `keep_until` leaves it, in place: its
/// checkpoints of later epochs (up to `epochs`) and every output of a finished run are gone.
pub fn crash(dir: &Path, keep_until: usize, epochs: usize) {
    for e in keep_until + 1..=epochs {
        fs::remove_dir_all(dir.join(format!("checkpoints/epoch-{e:06}"))).unwrap();
    }
    for f in [
        "summary.json",
        "reward.csv",
        "value.csv",
        "q.csv",
        "model.bpk",
    ] {
        fs::remove_file(dir.join(f)).unwrap();
    }
}

/// The error that preparing the config `text` with `overrides` gives (it must fail).
pub fn config_error(text: &str, overrides: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), text);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match run::prepare(&config, &overrides, None) {
        Ok(_) => panic!("expected an error for {text} {overrides:?}"),
        Err(e) => e.to_string(),
    }
}

/// A metrics.csv without its wall-clock column (`seconds`, the fourth).
pub fn without_seconds(metrics: &str) -> Vec<String> {
    metrics
        .lines()
        .map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            fields.remove(3);
            fields.join(",")
        })
        .collect()
}

/// Central differences of `f` at `x` along every coordinate.
pub fn finite_differences(x: &[f64], h: f64, mut f: impl FnMut(&[f64]) -> f64) -> Vec<f64> {
    let mut y = x.to_vec();
    (0..x.len())
        .map(|i| {
            y[i] = x[i] + h;
            let up = f(&y);
            y[i] = x[i] - h;
            let down = f(&y);
            y[i] = x[i];
            (up - down) / (2.0 * h)
        })
        .collect()
}

/// `a` and `b` agree within `abs + rel * max(|a|, |b|)`; `what` names the comparison.
pub fn assert_close(a: f64, b: f64, abs: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= abs + rel * a.abs().max(b.abs()),
        "{what}: {a} vs {b} (difference {:e})",
        (a - b).abs()
    );
}

/// BGI's gradient on (`mdp`, `pairs`) at `reward`, for gsoft (k = 5) and pnorm (k = 50): it is
/// finite and not vanishing, matches finite differences of its NLL, and the forward mode's
/// derivative along `direction` equals the adjoint's. Returns per backup the NLL and the forward
/// mode's NLL, for the caller's own checks.
pub fn check_bgi_gradients(
    mdp: &Mdp,
    pairs: &[Step],
    reward: &[f64],
    direction: &[f64],
) -> Vec<(Backup, f64, f64)> {
    let mut checked = Vec::new();
    for backup in [Backup::GSoft { k: 5.0 }, Backup::PNorm { k: 50.0 }] {
        let mut bgi = Bgi::new(Cow::Borrowed(mdp), backup, 1.5, pairs).unwrap();
        let (nll, grad) = bgi.value_and_gradient(reward).unwrap();
        assert!(nll.is_finite() && nll > 0.0, "{backup}: {nll}");
        let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(scale > 1e-3, "{backup}: a vanishing gradient tests nothing");
        let fd = finite_differences(reward, 1e-4, |r| bgi.value_and_gradient(r).unwrap().0);
        for (s, (g, f)) in grad.iter().zip(&fd).enumerate() {
            let what = format!("{backup}: dNLL/dr({s})");
            assert_close(*g, *f, 1e-6 * scale, 1e-4, &what);
        }
        let (forward_nll, derivative) = bgi.forward_mode_derivative(reward, direction).unwrap();
        let adjoint: f64 = grad.iter().zip(direction).map(|(g, d)| g * d).sum();
        let what = format!("{backup}: forward mode");
        assert_close(derivative, adjoint, 1e-9, 1e-6, &what);
        checked.push((backup, nll, forward_nll));
    }
    checked
}
