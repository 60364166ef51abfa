//! The dataset directory: every kind of malformed input gives an error naming file, line and
//! problem, and no input makes the reader panic.

mod common;

use std::fs;

use common::{check_error, expect_error, objectworld, read_lines, small, write_lines, written};
use fairl_mdp::env::objectworld::FeatureKind;
use fairl_mdp::{Dataset, MdpError};

#[test]
fn bad_row_sum() {
    // Line 2 is the first row of state 0 action 0.
    expect_error(
        "transitions.csv",
        Some(2),
        &["state 0 action 0", "sum to", "expected 1"],
        |l| {
            let f: Vec<&str> = l[2].split(',').collect();
            l[2] = format!("{},{},{},0.9", f[0], f[1], f[2]);
        },
    );
}

#[test]
fn bad_row_sum_in_unsorted_file() {
    expect_error(
        "transitions.csv",
        Some(2),
        &["state 0 action 0", "sum to 0.5"],
        |l| {
            l.truncate(1);
            let lines: Vec<String> = (0..9)
                .flat_map(|s| {
                    (0..5)
                        .map(move |a| format!("{s},{a},{s},{}", if s + a == 0 { 0.5 } else { 1.0 }))
                })
                .rev()
                .collect();
            l.push(lines[44].clone());
            l.extend(lines[..44].iter().cloned());
        },
    );
}

#[test]
fn out_of_range_indices() {
    expect_error(
        "transitions.csv",
        Some(3),
        &["next_state 99", "out of range", "states = 9"],
        |l| {
            let f: Vec<&str> = l[2].split(',').collect();
            l[2] = format!("{},{},99,{}", f[0], f[1], f[3]);
        },
    );
    expect_error(
        "transitions.csv",
        Some(2),
        &["action 5", "out of range"],
        |l| {
            let f: Vec<&str> = l[1].split(',').collect();
            l[1] = format!("{},5,{},{}", f[0], f[2], f[3]);
        },
    );
    expect_error("demos.csv", Some(4), &["state 9", "out of range"], |l| {
        l[3] = "0,2,9,0".into()
    });
    expect_error("reward.csv", Some(2), &["state 12", "out of range"], |l| {
        l[1] = "12,1".into()
    });
}

#[test]
fn non_finite_and_non_numeric_values() {
    expect_error(
        "features.csv",
        Some(3),
        &["NaN", "not a finite number"],
        |l| {
            let cols = l[2].split(',').count();
            l[2] = std::iter::once("NaN".to_string())
                .chain((1..cols).map(|_| "0".into()))
                .collect::<Vec<_>>()
                .join(",");
        },
    );
    expect_error("reward.csv", Some(5), &["inf", "not a finite"], |l| {
        l[4] = "3,inf".into()
    });
    expect_error(
        "transitions.csv",
        Some(2),
        &["prob", "abc", "not a number"],
        |l| {
            let f: Vec<&str> = l[1].split(',').collect();
            l[1] = format!("{},{},{},abc", f[0], f[1], f[2]);
        },
    );
    expect_error(
        "demos.csv",
        Some(2),
        &["step", "-1", "non-negative integer"],
        |l| l[1] = "0,-1,0,0".into(),
    );
    expect_error("transitions.csv", Some(2), &["negative probability"], |l| {
        let f: Vec<&str> = l[1].split(',').collect();
        l[1] = format!("{},{},{},-0.1", f[0], f[1], f[2]);
    });
}

#[test]
fn missing_and_unexpected_columns() {
    expect_error("demos.csv", Some(1), &["missing column `action`"], |l| {
        for line in l.iter_mut() {
            *line = line.rsplit_once(',').unwrap().0.to_string();
        }
    });
    expect_error(
        "transitions.csv",
        Some(1),
        &["unexpected column `p`"],
        |l| l[0] = "state,action,next_state,p".into(),
    );
    expect_error("reward.csv", Some(1), &["duplicate column `state`"], |l| {
        l[0] = "state,state".into()
    });
    expect_error("demos.csv", Some(3), &["expected 4 fields, found 3"], |l| {
        l[2] = "0,1,2".into()
    });
}

#[test]
fn missing_files() {
    for file in ["mdp.toml", "features.csv", "transitions.csv", "demos.csv"] {
        let (_tmp, dir) = written(&small());
        fs::remove_file(dir.join(file)).unwrap();
        check_error(&dir, file, None, &["missing"]);
    }
    // Optional files may be absent.
    let (_tmp, dir) = written(&small());
    fs::remove_file(dir.join("reward.csv")).unwrap();
    assert_eq!(Dataset::read(&dir).unwrap().reward, None);
}

#[test]
fn empty_files() {
    expect_error("demos.csv", None, &["empty demonstrations"], |l| {
        l.truncate(1)
    });
    expect_error(
        "transitions.csv",
        None,
        &["state 0 has no transitions", "`terminal`"],
        |l| l.truncate(1),
    );
    let (_tmp, dir) = written(&small());
    fs::write(dir.join("demos.csv"), "").unwrap();
    check_error(&dir, "demos.csv", Some(1), &["empty file"]);
}

#[test]
fn feature_rows_must_match_states() {
    expect_error(
        "features.csv",
        None,
        &["8 feature rows", "expected 9"],
        |l| {
            l.pop();
        },
    );
    expect_error(
        "features.csv",
        Some(11),
        &["more feature rows than states"],
        |l| {
            l.push(l[1].clone());
        },
    );
    expect_error(
        "features.csv",
        Some(1),
        &["duplicate feature name `x_0`"],
        |l| {
            l[0] = l[0].replace("x_1", "x_0");
        },
    );
}

#[test]
fn missing_pairs_and_duplicates() {
    // A missing pair is an unavailable action (tests/dataset_actions.rs); a state without any
    // pair must be terminal. State 4 is in the middle, state 8 the last.
    expect_error(
        "transitions.csv",
        None,
        &["state 4 has no transitions", "`terminal`"],
        |l| {
            l.retain(|line| !line.starts_with("4,"));
        },
    );
    expect_error(
        "transitions.csv",
        None,
        &["state 8 has no transitions", "`terminal`"],
        |l| {
            l.retain(|line| !line.starts_with("8,"));
        },
    );
    expect_error(
        "transitions.csv",
        Some(3),
        &["duplicate next_state", "also on line 2"],
        |l| {
            l.insert(2, l[1].clone());
        },
    );
    expect_error(
        "reward.csv",
        Some(3),
        &["duplicate reward for state 0", "line 2"],
        |l| {
            l[2] = l[1].clone();
        },
    );
    expect_error("reward.csv", None, &["no reward for state 8"], |l| {
        l.pop();
    });
}

#[test]
fn demo_step_sequences() {
    // Three trajectories of 4 steps: lines 2-5, 6-9, 10-13.
    expect_error(
        "demos.csv",
        Some(4),
        &["trajectory 0", "step 3 follows step 1", "expected 2"],
        |l| {
            l.remove(3);
        },
    );
    expect_error(
        "demos.csv",
        Some(6),
        &["trajectory 1 starts with step 1", "expected 0"],
        |l| {
            l.remove(5);
        },
    );
    expect_error(
        "demos.csv",
        Some(10),
        &["trajectory 0 appears again"],
        |l| {
            for line in &mut l[9..] {
                *line = line.replacen("2,", "0,", 1);
            }
        },
    );
}

#[test]
fn bad_mdp_toml() {
    let edit = |text: &str, line: Option<usize>, words: &[&str]| {
        let (_tmp, dir) = written(&small());
        fs::write(dir.join("mdp.toml"), text).unwrap();
        check_error(&dir, "mdp.toml", line, words);
    };
    edit(
        "states = 9\nactions = 5\ngamma = 1.0\n",
        Some(3),
        &["gamma", "[0, 1)"],
    );
    edit(
        "states = 0\nactions = 5\ngamma = 0.9\n",
        Some(1),
        &["states"],
    );
    edit(
        "states = 9\nactions = 0\ngamma = 0.9\n",
        Some(2),
        &["actions"],
    );
    edit(
        "states = 9\nactions = 5\ngamma = 0.9\ncolour = 1\n",
        Some(4),
        &["colour"],
    );
    edit("states = 9\nactions = 5\n", None, &["gamma"]);
    edit(
        "states = 9\nactions = 5\ngamma = 0.9\ngrid = [2, 2]\n",
        Some(4),
        &["grid"],
    );
    edit(
        "states = \"nine\"\nactions = 5\ngamma = 0.9\n",
        Some(1),
        &[],
    );
    // A different number of states is caught by the feature rows.
    let (_tmp, dir) = written(&small());
    fs::write(
        dir.join("mdp.toml"),
        "states = 10\nactions = 5\ngamma = 0.9\n",
    )
    .unwrap();
    check_error(
        &dir,
        "features.csv",
        None,
        &["9 feature rows", "expected 10"],
    );
}

#[test]
fn objects_must_fit_the_grid() {
    let (_tmp, dir) = written(&objectworld(FeatureKind::Continuous));
    let mut lines = read_lines(&dir, "objects.csv");
    lines[2] = "6,0,0,1".into();
    write_lines(&dir, "objects.csv", &lines);
    check_error(&dir, "objects.csv", Some(3), &["x 6", "out of range"]);
}

#[test]
fn garbage_never_panics() {
    let (_tmp, dir) = written(&small());
    let originals: Vec<(String, Vec<u8>)> = [
        "features.csv",
        "transitions.csv",
        "demos.csv",
        "reward.csv",
        "mdp.toml",
    ]
    .iter()
    .map(|f| (f.to_string(), fs::read(dir.join(f)).unwrap()))
    .collect();
    let mut seed = 12345u64;
    for round in 0..200 {
        let (name, bytes) = &originals[round % originals.len()];
        let mut bytes = bytes.clone();
        for _ in 0..3 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let at = (seed >> 33) as usize % bytes.len();
            let junk = [b',', b'\n', b'"', b'9', b'-', b'x', 0xff, b' ', b'.', b'e'];
            bytes[at] = junk[(seed >> 20) as usize % junk.len()];
        }
        fs::write(dir.join(name), &bytes).unwrap();
        // Any outcome but a panic is fine; errors must be dataset errors.
        if let Err(e) = Dataset::read(&dir) {
            assert!(matches!(e, MdpError::Dataset { .. }), "{e}");
        }
        fs::write(dir.join(name), &originals[round % originals.len()].1).unwrap();
    }
}

#[test]
fn a_missing_dataset_directory_is_named_as_such() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("other-ow");
    let e = Dataset::read(&missing).unwrap_err().to_string();
    assert!(
        e.contains("other-ow") && e.contains("no such directory"),
        "{e}"
    );
    assert!(!e.contains("mdp.toml"), "{e}");
    let file = tmp.path().join("a-file");
    fs::write(&file, "x").unwrap();
    let e = Dataset::read(&file).unwrap_err().to_string();
    assert!(e.contains("not a directory"), "{e}");
}

/// Written files get the mode the umask gives, like any file the process creates, not the 0600
/// of the temporary file they are written through.
#[cfg(unix)]
#[test]
fn written_files_get_the_mode_of_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let plain = tmp.path().join("plain");
    fs::write(&plain, "x").unwrap();
    let atomic = tmp.path().join("atomic");
    fairl_mdp::io::write_atomic(&atomic, b"x").unwrap();
    let mode = |p: &std::path::Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(
        mode(&atomic),
        mode(&plain),
        "write_atomic against fs::write"
    );
}
