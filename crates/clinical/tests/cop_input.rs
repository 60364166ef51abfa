//! The clinical pipeline's input side: reading and validating recordings, moves and segments,
//! scores, the table and the config. No training here (see `cop.rs`).

use std::fs;
use std::path::{Path, PathBuf};

use fairl_clinical::config::{Axis, CopConfig, InputConfig, PlateConfig};
use fairl_clinical::read::{read_file, read_recordings, Recording, Sample};
use fairl_clinical::score::{score, Cell, ScoreTable};
use fairl_clinical::segments::{moves, segments, smoothed, GridMap};
use fairl_mdp::env::pose::{Instruction, PoseMdp};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    fs::write(&path, text).unwrap();
    path
}

/// The error of reading `text` as `name`, which must mention `name:line` and `words`.
fn read_error(text: &str, line: Option<usize>, words: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "1u.csv", text);
    let err = read_file(&path, &InputConfig::default())
        .expect_err("the file is invalid")
        .to_string();
    let at = match line {
        Some(l) => format!("1u.csv:{l}:"),
        None => "1u.csv:".into(),
    };
    assert!(err.contains(&at), "`{err}` should name {at}");
    for w in words {
        assert!(err.contains(w), "`{err}` should mention `{w}`");
    }
}

#[test]
fn bad_input_is_an_error_naming_file_and_line() {
    let head = "time,x,y,instruction\n";
    read_error(
        "time,x,instruction\n0,1,left\n",
        Some(1),
        &["missing column `y`"],
    );
    read_error(
        &format!("{head}0,0,0,left\n0.1,abc,0,left\n"),
        Some(3),
        &["`x`", "not a number"],
    );
    read_error(
        &format!("{head}0,0,0,left\n0.1,NaN,0,left\n"),
        Some(3),
        &["`x`", "NaN"],
    );
    read_error(&format!("{head}0,0,inf,left\n"), Some(2), &["`y`", "inf"]);
    read_error(&format!("{head}0,0,,left\n"), Some(2), &["`y`", "empty"]);
    read_error(
        &format!("{head}0,0,0,left\n0.2,0,0,left\n0.1,0,0,left\n"),
        Some(4),
        &["time goes backwards", "line 3"],
    );
    read_error(
        &format!("{head}0,0,0,sideways\n"),
        Some(2),
        &["unknown instruction `sideways`"],
    );
    read_error(
        &format!("{head}0,0,0,left\n0.1,0,0\n"),
        Some(3),
        &["fields"],
    );
    read_error(head, None, &["no data rows"]);
    read_error("", Some(1), &["empty file"]);
}

#[test]
fn labels_aliases_sessions_and_axes() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "t,session,px,py,cue\n\
                0,A,1,2,Top Left\n\
                0.1,B,0,0,links\n\
                0.2,A,1,3,pause\n\
                0.3,B,0,1,\n\
                0.1,A,2,3,right backward\n";
    let path = write(tmp.path(), "both.csv", text);
    let mut input = InputConfig {
        time: "t".into(),
        x: "px".into(),
        y: "py".into(),
        instruction: "cue".into(),
        session: Some("session".into()),
        right: Axis::MinusY,
        forward: Axis::PlusX,
        ..Default::default()
    };
    input.aliases.insert("Links".into(), "left".into());
    input.aliases.insert("pause".into(), "none".into());
    // Session A's time goes back on line 6 even though session B lies in between.
    let err = read_file(&path, &input).unwrap_err().to_string();
    assert!(
        err.contains("both.csv:6:") && err.contains("session `A`"),
        "{err}"
    );
    let path = write(
        tmp.path(),
        "both.csv",
        &text.replace("0.1,A,2,3", "0.4,A,2,3"),
    );
    let recs = read_file(&path, &input).unwrap();
    assert_eq!(recs.len(), 2);
    let (a, b) = (&recs[0], &recs[1]);
    assert_eq!((a.session.as_str(), b.session.as_str()), ("A", "B"));
    let labels: Vec<_> = a.samples.iter().map(|s| s.label).collect();
    assert_eq!(
        labels,
        [
            Some(Instruction::ForwardLeft),
            None,
            Some(Instruction::BackwardRight)
        ]
    );
    assert_eq!(b.samples[0].label, Some(Instruction::Left));
    assert_eq!(b.samples[1].label, None);
    // right = -y, forward = +x.
    assert_eq!(a.samples[0].pos, [-2.0, 1.0]);
    assert_eq!(a.samples[2].line, 6);
    // The same session id in two files is refused.
    let other = write(
        tmp.path(),
        "again.csv",
        "t,session,px,py,cue\n0,A,0,0,left\n",
    );
    let err = read_recordings(&[path, other], &input)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("again.csv") && err.contains("both.csv"),
        "{err}"
    );
}

#[test]
fn plate_forces_give_the_centre_of_pressure() {
    let tmp = tempfile::tempdir().unwrap();
    // h = 0.1: x = (-h Fx - My) / Fz, y = (h Fy + Mx) / Fz.
    let text = "# exported by the plate\ntime,Fx,Fy,Fz,Mx,My,Mz,instruction\n\
                0,10,20,500,30,-40,0,forward\n0.1,0,0,0,0,0,0,forward\n";
    let path = write(tmp.path(), "p.csv", text);
    let input = InputConfig {
        skip_lines: 1,
        plate: Some(PlateConfig {
            height: 0.1,
            ..Default::default()
        }),
        ..Default::default()
    };
    let err = read_file(&path, &input).unwrap_err().to_string();
    assert!(err.contains("p.csv:4:") && err.contains("Fz"), "{err}");
    let path = write(
        tmp.path(),
        "p.csv",
        &text.replace("0.1,0,0,0,", "0.1,0,0,400,"),
    );
    let rec = &read_file(&path, &input).unwrap()[0];
    let [x, y] = rec.samples[0].pos;
    assert!((x - (-0.1 * 10.0 + 40.0) / 500.0).abs() < 1e-12);
    assert!((y - (0.1 * 20.0 + 30.0) / 500.0).abs() < 1e-12);
    assert_eq!(rec.samples[0].line, 3);
}

fn recording(points: &[[f64; 2]], label: Instruction) -> Recording {
    Recording {
        file: "r.csv".into(),
        session: "1u".into(),
        samples: points
            .iter()
            .enumerate()
            .map(|(i, &pos)| Sample {
                line: i + 2,
                time: i as f64 * 0.01,
                pos,
                label: Some(label),
            })
            .collect(),
    }
}

#[test]
fn a_diagonal_movement_has_diagonal_directions() {
    // Backward-right at 45 degrees in small steps: the cells form a staircase of right and
    // backward steps, but the COP's direction is backward-right throughout.
    let points: Vec<[f64; 2]> = (0..200)
        .map(|i| [i as f64 * 0.05, -(i as f64) * 0.05])
        .collect();
    let rec = recording(&points, Instruction::BackwardRight);
    let map = GridMap::fixed(20, [-0.5, 10.5, -10.5, 0.5]);
    let (mv, clamped) = moves(&rec, &smoothed(&rec, 0.0), &map);
    assert_eq!(clamped, 0);
    assert!(mv.len() >= 15, "{} moves", mv.len());
    assert!(
        mv.iter().all(|m| m.dir == 7),
        "{:?}",
        mv.iter().map(|m| m.dir).collect::<Vec<_>>()
    );
    let pose = PoseMdp::new(20).unwrap();
    let segs = segments(&rec, &mv, &pose);
    assert_eq!(segs.len(), 1);
    assert_eq!(segs[0].instruction, Instruction::BackwardRight);
    assert_eq!(segs[0].pairs(), mv.len() - 1);
    assert_eq!(segs[0].trajectories.len(), 1);
    // Every visited state has direction 7: the ideal reward is constant and the score undefined.
    let reward = vec![0.5f32; pose.states()];
    assert_eq!(
        score(
            &pose,
            &segs[0].visited,
            &reward,
            Instruction::BackwardRight,
            [0.0; 2]
        ),
        None
    );
    // A jump over several cells becomes a line of moves in the jump's direction.
    let rec = recording(&[[0.0, 0.0], [5.0, 0.0]], Instruction::Right);
    let (mv, _) = moves(
        &rec,
        &smoothed(&rec, 0.0),
        &GridMap::fixed(10, [-0.5, 9.5, -5.0, 5.0]),
    );
    assert_eq!(mv.len(), 5);
    assert!(mv.iter().all(|m| m.dir == 0));
    assert_eq!(mv.last().unwrap().cell, [5, 5]);
}

#[test]
fn scores_correlate_learned_and_ideal_rewards() {
    let pose = PoseMdp::new(10).unwrap();
    let centre = pose.grid_centre();
    let ideal: Vec<f32> = (0..pose.states())
        .map(|s| pose.ideal_reward(s, Instruction::Left, centre) as f32)
        .collect();
    let visited: Vec<u32> = (0..8).map(|d| pose.index(3, 4, d) as u32).collect();
    let s = score(&pose, &visited, &ideal, Instruction::Left, centre).unwrap();
    assert!((s - 1.0).abs() < 1e-6, "{s}");
    let flipped: Vec<f32> = ideal.iter().map(|r| -r).collect();
    let s = score(&pose, &visited, &flipped, Instruction::Left, centre).unwrap();
    assert!((s + 1.0).abs() < 1e-6, "{s}");
    // Origin: from (3, 4) the centre (4.5, 4.5) lies to the right.
    let right: Vec<f32> = (0..pose.states())
        .map(|s| pose.ideal_reward(s, Instruction::Right, centre) as f32)
        .collect();
    let s = score(&pose, &visited, &right, Instruction::Origin, centre).unwrap();
    assert!(s > 0.9, "{s}");
}

#[test]
fn the_table_has_the_layout_of_table_one() {
    let mut t = ScoreTable::default();
    t.set("2u", Instruction::Left, Cell::Score(0.25));
    t.set("1s", Instruction::Forward, Cell::Score(-0.5));
    t.set("1u", Instruction::Origin, Cell::Missing);
    t.add_session("10u");
    assert_eq!(t.sessions(), ["1u", "1s", "2u", "10u"]);
    let csv = t.to_csv();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "session,forward,backward,left,right,forward-left,forward-right,backward-left,backward-right,origin"
    );
    assert_eq!(lines[1], "1u,,,,,,,,,NaN");
    assert_eq!(lines[2], "1s,-0.5,,,,,,,,");
    assert_eq!(lines[3], "2u,,,0.25,,,,,,");
    assert_eq!(lines[4], "10u,,,,,,,,,");
    let md = t.to_markdown();
    assert!(md.contains("| 1s | -0.500 | | | | | | | | |"), "{md}");
    assert!(md.contains("| 1u | | | | | | | | | n/a |"), "{md}");
}

#[test]
fn the_shipped_config_is_the_defaults_and_bad_keys_are_refused() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/cop.toml");
    let config = CopConfig::load(&shipped, &[]).unwrap();
    assert_eq!(config, CopConfig::default());
    assert_eq!(config.grid.size, 100);
    assert_eq!(config.model.mlp().unwrap().hidden, [100, 50, 25]);
    assert_eq!(config.train.iterations, 10_000);
    let o = Path::new("cop.toml");
    let set = |kv: &str| CopConfig::parse("", o, &[kv.to_string()]);
    assert_eq!(set("grid.size=20").unwrap().grid.size, 20);
    for (bad, words) in [
        ("grid.sizes=20", "did you mean grid.size?"),
        ("grid.size=1", "grid.size"),
        ("grid.bounds=\"box\"", "grid.bounds"),
        ("grid.bounds=[1.0, 0.0, 0.0, 1.0]", "min < max"),
        ("grid.centre=\"middle\"", "grid.centre"),
        ("input.right=\"+y\"", "different COP axes"),
        ("input.aliases.foo=\"bar\"", "not an instruction"),
        ("train.iterations=0", "train.iterations"),
        ("train.learning_rate=-1", "learning_rate"),
        ("irl.backup=\"best\"", "irl.backup"),
    ] {
        let err = set(bad).expect_err(bad).to_string();
        assert!(
            err.contains(words),
            "--set {bad}: `{err}` should mention `{words}`"
        );
    }
    // Each segment's experiment: full batch, no validation split, the shared seed.
    let e = config.experiment(Path::new("/d")).unwrap();
    assert_eq!(e.train.batch_size, fairl_trainer::config::BatchSize::All);
    assert_eq!(e.train.epochs, 10_000);
    assert_eq!(e.train.validation_fraction, 0.0);
    assert_eq!(e.train.early_stopping.patience, 0);
    assert_eq!(e.irl.gamma, Some(0.9));
    assert_eq!(e.data.dir.as_deref(), Some(Path::new("/d")));
}

#[test]
fn the_model_section_is_fairl_trains_with_the_clinical_mlp_defaults() {
    let o = Path::new("cop.toml");
    // An MLP that names only its activation keeps the clinical layer sizes.
    let relu = CopConfig::parse("[model]\nactivation = \"relu\"\n", o, &[]).unwrap();
    let mlp = relu.model.mlp().unwrap();
    assert_eq!(mlp.hidden, [100, 50, 25]);
    assert_eq!(mlp.activation.name(), "relu");
    // The other families and their keys are those of `fairl train`, passed on to every segment.
    let gp = CopConfig::parse("[model]\nkind = \"gp\"\ninducing = 7\n", o, &[]).unwrap();
    let e = gp.experiment(Path::new("/d")).unwrap();
    assert_eq!(e.model, gp.model);
    let fairl_trainer::config::ModelConfig::Gp(g) = &e.model else {
        panic!("a GP: {:?}", e.model);
    };
    assert_eq!(g.inducing, 7);
    let switched = CopConfig::parse("", o, &["model.kind=linear".to_string()]).unwrap();
    assert_eq!(switched.model.kind().name(), "linear");
    let err = CopConfig::parse("[model]\ninducing = 7\n", o, &[])
        .unwrap_err()
        .to_string();
    assert!(err.contains("inducing") && err.contains("\"gp\""), "{err}");
}
