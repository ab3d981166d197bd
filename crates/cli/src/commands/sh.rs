//! `filum sh`: spherical-harmonic spectra of tables (how many levels each fiber needs).

use super::print_report;
use crate::progress;
use filum_core::Result;
use filum_report::spectra;
use std::path::PathBuf;

/// Arguments of `filum sh`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// One or more table files (one curve each on the plot).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Largest number of levels L (degrees 0..L-1, L^2 coefficients); at most 180/res
    /// [default: 30, or 180/res on a coarser grid].
    #[arg(long)]
    pub max_level: Option<usize>,
    /// Write the error-against-levels plot here (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub print: super::Print,
}

/// Runs `filum sh`.
pub fn run(a: Args) -> Result<()> {
    let fl = |e| super::flag_error(e, &["sh"]);
    if let Some(p) = &a.plot {
        spectra::check_plot(&a.files, p).map_err(fl)?;
    }
    spectra::check_tables(&a.files)?;
    let mut results = Vec::new();
    for f in &a.files {
        let pb = progress::bar(0, "sh", a.print.hide_progress());
        let r = spectra::analyse_file(f, a.max_level, &mut |n| pb.set_length(n), &|n| {
            pb.inc(n as u64)
        })
        .map_err(fl)?;
        pb.finish_and_clear();
        results.push(r);
    }
    if let Some(p) = &a.plot {
        spectra::plot_levels(&results, p)?;
    }
    if a.print.json {
        match results.as_slice() {
            [one] => print_report(one),
            _ => print_report(&spectra::ShList { tables: results }),
        }
        return Ok(());
    }
    for r in &results {
        let s = &r.analysis;
        let lf = |k: &str| {
            s.levels_for_nrmse.get(k).copied().flatten().map_or_else(
                || format!("more than {}", s.levels.last().copied().unwrap_or(0)),
                |l| l.to_string(),
            )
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
