//! `fairl sweep --slurm` against a running Slurm: the quick extension sweep through real `sbatch`
//! jobs equals a local `--jobs 2` run cell for cell, and a task cancelled mid-cell (`scancel`)
//! resumes from its checkpoint when the same command is submitted again, to the same results.
//!
//! It needs a cluster: `scripts/slurm/local-cluster.sh up` and
//! `eval "$(scripts/slurm/local-cluster.sh env)"` start one on this machine (`.ci/run` does).
//! Without `sbatch` on PATH, or with no cluster answering `sinfo`, each test says so and passes
//! without running, unless `FAIRL_REQUIRE_SLURM` is set (as `.ci/run` sets it): then it fails.
//! `FAIRL_NICE=19` in the environment runs the jobs' commands under nice.

mod common;
use common::{ok, s};

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The tests share one cluster (two CPUs in CI): one at a time, so that neither's timing limits
/// depend on the other.
static CLUSTER: Mutex<()> = Mutex::new(());

/// How long a sweep may take on the cluster before the test gives up.
const LIMIT: Duration = Duration::from_secs(300);

/// Whether a Slurm cluster answers; prints why not when it does not.
fn cluster_up() -> bool {
    let sinfo = Command::new("sinfo").args(["-h", "-o", "%T"]).output();
    let reason = match (&sinfo, Command::new("sbatch").arg("--version").output()) {
        (_, Err(_)) => "sbatch is not on PATH".to_string(),
        (Err(e), _) => format!("sinfo cannot run: {e}"),
        (Ok(o), _) if !o.status.success() => format!(
            "no cluster answers sinfo ({})",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or_default()
                .trim()
        ),
        (Ok(_), _) => return true,
    };
    let advice = "This test needs a running Slurm: \
         scripts/slurm/local-cluster.sh up && eval \"$(scripts/slurm/local-cluster.sh env)\"";
    // CI brings a cluster up and sets this, so that a cluster that is not there fails the test.
    if std::env::var_os("FAIRL_REQUIRE_SLURM").is_some() {
        panic!("FAIRL_REQUIRE_SLURM is set but {reason}. {advice}");
    }
    // Written to stderr itself, not through eprintln!, which the test harness captures: the
    // skip shows in every `cargo test` output.
    let _ = writeln!(
        std::io::stderr(),
        "tests/slurm.rs SKIPPED: {reason}. {advice}"
    );
    false
}

/// The job ids in `fairl sweep --slurm`'s output (`submitted job array N`, `collect job N`).
fn job_ids(stdout: &str) -> Vec<String> {
    stdout
        .lines()
        .filter(|l| l.starts_with("submitted "))
        .filter_map(|l| {
            l.split_whitespace()
                .find_map(|w| w.trim_end_matches(':').parse::<u64>().ok())
        })
        .map(|id| id.to_string())
        .collect()
}

/// Waits until none of `jobs` is in the queue any more.
fn wait_for(jobs: &[String], out: &Path) {
    let started = Instant::now();
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-o", "%F %A"])
            .output()
            .expect("squeue runs");
        let listing = String::from_utf8_lossy(&q.stdout).into_owned();
        let queued = listing
            .split_whitespace()
            .any(|w| jobs.iter().any(|j| j == w));
        if q.status.success() && !queued {
            return;
        }
        if started.elapsed() > LIMIT {
            let logs = out.join("slurm").join("logs");
            let mut text = String::new();
            for e in fs::read_dir(&logs).into_iter().flatten().flatten() {
                text.push_str(&format!(
                    "== {}\n{}\n",
                    e.path().display(),
                    fs::read_to_string(e.path()).unwrap_or_default()
                ));
            }
            let _ = Command::new("scancel").args(jobs).status();
            panic!("jobs {jobs:?} still queued after {LIMIT:?}:\n{listing}\n{text}");
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// The fields of one CSV line (quotes respected: cell names contain commas).
fn fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// `results.csv` as cell -> the row without its timing columns (the only ones that may differ).
fn results(out: &Path) -> BTreeMap<String, Vec<(String, String)>> {
    let text = fs::read_to_string(out.join("results.csv")).expect("results.csv");
    let mut lines = text.lines().map(fields);
    let header = lines.next().expect("a header");
    let timing = ["seconds_per_epoch", "train_seconds", "wall_seconds"];
    lines
        .map(|r| {
            let row: Vec<(String, String)> = header
                .iter()
                .zip(r.iter())
                .filter(|(h, _)| !timing.contains(&h.as_str()))
                .map(|(h, v)| (h.clone(), v.clone()))
                .collect();
            (r[0].clone(), row)
        })
        .collect()
}

/// Every cell of `a` and `b`: the same results.csv row (timing aside) and the same reward.csv,
/// byte for byte.
fn assert_same_cells(a: &Path, b: &Path, cells: usize) {
    let (ra, rb) = (results(a), results(b));
    assert_eq!(ra.len(), cells, "{} has {} rows", a.display(), ra.len());
    assert_eq!(ra, rb, "{} and {} differ", a.display(), b.display());
    for cell in ra.keys() {
        let reward = |d: &Path| fs::read(d.join("cells").join(cell).join("reward.csv")).unwrap();
        assert!(reward(a) == reward(b), "{cell}: reward.csv differs");
    }
}

fn submit(args: &[&str]) -> (String, Vec<String>) {
    let stdout = ok(args);
    let ids = job_ids(&stdout);
    assert!(!ids.is_empty(), "no job ids in:\n{stdout}");
    assert!(stdout.contains("squeue -j"), "{stdout}");
    (stdout, ids)
}

#[test]
fn quick_extension_sweep_through_slurm_equals_a_local_run() {
    let _one = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster_up() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let (local, cluster) = (tmp.path().join("local"), tmp.path().join("slurm"));
    let config = "configs/sweeps/extension.toml";
    ok(&[
        "sweep",
        "--config",
        config,
        "--quick",
        "--out",
        s(&local),
        "--jobs",
        "2",
    ]);
    let (stdout, ids) = submit(&[
        "sweep",
        "--config",
        config,
        "--quick",
        "--out",
        s(&cluster),
        "--slurm",
    ]);
    assert!(stdout.contains("tasks 1-24 of 24"), "{stdout}");
    wait_for(&ids, &cluster);
    assert_same_cells(&cluster, &local, 24);
    let status = ok(&["sweep", "--status", s(&cluster)]);
    assert!(status.trim_end().ends_with("complete"), "{status}");
    assert!(cluster.join("slurm/array.sbatch").is_file());
    assert!(cluster.join("slurm/collect.sbatch").is_file());
}

/// A sweep of two cells of a few seconds each, with a checkpoint every 100 epochs.
const SLOW: &str = r#"
base = "BASE"
name = "cancel"
set = [
  "data.generate.grid=16",
  "data.generate.objects=10",
  "data.generate.trajectories=100",
  "data.generate.length=16",
  "method.name=fairl",
  "model.kind=mlp",
  "model.heads=joint",
  "model.reward_hidden=",
  "model.value_coordinates=",
  "model.coordinate_span=",
  "model.hidden=[64, 64]",
  "irl.consistency=0.0",
  "train.epochs=2000",
  "train.validation_fraction=0.2",
  "train.early_stopping.patience=0",
  "train.early_stopping.restore_best=false",
  "train.early_stopping.folds=0",
  "train.ensemble=1",
  "train.single_model_from_pairs=0",
  "train.checkpoint_every=100",
  "train.checkpoint_seconds=0",
]

[grid]
"train.seed" = [0, 1]
"#;

/// Whether the run directory `dir` has written a periodic checkpoint.
fn has_checkpoint(dir: &Path) -> bool {
    fs::read_dir(dir.join("checkpoints"))
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().starts_with("epoch-"))
}

#[test]
fn a_cancelled_task_resumes_on_resubmission_to_the_same_results() {
    let _one = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster_up() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let base: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/objectworld.toml");
    let file = tmp.path().join("slow.toml");
    fs::write(&file, SLOW.replace("BASE", s(&base))).unwrap();
    let (local, cluster) = (tmp.path().join("local"), tmp.path().join("slurm"));
    ok(&[
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&local),
        "--jobs",
        "2",
    ]);

    let submit_args = [
        "sweep",
        "--config",
        s(&file),
        "--out",
        s(&cluster),
        "--slurm",
        "--array-size",
        "2",
    ];
    let (_, ids) = submit(&submit_args);
    // Task 1 runs cell 0 (seed=0): cancel it once it has a checkpoint and before it finishes.
    let cell = cluster.join("cells").join("seed=0");
    let started = Instant::now();
    while !has_checkpoint(&cell) {
        assert!(started.elapsed() < LIMIT, "seed=0 wrote no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        !cell.join("summary.json").exists(),
        "seed=0 finished before the cancel"
    );
    let task = format!("{}_1", ids[0]);
    let cancel = Command::new("scancel").arg(&task).status().unwrap();
    assert!(cancel.success(), "scancel {task}");
    wait_for(&ids, &cluster);

    // The collect job ran after the cancelled task and refused to call the sweep complete.
    let status = common::fairl(&["sweep", "--status", s(&cluster)]);
    let text = String::from_utf8_lossy(&status.stdout);
    assert_eq!(status.status.code(), Some(1), "{text}");
    assert!(
        text.contains("missing  seed=0  interrupted; resumes from its newest checkpoint"),
        "{text}"
    );
    assert!(
        text.lines().any(|l| l.starts_with("done     seed=1")),
        "{text}"
    );
    let collect_log = fs::read_dir(cluster.join("slurm/logs"))
        .unwrap()
        .flatten()
        .find(|e| e.file_name().to_string_lossy().ends_with("-collect.out"))
        .map(|e| fs::read_to_string(e.path()).unwrap())
        .expect("the collect job's log");
    assert!(
        collect_log.contains("not complete: 1 of 2 cells not done: seed=0"),
        "{collect_log}"
    );

    // The same command again submits task 1 alone; the cell resumes and the results match.
    let (stdout, ids) = submit(&submit_args);
    assert!(stdout.contains("tasks 1 of 2"), "{stdout}");
    wait_for(&ids, &cluster);
    let task_log =
        fs::read_to_string(cluster.join("slurm/logs").join(format!("{}_1.out", ids[0]))).unwrap();
    assert!(task_log.contains("resumed seed=0"), "{task_log}");
    assert_same_cells(&cluster, &local, 2);
    let status = ok(&["sweep", "--status", s(&cluster)]);
    assert!(status.trim_end().ends_with("complete"), "{status}");
}
