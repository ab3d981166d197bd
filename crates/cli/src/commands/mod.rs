//! One module per subcommand, plus the helpers they share.

pub mod bench;
pub mod check;
pub mod compare;
pub mod dataset;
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

/// `--json` and `--quiet`: how a command with progress prints.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Print {
    /// Print one JSON object with every figure on stdout (and no progress).
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

impl Print {
    /// Whether progress stays hidden (`--quiet`, or `--json`, whose stdout is for scripts).
    pub fn hide_progress(self) -> bool {
        self.quiet || self.json
    }
}

/// `--json`: how a command without progress prints.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Json {
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Prints a command's typed report as one JSON object on stdout.
pub fn print_report<T: serde::Serialize>(r: &T) {
    println!(
        "{}",
        serde_json::to_string_pretty(r).expect("a report serialises")
    );
}

/// Bytes of a file on disk.
pub use filum_core::output::file_bytes;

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

/// Refuses an output file (`-o`) that cannot be written, before long work, not after it.
pub fn check_output(path: &std::path::Path) -> Result<()> {
    filum_core::output::check_file("output", path).map_err(|e| flag_error(e, &[("output", "-o")]))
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

/// Refuses, before any work, an output that names one of the command's inputs or another of
/// its outputs; outputs are `(flag, path)`.
pub fn refuse_clobber(
    inputs: &[&std::path::Path],
    outputs: &[(&str, &std::path::Path)],
) -> Result<()> {
    filum_core::output::refuse_clobber(inputs, outputs).map_err(|e| {
        let same: Vec<(&str, &str)> = outputs.iter().map(|(f, _)| (*f, *f)).collect();
        flag_error(e, &same)
    })
}

pub use filum_core::output::check_memory;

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
