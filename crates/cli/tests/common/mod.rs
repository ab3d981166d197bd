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

/// `filum` with the words of `line` (literal words only: split on spaces), then [`Cmd::arg`]
/// for each path, whatever it holds: `cmd("simulate --fiber polyester -o").arg(&out).run()`.
pub fn cmd(line: &str) -> Cmd {
    Cmd(line.split_whitespace().map(String::from).collect())
}

/// A command line being built by [`cmd`].
pub struct Cmd(Vec<String>);

impl Cmd {
    /// One more argument, taken whole.
    pub fn arg(mut self, a: &str) -> Cmd {
        self.0.push(a.to_string());
        self
    }

    /// Runs it.
    pub fn run(&self) -> Output {
        filum(&self.0.iter().map(String::as_str).collect::<Vec<_>>())
    }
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

/// The `name` of every object in the JSON array `list`.
pub fn names(list: &serde_json::Value) -> Vec<&str> {
    list.as_array()
        .expect("an array")
        .iter()
        .map(|x| x["name"].as_str().expect("a name"))
        .collect()
}

/// Asserts that the JSON object `v` has every one of `keys`, not null.
pub fn assert_keys(v: &serde_json::Value, keys: &[&str]) {
    for key in keys {
        assert!(!v[key].is_null(), "missing {key}: {v}");
    }
}

/// A bad-input failure: exit 2, the message on stderr, no panic, no JSON.
pub fn expect_input_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "stderr lacks {needle:?}: {err}");
    assert!(!err.contains("panicked"), "a panic: {err}");
    assert!(out.stdout.is_empty() || !String::from_utf8_lossy(&out.stdout).contains('{'));
}

/// Starts `filum ARGS -o DIR/out`, sends `signal` after `ms`, and returns its exit status,
/// stderr and what is left in DIR.
#[cfg(unix)]
pub fn interrupt(args: &[&str], signal: &str, ms: u64) -> (Option<i32>, String, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_filum"))
        .args(args)
        .arg("-o")
        .arg(dir.path().join("out"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(ms));
    assert!(std::process::Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let left = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        left,
    )
}
