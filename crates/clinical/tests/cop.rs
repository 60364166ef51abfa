//! The clinical pipeline end to end through the library: simulated patients in, scores out. On a
//! coarse grid (20 x 20 x 8 = 3,200 states) and 1,000 iterations at a larger learning rate, so the
//! whole file runs in seconds.

use std::fs;
use std::path::{Path, PathBuf};

use fairl_clinical::analyze::{analyze, AnalyzeLog, QuietLog};
use fairl_clinical::{CopConfig, SimulateConfig};
use fairl_mdp::env::pose::Instruction;

/// The defaults with a coarse grid and a short training.
fn coarse(iterations: usize, learning_rate: f64) -> CopConfig {
    let set = [
        "grid.size=20".to_string(),
        format!("train.iterations={iterations}"),
        format!("train.learning_rate={learning_rate}"),
    ];
    CopConfig::parse("", Path::new("test"), &set).unwrap()
}

#[derive(Default)]
struct Collect(Vec<String>);
impl AnalyzeLog for Collect {
    fn warn(&mut self, message: &str) {
        self.0.push(message.to_string());
    }
}

#[test]
fn an_impaired_direction_scores_low_and_stimulation_raises_it() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = SimulateConfig {
        patients: 1,
        seed: 1,
        directions: 4,
        repeats: 3,
        impairments: vec![(Instruction::Left, 0.8)],
        ..Default::default()
    }
    .run(&tmp.path().join("data"))
    .unwrap();
    assert_eq!(sim.files.len(), 2);
    assert!(tmp.path().join("data/impairments.toml").is_file());
    let out = tmp.path().join("out");
    let a = analyze(&coarse(1000, 1e-4), &sim.files, &out, false, &mut QuietLog).unwrap();
    assert_eq!(a.states, 3200);
    let t = &a.table;
    print!("{}", t.to_markdown());
    let unimpaired = [
        Instruction::Forward,
        Instruction::Backward,
        Instruction::Right,
    ];
    let left_u = t.score("1u", Instruction::Left).unwrap();
    let left_s = t.score("1s", Instruction::Left).unwrap();
    for i in unimpaired {
        let u = t.score("1u", i).unwrap();
        assert!(
            left_u < u - 0.1,
            "1u: impaired left {left_u} should rank below {i} {u}"
        );
        assert!(u > 0.5, "1u: unimpaired {i} scores only {u}");
    }
    assert!(
        left_s > left_u + 0.2,
        "stimulation: left {left_u} -> {left_s}"
    );
    // Four directions: the diagonal columns stay empty; origin is scored.
    for s in ["1u", "1s"] {
        assert!(t.get(s, Instruction::ForwardLeft).is_none());
        assert!(t.score(s, Instruction::Origin).is_some());
    }
    // The outputs.
    let csv = fs::read_to_string(out.join("scores.csv")).unwrap();
    assert!(
        csv.starts_with("session,forward,backward,left,right,forward-left,"),
        "{csv}"
    );
    assert_eq!(csv.lines().nth(1).unwrap().split(',').nth(5), Some(""));
    for f in ["scores.md", "segments.csv", "analysis.json", "cop.toml"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    for s in ["1u", "1s"] {
        for kind in ["trajectory", "reward"] {
            let svg = fs::read_to_string(out.join(format!("plots/{s}-{kind}.svg"))).unwrap();
            assert!(
                svg.starts_with("<svg") && svg.len() > 5_000,
                "{s}-{kind}.svg"
            );
        }
        let run = out.join(format!("segments/{s}-left/run"));
        assert!(run.join("summary.json").is_file() && run.join("reward.csv").is_file());
        // Each segment's dataset is a valid dataset directory that `fairl evaluate` can use.
        let data = fairl_mdp::Dataset::read(&out.join(format!("segments/{s}-left/data"))).unwrap();
        assert_eq!(data.mdp.states(), 3200);
    }
    // Every segment ran from the same initial parameters for the same number of iterations.
    let configs: Vec<String> = a
        .segments
        .iter()
        .map(|r| {
            let text = fs::read_to_string(out.join(r.run.as_ref().unwrap()).join("config.toml"));
            let c: fairl_trainer::ExperimentConfig = toml::from_str(&text.unwrap()).unwrap();
            format!(
                "{} {} {:?}",
                c.train.seed,
                c.train.epochs,
                c.model.mlp().unwrap().hidden
            )
        })
        .collect();
    assert_eq!(configs.len(), 10);
    assert!(
        configs.iter().all(|c| c == "0 1000 [100, 50, 25]"),
        "{configs:?}"
    );
    // The output folder is not overwritten without `force`.
    let err = analyze(&coarse(1, 1e-4), &sim.files, &out, false, &mut QuietLog).unwrap_err();
    assert!(err.to_string().contains("--force"), "{err}");
}

/// A recording: `moves` steps of 1 cm to the right under `forward`, then `short` steps forward
/// under `left`, then a return under `origin`.
fn write_session(path: &Path, moves: usize, short: usize) {
    let mut text = String::from("time,x,y,instruction\n");
    let mut t = 0.0;
    let mut row = |x: f64, y: f64, label: &str| {
        text.push_str(&format!("{t},{x},{y},{label}\n"));
        t += 0.1;
    };
    for i in 0..moves {
        // A slight zig-zag so that the visited directions vary.
        row(i as f64, (i % 3) as f64 * 0.4, "forward");
    }
    let x = moves as f64;
    for j in 0..short {
        row(x, j as f64, "left");
    }
    for i in (0..moves).rev() {
        row(i as f64, ((i + 1) % 2) as f64 * 0.6, "origin");
    }
    fs::write(path, text).unwrap();
}

#[test]
fn a_short_segment_is_skipped_with_a_warning() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("7u.csv");
    write_session(&file, 19, 3);
    let mut log = Collect::default();
    let out = tmp.path().join("out");
    let a = analyze(&coarse(5, 1e-4), &[file], &out, false, &mut log).unwrap();
    assert_eq!(log.0, a.warnings);
    let warning = a
        .warnings
        .iter()
        .find(|w| w.contains("7u/left"))
        .unwrap_or_else(|| panic!("no warning about 7u/left in {:?}", a.warnings));
    assert!(
        warning.contains("7u.csv:") && warning.contains("skipped"),
        "{warning}"
    );
    let left = a
        .segments
        .iter()
        .find(|s| s.instruction == Instruction::Left)
        .unwrap();
    assert_eq!(left.status, "skipped");
    assert!(left.run.is_none());
    assert!(a.table.get("7u", Instruction::Left).is_some());
    assert_eq!(a.table.score("7u", Instruction::Left), None);
    let csv = fs::read_to_string(out.join("scores.csv")).unwrap();
    assert_eq!(
        csv.lines().nth(1).unwrap().split(',').nth(3),
        Some("NaN"),
        "{csv}"
    );
    assert!(out.join("segments/7u-forward/run/summary.json").is_file());
}

#[test]
fn a_session_without_movement_is_an_error_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let moving = tmp.path().join("1u.csv");
    write_session(&moving, 15, 12);
    let still = tmp.path().join("1s.csv");
    let rows: String = (0..50)
        .map(|i| format!("{},0.5,0.5,left\n", i as f64 * 0.01))
        .collect();
    fs::write(&still, format!("time,x,y,instruction\n{rows}")).unwrap();
    let out = tmp.path().join("out");
    let files: Vec<PathBuf> = vec![moving, still];
    let err = analyze(&coarse(5, 1e-4), &files, &out, false, &mut QuietLog)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("1s.csv") && err.contains("no movement"),
        "{err}"
    );
    assert!(err.contains("lines 2-51"), "{err}");
    assert!(!out.exists());
    // A bad row anywhere stops the analysis before any training, naming file and line.
    let bad = tmp.path().join("2u.csv");
    fs::write(&bad, "time,x,y,instruction\n0,0,0,left\n0.1,1,zero,left\n").unwrap();
    let err = analyze(
        &coarse(5, 1e-4),
        &[files[0].clone(), bad],
        &out,
        false,
        &mut QuietLog,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("2u.csv:3:") && err.contains("`y`"), "{err}");
    assert!(!out.exists());
}
