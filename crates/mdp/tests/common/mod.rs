//! Helpers shared by the dataset tests: small generated datasets and file surgery.

// Each test crate compiles this module separately and uses only some of the helpers.
#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};

use fairl_mdp::env::gridworld::GridworldConfig;
use fairl_mdp::env::objectworld::{FeatureKind, ObjectworldConfig};
use fairl_mdp::{Dataset, MdpError};

pub fn small() -> Dataset {
    GridworldConfig {
        grid: 3,
        trajectories: 3,
        length: 4,
        ..Default::default()
    }
    .generate()
    .unwrap()
}

pub fn objectworld(kind: FeatureKind) -> Dataset {
    ObjectworldConfig {
        grid: 6,
        objects: 5,
        features: kind,
        ..Default::default()
    }
    .generate()
    .unwrap()
}

/// Writes `data` into a fresh temporary directory.
pub fn written(data: &Dataset) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("data");
    data.write(&dir).unwrap();
    (tmp, dir)
}

pub fn read_lines(dir: &Path, file: &str) -> Vec<String> {
    fs::read_to_string(dir.join(file))
        .unwrap()
        .lines()
        .map(String::from)
        .collect()
}

pub fn write_lines(dir: &Path, file: &str, lines: &[String]) {
    fs::write(dir.join(file), lines.join("\n") + "\n").unwrap();
}

/// Applies `edit` to the lines of `file` of a freshly written small dataset and reads it back,
/// expecting an error in `file` at `line` whose message contains every word of `words`.
pub fn expect_error(
    file: &str,
    line: Option<usize>,
    words: &[&str],
    edit: impl FnOnce(&mut Vec<String>),
) {
    let (_tmp, dir) = written(&small());
    let mut lines = read_lines(&dir, file);
    edit(&mut lines);
    write_lines(&dir, file, &lines);
    check_error(&dir, file, line, words);
}

pub fn check_error(dir: &Path, file: &str, line: Option<usize>, words: &[&str]) {
    match Dataset::read(dir) {
        Err(MdpError::Dataset {
            file: f,
            line: l,
            message,
        }) => {
            assert_eq!(f, dir.join(file), "wrong file for {message}");
            assert_eq!(l, line, "wrong line for {message}");
            for w in words {
                assert!(message.contains(w), "`{message}` lacks `{w}`");
            }
            // The Display form names the file too.
            let shown = MdpError::Dataset {
                file: f,
                line: l,
                message,
            }
            .to_string();
            assert!(shown.contains(file), "{shown}");
        }
        other => panic!("expected a dataset error in {file}, got {other:?}"),
    }
}
