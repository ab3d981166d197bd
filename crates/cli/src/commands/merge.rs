//! `filum merge`: shards of one simulation into its table.

use super::{file_bytes, print_json};
use filum_core::{check, file, Result};
use filum_simulate::shard;
use std::path::PathBuf;

/// Arguments of `filum merge`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Shard files written by `filum simulate --cells/--shard`, in any order.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output table file.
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
    let (table, r) = shard::merge(&a.shards)?;
    file::write_table(&a.output, &table)?;
    let albedo = check::Stats::of(check::albedo_mean_per_cell(&table));
    let v = serde_json::json!({
        "output": a.output,
        "shards": a.shards.len(),
        "fiber": table.meta().source.model,
        "res_deg": table.meta().res_deg,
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
        println!(
            "merged {} shards into {} ({} bytes): albedo mean {:.4}, split_half_nrmse {:.4}",
            a.shards.len(),
            a.output.display(),
            v["bytes"],
            albedo.mean,
            r.split_half_nrmse
        );
    }
    Ok(())
}
