//! `filum slice`: a false-colour picture of one outgoing slice.

use super::{incoming_dir, print_json};
use crate::plot;
use filum_core::{file, Error, Result};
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
    /// Incoming theta, degrees from the fiber axis.
    #[arg(long)]
    pub theta_i: f64,
    /// Incoming phi, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub phi_i: f64,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Channel to show.
    #[arg(long, value_enum, default_value = "mean")]
    pub channel: Channel,
    /// Logarithmic colour scale (log10 of f, four decades below the maximum).
    #[arg(long)]
    pub log: bool,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Draws the picture; returns the figures as JSON.
pub fn slice(a: &Args) -> Result<serde_json::Value> {
    let wi = incoming_dir(a.theta_i, a.phi_i)?;
    let t = file::open_table(&a.file)?;
    let g = t.grid();
    let (ti, pi) = g.cell_of(wi);
    let s = t.slice(ti, pi);
    let c = t.channels();
    let pick = match a.channel {
        Channel::Mean => None,
        Channel::R => Some(0),
        Channel::G => Some(1),
        Channel::B => Some(2),
    };
    if let Some(k) = pick {
        if k >= c {
            return Err(Error::input(format!(
                "--channel: the table has {c} channel(s)"
            )));
        }
    }
    let values: Vec<f64> = (0..g.cells())
        .map(|ko| {
            let cell = &s[ko * c..ko * c + c];
            match pick {
                Some(k) => cell[k] as f64,
                None => cell.iter().map(|&v| v as f64).sum::<f64>() / c as f64,
            }
        })
        .collect();
    if let Some(bad) = values.iter().position(|v| !v.is_finite() || *v < 0.0) {
        return Err(Error::bad_file(
            &a.file,
            format!(
                "slice ({ti}, {pi}) holds an invalid value {} at outgoing cell {bad}",
                values[bad]
            ),
        ));
    }
    let (ta, tb) = g.theta_bounds(ti);
    let (pa, pb) = g.phi_bounds(pi);
    let title = format!(
        "{}: theta_i {:.0}-{:.0}, phi_i {:.0}-{:.0} deg ({})",
        a.file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        ta.to_degrees(),
        tb.to_degrees(),
        pa.to_degrees(),
        pb.to_degrees(),
        if a.log { "log10 f, 1/sr" } else { "f, 1/sr" }
    );
    let range = plot::heatmap(&a.output, &values, g.n_theta, g.n_phi, &title, a.log)?;
    let max = values.iter().cloned().fold(0.0, f64::max);
    // The stored values, channel by channel, beside what the picture shows.
    let max_per_channel: Vec<f64> = (0..c)
        .map(|k| {
            (0..g.cells())
                .map(|ko| s[ko * c + k] as f64)
                .fold(0.0, f64::max)
        })
        .collect();
    let shown = match pick {
        Some(k) => t
            .meta()
            .channel_names
            .get(k)
            .cloned()
            .unwrap_or_else(|| k.to_string()),
        None => "mean of the channels".to_string(),
    };
    Ok(serde_json::json!({
        "output": a.output, "cell": [ti, pi], "channel": shown, "max": max,
        "channel_names": t.meta().channel_names, "max_per_channel": max_per_channel,
        "colour_range": range,
    }))
}

/// Runs `filum slice`.
pub fn run(a: Args) -> Result<()> {
    super::refuse_clobber(&[&a.file], &[("-o", &a.output)])?;
    let v = slice(&a)?;
    if a.json {
        print_json(&v);
    } else {
        println!(
            "wrote {} (slice of cell {}, {}: max f {:.4} 1/sr; stored maxima per channel {})",
            a.output.display(),
            v["cell"],
            v["channel"].as_str().unwrap_or(""),
            v["max"].as_f64().unwrap_or(f64::NAN),
            v["max_per_channel"]
        );
    }
    Ok(())
}
