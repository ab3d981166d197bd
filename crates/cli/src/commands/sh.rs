//! `filum sh`: spherical-harmonic spectra of tables (how many levels each fiber needs).

use super::print_report;
use crate::progress;
use filum_analyse::{analyse_table, ShAnalysis};
use filum_core::{file, Error, Result};
use filum_report::figures;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Arguments of `filum sh`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// One or more table files (one curve each on the plot).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Largest number of levels L (degrees 0..L-1, L^2 coefficients); at most 180/res.
    #[arg(long, default_value_t = 30)]
    pub max_level: usize,
    /// Write the error-against-levels plot here (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub print: super::Print,
}

/// The `--json` report of `filum sh` for one table: its analysis and where it came from.
#[derive(Debug, Serialize, Deserialize)]
pub struct Report {
    /// The table.
    pub file: PathBuf,
    /// Its bytes on disk.
    pub table_bytes: u64,
    /// Its resolution, degrees.
    pub res_deg: f64,
    /// The spectrum and the truncation errors.
    #[serde(flatten)]
    pub analysis: ShAnalysis,
}

/// The `--json` report of `filum sh` for several tables.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct List {
    /// One report per table, in the order given.
    pub tables: Vec<Report>,
}

/// Analyses one table.
pub fn analyse(path: &std::path::Path, max_level: usize, quiet: bool) -> Result<Report> {
    let t = file::open_table_checked(path)?;
    let pb = progress::bar(t.grid().n_theta as u64, "sh", quiet);
    let analysis =
        analyse_table(&t, max_level, &|n| pb.inc(n as u64)).map_err(
            |e| match super::flag_error(e, &["sh"]) {
                Error::Input(m) if !m.starts_with("--") => Error::bad_file(path, m),
                e => e,
            },
        )?;
    pb.finish_and_clear();
    Ok(Report {
        file: path.to_path_buf(),
        table_bytes: super::file_bytes(path)?,
        res_deg: t.grid().res_deg(),
        analysis,
    })
}

/// Runs `filum sh`.
pub fn run(a: Args) -> Result<()> {
    if let Some(p) = &a.plot {
        let inputs: Vec<&std::path::Path> = a.files.iter().map(|f| f.as_path()).collect();
        super::refuse_clobber(&inputs, &[("--plot", p)])?;
    }
    let mut results = Vec::new();
    for f in &a.files {
        results.push(analyse(f, a.max_level, a.print.hide_progress())?);
    }
    if let Some(p) = &a.plot {
        let curves: Vec<(String, &ShAnalysis)> = results
            .iter()
            .map(|r| (figures::file_name(&r.file), &r.analysis))
            .collect();
        figures::sh_levels(&curves, p)?;
    }
    if a.print.json {
        match results.as_slice() {
            [one] => print_report(one),
            _ => print_report(&List { tables: results }),
        }
        return Ok(());
    }
    for r in &results {
        let s = &r.analysis;
        let lf = |k: &str| {
            s.levels_for_nrmse
                .get(k)
                .copied()
                .flatten()
                .map_or_else(|| "null".to_string(), |l| l.to_string())
        };
        println!(
            "{}: levels for nrmse 0.1: {}, 0.05: {}, 0.01: {}; most negative value {:.3e} (max {:.3}); {:.2} s",
            r.file.display(),
            lf("0.1"),
            lf("0.05"),
            lf("0.01"),
            s.min_value,
            s.max_value,
            s.seconds
        );
        let line: Vec<String> = s
            .levels
            .iter()
            .zip(&s.nrmse)
            .enumerate()
            .filter(|(i, _)| (i + 1) % 5 == 0 || *i == 0)
            .map(|(_, (l, e))| format!("L={l}: {e:.4}"))
            .collect();
        println!("  nrmse  {}", line.join("  "));
    }
    if let Some(p) = &a.plot {
        println!("plot: {}", p.display());
    }
    Ok(())
}
