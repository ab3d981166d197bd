//! Names the build in `filum --version` and in what filum writes about its runs (a dataset's
//! manifest): the package version and the git commit the binary was built from, e.g.
//! `0.1.0 (git 3e94517c2a1f)`, so that a table set can be reproduced byte for byte by
//! checking out that commit. Where the source is not a git checkout (a source tarball) or
//! git is missing, the version alone. Written by hand: a crate for it (vergen) would bring a
//! dependency tree for twenty lines.
//!
//! The script runs again when the commit changes (a new commit, a checkout): it watches
//! `HEAD` and the branch it names. Local edits since that commit are not tracked (watching
//! every source file would rebuild the binary's crate on each edit), so the name says which
//! commit a build started from, not that its tree was clean.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    let s = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !s.trim().is_empty()).then(|| s.trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let version = env!("CARGO_PKG_VERSION");
    let name = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(rev) => {
            let mut watch = vec!["HEAD".to_string()];
            if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
                watch.push(branch);
            }
            watch.push("packed-refs".into());
            for w in watch {
                // A path that does not exist would make cargo run the script on every build.
                if let Some(p) = git(&["rev-parse", "--git-path", &w]).map(PathBuf::from) {
                    if p.exists() {
                        println!("cargo:rerun-if-changed={}", p.display());
                    }
                }
            }
            format!("{version} (git {rev})")
        }
        None => version.to_string(),
    };
    println!("cargo:rustc-env=FILUM_VERSION={name}");
}
