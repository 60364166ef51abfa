//! Sweeps through the library: expansion order, variants, bad input, shards, skipping finished
//! cells, resuming interrupted ones, refusing changed configs, and the reports.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use fairl_experiments::sweep::{self, CellState, Shard, Sweep};
use fairl_trainer::train::Silent;

/// burn's seeding may be process-global, so tests that train take turns.
static TRAINING: Mutex<()> = Mutex::new(());

const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 5
objects = 4
trajectories = 6
length = 5
seed = 1

[model]
kind = "linear"

[train]
epochs = 3
batch_size = 16
keep_checkpoints = 10
checkpoint_every = 1
seed = 0

[train.early_stopping]
patience = 0
"#;

/// Keys deliberately not in alphabetical order: `train.seed` must stay the outer axis.
const SWEEP: &str = r#"
base = "base.toml"
name = "tiny"
set = ["train.learning_rate=0.05"]

[grid]
"train.seed" = [0, 1]
"irl.backup" = ["max", "gsoft"]

[quick]
"irl.backup" = ["max"]
set = ["train.epochs=2"]
"#;

fn setup(sweep_text: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("base.toml"), BASE).unwrap();
    let path = tmp.path().join("sweep.toml");
    fs::write(&path, sweep_text).unwrap();
    (tmp, path)
}

fn load_err(sweep_text: &str, quick: bool) -> String {
    let (_tmp, path) = setup(sweep_text);
    match Sweep::load(&path, quick) {
        Ok(_) => panic!("the sweep should be refused:\n{sweep_text}"),
        Err(e) => e.to_string(),
    }
}

fn slugs(sweep: &Sweep) -> Vec<&str> {
    sweep.cells.iter().map(|c| c.slug.as_str()).collect()
}

#[test]
fn cells_are_the_product_in_the_written_order() {
    let (_tmp, path) = setup(SWEEP);
    let s = Sweep::load(&path, false).unwrap();
    assert_eq!(
        slugs(&s),
        [
            "seed=0,backup=max",
            "seed=0,backup=gsoft",
            "seed=1,backup=max",
            "seed=1,backup=gsoft"
        ]
    );
    let fields: Vec<_> = s.fields();
    assert_eq!(fields, [("train.seed", true), ("irl.backup", false)]);
    let c = &s.cells[3];
    assert_eq!(c.index, 3);
    assert_eq!(c.labels, ["1", "gsoft"]);
    // The sweep's `set` first, then the axes in order; strings are quoted TOML.
    assert_eq!(
        c.overrides,
        [
            "train.learning_rate=0.05",
            "train.seed=1",
            "irl.backup=\"gsoft\""
        ]
    );
    let q = Sweep::load(&path, true).unwrap();
    assert_eq!(q.name, "tiny-quick");
    assert_eq!(slugs(&q), ["seed=0,backup=max", "seed=1,backup=max"]);
    // The [quick] table's `set` comes last, so it wins over the grid's variants.
    assert_eq!(
        q.cells[1].overrides.last().map(String::as_str),
        Some("train.epochs=2")
    );
}

#[test]
fn variants_zipped_keys_and_nested_keys() {
    let text = r#"
base = "base.toml"
[grid]
method = ["fairl", "deep-maxent"]
"data.generate.seed,train.seed" = [3, [4, 5]]
model.hidden = [[8, 8], [16]]

[variants.method]
fairl = { "method.name" = "fairl", "model.kind" = "mlp" }
deep-maxent = { model.kind = "mlp", method.name = "deep-maxent", irl = { backup = "logsumexp", motion = "maxent-reward" } }
"#;
    let (_tmp, path) = setup(text);
    let s = Sweep::load(&path, false).unwrap();
    assert_eq!(s.name, "sweep", "the file name is the default name");
    assert_eq!(s.cells.len(), 8);
    assert_eq!(s.cells[0].slug, "method=fairl,seed=3,hidden=8x8");
    assert_eq!(s.cells[3].slug, "method=fairl,seed=4+5,hidden=16");
    let seeds: Vec<bool> = s.axes.iter().map(|a| a.seed).collect();
    assert_eq!(seeds, [false, true, false]);
    let maxent = &s.cells[4];
    assert_eq!(maxent.labels, ["deep-maxent", "3", "3", "[8, 8]"]);
    for o in [
        "method.name=\"deep-maxent\"",
        "irl.backup=\"logsumexp\"",
        "irl.motion=\"maxent-reward\"",
        "data.generate.seed=3",
        "train.seed=3",
        "model.hidden=[8, 8]",
    ] {
        assert!(
            maxent.overrides.iter().any(|x| x == o),
            "{o} missing: {maxent:?}"
        );
    }
    // Each cell's config is checked as a whole: without its variant's model.kind, the
    // deep-maxent cells keep the base's linear model, which has no hidden layers.
    let text_bad = text.replace("deep-maxent = { model.kind = \"mlp\", ", "deep-maxent = { ");
    let (_tmp2, path2) = setup(&text_bad);
    let e = Sweep::load(&path2, false).unwrap_err().to_string();
    assert!(
        e.contains("cell method=deep-maxent,seed=3,hidden=8x8"),
        "{e}"
    );
    assert!(
        e.contains("model.hidden") && e.contains("model.kind"),
        "{e}"
    );
}

#[test]
fn bad_sweeps_are_refused_with_the_reason() {
    let grid = |g: &str| format!("base = \"base.toml\"\n[grid]\n{g}\n");
    for (text, quick, expect) in [
        (grid("\"irl.bogus\" = [1, 2]"), false, "irl.bogus"),
        (
            grid("\"irl.bogus\" = [1, 2]"),
            false,
            "unknown field `bogus`",
        ),
        (
            grid("\"nosuch.key\" = [1]"),
            false,
            "unknown field `nosuch`",
        ),
        (
            grid("\"data.generate.trajectories\" = [\"many\"]"),
            false,
            "expected a whole number (0 or more)",
        ),
        (grid(""), false, "empty grid"),
        ("base = \"base.toml\"\n".to_string(), false, "empty grid"),
        (grid("\"train.seed\" = []"), false, "has no values"),
        (grid("\"train.seed\" = 3"), false, "must be a list"),
        (grid("\"train.seed\" = [1, 1]"), false, "twice"),
        (grid("method = [\"a\"]"), false, "neither a config key"),
        (
            grid("method = [\"b\"]\n[variants.method]\na = {}"),
            false,
            "`b` is not in [variants.method]",
        ),
        (
            grid("\"train.seed,data.generate.seed\" = [[1, 2, 3]]"),
            false,
            "3 values for 2 keys",
        ),
        (
            grid("\"train.seed\" = [1]\n\"data.generate.seed,train.seed\" = [2]"),
            false,
            "set by two grid axes",
        ),
        (grid("\"train.seed\" = [1]"), true, "no [quick] table"),
        (
            grid("\"train.seed\" = [1]\n[quick]\n\"irl.backup\" = [\"max\"]"),
            true,
            "not a key of [grid]",
        ),
        (
            grid("\"irl.backup\" = [\"max\"]\n[[plot]]\nx = \"irl.backup\""),
            false,
            "not numbers",
        ),
        (
            grid("\"train.seed\" = [1]\n[[plot]]\nx = \"train.seed\"\ny = \"accuracy\""),
            false,
            "y = \"accuracy\"",
        ),
        (
            grid("\"train.epochs\" = [0]"),
            false,
            "train.epochs must be at least 1",
        ),
        (
            "base = \"missing.toml\"\n[grid]\n\"train.seed\" = [1]".to_string(),
            false,
            "missing.toml",
        ),
        (
            "base = \"base.toml\"\nbogus = 1\n[grid]\n\"train.seed\" = [1]".to_string(),
            false,
            "unknown field `bogus`",
        ),
    ] {
        let e = load_err(&text, quick);
        assert!(
            e.contains(expect),
            "expected `{expect}` in the error for\n{text}\ngot: {e}"
        );
    }
}

#[test]
fn shards_partition_the_cells() {
    for (bad, expect) in [
        ("0/2", "1..=2"),
        ("3/2", "1..=2"),
        ("1/0", "at least 1"),
        ("x", "not I/N"),
        ("1/2/3", "not I/N"),
        ("-1/2", "not I/N"),
    ] {
        let e = bad.parse::<Shard>().unwrap_err();
        assert!(e.contains(expect), "{bad}: {e}");
    }
    let (_tmp, path) = setup(SWEEP);
    let s = Sweep::load(&path, false).unwrap();
    for n in 1..=5 {
        let mut seen: Vec<usize> = Vec::new();
        for i in 1..=n {
            let shard: Shard = format!("{i}/{n}").parse().unwrap();
            seen.extend(s.shard(shard).map(|c| c.index));
        }
        seen.sort();
        assert_eq!(seen, [0, 1, 2, 3], "shards of {n}");
    }
    let two: Vec<usize> = s.shard("2/3".parse().unwrap()).map(|c| c.index).collect();
    assert_eq!(two, [1]);
}

/// Runs the cells of `shard` in `out`; returns (slug, state found, pearson).
fn run_all(s: &Sweep, out: &Path, shard: Shard) -> Vec<(String, CellState, Option<f64>)> {
    let planned = sweep::plan(s, out, shard).unwrap();
    sweep::init_out(s, out).unwrap();
    planned
        .iter()
        .map(|p| {
            let (state, summary) = sweep::run_cell(s, p, &mut Silent).unwrap();
            (p.cell.slug.clone(), state, summary.pearson)
        })
        .collect()
}

#[test]
fn finished_cells_are_skipped_and_interrupted_ones_resumed() {
    let _turn = TRAINING.lock().unwrap_or_else(|e| e.into_inner());
    let (tmp, path) = setup(SWEEP);
    let s = Sweep::load(&path, false).unwrap();
    let out = tmp.path().join("out");
    let first = run_all(&s, &out, Shard::ALL);
    assert!(first.iter().all(|r| r.1 == CellState::New));
    assert!(first.iter().all(|r| r.2.is_some_and(f64::is_finite)));
    let dir = sweep::cell_dir(&out, &s.cells[1]);
    let record = sweep::CellRecord::read(&dir.join(sweep::CELL_FILE)).unwrap();
    assert_eq!(record.overrides, s.cells[1].overrides);
    assert!(out.join(sweep::MANIFEST_FILE).is_file());

    // A rerun touches nothing.
    let summary = dir.join("summary.json");
    let before = fs::metadata(&summary).unwrap().modified().unwrap();
    let again = run_all(&s, &out, Shard::ALL);
    assert!(again.iter().all(|r| r.1 == CellState::Finished));
    assert_eq!(
        again.iter().map(|r| r.2).collect::<Vec<_>>(),
        first.iter().map(|r| r.2).collect::<Vec<_>>()
    );
    assert_eq!(fs::metadata(&summary).unwrap().modified().unwrap(), before);

    // Interrupted after its last checkpoint but before the summary: resumed to the same result.
    fs::remove_file(&summary).unwrap();
    fs::remove_file(dir.join("reward.csv")).unwrap();
    // And a cell that never started: trained from scratch to the same result.
    let gone = sweep::cell_dir(&out, &s.cells[2]);
    fs::remove_dir_all(&gone).unwrap();
    let third = run_all(&s, &out, Shard::ALL);
    let states: Vec<CellState> = third.iter().map(|r| r.1).collect();
    assert_eq!(
        states,
        [
            CellState::Finished,
            CellState::Interrupted,
            CellState::New,
            CellState::Finished
        ]
    );
    assert_eq!(
        third.iter().map(|r| r.2).collect::<Vec<_>>(),
        first.iter().map(|r| r.2).collect::<Vec<_>>()
    );
    assert!(dir.join("reward.csv").is_file());

    // A `set` entry that spells out a default changes the recorded overrides, not the
    // experiment: the finished cells are still reused and still reported.
    let pinned = SWEEP.replace(
        "set = [\"train.learning_rate=0.05\"]",
        "set = [\"train.learning_rate=0.05\", \"train.early_stopping.folds=0\"]",
    );
    let s_pinned = Sweep::parse(&pinned, &path, false).unwrap();
    assert_ne!(s_pinned.cells[0].overrides, s.cells[0].overrides);
    let planned = sweep::plan(&s_pinned, &out, Shard::ALL).unwrap();
    assert!(planned.iter().all(|p| p.state == CellState::Finished));
    let gathered = sweep::gather(&s_pinned, std::slice::from_ref(&out)).unwrap();
    assert_eq!(gathered.results.len(), 4);
    assert!(gathered.foreign.is_empty(), "{:?}", gathered.foreign);

    // The sweep changes a cell's config: the old folder is refused, naming the key.
    let changed = SWEEP.replace("learning_rate=0.05", "learning_rate=0.02");
    let s2 = Sweep::parse(&changed, &path, false).unwrap();
    let e = sweep::plan(&s2, &out, Shard::ALL).unwrap_err().to_string();
    assert!(e.contains("train.learning_rate"), "{e}");
    assert!(e.contains("seed=0,backup=max"), "{e}");
    // Another sweep in the same folder is refused too.
    let other = SWEEP.replace("name = \"tiny\"", "name = \"other\"");
    let s3 = Sweep::parse(&other, &path, false).unwrap();
    let e = sweep::plan(&s3, &out, Shard::ALL).unwrap_err().to_string();
    assert!(e.contains("holds the sweep `tiny`"), "{e}");
}

#[test]
fn shards_collect_to_the_results_of_one_run_and_reports_aggregate_seeds() {
    let _turn = TRAINING.lock().unwrap_or_else(|e| e.into_inner());
    let (tmp, path) = setup(SWEEP);
    let s = Sweep::load(&path, false).unwrap();
    let whole = tmp.path().join("whole");
    run_all(&s, &whole, Shard::ALL);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run_all(&s, &a, "1/2".parse().unwrap());
    run_all(&s, &b, "2/2".parse().unwrap());

    let one = sweep::gather(&s, std::slice::from_ref(&whole)).unwrap();
    let partial = sweep::gather(&s, std::slice::from_ref(&a)).unwrap();
    assert_eq!(partial.results.len(), 2);
    assert_eq!(partial.missing.len(), 2);
    let (s_ab, merged) = sweep::collect(&[a.clone(), b.clone()]).unwrap();
    assert_eq!(s_ab, s);
    assert!(merged.missing.is_empty() && merged.foreign.is_empty());
    // Everything but the timings is identical.
    let strip = |csv_text: String| -> Vec<Vec<String>> {
        let mut r = csv::Reader::from_reader(csv_text.as_bytes());
        let header = r.headers().unwrap().clone();
        let keep: Vec<usize> = (0..header.len())
            .filter(|&i| !header[i].contains("seconds"))
            .collect();
        let mut rows = vec![keep.iter().map(|&i| header[i].to_string()).collect()];
        for rec in r.records() {
            let rec = rec.unwrap();
            rows.push(keep.iter().map(|&i| rec[i].to_string()).collect());
        }
        rows
    };
    let pearson = |g: &sweep::Gathered| -> Vec<Option<f64>> {
        g.results.iter().map(|r| r.summary.pearson).collect()
    };
    assert_eq!(pearson(&merged), pearson(&one));
    let csv_one = sweep::results_csv(&s, &one.results);
    assert_eq!(
        strip(sweep::results_csv(&s, &merged.results)),
        strip(csv_one.clone())
    );
    assert_eq!(csv_one.lines().count(), 5);
    assert!(csv_one.starts_with("cell,train.seed,irl.backup,pearson,evd,valid_nll"));

    // results.md: one row per backup, the mean ± sd over the two seeds.
    let md = sweep::results_markdown(&s, &one.results);
    let p: Vec<f64> = one
        .results
        .iter()
        .filter(|r| r.cell.labels[1] == "gsoft")
        .map(|r| r.summary.pearson.unwrap())
        .collect();
    let (mean, sd) = sweep::mean_sd(&p).unwrap();
    let expected = ((p[0] - p[1]).powi(2) / 2.0).sqrt();
    assert!((sd.unwrap() - expected).abs() < 1e-12);
    let row = format!("| gsoft | 2 | {mean:.3} ± {:.3} |", sd.unwrap());
    assert!(md.contains(&row), "{row} not in\n{md}");
    assert!(md.contains("over `train.seed`"), "{md}");

    // The default plots: pearson, evd and seconds against the numeric non-seed key... there is
    // none here (train.seed is a seed, irl.backup is not numeric), so only the tables.
    let written = sweep::write_reports(&s, &one.results, &whole).unwrap();
    assert_eq!(written.len(), 2);

    // A sweep with a plot: the SVG is written.
    let with_plot =
        format!("{SWEEP}\n[[plot]]\nx = \"train.seed\"\ny = \"evd\"\nfile = \"evd.svg\"\n");
    let s4 = Sweep::parse(&with_plot, &path, false).unwrap();
    let written = sweep::write_reports(&s4, &one.results, &whole).unwrap();
    let svg = fs::read_to_string(whole.join("evd.svg")).unwrap();
    assert!(written.contains(&whole.join("evd.svg")));
    assert!(svg.starts_with("<svg") && svg.contains("max") && svg.contains("gsoft"));

    // One plot per value of a split key.
    let split = with_plot.replace(
        "file = \"evd.svg\"",
        "file = \"evd.svg\"\nsplit = \"irl.backup\"",
    );
    let s6 = Sweep::parse(&split, &path, false).unwrap();
    sweep::write_reports(&s6, &one.results, &whole).unwrap();
    let max = fs::read_to_string(whole.join("evd-max.svg")).unwrap();
    assert!(max.contains("irl.backup = max") && !max.contains("gsoft"));
    assert!(whole.join("evd-gsoft.svg").is_file());

    // Collecting folders of different sweeps is refused.
    let other = SWEEP.replace("[0, 1]", "[0, 1, 2]");
    let s5 = Sweep::parse(&other, &path, false).unwrap();
    let c = tmp.path().join("c");
    sweep::init_out(&s5, &c).unwrap();
    let e = sweep::collect(&[a, c]).unwrap_err().to_string();
    assert!(e.contains("another sweep"), "{e}");
}
