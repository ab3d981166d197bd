//! `filum compare`: a model or table against a reference table, with the paper's Figure 2.

use super::incoming_dir;
use filum_core::{compare, file, Error, Result, SamplerKind};
use filum_report::figures;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Arguments of `filum compare`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The reference table.
    pub reference: PathBuf,
    /// A model or a table to compare with it.
    pub other: PathBuf,
    /// Width of the edge band for `edge_nrmse`, degrees from the axis.
    #[arg(long, default_value_t = 10.0)]
    pub edge_deg: f64,
    /// Write reference / approximation / absolute error pictures for a few incoming
    /// directions into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Incoming theta values (degrees) for --plot.
    #[arg(long, value_delimiter = ',', default_value = "30,60,90")]
    pub theta_i: Vec<f64>,
    #[command(flatten)]
    pub print: super::Json,
}

/// The `--json` report of `filum compare`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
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

/// Runs `filum compare`.
pub fn run(a: Args) -> Result<()> {
    super::check_edge_deg(a.edge_deg)?;
    // Every argument before any work (the picture folder is created only then).
    let dirs: Vec<filum_core::Dir> = a
        .theta_i
        .iter()
        .map(|&t| incoming_dir(t, 0.0))
        .collect::<Result<_>>()?;
    let reference = file::open_table_checked(&a.reference)?;
    let other = filum_render::bcsdf_file::open(&a.other, SamplerKind::Cdf)?;
    let b = other.bcsdf();
    let start = std::time::Instant::now();
    let e = compare::compare(&reference, b, a.edge_deg);
    let mut pictures = Vec::new();
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).map_err(|err| Error::io(dir, err))?;
        for (k, &t) in a.theta_i.iter().enumerate() {
            let p = dir.join(format!("compare_theta{t:.0}.png"));
            let title = format!(
                "theta_i {t:.0} deg, phi_i 0: {} vs {}",
                figures::file_name(&a.reference),
                figures::file_name(&a.other)
            );
            figures::table_vs_approx(&reference, b, dirs[k], &p, &title)?;
            pictures.push(p);
        }
    }
    let r = Report {
        reference: a.reference.clone(),
        other: a.other.clone(),
        nrmse: e.nrmse,
        nrmse_slice_mean: e.nrmse_slice_mean,
        edge_nrmse: e.edge_nrmse,
        edge_deg: e.edge_deg,
        bytes: super::file_bytes(&a.other)?,
        reference_bytes: super::file_bytes(&a.reference)?,
        seconds: start.elapsed().as_secs_f64(),
        pictures,
    };
    super::emit(&r, a.print.json, |r| {
        println!(
            "{} vs {}: nrmse {:.4}, slice mean {:.4}, edge ({} deg) {}",
            a.other.display(),
            a.reference.display(),
            e.nrmse,
            e.nrmse_slice_mean,
            e.edge_deg,
            super::show_band(e.edge_nrmse)
        );
        for p in &r.pictures {
            println!("  picture {}", p.display());
        }
    })
}
