//! End-to-end tests of `fairl sweep`: a tiny sweep run, rerun (finished cells skipped),
//! interrupted and resumed, split into shards and collected, run with --jobs, and refused
//! when its input is bad.

mod common;
use common::{fails, fairl, ok, s};

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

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

[train.early_stopping]
patience = 0
"#;

const SWEEP: &str = r#"
base = "base.toml"
name = "tiny"

[grid]
"irl.backup" = ["max", "gsoft"]
"data.generate.trajectories" = [4, 8]
"train.seed" = [0, 1]

[quick]
"data.generate.trajectories" = [4]
"train.seed" = [0]
"#;

fn setup(sweep: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("base.toml"), BASE).unwrap();
    let path = tmp.path().join("sweep.toml");
    fs::write(&path, sweep).unwrap();
    (tmp, path)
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

/// results.csv of `dir` without its timing columns (the only ones that differ between runs).
fn results(dir: &Path) -> Vec<Vec<String>> {
    let text = fs::read_to_string(dir.join("results.csv")).unwrap();
    let rows: Vec<Vec<String>> = text.lines().map(fields).collect();
    let keep: Vec<usize> = (0..rows[0].len())
        .filter(|&i| !rows[0][i].contains("seconds"))
        .collect();
    rows.iter()
        .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
        .collect()
}

#[test]
fn a_sweep_runs_reruns_resumes_and_reports() {
    let (tmp, sweep) = setup(SWEEP);
    let out = tmp.path().join("out");
    let first = ok(&["sweep", "--config", s(&sweep), "--out", s(&out)]);
    assert!(
        first.contains("8 cells; 0 finished, 0 interrupted, 8 new"),
        "{first}"
    );
    assert_eq!(first.matches("] trained ").count(), 8, "{first}");
    let rows = results(&out);
    assert_eq!(rows.len(), 9);
    assert_eq!(
        rows[0][..5],
        [
            "cell",
            "irl.backup",
            "data.generate.trajectories",
            "train.seed",
            "pearson"
        ]
    );
    assert_eq!(rows[1][0], "backup=max,trajectories=4,seed=0");
    assert_eq!(rows[8][0], "backup=gsoft,trajectories=8,seed=1");
    let md = fs::read_to_string(out.join("results.md")).unwrap();
    assert!(
        md.contains("| irl.backup | data.generate.trajectories | n |"),
        "{md}"
    );
    assert!(md.contains("| gsoft | 8 | 2 |"), "{md}");
    // The default plots are against data.generate.trajectories, one line per backup.
    let svg = fs::read_to_string(out.join("pearson-vs-trajectories.svg")).unwrap();
    assert!(svg.contains("gsoft"), "{svg}");
    assert!(out.join("seconds_per_epoch-vs-trajectories.svg").is_file());

    // Rerun: everything is finished, nothing is touched.
    let cell = out.join("cells/backup=max,trajectories=8,seed=1");
    let summary = cell.join("summary.json");
    let stamp = fs::metadata(&summary).unwrap().modified().unwrap();
    let again = ok(&["sweep", "--config", s(&sweep), "--out", s(&out)]);
    assert!(
        again.contains("8 finished, 0 interrupted, 0 new"),
        "{again}"
    );
    assert!(!again.contains("] trained "), "{again}");
    assert_eq!(fs::metadata(&summary).unwrap().modified().unwrap(), stamp);
    assert_eq!(results(&out), rows);

    // An interrupted cell (no summary yet) is resumed from its checkpoint to the same result.
    fs::remove_file(&summary).unwrap();
    let listed = ok(&["sweep", "--config", s(&sweep), "--out", s(&out), "--list"]);
    assert!(
        listed.contains("interrupted  backup=max,trajectories=8,seed=1"),
        "{listed}"
    );
    let resumed = ok(&["sweep", "--config", s(&sweep), "--out", s(&out)]);
    assert!(
        resumed.contains("7 finished, 1 interrupted, 0 new"),
        "{resumed}"
    );
    assert!(
        resumed.contains("resumed backup=max,trajectories=8,seed=1"),
        "{resumed}"
    );
    assert_eq!(results(&out), rows);

    // The quick variant goes to its own default folder, under runs/ of the working directory.
    let quick = Command::new(env!("CARGO_BIN_EXE_fairl"))
        .args(["sweep", "--config", s(&sweep), "--quick"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(quick.status.success());
    assert_eq!(results(&tmp.path().join("runs/sweeps/tiny-quick")).len(), 3);
}

#[test]
fn shards_collect_and_jobs_give_the_results_of_one_run() {
    let (tmp, sweep) = setup(SWEEP);
    let t = tmp.path();
    let sw = s(&sweep);
    ok(&["sweep", "--config", sw, "--out", s(&t.join("one"))]);
    let one = results(&t.join("one"));
    // Shards on machines with separate disks, merged afterwards.
    for (i, dir) in ["1/3", "2/3", "3/3"].iter().zip(["a", "b", "c"]) {
        let part = ok(&[
            "sweep",
            "--config",
            sw,
            "--out",
            s(&t.join(dir)),
            "--shard",
            i,
        ]);
        assert!(part.contains("shard"), "{part}");
    }
    let a = results(&t.join("a"));
    assert_eq!(a.len(), 4, "shard 1/3 holds cells 0, 3, 6: {a:?}");
    let merged = t.join("merged");
    let collected = ok(&[
        "sweep",
        "--collect",
        s(&t.join("a")),
        s(&t.join("b")),
        s(&t.join("c")),
        "--out",
        s(&merged),
    ]);
    assert!(
        collected.contains("8 of 8 cells finished in 3 folders"),
        "{collected}"
    );
    assert_eq!(results(&merged), one);
    // Shards sharing one folder (a cluster file system), then collected in place.
    for i in ["2/2", "1/2"] {
        ok(&[
            "sweep",
            "--config",
            sw,
            "--out",
            s(&t.join("shared")),
            "--shard",
            i,
        ]);
    }
    ok(&["sweep", "--collect", s(&t.join("shared"))]);
    assert_eq!(results(&t.join("shared")), one);
    // Parallel child processes.
    let par = ok(&[
        "sweep",
        "--config",
        sw,
        "--out",
        s(&t.join("jobs")),
        "--jobs",
        "3",
    ]);
    assert_eq!(par.matches("] done ").count(), 8, "{par}");
    assert_eq!(results(&t.join("jobs")), one);
}

#[test]
fn two_sweeps_on_one_folder_share_the_cells() {
    // Cells long enough that the two processes overlap.
    let sweep = SWEEP.replace(
        "name = \"tiny\"",
        "name = \"tiny\"\nset = [\"train.epochs=300\"]",
    );
    let (tmp, path) = setup(&sweep);
    let t = tmp.path();
    let shared = t.join("shared");
    let spawn = || {
        Command::new(env!("CARGO_BIN_EXE_fairl"))
            .args(["sweep", "--config", s(&path), "--out", s(&shared)])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success(), "{a:?}\n{b:?}");
    let printed = format!(
        "{}{}",
        String::from_utf8_lossy(&a.stdout),
        String::from_utf8_lossy(&b.stdout)
    );
    // Every cell is trained by exactly one of them; the other skips it or finds it finished.
    for backup in ["max", "gsoft"] {
        for n in [4, 8] {
            for seed in [0, 1] {
                let slug = format!("backup={backup},trajectories={n},seed={seed}");
                let trained = printed.matches(&format!("] trained {slug} ")).count();
                assert_eq!(trained, 1, "{slug}:\n{printed}");
            }
        }
    }
    assert!(
        !printed.contains("] resumed ") && !printed.contains("FAILED"),
        "{printed}"
    );
    ok(&["sweep", "--config", s(&path), "--out", s(&t.join("one"))]);
    assert_eq!(results(&shared), results(&t.join("one")));
}

#[test]
fn bad_input_is_refused_before_anything_runs() {
    let (tmp, sweep) = setup(SWEEP);
    let t = tmp.path();
    let out = t.join("out");
    let bad_key = SWEEP.replace("\"irl.backup\"", "\"irl.bakup\"");
    let bad = t.join("bad.toml");
    for (text, expect) in [
        (bad_key.as_str(), "irl.bakup"),
        ("base = \"base.toml\"\n[grid]\n", "empty grid"),
        (
            "base = \"base.toml\"\n[grid]\n\"train.seed\" = []\n",
            "has no values",
        ),
    ] {
        fs::write(&bad, text).unwrap();
        let e = fails(&["sweep", "--config", s(&bad), "--out", s(&out)]);
        assert!(e.contains(expect), "{expect}: {e}");
        assert!(!out.exists(), "nothing may be written for a bad sweep");
    }
    for shard in ["0/2", "3/2", "1/0", "two"] {
        let e = fails(&[
            "sweep",
            "--config",
            s(&sweep),
            "--out",
            s(&out),
            "--shard",
            shard,
        ]);
        assert!(e.contains("shard") || e.contains("I/N"), "{shard}: {e}");
        assert!(!out.exists());
    }
    let e = fails(&[
        "sweep",
        "--config",
        s(&sweep),
        "--out",
        s(&out),
        "--jobs",
        "0",
    ]);
    assert!(e.contains("--jobs"), "{e}");
    let e = fails(&["sweep", "--collect", s(t)]);
    assert!(e.contains("not a sweep output folder"), "{e}");
    let e = fails(&["sweep"]);
    assert!(e.contains("--config"), "{e}");
}

#[test]
fn a_failing_cell_does_not_stop_the_others() {
    // pnorm with k = 1 diverges; that is found when the cell starts, not before.
    let text = r#"
base = "base.toml"
set = ["method.name=bgi", "irl.backup=pnorm"]
[grid]
"irl.k" = [1.0, 50.0]
"#;
    let (tmp, sweep) = setup(text);
    let out = tmp.path().join("out");
    for jobs in ["1", "2"] {
        let o = fairl(&[
            "sweep",
            "--config",
            s(&sweep),
            "--out",
            s(&out),
            "--jobs",
            jobs,
        ]);
        assert_eq!(o.status.code(), Some(1), "jobs {jobs}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("1 cell failed"), "{err}");
        assert!(err.contains("k=1.0: ") && err.contains("irl.k"), "{err}");
        let rows = results(&out);
        assert_eq!(rows.len(), 2, "the other cell is reported: {rows:?}");
        assert_eq!(rows[1][0], "k=50.0");
    }
}

#[test]
fn the_repository_sweeps_expand() {
    let tmp = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (name, cells, quick_cells) in [
        ("accuracy", 4800, 80),
        ("scalability", 50, 10),
        ("extension", 96, 24),
        ("defaults", 1000, 10),
        ("fallbacks", 300, 3),
        ("scale", 320, 4),
        ("tuning", 12300, 4),
        ("tuning-scale", 2760, 2),
        ("tuning-5x5", 5760, 3),
        ("tuning-few", 7920, 3),
        ("tuning-few-check", 100, 1),
        ("tuning-few-r30", 720, 3),
        ("tuning-few-baselines", 6720, 4),
        ("second-family", 200, 10),
    ] {
        let file = root.join(format!("configs/sweeps/{name}.toml"));
        let out = tmp.path().join(name);
        let full = ok(&["sweep", "--config", s(&file), "--out", s(&out), "--list"]);
        assert!(
            full.contains(&format!("sweep {name}: {cells} cells")),
            "{full}"
        );
        let quick = ok(&[
            "sweep",
            "--config",
            s(&file),
            "--out",
            s(&out),
            "--list",
            "--quick",
        ]);
        assert!(
            quick.contains(&format!("sweep {name}-quick: {quick_cells} cells")),
            "{quick}"
        );
        assert!(!out.exists(), "--list writes nothing");
    }
}

/// configs/second-family.toml is configs/objectworld.toml on other data (a sweep cannot remove the
/// base's `[data.generate]`, so it is a copy): everything but `[data]` must stay equal.
#[test]
fn the_second_family_base_is_the_default_config_on_other_data() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let load = |name: &str| {
        fairl_trainer::ExperimentConfig::load(&root.join("configs").join(name), &[]).unwrap()
    };
    let (default, second) = (load("objectworld.toml"), load("second-family.toml"));
    assert_eq!(second.model, default.model, "[model]");
    assert_eq!(second.irl, default.irl, "[irl]");
    assert_eq!(second.train, default.train, "[train]");
    assert_eq!(second.method, default.method, "[method]");
    assert_eq!(second.backend, default.backend, "[backend]");
}

/// `--only` runs and reports the selected cells alone, names the restriction in results.md, and
/// refuses a field or value the sweep does not have, naming the argument.
#[test]
fn only_runs_the_selected_cells() {
    let (tmp, sweep) = setup(SWEEP);
    let t = tmp.path();
    let sw = s(&sweep);
    let out = t.join("row");
    let printed = ok(&[
        "sweep",
        "--config",
        sw,
        "--out",
        s(&out),
        "--only",
        "irl.backup=gsoft",
        "--only",
        "data.generate.trajectories=8",
    ]);
    assert!(printed.contains("2 of 8 cells"), "{printed}");
    assert_eq!(printed.matches("] trained ").count(), 2, "{printed}");
    let rows = results(&out);
    assert_eq!(rows.len(), 3, "a header and two cells: {rows:?}");
    for row in &rows[1..] {
        assert!(
            row[0].contains("backup=gsoft") && row[0].contains("trajectories=8"),
            "{row:?}"
        );
    }
    let md = fs::read_to_string(out.join("results.md")).unwrap();
    assert!(
        md.contains("--only irl.backup=gsoft --only data.generate.trajectories=8`"),
        "{md}"
    );
    assert!(md.contains("2 of 2 cells finished"), "{md}");
    // The same cells as a run of the whole grid.
    ok(&["sweep", "--config", sw, "--out", s(&t.join("all"))]);
    let all = results(&t.join("all"));
    let same: Vec<&Vec<String>> = all[1..]
        .iter()
        .filter(|r| r[0].contains("backup=gsoft") && r[0].contains("trajectories=8"))
        .collect();
    assert_eq!(same, rows[1..].iter().collect::<Vec<_>>());
    // Two values of one field: either.
    let both = ok(&[
        "sweep",
        "--config",
        sw,
        "--out",
        s(&out),
        "--list",
        "--only",
        "train.seed=0",
        "--only",
        "train.seed=1",
    ]);
    assert!(both.contains("8 of 8 cells"), "{both}");
    let err = fails(&["sweep", "--config", sw, "--only", "irl.k=3", "--list"]);
    assert!(
        err.contains("--only irl.k=3")
            && err.contains("no field `irl.k`")
            && err.contains("irl.backup"),
        "{err}"
    );
    let err = fails(&[
        "sweep",
        "--config",
        sw,
        "--only",
        "irl.backup=pnorm",
        "--list",
    ]);
    assert!(
        err.contains("--only irl.backup=pnorm") && err.contains("max, gsoft"),
        "{err}"
    );
    let err = fails(&["sweep", "--config", sw, "--only", "method", "--list"]);
    assert!(err.contains("FIELD=VALUE"), "{err}");
}

/// A `--jobs` child re-reads the sweep file and its base config: when they differ from what its
/// parent read (`--source-digest`), it refuses its cell instead of running an unplanned config.
#[test]
fn a_child_refuses_a_sweep_that_changed_under_it() {
    let (tmp, sweep) = setup(SWEEP);
    let out = tmp.path().join("out");
    let err = fails(&[
        "sweep",
        "--config",
        s(&sweep),
        "--out",
        s(&out),
        "--cell",
        "backup=max,trajectories=4,seed=0",
        "--source-digest",
        "0000000000000000",
    ]);
    assert!(
        err.contains("changed since this sweep started") && err.contains("base.toml"),
        "{err}"
    );
    assert!(!out.join("cells").exists(), "nothing ran");
}
