//! The Python package's own test suite (python/tests: the bindings bit for bit against
//! `filum eval`, sampling against pdf, the Mitsuba 3 plugin's furnace and its agreement with
//! filum's renderer), run from the workspace's test command when a Python with the package
//! installed is named by FILUM_PYTHON (`.ci/run` builds one); without it the test says what
//! to set and passes, since the default build needs nothing but Rust.

use std::path::Path;
use std::process::Command;

#[test]
fn python_package_test_suite() {
    let Some(python) = std::env::var_os("FILUM_PYTHON") else {
        eprintln!(
            "skipped: set FILUM_PYTHON to a Python with the filum package installed (README, \
             \"Python and Mitsuba 3\") to run python/tests"
        );
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new(&python)
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "python/tests",
        ])
        .current_dir(&root)
        .output()
        .unwrap_or_else(|e| panic!("FILUM_PYTHON={}: cannot run: {e}", python.to_string_lossy()));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "pytest failed:\n{text}");
    eprintln!("{}", text.lines().last().unwrap_or(""));
}
