//! `fairl cop simulate` then `fairl cop analyze` through the binary, as the README shows them.

mod common;
use common::{fails, ok, s};

use std::fs;

#[test]
fn simulate_then_analyze() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let printed = ok(&[
        "cop",
        "simulate",
        "--out",
        s(&data),
        "--patients",
        "1",
        "--directions",
        "4",
        "--impair",
        "right=0.9",
        "--stimulation",
        "0.5",
    ]);
    assert!(printed.contains("1u: right impaired at 0.90"), "{printed}");
    assert!(printed.contains("1s: right impaired at 0.45"), "{printed}");
    let (u, st) = (data.join("1u.csv"), data.join("1s.csv"));
    let head = fs::read_to_string(&u).unwrap();
    assert!(head.starts_with("time,x,y,instruction\n"));
    let out = tmp.path().join("out");
    let printed = ok(&[
        "cop",
        "analyze",
        "--config",
        "configs/cop.toml",
        "--out",
        s(&out),
        "--set",
        "grid.size=12",
        "--set",
        "train.iterations=20",
        "--quiet",
        s(&u),
        s(&st),
    ]);
    assert!(
        printed.contains("10 of 10 segments scored on 1152 states"),
        "{printed}"
    );
    assert!(
        printed.contains("| 1u |") && printed.contains("| 1s |"),
        "{printed}"
    );
    for f in [
        "scores.csv",
        "scores.md",
        "segments.csv",
        "plots/1u-trajectory.svg",
        "plots/1s-reward.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let md = fs::read_to_string(out.join("scores.md")).unwrap();
    assert!(printed.contains(&md), "the printed table is scores.md");
    // A segment's run directory is an ordinary run: `fairl evaluate` reads it.
    let eval = ok(&["evaluate", s(&out.join("segments/1u-forward/run"))]);
    assert!(eval.contains("states     1152"), "{eval}");
    // The same folder again needs --force.
    let err = fails(&[
        "cop",
        "analyze",
        "--out",
        s(&out),
        "--set",
        "grid.size=12",
        s(&u),
    ]);
    assert!(err.contains("--force"), "{err}");
}

#[test]
fn bad_input_fails_with_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("3u.csv");
    fs::write(
        &bad,
        "time,x,y,instruction\n0,0,0,forward\n0.1,0.2,0.1,diagonal\n",
    )
    .unwrap();
    let err = fails(&["cop", "analyze", "--out", s(&tmp.path().join("o")), s(&bad)]);
    assert!(
        err.contains("3u.csv:3:") && err.contains("unknown instruction `diagonal`"),
        "{err}"
    );
    let err = fails(&["cop", "analyze", "--set", "grid.bogus=1", s(&bad)]);
    assert!(err.contains("bogus"), "{err}");
    let err = fails(&[
        "cop",
        "simulate",
        "--out",
        s(tmp.path()),
        "--directions",
        "5",
    ]);
    assert!(err.contains("directions = 5"), "{err}");
    let err = fails(&[
        "cop",
        "simulate",
        "--out",
        s(tmp.path()),
        "--impair",
        "up-ish=0.5",
    ]);
    assert!(err.contains("unknown instruction"), "{err}");
    assert!(!tmp.path().join("o").exists());
}
