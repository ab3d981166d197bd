//! `filum merge`: shards of one simulation into its table (or its recolourable record).

use super::{file_bytes, print_json};
use filum_core::{check, file, Result};
use filum_recolour::recolourable::Recolourable;
use filum_simulate::shard;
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
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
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
    let r = merged.report.clone();
    // A record's channels are length bins, not colours: it has no albedo of its own.
    let (kind, albedo) = if merged.extra.is_some() {
        Recolourable::from_merged(merged, &a.shards[0])?.write(&a.output)?;
        ("recolourable", None)
    } else {
        file::write_table(&a.output, &merged.table)?;
        let albedo = check::Stats::of(check::albedo_mean_per_cell(&merged.table));
        ("table", Some(albedo))
    };
    let v = serde_json::json!({
        "output": a.output,
        "kind": kind,
        "shards": a.shards.len(),
        "fiber": fiber,
        "res_deg": res_deg,
        "paths": r.paths,
        "seconds": r.seconds,
        "paths_per_s": r.paths_per_s,
        "energy_lost": r.energy_lost,
        "missed": r.missed,
        "microfacet_loss": r.microfacet_loss,
        "albedo": albedo,
        "split_half_nrmse": r.split_half_nrmse,
        "bytes": file_bytes(&a.output)?,
    });
    if a.json {
        print_json(&v);
    } else {
        let albedo = albedo.map_or(String::new(), |s| format!("albedo mean {:.4}, ", s.mean));
        println!(
            "merged {} shards into {} {} ({} bytes): {albedo}split_half_nrmse {:.4}",
            a.shards.len(),
            if kind == "table" {
                "table"
            } else {
                "recolourable record"
            },
            a.output.display(),
            v["bytes"],
            r.split_half_nrmse
        );
    }
    Ok(())
}
