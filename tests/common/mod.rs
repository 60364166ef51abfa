//! Running the `fairl` binary from the end-to-end tests.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs `fairl ARGS` from the repository root (so `configs/...` paths resolve).
pub fn fairl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fairl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

/// Runs `fairl ARGS`, asserts success and returns its standard output.
pub fn ok(args: &[&str]) -> String {
    let out = fairl(args);
    assert!(
        out.status.success(),
        "fairl {args:?} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs `fairl ARGS`, asserts failure and returns its standard error.
pub fn fails(args: &[&str]) -> String {
    let out = fairl(args);
    assert!(
        !out.status.success(),
        "fairl {args:?} should have failed:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A path as the `&str` an argument list takes.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}
