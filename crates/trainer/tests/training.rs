//! The training loop through the library: determinism, resume, early stopping, config errors.

mod common;

use std::fs;

use fairl_trainer::run::{self, Resumed};
use fairl_trainer::train::Silent;
use fairl_trainer::ExperimentConfig;

use common::{config_error, crashed_copy, read, train, write_config};

const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 8
objects = 10
trajectories = 24
length = 10
seed = 3

[model]
hidden = [16, 16]

[train]
batch_size = 32
epochs = 12
learning_rate = 0.01
keep_checkpoints = 100
checkpoint_every = 1
seed = 5

[train.early_stopping]
patience = 0
"#;

#[test]
fn same_config_and_seed_give_the_same_run() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let a = train(&config, &tmp.path().join("a"), &[]);
    let b = train(&config, &tmp.path().join("b"), &[]);
    assert_eq!(
        read(&tmp.path().join("a/reward.csv")),
        read(&tmp.path().join("b/reward.csv"))
    );
    assert_eq!(a.valid_nll, b.valid_nll);
    assert_eq!(a.pearson, b.pearson);
    let c = train(&config, &tmp.path().join("c"), &["train.seed=6"]);
    assert_ne!(
        read(&tmp.path().join("a/reward.csv")),
        read(&tmp.path().join("c/reward.csv"))
    );
    assert_ne!(a.valid_nll, c.valid_nll);
}

#[test]
fn resuming_from_any_checkpoint_reproduces_the_uninterrupted_run_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let full = tmp.path().join("full");
    train(&config, &full, &[]);
    let reference = read(&full.join("reward.csv"));
    let q_reference = read(&full.join("q.csv"));
    for keep_until in [1usize, 5, 11] {
        // Emulate a crash after epoch `keep_until`: later checkpoints, outputs and summary gone,
        // plus a half-written checkpoint folder and one without its state file.
        let run = tmp.path().join(format!("cut{keep_until}"));
        crashed_copy(&full, &run, keep_until, 12);
        fs::create_dir_all(run.join("checkpoints/.epoch-000012.tmp")).unwrap();
        fs::write(
            run.join("checkpoints/.epoch-000012.tmp/model.bpk"),
            b"garbage",
        )
        .unwrap();
        fs::create_dir_all(run.join("checkpoints/epoch-000099")).unwrap();
        match run::resume(&run, &mut Silent).unwrap() {
            Resumed::Finished(s) => assert_eq!(s.epochs, 12),
            Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
        }
        assert_eq!(
            read(&run.join("reward.csv")),
            reference,
            "resumed after epoch {keep_until}"
        );
        assert_eq!(
            read(&run.join("q.csv")),
            q_reference,
            "resumed after epoch {keep_until}"
        );
        assert_eq!(
            without_seconds(&read(&run.join("metrics.csv"))),
            without_seconds(&read(&full.join("metrics.csv"))),
            "resumed after epoch {keep_until}"
        );
    }
    // Checkpoints do not carry the metrics history: the last is as small as the first.
    let size = |e: usize| {
        fs::metadata(full.join(format!("checkpoints/epoch-{e:06}/state.json")))
            .unwrap()
            .len()
    };
    assert!(size(12) < size(1) + 64, "{} vs {}", size(12), size(1));
}

/// metrics.csv without its `seconds` column, the one that differs between runs.
fn without_seconds(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(3);
            f.join(",")
        })
        .collect()
}

#[test]
fn rows_appended_after_the_newest_checkpoint_are_dropped_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let full = tmp.path().join("full");
    train(&config, &full, &[]);
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 6, 12);
    // metrics.csv holds all 12 epochs (and a torn line), the newest checkpoint 6.
    let mut metrics = read(&cut.join("metrics.csv"));
    metrics.push_str("13,0.5");
    fs::write(cut.join("metrics.csv"), metrics).unwrap();
    run::resume(&cut, &mut Silent).unwrap();
    let rows = read(&cut.join("metrics.csv"));
    assert_eq!(rows.lines().count(), 13, "{rows}");
    assert_eq!(
        without_seconds(&rows),
        without_seconds(&read(&full.join("metrics.csv")))
    );
}

#[test]
fn resuming_a_finished_run_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    train(&config, &out, &["train.epochs=3"]);
    let before = read(&out.join("summary.json"));
    let modified = fs::metadata(out.join("reward.csv"))
        .unwrap()
        .modified()
        .unwrap();
    assert!(matches!(
        run::resume(&out, &mut Silent).unwrap(),
        Resumed::AlreadyFinished(_)
    ));
    assert_eq!(read(&out.join("summary.json")), before);
    assert_eq!(
        fs::metadata(out.join("reward.csv"))
            .unwrap()
            .modified()
            .unwrap(),
        modified
    );
}

#[test]
fn early_stopping_restores_the_best_validation_epoch() {
    let tmp = tempfile::tempdir().unwrap();
    // A large learning rate on few demonstrations overfits quickly: the validation NLL turns up.
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    let s = train(
        &config,
        &out,
        &[
            "train.epochs=200",
            "train.learning_rate=0.05",
            "train.early_stopping.patience=5",
        ],
    );
    let metrics = read(&out.join("metrics.csv"));
    let rows: Vec<Vec<f64>> = metrics
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert!(s.stopped_early, "expected early stopping within 200 epochs");
    assert_eq!(rows.len(), s.epochs);
    let (best_epoch, best_nll) =
        rows.iter()
            .map(|r| (r[0] as usize, r[2]))
            .fold(
                (0, f64::INFINITY),
                |acc, x| if x.1 < acc.1 { x } else { acc },
            );
    assert_eq!(s.best_epoch, best_epoch);
    assert_eq!(
        s.epochs,
        best_epoch + 5,
        "stops `patience` epochs after the best"
    );
    // The final model is the best epoch's: its validation NLL is the best one recorded.
    assert!(
        (s.valid_nll - best_nll).abs() < 1e-6,
        "{} vs {best_nll}",
        s.valid_nll
    );
}

#[test]
fn overrides_change_the_resolved_config() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let overrides = vec![
        "train.epochs=2".to_string(),
        "irl.backup=gsoft".to_string(),
        "model.hidden=[8]".to_string(),
        "data.generate.grid=6".to_string(),
    ];
    let c = ExperimentConfig::load(&config, &overrides).unwrap();
    assert_eq!(c.train.epochs, 2);
    assert_eq!(c.irl.backup, fairl_trainer::config::BackupName::Gsoft);
    assert_eq!(c.model.mlp().unwrap().hidden, vec![8]);
    let out = tmp.path().join("run");
    let s = train(
        &config,
        &out,
        &overrides.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
    );
    assert_eq!(s.states, 36);
    assert_eq!(s.epochs, 2);
    let resolved = ExperimentConfig::load(&out.join("config.toml"), &[]).unwrap();
    assert_eq!(resolved, c, "config.toml holds the resolved config");
}

#[test]
fn bad_configs_are_refused_with_the_file_and_key() {
    let e = config_error(&format!("{BASE}\n[extra]\nx = 1\n"), &[]);
    assert!(e.contains("exp.toml") && e.contains("extra"), "{e}");
    let e = config_error(
        &BASE.replace("batch_size = 32", "batch_size = 32\nbatchsize = 4"),
        &[],
    );
    assert!(e.contains("batchsize"), "{e}");
    let e = config_error(BASE, &["train.learning_rate=-1"]);
    assert!(e.contains("train.learning_rate"), "{e}");
    let e = config_error(BASE, &["train.batch_size=0"]);
    assert!(e.contains("train.batch_size"), "{e}");
    let e = config_error(BASE, &["irl.backup=softest"]);
    assert!(e.contains("irl.backup") && e.contains("softest"), "{e}");
    let e = config_error(BASE, &["train.unknown_key=3"]);
    assert!(e.contains("unknown_key"), "{e}");
    // A bad override is named as the user wrote it, with the closest key, and no line number of
    // the merged document the user never saw.
    let e = config_error(BASE, &["train.epochs=20", "train.epoch=50"]);
    assert!(
        e.contains("--set train.epoch=50: unknown key train.epoch; did you mean train.epochs?"),
        "{e}"
    );
    assert!(!e.contains("line"), "{e}");
    // A misspelt section is named as the section, with the closest one.
    // Types in words a user knows, not serde's.
    let e = config_error(BASE, &["train.epochs=-3"]);
    assert!(
        e.contains("expected a whole number (0 or more)") && !e.contains("usize"),
        "{e}"
    );
    let e = config_error(BASE, &["train.learning_rate=fast"]);
    assert!(
        e.contains("\"fast\", expected a number") && !e.contains("f64"),
        "{e}"
    );
    let e = config_error(BASE, &["train.ensemble=1.5"]);
    assert!(
        e.contains("the decimal number `1.5`, expected a whole number"),
        "{e}"
    );
    let e = config_error(BASE, &["model.value_coordinates=3"]);
    assert!(e.contains("expected true or false"), "{e}");
    let e = config_error(BASE, &["trian.learning_rate=0.1"]);
    assert!(e.contains("unknown key trian; did you mean train?"), "{e}");
    let e = config_error(BASE, &["train.early_stoping.patience=3"]);
    assert!(
        e.contains("unknown key train.early_stoping; did you mean train.early_stopping?"),
        "{e}"
    );
    let e = config_error(BASE, &["model.hidden=64,64"]);
    assert!(
        e.contains("--set model.hidden=64,64") && e.contains("[64, 64]"),
        "{e}"
    );
    let e = config_error(BASE, &["train.epochs"]);
    assert!(e.contains("section.key=value"), "{e}");
    let e = config_error("[model]\nkind = \"mlp\"\n", &[]);
    assert!(e.contains("[data]"), "{e}");
    let e = config_error(&BASE.replace("grid = 8", "grid = 0"), &[]);
    assert!(e.contains("grid"), "{e}");
    let e = config_error("this is = not toml", &[]);
    assert!(e.contains("exp.toml"), "{e}");
}

#[test]
fn an_existing_run_directory_is_never_clobbered() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    fs::create_dir_all(&out).unwrap();
    fs::write(out.join("precious.txt"), "keep me").unwrap();
    let prepared = run::prepare(&config, &[], None).unwrap();
    let err = run::train(prepared, &out, false, &mut Silent).expect_err("refused");
    assert!(err.to_string().contains("--force"), "{err}");
    assert_eq!(read(&out.join("precious.txt")), "keep me");
    assert!(!out.join("config.toml").exists());
}

#[test]
fn a_finished_run_without_validation_set_reads_back() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    let s = train(
        &config,
        &out,
        &["train.epochs=2", "train.validation_fraction=0"],
    );
    assert!(s.valid_nll.is_nan());
    match run::resume(&out, &mut Silent).unwrap() {
        Resumed::AlreadyFinished(read) => assert!(read.valid_nll.is_nan()),
        Resumed::Finished(_) => panic!("the run had finished"),
    }
}

/// Collects the warnings of a run.
struct Warnings(Vec<String>);
impl fairl_trainer::train::Observer for Warnings {
    fn warn(&mut self, message: &str) {
        self.0.push(message.to_string());
    }
}

#[test]
fn damaged_checkpoints_are_skipped_with_a_warning_and_resume_ends_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let full = tmp.path().join("full");
    train(&config, &full, &[]);
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 8, 12);
    // Epoch 8's state flipped in one digit (still valid JSON), epoch 7's model truncated.
    let state = cut.join("checkpoints/epoch-000008/state.json");
    let text = read(&state).replacen("\"epoch\": 8", "\"epoch\": 9", 1);
    fs::write(&state, text).unwrap();
    let model = cut.join("checkpoints/epoch-000007/model.bpk");
    let bytes = fs::read(&model).unwrap();
    fs::write(&model, &bytes[..bytes.len() - 7]).unwrap();
    let mut warnings = Warnings(Vec::new());
    match run::resume(&cut, &mut warnings).unwrap() {
        Resumed::Finished(s) => assert_eq!(s.epochs, 12),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(
        read(&cut.join("reward.csv")),
        read(&full.join("reward.csv"))
    );
    assert_eq!(warnings.0.len(), 2, "{:?}", warnings.0);
    assert!(warnings.0[0].contains("epoch-000008") && warnings.0[0].contains("state.json"));
    assert!(warnings.0[1].contains("epoch-000007") && warnings.0[1].contains("model.bpk"));
    for e in [7, 8] {
        assert!(cut
            .join(format!("checkpoints/epoch-{e:06}.corrupt"))
            .is_dir());
    }

    // When no checkpoint verifies, the error says so and names them.
    let none = tmp.path().join("none");
    crashed_copy(&full, &none, 2, 12);
    for e in 1..=2 {
        let model = none.join(format!("checkpoints/epoch-{e:06}/optim.bpk"));
        fs::write(&model, b"").unwrap();
    }
    let Err(e) = run::resume(&none, &mut Warnings(Vec::new())) else {
        panic!("resumed without a valid checkpoint");
    };
    let e = e.to_string();
    assert!(
        e.contains("no checkpoint") && e.contains("epoch-000001") && e.contains("epoch-000002"),
        "{e}"
    );
}

#[test]
fn a_run_without_validation_set_resumes_from_a_checkpoint() {
    // Its checkpoints hold no best validation NLL (+infinity) and NaN epoch records, which JSON
    // writes as null.
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let full = tmp.path().join("full");
    train(&config, &full, &["train.validation_fraction=0"]);
    let cut = tmp.path().join("cut");
    crashed_copy(&full, &cut, 4, 12);
    match run::resume(&cut, &mut Silent).unwrap() {
        Resumed::Finished(s) => assert!(s.epochs == 12 && s.valid_nll.is_nan()),
        Resumed::AlreadyFinished(_) => panic!("the cut run was not finished"),
    }
    assert_eq!(
        read(&cut.join("reward.csv")),
        read(&full.join("reward.csv"))
    );
}

#[test]
fn a_session_works_on_a_pool_of_backend_threads() {
    for threads in [1, 3] {
        let text = format!("{BASE}\n[backend]\nthreads = {threads}\n");
        let config = ExperimentConfig::parse(&text, std::path::Path::new("t.toml"), &[]).unwrap();
        let data =
            fairl_trainer::data::load(&config.data, std::path::Path::new("."), None).unwrap();
        let session = fairl_trainer::session::Session::new(&config, data, None).unwrap();
        let in_pool =
            session.in_pool(|| (rayon::current_num_threads(), rayon::current_thread_index()));
        assert_eq!(in_pool.0, threads, "[backend] threads = {threads}");
        assert!(in_pool.1.is_some(), "in_pool runs on a thread of the pool");
    }
}

/// The products and elementwise passes that split their rows over the pool's threads, and the
/// minibatch described ahead on another thread, give the same run whatever the thread count:
/// a world large enough for every split (about 1,000 distinct successors per batch of 400).
#[test]
fn the_number_of_backend_threads_does_not_change_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let text = r#"
[data.generate]
env = "objectworld"
grid = 32
objects = 60
trajectories = 120
length = 10
seed = 4

[model]
hidden = [64, 64]

[train]
batch_size = 400
epochs = 3
seed = 2

[train.early_stopping]
patience = 0
"#;
    let config = write_config(tmp.path(), text);
    let rewards: Vec<String> = [1, 2, 3]
        .iter()
        .map(|threads| {
            let out = tmp.path().join(format!("threads-{threads}"));
            train(&config, &out, &[&format!("backend.threads={threads}")]);
            read(&out.join("reward.csv"))
        })
        .collect();
    assert_eq!(rewards[0], rewards[1], "1 and 2 threads");
    assert_eq!(rewards[0], rewards[2], "1 and 3 threads");
}
