//! `filum sh`: spherical-harmonic spectra of tables (how many levels each fiber needs).

use super::print_json;
use crate::{plot, progress};
use filum_analyse::analyse_table;
use filum_core::{file, Error, Result};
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
    /// Print JSON on stdout: one object for one table, `{"tables": [...]}` for several.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Analyses one table; returns its figures as JSON.
pub fn analyse(path: &std::path::Path, max_level: usize, quiet: bool) -> Result<serde_json::Value> {
    let t = file::open_table_checked(path)?;
    let pb = progress::bar(t.grid().n_theta as u64, "sh", quiet);
    let a = analyse_table(&t, max_level, &|n| pb.inc(n as u64)).map_err(
        |e| match super::flag_error(e, &[("max_level", "--max-level")]) {
            Error::Input(m) if !m.starts_with("--") => Error::bad_file(path, m),
            e => e,
        },
    )?;
    pb.finish_and_clear();
    let mut v = serde_json::to_value(&a).expect("analysis serialises");
    v["file"] = serde_json::json!(path);
    v["table_bytes"] = serde_json::json!(super::file_bytes(path)?);
    v["res_deg"] = serde_json::json!(t.grid().res_deg());
    Ok(v)
}

/// Analyses several tables and writes their plot, printing nothing.
pub fn run_quiet(
    files: &[PathBuf],
    max_level: usize,
    plot_path: &std::path::Path,
) -> Result<Vec<serde_json::Value>> {
    let results = files
        .iter()
        .map(|f| analyse(f, max_level, true))
        .collect::<Result<Vec<_>>>()?;
    plot_curves(&results, files, plot_path)?;
    Ok(results)
}

fn plot_curves(
    results: &[serde_json::Value],
    files: &[PathBuf],
    p: &std::path::Path,
) -> Result<()> {
    let series: Vec<plot::Series> = results
        .iter()
        .zip(files)
        .map(|(r, f)| plot::Series {
            name: f
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            points: r["levels"]
                .as_array()
                .into_iter()
                .flatten()
                .zip(r["nrmse"].as_array().into_iter().flatten())
                .map(|(l, e)| (l.as_f64().unwrap_or(0.0), e.as_f64().unwrap_or(0.0)))
                .collect(),
        })
        .collect();
    plot::log_curves(
        p,
        "SH truncation error of fiber tables",
        "SH levels L (L^2 coefficients)",
        "nrmse",
        &series,
        &[0.1, 0.05],
        false,
    )
}

/// Runs `filum sh`.
pub fn run(a: Args) -> Result<()> {
    if let Some(p) = &a.plot {
        let inputs: Vec<&std::path::Path> = a.files.iter().map(|f| f.as_path()).collect();
        super::refuse_clobber(&inputs, &[("--plot", p)])?;
    }
    let mut results = Vec::new();
    for f in &a.files {
        results.push(analyse(f, a.max_level, a.quiet || a.json)?);
    }
    if let Some(p) = &a.plot {
        plot_curves(&results, &a.files, p)?;
    }
    if a.json {
        if results.len() == 1 {
            print_json(&results[0]);
        } else {
            print_json(&serde_json::json!({ "tables": results }));
        }
        return Ok(());
    }
    for r in &results {
        let lf = &r["levels_for_nrmse"];
        println!(
            "{}: levels for nrmse 0.1: {}, 0.05: {}, 0.01: {}; most negative value {:.3e} (max {:.3}); {:.2} s",
            r["file"].as_str().unwrap_or("?"),
            lf["0.1"],
            lf["0.05"],
            lf["0.01"],
            r["min_value"].as_f64().unwrap_or(f64::NAN),
            r["max_value"].as_f64().unwrap_or(f64::NAN),
            r["seconds"].as_f64().unwrap_or(f64::NAN)
        );
        let levels = r["levels"].as_array().cloned().unwrap_or_default();
        let line: Vec<String> = levels
            .iter()
            .enumerate()
            .filter(|(i, _)| (i + 1) % 5 == 0 || *i == 0)
            .map(|(i, l)| format!("L={l}: {:.4}", r["nrmse"][i].as_f64().unwrap_or(f64::NAN)))
            .collect();
        println!("  nrmse  {}", line.join("  "));
    }
    if let Some(p) = &a.plot {
        println!("plot: {}", p.display());
    }
    Ok(())
}
