//! `filum merge`: shards of one simulation into its table (or its recolourable record).

use super::file_bytes;
use filum_core::{check, file, Result};
use filum_recolour::recolourable::Recolourable;
use filum_simulate::shard;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Arguments of `filum merge`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Shard files written by `filum simulate --cells/--shard`, in any order.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output file: a table, or a recolourable record for shards of `simulate --recolourable`.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
}

/// The `--json` report of `filum merge`.
#[derive(Debug, Serialize, Deserialize)]
pub struct Report {
    /// The file written.
    pub output: PathBuf,
    /// `table` or `recolourable`.
    pub kind: String,
    /// Shards joined.
    pub shards: usize,
    /// The fiber's name.
    pub fiber: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// The whole run's figures.
    #[serde(flatten)]
    pub simulation: filum_simulate::goniometer::SimulationReport,
    /// Albedo statistics over the incoming cells (a table's only).
    pub albedo: Option<check::Stats>,
    /// Bytes written.
    pub bytes: u64,
}

/// Runs `filum merge`.
pub fn run(a: Args) -> Result<()> {
    let inputs: Vec<&std::path::Path> = a.shards.iter().map(|f| f.as_path()).collect();
    super::refuse_clobber(&inputs, &[("-o", &a.output)])?;
    super::check_output(&a.output)?;
    let merged = shard::merge(&a.shards)?;
    let (fiber, res_deg) = (
        merged.table.meta().source.model.clone(),
        merged.table.meta().res_deg,
    );
    let simulation = merged.report.clone();
    // A record's channels are length bins, not colours: it has no albedo of its own.
    let (kind, albedo) = if merged.extra.is_some() {
        Recolourable::from_merged(merged, &a.shards[0])?.write(&a.output)?;
        ("recolourable".to_string(), None)
    } else {
        file::write_table(&a.output, &merged.table)?;
        let albedo = check::Stats::of(check::albedo_mean_per_cell(&merged.table));
        ("table".to_string(), Some(albedo))
    };
    let r = Report {
        bytes: file_bytes(&a.output)?,
        output: a.output,
        kind,
        shards: a.shards.len(),
        fiber,
        res_deg,
        simulation,
        albedo,
    };
    super::emit(&r, a.print.json, |r| {
        let albedo = r
            .albedo
            .map_or(String::new(), |s| format!("albedo mean {:.4}, ", s.mean));
        println!(
            "merged {} shards into {} {} ({} bytes): {albedo}split_half_nrmse {:.4}",
            r.shards,
            if r.kind == "table" {
                "table"
            } else {
                "recolourable record"
            },
            r.output.display(),
            r.bytes,
            r.simulation.split_half_nrmse
        );
    })
}
