//! `filum info`: what a filum file holds (a table, a model, a shard, a recolourable record).

use filum_compress::file::ModelInfo;
use filum_core::info::TableInfo;
use filum_core::Result;
use filum_recolour::recolourable::RecordInfo;
use filum_render::bcsdf_file::{self, FileInfo};
use filum_simulate::shard::ShardInfo;

/// Arguments of `filum info`.
pub type Args = super::OneFile;

/// Runs `filum info`.
pub fn run(a: Args) -> Result<()> {
    super::emit(&bcsdf_file::info(&a.file)?, a.print.json, |r| match r {
        FileInfo::Shard(v) => print_shard(v),
        FileInfo::Model(v) => print_model(v),
        FileInfo::Table(v) => print_table(v),
        FileInfo::Recolourable(v) => print_record(v),
    })
}

fn print_shard(v: &ShardInfo) {
    println!(
        "{}: shard of a simulated {}, incoming cells {}..{} of {} ({:?} fiber at {} deg, seed \
         {}); join every shard with `filum merge`",
        v.file.display(),
        if v.of == "recolourable" {
            "recolourable record"
        } else {
            "table"
        },
        v.cells[0],
        v.cells[1],
        v.total_cells,
        v.metadata.source.model,
        v.res_deg,
        show(&v.metadata.seed),
    );
}

fn print_model(v: &ModelInfo) {
    println!(
        "{}: filum Gaussian-mixture model, {} components x {} stored nodes (incoming every {} deg, mirror {}, circular {}), param {}",
        v.grid.file.display(),
        v.components,
        v.stored_nodes,
        v.incoming_res_deg,
        v.mirror,
        v.circular,
        show(&v.param)
    );
    println!(
        "  bytes      {} on disk, {} in memory",
        v.grid.bytes, v.memory_bytes
    );
    let src = &v.metadata.source["source"];
    println!(
        "  source     {} {} at {} deg",
        src["kind"], src["model"], v.grid.res_deg
    );
    println!(
        "  albedo     min {:.4} max {:.4} mean {:.4}",
        v.albedo.min, v.albedo.max, v.albedo.mean
    );
}

fn print_table(v: &TableInfo) {
    let m = &v.metadata;
    println!(
        "{}: filum table, format {}, written by filum {}",
        v.grid.file.display(),
        m.format_version,
        m.filum_version
    );
    println!(
        "  grid       {} deg: {} x {} cells per direction, shape {:?}",
        v.grid.res_deg, v.grid.n_theta, v.grid.n_phi, v.shape
    );
    println!("  channels   {} {:?}", v.grid.channels, v.channel_names);
    println!("  source     {:?} {:?}", m.source.kind, m.source.model);
    println!("  params     {}", m.source.params);
    println!(
        "  dos {}  samples/cell {}  seed {}",
        show(&m.depth_of_shade),
        show(&m.samples_per_cell),
        show(&m.seed)
    );
    println!(
        "  bytes      {} on disk; sampler tables would take {} (cdf) or {} (alias)",
        v.grid.bytes, v.sampler_bytes.cdf, v.sampler_bytes.alias
    );
    println!(
        "  albedo     min {:.4} max {:.4} mean {:.4}",
        v.albedo.min, v.albedo.max, v.albedo.mean
    );
}

fn print_record(v: &RecordInfo) {
    println!(
        "{}: filum recolourable record of {} at {} deg, {} length bins (edges {} um), {} \
         floats per cell, {} bytes; clear albedo min {:.4} max {:.4} mean {:.4}; make a \
         table of any DoS with `filum dos recolour`",
        v.grid.file.display(),
        v.fiber.name,
        v.grid.res_deg,
        v.length_edges_um.len() + 1,
        v.length_edges_um
            .iter()
            .map(|e| format!("{e:.2}"))
            .collect::<Vec<_>>()
            .join(", "),
        v.floats_per_cell,
        v.grid.bytes,
        v.clear_albedo.min,
        v.clear_albedo.max,
        v.clear_albedo.mean,
    );
}

/// A value as the JSON report shows it, "none" where it has none (a tabulated table has no
/// seed).
fn show<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v).expect("a value serialises") {
        serde_json::Value::Null => "none".to_string(),
        v => v.to_string(),
    }
}
