//! `filum info`: what a table file holds.

use super::{file_bytes, print_json};
use filum_core::tabulated::sampler_bytes_full;
use filum_core::{check, file, Result, SamplerKind};
use std::path::PathBuf;

/// Arguments of `filum info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A table, model or shard file.
    pub file: PathBuf,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The figures of `filum info` for one file (a table or a model).
pub fn info(path: &std::path::Path) -> Result<serde_json::Value> {
    match file::detect(path)? {
        file::FileKind::GmmModel => return model_info(path),
        file::FileKind::Shard => return shard_info(path),
        _ => {}
    }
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

/// The figures of a model: its own and its source table's grid, storage, albedo statistics
/// over the source table's incoming cell centres.
fn model_info(path: &std::path::Path) -> Result<serde_json::Value> {
    let m = filum_compress::file::read_model(path)?;
    let meta = m.meta();
    let res = meta.source["res_deg"]
        .as_f64()
        .unwrap_or(meta.incoming_res_deg);
    let g = filum_core::Grid::from_res_deg(res)
        .map_err(|e| filum_core::Error::bad_file(path, format!("source res_deg: {e}")))?;
    let albedo = check::Stats::of((0..g.cells()).map(|k| {
        use filum_core::Bcsdf;
        m.albedo(g.cell_center(k / g.n_phi, k % g.n_phi)).mean() as f64
    }));
    Ok(serde_json::json!({
        "file": path,
        "kind": "model",
        "res_deg": res,
        "n_theta": g.n_theta,
        "n_phi": g.n_phi,
        "channels": 3,
        "bytes": file_bytes(path)?,
        "memory_bytes": m.memory_bytes(),
        "components": meta.components,
        "param": meta.param,
        "incoming_res_deg": meta.incoming_res_deg,
        "stored_nodes": meta.stored_nodes(),
        "mirror": meta.mirror,
        "circular": meta.circular,
        "albedo": albedo,
        "metadata": meta,
    }))
}

/// The figures of a simulation shard: its cells, its run, its report sums.
fn shard_info(path: &std::path::Path) -> Result<serde_json::Value> {
    let (shard, part) = filum_simulate::shard::read_shard(path)?;
    let meta = shard.table;
    let g = meta.validate().map_err(filum_core::Error::input)?;
    let report = part.sums.report(part.cells.len());
    Ok(serde_json::json!({
        "file": path,
        "kind": "shard",
        "of": if shard.extra.is_some() { "recolourable" } else { "table" },
        "res_deg": g.res_deg(),
        "cells": [part.cells.start, part.cells.end],
        "total_cells": g.cells(),
        "bytes": file_bytes(path)?,
        "report": report,
        "metadata": meta,
    }))
}

/// Runs `filum info`.
pub fn run(a: Args) -> Result<()> {
    let v = info(&a.file)?;
    if a.json {
        print_json(&v);
        return Ok(());
    }
    if v["kind"] == "shard" {
        println!(
            "{}: shard of a simulated {}, incoming cells {}..{} of {} ({} fiber at {} deg, seed \
             {}); join every shard with `filum merge`",
            a.file.display(),
            if v["of"] == "recolourable" {
                "recolourable record"
            } else {
                "table"
            },
            v["cells"][0],
            v["cells"][1],
            v["total_cells"],
            v["metadata"]["source"]["model"],
            v["res_deg"],
            v["metadata"]["seed"]
        );
        return Ok(());
    }
    if v["kind"] == "model" {
        println!(
            "{}: filum Gaussian-mixture model, {} components x {} stored nodes (incoming every {} deg, mirror {}, circular {}), param {}",
            a.file.display(),
            v["components"],
            v["stored_nodes"],
            v["incoming_res_deg"],
            v["mirror"],
            v["circular"],
            v["param"]
        );
        println!(
            "  bytes      {} on disk, {} in memory",
            v["bytes"], v["memory_bytes"]
        );
        println!(
            "  source     {} {} at {} deg",
            v["metadata"]["source"]["source"]["kind"],
            v["metadata"]["source"]["source"]["model"],
            v["res_deg"]
        );
        println!(
            "  albedo     min {:.4} max {:.4} mean {:.4}",
            v["albedo"]["min"].as_f64().unwrap_or(f64::NAN),
            v["albedo"]["max"].as_f64().unwrap_or(f64::NAN),
            v["albedo"]["mean"].as_f64().unwrap_or(f64::NAN)
        );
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
