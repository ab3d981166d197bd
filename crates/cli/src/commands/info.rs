//! `filum info`: what a table file holds.

use super::{file_bytes, print_json};
use filum_core::tabulated::sampler_bytes_full;
use filum_core::{check, file, Result, SamplerKind};
use std::path::PathBuf;

/// Arguments of `filum info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A table file.
    pub file: PathBuf,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The figures of `filum info` for one file.
pub fn info(path: &std::path::Path) -> Result<serde_json::Value> {
    let t = file::open_table_checked(path)?;
    let m = t.meta();
    let g = t.grid();
    let albedo = check::Stats::of(check::albedo_mean_per_cell(&t));
    Ok(serde_json::json!({
        "file": path,
        "kind": "table",
        "res_deg": g.res_deg(),
        "n_theta": g.n_theta,
        "n_phi": g.n_phi,
        "channels": m.channels,
        "channel_names": m.channel_names,
        "shape": m.shape(),
        "bytes": file_bytes(path)?,
        "value_bytes": t.value_bytes(),
        "sampler_bytes": {
            "cdf": sampler_bytes_full(g, SamplerKind::Cdf),
            "alias": sampler_bytes_full(g, SamplerKind::Alias),
        },
        "albedo": albedo,
        "metadata": m,
    }))
}

/// Runs `filum info`.
pub fn run(a: Args) -> Result<()> {
    let v = info(&a.file)?;
    if a.json {
        print_json(&v);
        return Ok(());
    }
    let m = &v["metadata"];
    println!(
        "{}: filum table, format {}, written by filum {}",
        a.file.display(),
        m["format_version"],
        m["filum_version"]
    );
    println!(
        "  grid       {} deg: {} x {} cells per direction, shape {}",
        v["res_deg"], v["n_theta"], v["n_phi"], v["shape"]
    );
    println!("  channels   {} {}", v["channels"], v["channel_names"]);
    println!(
        "  source     {} {}",
        m["source"]["kind"], m["source"]["model"]
    );
    println!("  params     {}", m["source"]["params"]);
    println!(
        "  dos {}  samples/cell {}  seed {}",
        m["depth_of_shade"], m["samples_per_cell"], m["seed"]
    );
    println!(
        "  bytes      {} on disk; sampler tables would take {} (cdf) or {} (alias)",
        v["bytes"], v["sampler_bytes"]["cdf"], v["sampler_bytes"]["alias"]
    );
    println!(
        "  albedo     min {:.4} max {:.4} mean {:.4}",
        v["albedo"]["min"].as_f64().unwrap_or(f64::NAN),
        v["albedo"]["max"].as_f64().unwrap_or(f64::NAN),
        v["albedo"]["mean"].as_f64().unwrap_or(f64::NAN)
    );
    Ok(())
}
