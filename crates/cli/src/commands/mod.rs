//! One module per subcommand, plus the helpers they share.

pub mod bench;
pub mod check;
pub mod compare;
pub mod demo;
pub mod dos;
pub mod eval;
pub mod export;
pub mod fibers;
pub mod fit;
pub mod info;
pub mod merge;
pub mod render;
pub mod render_compare;
pub mod report;
pub mod sample;
pub mod scenes;
pub mod sh;
pub mod simulate;
pub mod slice;
pub mod tabulate;

use filum_core::{Error, Result};
use std::path::Path;

/// Prints a command's typed report as one JSON object on stdout.
pub fn print_report<T: serde::Serialize>(r: &T) {
    println!(
        "{}",
        serde_json::to_string_pretty(r).expect("a report serialises")
    );
}

/// Bytes of a file on disk.
pub fn file_bytes(path: &Path) -> Result<u64> {
    Ok(std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len())
}

/// Parses "a,b,c" into three numbers (one number is repeated).
pub fn parse_rgb(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("{t:?} is not a number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    match v.as_slice() {
        [x] => Ok([*x; 3]),
        [r, g, b] => Ok([*r, *g, *b]),
        _ => Err(format!(
            "expected one value or three (r,g,b), got {}",
            v.len()
        )),
    }
}

/// Checks an incoming direction given in degrees.
pub fn incoming_dir(theta_deg: f64, phi_deg: f64) -> Result<filum_core::Dir> {
    if !(0.0..=180.0).contains(&theta_deg) {
        return Err(Error::input(format!(
            "--theta-i {theta_deg}: must be in [0, 180] degrees"
        )));
    }
    if !phi_deg.is_finite() {
        return Err(Error::input(format!(
            "--phi-i {phi_deg}: must be a finite angle in degrees"
        )));
    }
    Ok(filum_core::Dir::from_degrees(theta_deg, phi_deg))
}

/// Refuses an output that cannot be written before long work, not after it: its folder must
/// exist and take a new file, and it must not be a folder itself.
pub fn check_output(path: &std::path::Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::input(format!(
            "-o {}: is a folder; give a file name",
            path.display()
        )));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::input(format!(
            "-o {}: the folder {} does not exist",
            path.display(),
            dir.display()
        )));
    }
    tempfile::Builder::new()
        .prefix(".filum-probe-")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| Error::io(dir, e))
}

/// A library error whose message starts with a parameter name (`eta = 0.9: ...`), retold with
/// the command's flag for it (`--eta 0.9: ...`); other errors pass unchanged.
pub fn flag_error(e: filum_core::Error, flags: &[(&str, &str)]) -> filum_core::Error {
    if let filum_core::Error::Input(msg) = &e {
        for (param, flag) in flags {
            if let Some(rest) = msg.strip_prefix(&format!("{param} = ")) {
                return filum_core::Error::input(format!("{flag} {rest}"));
            }
        }
    }
    e
}

/// Refuses, before any work, an output that names one of the command's inputs (directly,
/// through a link or another spelling) or another of its outputs: writing it would destroy the
/// input or the other output.
pub fn refuse_clobber(
    inputs: &[&std::path::Path],
    outputs: &[(&str, &std::path::Path)],
) -> Result<()> {
    let key = |p: &std::path::Path| std::fs::canonicalize(p).ok();
    for (k, (flag, out)) in outputs.iter().enumerate() {
        let Some(o) = key(out) else { continue };
        if let Some(i) = inputs.iter().find(|i| key(i).as_ref() == Some(&o)) {
            return Err(Error::input(format!(
                "{flag} {}: is the input {}; writing it would destroy the input, choose another name",
                out.display(),
                i.display()
            )));
        }
        if let Some((f2, _)) = outputs[..k]
            .iter()
            .find(|(_, p)| key(p).as_ref() == Some(&o))
        {
            return Err(Error::input(format!(
                "{flag} {}: is also the {f2} output; choose two names",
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

/// Refuses, before the work, a command whose estimated memory exceeds what the machine has:
/// the message names the figure, the machine's, and the flag that lowers it (`hint`).
pub fn check_memory(bytes: u128, what: &str, hint: &str) -> Result<()> {
    let avail = memory_available().unwrap_or(u128::MAX);
    if bytes > avail {
        return Err(Error::input(format!(
            "{what} needs about {:.1} GB of memory, and this machine has {:.1} GB available: {hint}",
            bytes as f64 / 1e9,
            avail as f64 / 1e9
        )));
    }
    Ok(())
}

/// Checks `--edge-deg`: the width of the band of outgoing cells near the fiber axis where
/// `edge_nrmse` is measured, in (0, 90] degrees.
pub fn check_edge_deg(v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= 90.0 {
        Ok(())
    } else {
        Err(Error::input(format!(
            "--edge-deg {v}: the edge band must be in (0, 90] degrees"
        )))
    }
}

/// An optional error figure for text output: the value, or why there is none (an edge band
/// with no cell of the grid, or no energy of the reference, has no `edge_nrmse`).
pub fn show_band(v: Option<f64>) -> String {
    v.map_or_else(
        || "n/a (no reference energy in the band)".into(),
        |x| format!("{x:.4}"),
    )
}
