//! Destinations (issue #34): `demos.csv` may carry a `goal` column, the trajectory's destination,
//! and `heldout.csv` holds trips kept out of training. Reading refuses, with file and line, a goal
//! that changes within a trajectory, a step taken in the trajectory's own goal and a goal out of
//! range; a dataset without the column reads and writes exactly as before.

mod common;

use std::path::Path;

use common::{read_lines, write_lines, written};
use fairl_mdp::{Dataset, Demonstrations, Features, Mdp, MdpError, Step, Trajectory, Transitions};

/// Expects `result` to be a dataset error in `dir/file` at `line` whose message has `words`.
fn expect<T: std::fmt::Debug>(
    result: Result<T, MdpError>,
    dir: &Path,
    file: &str,
    line: Option<usize>,
    words: &str,
) {
    match result {
        Err(MdpError::Dataset {
            file: f,
            line: l,
            message,
        }) => {
            assert_eq!(f, dir.join(file), "wrong file for {message}");
            assert_eq!(l, line, "wrong line for {message}");
            assert!(message.contains(words), "`{message}` lacks `{words}`");
        }
        other => panic!("expected a dataset error in {file}, got {other:?}"),
    }
}

/// A line of four states 0 - 1 - 2 - 3, action 0 to the left and 1 to the right; two trips with
/// destinations 3 and 0.
fn line() -> Dataset {
    let t = Transitions::from_fn(4, 2, |s, a, out| {
        let next = if a == 0 {
            s.saturating_sub(1)
        } else {
            (s + 1).min(3)
        };
        out.push((next as u32, 1.0));
    })
    .unwrap();
    let mdp = Mdp::new(0.9, t).unwrap();
    let features = Features::new(vec!["x".into()], vec![0.0, 1.0, 2.0, 3.0]).unwrap();
    let trip = |id, states: &[u32], action, goal| Trajectory {
        id,
        steps: states
            .iter()
            .map(|&state| Step {
                state,
                action,
                goal: Some(goal),
            })
            .collect(),
    };
    let demos = Demonstrations::new(vec![trip(0, &[0, 1, 2], 1, 3), trip(1, &[2, 1], 0, 0)]);
    Dataset::new(mdp, features, demos, None, None).unwrap()
}

#[test]
fn goals_round_trip_and_list() {
    let data = line();
    assert!(data.demos.has_goals());
    assert_eq!(data.demos.goals(), [0, 3]);
    let (_tmp, dir) = written(&data);
    let lines = read_lines(&dir, "demos.csv");
    assert_eq!(lines[0], "trajectory,step,state,action,goal");
    assert_eq!(lines[1], "0,0,0,1,3");
    assert_eq!(Dataset::read(&dir).unwrap(), data);
}

#[test]
fn a_dataset_without_goals_keeps_its_format() {
    let mut data = line();
    for step in data
        .demos
        .trajectories
        .iter_mut()
        .flat_map(|t| &mut t.steps)
    {
        step.goal = None;
    }
    assert!(!data.demos.has_goals());
    assert!(data.demos.goals().is_empty());
    let (_tmp, dir) = written(&data);
    assert_eq!(
        read_lines(&dir, "demos.csv")[0],
        "trajectory,step,state,action"
    );
    assert_eq!(Dataset::read(&dir).unwrap(), data);
}

#[test]
fn bad_goals_name_file_and_line() {
    let (_tmp, dir) = written(&line());
    let lines = read_lines(&dir, "demos.csv");
    let with = |row: usize, text: &str| {
        let mut l = lines.clone();
        l[row] = text.into();
        write_lines(&dir, "demos.csv", &l);
        Dataset::read(&dir)
    };
    expect(
        with(2, "0,1,1,1,2"),
        &dir,
        "demos.csv",
        Some(3),
        "differs from the goal 3",
    );
    expect(
        with(3, "0,2,3,1,3"),
        &dir,
        "demos.csv",
        Some(4),
        "is the trajectory's goal",
    );
    expect(with(1, "0,0,0,1,9"), &dir, "demos.csv", Some(2), "goal");
    write_lines(&dir, "demos.csv", &lines);
    assert!(Dataset::read(&dir).is_ok());
}

#[test]
fn validate_refuses_what_read_refuses() {
    let with_goals = |t: usize, goal: Option<u32>| {
        let mut data = line();
        for step in &mut data.demos.trajectories[t].steps {
            step.goal = goal;
        }
        data.validate().unwrap_err().to_string()
    };
    assert!(with_goals(1, None).contains("every"));
    assert!(with_goals(0, Some(2)).contains("absorbing"));
    assert!(with_goals(0, Some(7)).contains("out of range"));
    let mut data = line();
    data.demos.trajectories[0].steps[1].goal = Some(0);
    let message = data.validate().unwrap_err().to_string();
    assert!(message.contains("different goals"), "{message}");
}

#[test]
fn heldout_trips_read_against_the_mdp() {
    let data = line();
    let (_tmp, dir) = written(&data);
    assert_eq!(data.read_heldout(&dir).unwrap(), None);
    let heldout = Demonstrations::new(vec![data.demos.trajectories[1].clone()]);
    Dataset::write_heldout(&dir, &heldout).unwrap();
    assert_eq!(data.read_heldout(&dir).unwrap(), Some(heldout));
    write_lines(
        &dir,
        "heldout.csv",
        &["trajectory,step,state,action".into(), "0,0,1,0".into()],
    );
    expect(
        data.read_heldout(&dir),
        &dir,
        "heldout.csv",
        Some(1),
        "no `goal` column",
    );
    write_lines(
        &dir,
        "heldout.csv",
        &[
            "trajectory,step,state,action,goal".into(),
            "0,0,1,5,0".into(),
        ],
    );
    expect(
        data.read_heldout(&dir),
        &dir,
        "heldout.csv",
        Some(2),
        "action",
    );
}
