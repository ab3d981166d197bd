//! Checks made before long work on where its results go and what it will cost: an output that
//! cannot be written, one that would overwrite an input, a job larger than the machine's
//! memory. Run first, they turn an hour of wasted work into an immediate message.
//!
//! Messages start with the parameter they are about (`output = PATH: ...`), so that a front
//! end can retell them with its own name for it (the CLI's `-o PATH: ...`).

use crate::{Error, Result};
use std::path::Path;

/// Bytes of a file on disk.
pub fn file_bytes(path: &Path) -> Result<u64> {
    Ok(std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len())
}

/// Refuses an output file that cannot be written: its folder must exist and take a new file,
/// and it must not be a folder itself. `param` names it in the message.
pub fn check_file(param: &str, path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::input(format!(
            "{param} = {}: is a folder; give a file name",
            path.display()
        )));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::input(format!(
            "{param} = {}: the folder {} does not exist",
            path.display(),
            dir.display()
        )));
    }
    // A probe file, not a permission check: ACLs, read-only mounts and quotas all show here.
    tempfile::Builder::new()
        .prefix(".filum-probe-")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| Error::io(dir, e))
}

/// Refuses an output folder that is a file, or that already holds the file `marker` (the
/// manifest of an earlier run, which the job would overwrite); `what` says what the job writes.
pub fn check_new_folder(param: &str, dir: &Path, marker: &str, what: &str) -> Result<()> {
    if dir.is_file() {
        return Err(Error::input(format!(
            "{param} = {}: is a file; {what} is a folder",
            dir.display()
        )));
    }
    if dir.join(marker).exists() {
        return Err(Error::input(format!(
            "{param} = {}: already holds {what} ({marker}); choose another folder or remove it",
            dir.display()
        )));
    }
    Ok(())
}

/// Refuses an output that names one of the inputs (directly, through a link or another
/// spelling) or another output: writing it would destroy the input or the other output.
/// Outputs are `(parameter, path)`.
pub fn refuse_clobber(inputs: &[&Path], outputs: &[(&str, &Path)]) -> Result<()> {
    let key = |p: &Path| std::fs::canonicalize(p).ok();
    for (k, (param, out)) in outputs.iter().enumerate() {
        let Some(o) = key(out) else { continue };
        if let Some(i) = inputs.iter().find(|i| key(i).as_ref() == Some(&o)) {
            return Err(Error::input(format!(
                "{param} = {}: is the input {}; writing it would destroy the input, choose another name",
                out.display(),
                i.display()
            )));
        }
        if let Some((p2, _)) = outputs[..k]
            .iter()
            .find(|(_, p)| key(p).as_ref() == Some(&o))
        {
            return Err(Error::input(format!(
                "{param} = {}: is also the {p2} output; choose two names",
                out.display()
            )));
        }
    }
    Ok(())
}

/// Memory the system can still give (Linux `MemAvailable`), if it says.
pub fn memory_available() -> Option<u128> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses a job whose estimated memory exceeds what the machine has: the message names the
/// job (`what`), both figures, and what lowers the need (`hint`).
pub fn check_memory(bytes: u128, what: &str, hint: &str) -> Result<()> {
    let avail = memory_available().unwrap_or(u128::MAX);
    if bytes > avail {
        return Err(Error::input(format!(
            "{what} needs about {} of memory, and this machine has {} available: {hint}",
            gigabytes(bytes),
            gigabytes(avail)
        )));
    }
    Ok(())
}

/// A byte count in GB, one decimal; past a million GB in powers of ten (a mistyped
/// resolution asks for 1.5e18 GB, which 19 digits only hide).
fn gigabytes(bytes: u128) -> String {
    let gb = bytes as f64 / 1e9;
    if gb < 1e6 {
        format!("{gb:.1} GB")
    } else {
        format!("{gb:.1e} GB")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_is_told_in_readable_gigabytes() {
        assert_eq!(gigabytes(3_140_000_000), "3.1 GB");
        assert_eq!(gigabytes(999_000_000_000_000), "999000.0 GB");
        assert_eq!(
            gigabytes(1_511_654_400_002_488_320_000_000_000),
            "1.5e18 GB"
        );
    }

    #[test]
    fn outputs_that_cannot_be_written_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = check_file("output", dir.path()).unwrap_err().to_string();
        assert!(
            e.starts_with("output = ") && e.contains("is a folder"),
            "{e}"
        );
        let missing = dir.path().join("no/such/t.filum");
        let e = check_file("output", &missing).unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");
        check_file("output", &dir.path().join("t.filum")).unwrap();
    }

    #[test]
    fn an_output_naming_an_input_or_another_output_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a");
        std::fs::write(&a, b"x").unwrap();
        let spelled = dir.path().join(".").join("a");
        let e = refuse_clobber(&[&a], &[("output", &spelled)]).unwrap_err();
        assert!(e.to_string().contains("is the input"), "{e}");
        let e = refuse_clobber(&[], &[("output", &a), ("plot", &spelled)]).unwrap_err();
        assert!(e.to_string().contains("is also the output output"), "{e}");
        refuse_clobber(&[&a], &[("output", &dir.path().join("b"))]).unwrap();
    }

    #[test]
    fn a_folder_with_an_earlier_run_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        check_new_folder("output", dir.path(), "manifest.json", "a sweep").unwrap();
        std::fs::write(dir.path().join("manifest.json"), b"{}").unwrap();
        let e = check_new_folder("output", dir.path(), "manifest.json", "a sweep").unwrap_err();
        assert!(e.to_string().contains("already holds a sweep"), "{e}");
    }

    #[test]
    fn a_job_beyond_memory_is_refused_with_both_figures() {
        if memory_available().is_none() {
            return; // no /proc/meminfo: nothing to refuse against
        }
        let e = check_memory(u128::MAX / 2, "a test", "ask for less").unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("a test needs about") && m.ends_with("ask for less"),
            "{m}"
        );
        check_memory(1, "a test", "").unwrap();
    }
}
