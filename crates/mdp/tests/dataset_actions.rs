//! Variable action sets (issue #34) in the dataset directory: transitions.csv may leave out
//! (state, action) pairs, which are then unavailable, and reading refuses, with file and line,
//! a state without actions that is not terminal, a terminal state that lists only some actions
//! and a demonstration step that takes an unavailable action.

mod common;

use common::{check_error, read_lines, write_lines, written};
use fairl_mdp::{Dataset, Demonstrations, Features, Mdp, MdpError, Step, Trajectory, Transitions};

/// Four states, three action indices. State 0: actions 0 and 1; state 1: action 2 alone;
/// state 2: action 1 alone; state 3: none (terminal).
fn road(steps: &[(u32, u32)], terminal: bool) -> Result<Dataset, MdpError> {
    let t = Transitions::from_fn(4, 3, |s, a, out| match (s, a) {
        (0, 0) => out.extend([(1, 0.75), (2, 0.25)]),
        (0, 1) | (2, 1) => out.push((2, 1.0)),
        (1, 2) => out.push((3, 1.0)),
        _ => {}
    })?;
    let mut mdp = Mdp::new(0.9, t)?;
    if terminal {
        mdp.set_terminal(vec![3])?;
    }
    let features = Features::new(vec!["x".into()], vec![0.0, 1.0, 2.0, 3.0])?;
    let steps = steps
        .iter()
        .map(|&(state, action)| Step {
            state,
            action,
            goal: None,
        })
        .collect();
    let demos = Demonstrations::new(vec![Trajectory { id: 0, steps }]);
    Dataset::new(mdp, features, demos, Some(vec![0.0, 1.0, 0.2, 5.0]), None)
}

fn valid() -> Dataset {
    road(&[(0, 0), (1, 2)], true).unwrap()
}

#[test]
fn missing_pairs_round_trip() {
    let data = valid();
    let (_tmp, dir) = written(&data);
    let lines = read_lines(&dir, "transitions.csv");
    assert_eq!(lines.len(), 1 + 5, "{lines:?}");
    assert!(!lines
        .iter()
        .any(|l| l.starts_with("0,2,") || l.starts_with("3,")));
    let back = Dataset::read(&dir).unwrap();
    assert_eq!(back, data);
    let t = &back.mdp.transitions;
    assert_eq!(t.actions_of(0).collect::<Vec<_>>(), [0, 1]);
    assert_eq!(t.action_count(3), 0);
    assert_eq!(back.summary().min_successors, 1);
    // The same rows in reverse order take the second (sorting) pass and give the same dataset.
    let mut reversed = lines.clone();
    reversed[1..].reverse();
    write_lines(&dir, "transitions.csv", &reversed);
    assert_eq!(Dataset::read(&dir).unwrap(), data);
}

#[test]
fn a_dataset_with_every_pair_reads_as_before() {
    // Dropping one pair of a gridworld makes that action unavailable and nothing else.
    let (_tmp, dir) = written(&common::small());
    let full = Dataset::read(&dir).unwrap();
    assert!(full.mdp.transitions.all_available());
    let mut lines = read_lines(&dir, "transitions.csv");
    lines.retain(|l| !l.starts_with("4,2,"));
    write_lines(&dir, "transitions.csv", &lines);
    let back = Dataset::read(&dir).unwrap();
    let t = &back.mdp.transitions;
    assert_eq!(t.unavailable_pairs(), 1);
    assert!(!t.available(4, 2) && t.available(4, 1) && t.available(5, 2));
    for (s, a) in [(0, 0), (4, 1), (8, 4)] {
        assert_eq!(t.successors(s, a), full.mdp.transitions.successors(s, a));
    }
}

#[test]
fn a_demonstration_of_an_unavailable_action_is_refused_with_its_line() {
    let (_tmp, dir) = written(&valid());
    let mut lines = read_lines(&dir, "demos.csv");
    lines[2] = "0,1,1,0".into();
    write_lines(&dir, "demos.csv", &lines);
    check_error(
        &dir,
        "demos.csv",
        Some(3),
        &[
            "trajectory 0 step 1",
            "action 0 is not available in state 1",
            "its actions are 2",
        ],
    );
    lines[2] = "0,1,3,0".into();
    write_lines(&dir, "demos.csv", &lines);
    check_error(
        &dir,
        "demos.csv",
        Some(3),
        &["not available in state 3", "state 3 has no action"],
    );
    // In memory too.
    let err = road(&[(0, 2)], true).unwrap_err().to_string();
    assert!(
        err.contains("action 2 is not available in state 0"),
        "{err}"
    );
}

#[test]
fn a_terminal_state_with_some_of_its_actions_is_refused_with_its_line() {
    let (_tmp, dir) = written(&valid());
    let mut lines = read_lines(&dir, "transitions.csv");
    // At the end, in order (the streaming pass): line 7.
    lines.push("3,1,3,1".into());
    write_lines(&dir, "transitions.csv", &lines);
    let words = ["state 3 is terminal", "lists 1 of the 3 actions", "or none"];
    check_error(&dir, "transitions.csv", Some(7), &words);
    // Out of order (the sorting pass): line 2.
    let last = lines.pop().unwrap();
    lines.insert(1, last);
    write_lines(&dir, "transitions.csv", &lines);
    check_error(&dir, "transitions.csv", Some(2), &words);
    // Every action of a terminal state, the format before variable action sets, is accepted.
    lines.remove(1);
    lines.extend((0..3).map(|a| format!("3,{a},3,1")));
    write_lines(&dir, "transitions.csv", &lines);
    let t = Dataset::read(&dir).unwrap().mdp.transitions;
    assert_eq!(t.action_count(3), 3);
}

#[test]
fn a_state_without_actions_must_be_terminal() {
    let (_tmp, dir) = written(&valid());
    let mut lines = read_lines(&dir, "mdp.toml");
    assert!(lines.iter().any(|l| l == "terminal = [3]"), "{lines:?}");
    lines.retain(|l| !l.starts_with("terminal"));
    write_lines(&dir, "mdp.toml", &lines);
    check_error(
        &dir,
        "transitions.csv",
        None,
        &["state 3 has no transitions", "mdp.toml's `terminal`"],
    );
    let err = road(&[(0, 0)], false).unwrap_err().to_string();
    assert!(
        err.contains("state 3 has no available action") && err.contains("`terminal`"),
        "{err}"
    );
}
