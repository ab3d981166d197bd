//! Helpers shared by the end-to-end tests of the `filum` binary.
#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs the binary.
pub fn filum(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_filum"))
        .args(args)
        .output()
        .expect("filum runs")
}

/// Its stdout as one JSON object (it must have succeeded).
pub fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "filum failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON object ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// A bad-input failure: exit 2, the message on stderr, no panic, no JSON.
pub fn expect_input_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "stderr lacks {needle:?}: {err}");
    assert!(!err.contains("panicked"), "a panic: {err}");
    assert!(out.stdout.is_empty() || !String::from_utf8_lossy(&out.stdout).contains('{'));
}
