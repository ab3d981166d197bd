//! `filum compare`: a model or a table against a reference table, its error figures
//! ([`filum_core::compare`]) and, on request, the paper's Figure 2 pictures (reference,
//! approximation and absolute error of a few incoming slices, [`crate::figures`]).

use crate::figures;
use filum_core::{compare, file, output, Dir, Error, Result, SamplerKind};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What [`compare_files`] did: `filum compare --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareReport {
    /// The reference table.
    pub reference: PathBuf,
    /// The file compared with it.
    pub other: PathBuf,
    /// nrmse over every cell and channel.
    pub nrmse: f64,
    /// nrmse per incoming cell, averaged.
    pub nrmse_slice_mean: f64,
    /// nrmse near the axis (null: the band has no cell or no energy).
    pub edge_nrmse: Option<f64>,
    /// The edge band's width, degrees.
    pub edge_deg: f64,
    /// The other file's bytes.
    pub bytes: u64,
    /// The reference's bytes.
    pub reference_bytes: u64,
    /// Seconds of the comparison.
    pub seconds: f64,
    /// Pictures written.
    pub pictures: Vec<PathBuf>,
}

/// Compares the BCSDF file `other` (a table, a model, an analytic fiber or a family) with the
/// reference table `reference`, with an edge band of `edge_deg` degrees from the axis; with
/// `plot`, writes into that folder (created) one picture per incoming `theta_i` (degrees,
/// `phi_i` 0). Every argument is checked before any work.
pub fn compare_files(
    reference: &Path,
    other: &Path,
    edge_deg: f64,
    plot: Option<&Path>,
    theta_i: &[f64],
) -> Result<CompareReport> {
    compare::check_edge_deg(edge_deg)?;
    let dirs: Vec<Dir> = theta_i
        .iter()
        .map(|&t| Dir::incoming_degrees(t, 0.0))
        .collect::<Result<_>>()?;
    let table = file::open_table_checked(reference)?;
    let loaded = filum_render::bcsdf_file::open(other, SamplerKind::Cdf)?;
    let b = loaded.bcsdf();
    let start = std::time::Instant::now();
    let e = compare::compare(&table, b, edge_deg);
    let mut pictures = Vec::new();
    if let Some(dir) = plot {
        std::fs::create_dir_all(dir).map_err(|err| Error::io(dir, err))?;
        for (&t, &wi) in theta_i.iter().zip(&dirs) {
            let p = dir.join(format!("compare_theta{t:.0}.png"));
            let title = format!(
                "theta_i {t:.0} deg, phi_i 0: {} vs {}",
                figures::file_name(reference),
                figures::file_name(other)
            );
            figures::table_vs_approx(&table, b, wi, &p, &title)?;
            pictures.push(p);
        }
    }
    Ok(CompareReport {
        reference: reference.to_path_buf(),
        other: other.to_path_buf(),
        nrmse: e.nrmse,
        nrmse_slice_mean: e.nrmse_slice_mean,
        edge_nrmse: e.edge_nrmse,
        edge_deg: e.edge_deg,
        bytes: output::file_bytes(other)?,
        reference_bytes: output::file_bytes(reference)?,
        seconds: start.elapsed().as_secs_f64(),
        pictures,
    })
}
