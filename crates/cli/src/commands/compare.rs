//! `filum compare`: a model or table against a reference table, with the paper's Figure 2.

use filum_core::Result;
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

/// Runs `filum compare`.
pub fn run(a: Args) -> Result<()> {
    let r = filum_report::compare::compare_files(
        &a.reference,
        &a.other,
        a.edge_deg,
        a.plot.as_deref(),
        &a.theta_i,
    )
    .map_err(|e| super::flag_error(e, &["compare"]))?;
    super::emit(&r, a.print.json, |r| {
        println!(
            "{} vs {}: nrmse {:.4}, slice mean {:.4}, edge ({} deg) {}",
            a.other.display(),
            a.reference.display(),
            r.nrmse,
            r.nrmse_slice_mean,
            r.edge_deg,
            super::show_band(r.edge_nrmse)
        );
        for p in &r.pictures {
            println!("  picture {}", p.display());
        }
    })
}
