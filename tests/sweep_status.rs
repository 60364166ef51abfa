//! `fairl sweep --status` on a folder whose cells are done, running, failed and missing, and
//! `fairl sweep --slurm` without a cluster: `--dry-run`'s scripts, and the written scripts run
//! by hand (a stand-in `sbatch` records what would be submitted), resubmission included.
//! tests/slurm.rs runs the same against a real Slurm.

mod common;
use common::{fails, fairl, ok, s};

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 5
objects = 4
trajectories = 6
length = 5
seed = 2

[model]
kind = "linear"

[train]
epochs = 3
batch_size = 16
learning_rate = 0.05
seed = 0
checkpoint_every = 1

[train.early_stopping]
patience = 0
"#;

const SWEEP: &str = r#"
base = "base.toml"
name = "five"

[grid]
"train.seed" = [0, 1, 2, 3, 4]
"#;

fn setup() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("base.toml"), BASE).unwrap();
    let path = tmp.path().join("sweep.toml");
    fs::write(&path, SWEEP).unwrap();
    (tmp, path)
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The line of `--status` output for `cell`.
fn line<'a>(status: &'a str, cell: &str) -> &'a str {
    status
        .lines()
        .find(|l| l.split_whitespace().nth(1) == Some(cell))
        .unwrap_or_else(|| panic!("no line for {cell} in:\n{status}"))
}

#[test]
fn status_reports_done_running_failed_and_missing_cells() {
    let (tmp, file) = setup();
    let out = tmp.path().join("out");
    ok(&["sweep", "--config", s(&file), "--out", s(&out)]);
    let all_done = fairl(&["sweep", "--status", s(&out)]);
    assert!(all_done.status.success());
    let text = stdout(&all_done);
    assert!(
        text.contains("5 done, 0 running, 0 failed, 0 missing"),
        "{text}"
    );
    assert_eq!(text.lines().last(), Some("complete"), "{text}");

    let cell = |seed: usize| out.join("cells").join(format!("seed={seed}"));
    // seed=0 fails: its summary gone and every checkpoint damaged, so resuming it fails.
    fs::remove_file(cell(0).join("summary.json")).unwrap();
    for e in fs::read_dir(cell(0).join("checkpoints")).unwrap().flatten() {
        if e.path().is_dir() {
            for f in fs::read_dir(e.path()).unwrap().flatten() {
                fs::write(f.path(), b"damaged").unwrap();
            }
        } else {
            fs::write(e.path(), b"damaged").unwrap();
        }
    }
    let failed = fairl(&[
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&out),
        "--only",
        "train.seed=0",
    ]);
    assert_eq!(failed.status.code(), Some(1), "{}", stdout(&failed));
    assert!(cell(0).join("failure.json").is_file());
    // seed=1 was interrupted (no summary; its checkpoints remain), seed=2 never started.
    fs::remove_file(cell(1).join("summary.json")).unwrap();
    fs::remove_dir_all(cell(2)).unwrap();
    // seed=3 is being written: another process (this test) holds its lock.
    fs::remove_file(cell(3).join("summary.json")).unwrap();
    let lock = fs::OpenOptions::new()
        .write(true)
        .open(cell(3).join(".lock"))
        .unwrap();
    lock.lock().unwrap();
    fs::write(cell(3).join(".lock"), format!("{}\n", std::process::id())).unwrap();

    let partial = fairl(&["sweep", "--status", s(&out)]);
    let text = stdout(&partial);
    assert_eq!(partial.status.code(), Some(1), "{text}");
    assert!(
        text.contains("1 done, 1 running, 1 failed, 2 missing"),
        "{text}"
    );
    let failed_line = line(&text, "seed=0");
    assert!(failed_line.starts_with("failed "), "{failed_line}");
    assert!(
        failed_line.contains("checkpoint"),
        "the error is shown: {failed_line}"
    );
    assert!(line(&text, "seed=1").starts_with("missing  seed=1  interrupted; resumes"));
    assert!(line(&text, "seed=2").starts_with("missing  seed=2  not started"));
    assert_eq!(
        line(&text, "seed=3"),
        format!("running  seed=3  by fairl process {}", std::process::id())
    );
    // The finished cell's results are shown too.
    assert!(
        line(&text, "seed=4").starts_with("done     seed=4  pearson"),
        "{text}"
    );
    assert!(
        text.contains("not complete: 4 of 5 cells not done: seed=0, seed=1, seed=2, seed=3"),
        "{text}"
    );
    assert!(!text.lines().any(|l| l == "complete"), "{text}");
    // --only narrows the report to those cells.
    let one = ok(&["sweep", "--status", s(&out), "--only", "train.seed=4"]);
    assert_eq!(one.lines().last(), Some("complete"), "{one}");

    // Running the sweep again (the lock released, the damaged cell removed) finishes it.
    drop(lock);
    fs::remove_dir_all(cell(0)).unwrap();
    ok(&["sweep", "--config", s(&file), "--out", s(&out)]);
    let text = ok(&["sweep", "--status", s(&out)]);
    assert_eq!(text.lines().last(), Some("complete"), "{text}");
    assert!(!cell(0).join("failure.json").exists());
}

#[test]
fn status_of_a_folder_without_a_sweep_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(&["sweep", "--status", s(tmp.path())]);
    assert!(err.contains("is not a sweep output folder"), "{err}");
}

#[test]
fn dry_run_prints_the_scripts_and_submits_only_unfinished_shards() {
    let (tmp, file) = setup();
    let out = tmp.path().join("out");
    // Shard 2 of 3 (cells 1 and 4) is finished already.
    ok(&[
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&out),
        "--shard",
        "2/3",
    ]);
    let text = ok(&[
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&out),
        "--slurm",
        "--array-size",
        "3",
        "--partition",
        "debug",
        "--sbatch-arg=--time=5:00",
        "--dry-run",
    ]);
    for expected in [
        "#SBATCH --array=1-3",
        "--shard \"$SLURM_ARRAY_TASK_ID/3\"",
        "#SBATCH --partition=debug",
        "#SBATCH --time=5:00",
        "#SBATCH --job-name=fairl-five",
        "sweep --status ",
        "# 3 unfinished cells in 2 of 3 tasks; the commands:",
        "sbatch --parsable --array=1,3 ",
        "sbatch --parsable --dependency=afterany:ARRAY_ID ",
    ] {
        assert!(text.contains(expected), "no `{expected}` in:\n{text}");
    }
    assert!(
        !out.join("slurm").exists(),
        "--dry-run wrote {}",
        out.display()
    );

    let err = fails(&[
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&out),
        "--slurm",
        "--sbatch-arg=--array=1-2",
    ]);
    assert!(err.contains("fairl sets --array itself"), "{err}");
    let err = fails(&["sweep", "--config", s(&file), "--partition", "debug"]);
    assert!(err.contains("--slurm"), "{err}");
}

/// A stand-in `sbatch` that appends its arguments to `sbatch.log` and prints job ids 101, 102,
/// ...; and a `squeue` whose queue is empty.
fn fake_slurm(dir: &Path) -> PathBuf {
    let bin = dir.join("bin");
    fs::create_dir_all(&bin).unwrap();
    let log = dir.join("sbatch.log");
    let sbatch = format!(
        "#!/bin/sh\necho \"$@\" >> '{log}'\necho $((100 + $(wc -l < '{log}')))\n",
        log = log.display()
    );
    fs::write(bin.join("sbatch"), sbatch).unwrap();
    fs::write(bin.join("squeue"), "#!/bin/sh\nexit 0\n").unwrap();
    for f in ["sbatch", "squeue"] {
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(bin.join(f), fs::Permissions::from_mode(0o755)).unwrap();
    }
    bin
}

fn with_path(bin: &Path, program: &str, args: &[&str], env: &[(&str, &str)]) -> Output {
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    Command::new(program)
        .args(args)
        .envs(env.iter().copied())
        .env("PATH", path)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn written_scripts_run_the_shards_and_resubmission_runs_what_is_left() {
    let (tmp, file) = setup();
    let out = tmp.path().join("out");
    let bin = fake_slurm(tmp.path());
    let fairl_bin = env!("CARGO_BIN_EXE_fairl");
    let submit = [
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&out),
        "--slurm",
        "--array-size",
        "2",
    ];
    let first = with_path(&bin, fairl_bin, &submit, &[]);
    let text = stdout(&first);
    assert!(
        first.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(
        text.contains("submitted job array 101: tasks 1-2 of 2"),
        "{text}"
    );
    assert!(text.contains("submitted collect job 102"), "{text}");
    assert!(text.contains("squeue -j 101,102"), "{text}");
    let log = fs::read_to_string(tmp.path().join("sbatch.log")).unwrap();
    let array = out.join("slurm/array.sbatch");
    let collect = out.join("slurm/collect.sbatch");
    assert_eq!(
        log.lines().collect::<Vec<_>>(),
        [
            format!("--parsable --array=1-2 {}", array.display()),
            format!("--parsable --dependency=afterany:101 {}", collect.display()),
        ]
    );

    // Task 1 runs (cells 0, 2, 4); task 2 never does. The collect job names what is missing.
    let task = with_path(&bin, "bash", &[s(&array)], &[("SLURM_ARRAY_TASK_ID", "1")]);
    assert!(
        task.status.success(),
        "{}",
        String::from_utf8_lossy(&task.stderr)
    );
    let report = with_path(&bin, "bash", &[s(&collect)], &[]);
    let text = stdout(&report);
    assert_eq!(report.status.code(), Some(1), "{text}");
    assert!(
        text.contains("not complete: 2 of 5 cells not done: seed=1, seed=3"),
        "{text}"
    );
    assert!(
        out.join("results.csv").is_file(),
        "the finished cells are reported"
    );

    // Submitting again submits task 2 alone; after it the collect job calls the sweep complete.
    let again = with_path(&bin, fairl_bin, &submit, &[]);
    assert!(
        stdout(&again).contains("tasks 2 of 2"),
        "{}",
        stdout(&again)
    );
    let log = fs::read_to_string(tmp.path().join("sbatch.log")).unwrap();
    assert_eq!(
        log.lines().nth(2),
        Some(format!("--parsable --array=2 {}", array.display()).as_str())
    );
    let task = with_path(&bin, "bash", &[s(&array)], &[("SLURM_ARRAY_TASK_ID", "2")]);
    assert!(
        task.status.success(),
        "{}",
        String::from_utf8_lossy(&task.stderr)
    );
    let report = with_path(&bin, "bash", &[s(&collect)], &[]);
    let text = stdout(&report);
    assert!(report.status.success(), "{text}");
    assert_eq!(text.lines().last(), Some("complete"), "{text}");
    let rows = fs::read_to_string(out.join("results.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 6, "a header and five cells");
    let jobs = fs::read_to_string(out.join("slurm/jobs.tsv")).unwrap();
    assert_eq!(jobs.lines().count(), 3, "{jobs}");
}
