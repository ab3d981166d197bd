//! `filum merge`: shards of one simulation into its table (or its recolourable record).

use filum_core::Result;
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

/// Runs `filum merge`.
pub fn run(a: Args) -> Result<()> {
    let r = filum_recolour::jobs::merge_files(&a.shards, &a.output)
        .map_err(|e| super::flag_error(e, &["merge"]))?;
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
