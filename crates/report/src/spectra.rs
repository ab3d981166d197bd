//! `filum sh`: the spherical-harmonic spectra of tables ([`filum_analyse::analyse_table`]: how
//! many SH levels a fiber needs), one report per table, and their error-against-levels plot
//! ([`crate::figures::sh_levels`]).

use crate::figures;
use filum_analyse::{analyse_table, ShAnalysis};
use filum_core::{file, output, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The spectrum of one table and where it came from: `filum sh FILE --json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct ShReport {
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

/// The spectra of several tables: `filum sh FILE FILE... --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShList {
    /// One report per table, in the order given.
    pub tables: Vec<ShReport>,
}

/// The spectrum of the table at `path` up to `max_level` levels
/// ([`filum_analyse::default_levels`] if `None`). `begin(rows)` is called once the table is
/// open, then `progress(1)` per finished incoming theta row.
pub fn analyse_file(
    path: &Path,
    max_level: Option<usize>,
    begin: &mut dyn FnMut(u64),
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ShReport> {
    let t = file::open_table_checked(path)?;
    begin(t.grid().n_theta as u64);
    Ok(ShReport {
        file: path.to_path_buf(),
        table_bytes: output::file_bytes(path)?,
        res_deg: t.grid().res_deg(),
        analysis: analyse_table(
            &t,
            max_level.unwrap_or_else(|| filum_analyse::default_levels(t.grid())),
            progress,
        )?,
    })
}

/// Opens every table's structure (not its values) before the first spectrum, so that a
/// damaged or mistaken file among several is refused before minutes of work on the others.
pub fn check_tables(files: &[PathBuf]) -> Result<()> {
    for f in files {
        file::open_table(f)?;
    }
    Ok(())
}

/// Refuses a plot that would overwrite one of the tables.
pub fn check_plot(files: &[PathBuf], plot: &Path) -> Result<()> {
    let inputs: Vec<&Path> = files.iter().map(|f| f.as_path()).collect();
    output::refuse_clobber(&inputs, &[("plot", plot)])
}

/// The error-against-levels plot of `reports`, one curve per table, written to `plot` (PNG).
pub fn plot_levels(reports: &[ShReport], plot: &Path) -> Result<()> {
    let curves: Vec<(String, &ShAnalysis)> = reports
        .iter()
        .map(|r| (figures::file_name(&r.file), &r.analysis))
        .collect();
    figures::sh_levels(&curves, plot)
}
