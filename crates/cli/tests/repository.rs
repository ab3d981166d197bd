//! The repository stands on its own: no file refers to documents outside it (a user of the
//! repository has only what it holds).

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        let name = e.file_name();
        let name = name.to_string_lossy();
        if name == "target" || name == ".git" || name.starts_with("filum-demo") {
            continue;
        }
        if p.is_dir() {
            files(&p, out);
        } else if ["rs", "md", "toml", "py", "pyi", "sh", "html"]
            .iter()
            .any(|x| p.extension().is_some_and(|e| e == *x))
            || name == "run"
        {
            out.push(p);
        }
    }
}

#[test]
fn no_file_points_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut all = Vec::new();
    files(&root, &mut all);
    assert!(
        all.len() > 50,
        "only {} files found under {}",
        all.len(),
        root.display()
    );
    // Spelled in pieces so that this file does not match itself.
    let outside = [
        format!("{}/{}", "..", "shared"),
        format!("{}{}", "shared/", "CONVENTIONS"),
        format!("{}{}", "CONVENTIONS", ".md"),
        format!("{}{}", "BACKGROUND", ".md"),
        format!("{}{}", "DEPENDENCIES", ".md"),
    ];
    let mut bad = Vec::new();
    for f in &all {
        let Ok(text) = std::fs::read_to_string(f) else {
            continue;
        };
        for (n, line) in text.lines().enumerate() {
            if outside.iter().any(|o| line.contains(o.as_str())) {
                bad.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "references outside the repository:\n{}",
        bad.join("\n")
    );
}
