//! What a filum file holds, as figures (`filum info`): the grid every kind of file shares
//! ([`FileGrid`]), and a table's own description ([`TableInfo`]). The other kinds describe
//! themselves in their crates (a model in `filum-compress`, a shard in `filum-simulate`, a
//! recolourable record in `filum-recolour`).

use crate::tabulated::sampler_bytes_full;
use crate::{check, file, output, Grid, Result, SamplerKind, TableMeta};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A file's kind and the grid of its values.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileGrid {
    /// The file.
    pub file: PathBuf,
    /// `table`, `model` or `recolourable`.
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
    /// The figures of the file at `path` of `kind` on grid `g`.
    pub fn of(path: &Path, kind: &str, g: Grid, channels: usize) -> Result<Self> {
        Ok(FileGrid {
            file: path.to_path_buf(),
            kind: kind.into(),
            res_deg: g.res_deg(),
            n_theta: g.n_theta,
            n_phi: g.n_phi,
            channels,
            bytes: output::file_bytes(path)?,
        })
    }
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
    pub metadata: TableMeta,
}

/// Opens the table at `path` (structure and values checked) and describes it.
pub fn table_info(path: &Path) -> Result<TableInfo> {
    let t = file::open_table_checked(path)?;
    let m = t.meta();
    let g = t.grid();
    Ok(TableInfo {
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
    })
}
