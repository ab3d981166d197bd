//! `filum info`: what a table file holds.

use super::{file_bytes, print_report};
use filum_core::tabulated::sampler_bytes_full;
use filum_core::{check, file, Result, SamplerKind};
use serde::{Deserialize, Serialize};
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

/// The `--json` report of `filum info`: a table's, a model's or a shard's figures.
#[derive(Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Report {
    /// A table.
    Table(TableInfo),
    /// A Gaussian-mixture model.
    Model(ModelInfo),
    /// A simulation's shard.
    Shard(ShardInfo),
}

/// Bytes the table's samplers would take.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplerBytes {
    /// Per-slice CDFs.
    pub cdf: usize,
    /// Per-slice alias tables.
    pub alias: usize,
}

/// A file's kind and the grid of its values.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileGrid {
    /// The file.
    pub file: PathBuf,
    /// `table` or `model`.
    pub kind: String,
    /// Cell size, degrees (a model's: its source table's).
    pub res_deg: f64,
    /// Theta cells.
    pub n_theta: usize,
    /// Phi cells.
    pub n_phi: usize,
    /// Channels.
    pub channels: usize,
    /// Bytes on disk.
    pub bytes: u64,
}

impl FileGrid {
    fn of(
        path: &std::path::Path,
        kind: &str,
        g: filum_core::Grid,
        channels: usize,
    ) -> Result<Self> {
        Ok(FileGrid {
            file: path.to_path_buf(),
            kind: kind.into(),
            res_deg: g.res_deg(),
            n_theta: g.n_theta,
            n_phi: g.n_phi,
            channels,
            bytes: file_bytes(path)?,
        })
    }
}

/// What a table file holds.
#[derive(Debug, Serialize, Deserialize)]
pub struct TableInfo {
    /// Its kind and grid.
    #[serde(flatten)]
    pub grid: FileGrid,
    /// The channels' names.
    pub channel_names: Vec<String>,
    /// The array's shape.
    pub shape: [usize; 5],
    /// Bytes of the values.
    pub value_bytes: usize,
    /// Bytes the samplers would take.
    pub sampler_bytes: SamplerBytes,
    /// Albedo statistics over the incoming cells.
    pub albedo: check::Stats,
    /// The table's metadata.
    pub metadata: filum_core::TableMeta,
}

/// What a model file holds.
#[derive(Debug, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Its kind and its source table's grid.
    #[serde(flatten)]
    pub grid: FileGrid,
    /// Bytes in memory.
    pub memory_bytes: usize,
    /// Components per node and channel.
    pub components: usize,
    /// The parameterisation.
    pub param: filum_compress::Param,
    /// Spacing of the incoming nodes, degrees.
    pub incoming_res_deg: f64,
    /// Nodes stored.
    pub stored_nodes: usize,
    /// Whether the z mirror is exploited.
    pub mirror: bool,
    /// Whether the circular symmetry is exploited.
    pub circular: bool,
    /// Albedo statistics over the source grid's incoming cell centres.
    pub albedo: check::Stats,
    /// The model's metadata.
    pub metadata: filum_compress::model::ModelMeta,
}

/// What a shard file holds.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardInfo {
    /// The file.
    pub file: PathBuf,
    /// `shard`.
    pub kind: String,
    /// What its merge makes: `table` or `recolourable`.
    pub of: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Incoming cells `[start, end)` it holds.
    pub cells: [usize; 2],
    /// Incoming cells of the whole run.
    pub total_cells: usize,
    /// Bytes on disk.
    pub bytes: u64,
    /// Its cells' figures.
    pub report: filum_simulate::goniometer::SimulationReport,
    /// The whole run's table metadata.
    pub metadata: filum_core::TableMeta,
}

/// The figures of `filum info` for one file (a table, a model or a shard).
pub fn info(path: &std::path::Path) -> Result<Report> {
    match file::detect(path)? {
        file::FileKind::GmmModel => return model_info(path).map(Report::Model),
        file::FileKind::Shard => return shard_info(path).map(Report::Shard),
        _ => {}
    }
    let t = file::open_table_checked(path)?;
    let m = t.meta();
    let g = t.grid();
    Ok(Report::Table(TableInfo {
        grid: FileGrid::of(path, "table", g, m.channels)?,
        channel_names: m.channel_names.clone(),
        shape: m.shape(),
        value_bytes: t.value_bytes(),
        sampler_bytes: SamplerBytes {
            cdf: sampler_bytes_full(g, SamplerKind::Cdf),
            alias: sampler_bytes_full(g, SamplerKind::Alias),
        },
        albedo: check::Stats::of(check::albedo_mean_per_cell(&t)),
        metadata: m.clone(),
    }))
}

/// The figures of a model: its own and its source table's grid, storage, albedo statistics
/// over the source table's incoming cell centres.
fn model_info(path: &std::path::Path) -> Result<ModelInfo> {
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
    Ok(ModelInfo {
        grid: FileGrid::of(path, "model", g, 3)?,
        memory_bytes: m.memory_bytes(),
        components: meta.components,
        param: meta.param,
        incoming_res_deg: meta.incoming_res_deg,
        stored_nodes: meta.stored_nodes(),
        mirror: meta.mirror,
        circular: meta.circular,
        albedo,
        metadata: meta.clone(),
    })
}

/// The figures of a simulation shard: its cells, its run, its report sums.
fn shard_info(path: &std::path::Path) -> Result<ShardInfo> {
    let (shard, part) = filum_simulate::shard::read_shard(path)?;
    let g = shard.table.validate().map_err(filum_core::Error::input)?;
    Ok(ShardInfo {
        file: path.to_path_buf(),
        kind: "shard".into(),
        of: if shard.extra.is_some() {
            "recolourable"
        } else {
            "table"
        }
        .into(),
        res_deg: g.res_deg(),
        cells: [part.cells.start, part.cells.end],
        total_cells: g.cells(),
        bytes: file_bytes(path)?,
        report: part.sums.report(part.cells.len()),
        metadata: shard.table,
    })
}

/// Runs `filum info`.
pub fn run(a: Args) -> Result<()> {
    let r = info(&a.file)?;
    if a.json {
        print_report(&r);
        return Ok(());
    }
    match &r {
        Report::Shard(v) => print_shard(v),
        Report::Model(v) => print_model(v),
        Report::Table(v) => print_table(v),
    }
    Ok(())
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

/// A value as the JSON report shows it (`null` for none).
fn show<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("a value serialises")
}
