//! `filum slice`: a false-colour picture of one outgoing slice.

use super::print_report;
use filum_core::{file, Result};
use filum_report::figures;
pub use filum_report::figures::SliceFigure;
use std::path::PathBuf;

/// Which value of each cell is shown.
#[derive(Clone, Copy, Debug, clap::ValueEnum, PartialEq)]
pub enum Channel {
    /// Mean of the channels.
    Mean,
    /// First channel.
    R,
    /// Second channel.
    G,
    /// Third channel.
    B,
}

/// Arguments of `filum slice`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A table file.
    pub file: PathBuf,
    #[command(flatten)]
    pub incoming: super::Incoming,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Channel to show.
    #[arg(long, value_enum, default_value = "mean")]
    pub channel: Channel,
    /// Logarithmic colour scale (log10 of f, four decades below the maximum).
    #[arg(long)]
    pub log: bool,
    #[command(flatten)]
    pub print: super::Json,
}

/// Draws the picture; returns its figures.
pub fn slice(a: &Args) -> Result<SliceFigure> {
    let wi = a.incoming.dir()?;
    let t = file::open_table(&a.file)?;
    let pick = match a.channel {
        Channel::Mean => None,
        Channel::R => Some(0),
        Channel::G => Some(1),
        Channel::B => Some(2),
    };
    figures::slice(&t, wi, pick, a.log, &a.file, &a.output)
        .map_err(|e| super::flag_error(e, &["slice"]))
}

/// Runs `filum slice`.
pub fn run(a: Args) -> Result<()> {
    super::refuse_clobber(&[&a.file], &[("-o", &a.output)])?;
    let f = slice(&a)?;
    if a.print.json {
        print_report(&f);
    } else {
        println!(
            "wrote {} (slice of cell {:?}, {}: max f {:.4} 1/sr; stored maxima per channel {:?})",
            a.output.display(),
            f.cell,
            f.channel,
            f.max,
            f.max_per_channel
        );
    }
    Ok(())
}
