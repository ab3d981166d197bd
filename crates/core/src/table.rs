//! The tabulated BCSDF's data: a dense 4D array of cell-averaged `f` over incoming and outgoing
//! cells, shape `[n_t, n_p, n_t, n_p, C]` (t_i, p_i, t_o, p_o, channel), row-major f32
//! (docs/conventions.md, "Tabulated BCSDF"), with the metadata that travels with it.
//!
//! The array lives either in memory or in a memory-mapped file ([`crate::file`]), so that a
//! 3 GB table can be opened and one slice read without touching the rest.

use crate::{Dir, Error, Grid, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Where a table's values came from: an analytic model, a simulation, or anything else.
/// Unknown keys are refused, so that a misspelled key is an error, not a silent null.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// `"analytic"`, `"simulated"`, or another producer's name.
    pub kind: String,
    /// The model or fiber name (e.g. `"chiang"`, `"cotton"`).
    pub model: String,
    /// The full parameters (the analytic model's, or the fiber's complete description).
    pub params: serde_json::Value,
}

/// Metadata stored in every table file. Unknown keys are refused (a misspelled
/// `depth_of_shade` would otherwise read as absent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableMeta {
    /// Version of filum's table format.
    pub format_version: u32,
    /// Version of filum that wrote the file.
    pub filum_version: String,
    /// Cell size in degrees.
    pub res_deg: f64,
    /// Cells in theta.
    pub n_theta: usize,
    /// Cells in phi.
    pub n_phi: usize,
    /// Number of channels C.
    pub channels: usize,
    /// Channel names (`["R", "G", "B"]` for linear RGB, or wavelengths in nm).
    pub channel_names: Vec<String>,
    /// What produced the values.
    pub source: Source,
    /// Depth of shade in % owf, where a dye is involved.
    pub depth_of_shade: Option<f64>,
    /// Monte Carlo paths per incoming cell (simulated tables), or quadrature points per cell.
    pub samples_per_cell: Option<u64>,
    /// The seed of every random choice, where there were any.
    pub seed: Option<u64>,
    /// The fiber's projected width `D_proj(p) / D` averaged over each phi cell (`n_phi`
    /// values); absent for a circular fiber (all ones). Used by reciprocity and the furnace.
    pub projected_width: Option<Vec<f64>>,
}

/// Current version of the table format.
pub const FORMAT_VERSION: u32 = 1;

impl TableMeta {
    /// Metadata for an RGB table on `grid` produced by `source`.
    pub fn rgb(grid: Grid, source: Source) -> Self {
        TableMeta {
            format_version: FORMAT_VERSION,
            filum_version: env!("CARGO_PKG_VERSION").to_string(),
            res_deg: grid.res_deg(),
            n_theta: grid.n_theta,
            n_phi: grid.n_phi,
            channels: 3,
            channel_names: vec!["R".into(), "G".into(), "B".into()],
            source,
            depth_of_shade: None,
            samples_per_cell: None,
            seed: None,
            projected_width: None,
        }
    }

    /// The array shape `[n_t, n_p, n_t, n_p, C]`.
    pub fn shape(&self) -> [usize; 5] {
        [
            self.n_theta,
            self.n_phi,
            self.n_theta,
            self.n_phi,
            self.channels,
        ]
    }

    /// Checks the fields against each other; the message names the field at fault.
    pub fn validate(&self) -> std::result::Result<Grid, String> {
        if self.format_version != FORMAT_VERSION {
            return Err(format!(
                "unknown table format version {} (this filum reads version {FORMAT_VERSION})",
                self.format_version
            ));
        }
        let grid = Grid::from_res_deg(self.res_deg).map_err(|e| format!("field res_deg: {e}"))?;
        if grid.n_theta != self.n_theta || grid.n_phi != self.n_phi {
            return Err(format!(
                "fields n_theta/n_phi = {}/{} do not match res_deg {} (expected {}/{})",
                self.n_theta, self.n_phi, self.res_deg, grid.n_theta, grid.n_phi
            ));
        }
        if self.channels == 0 || self.channel_names.len() != self.channels {
            return Err(format!(
                "field channels = {} but channel_names has {} entries",
                self.channels,
                self.channel_names.len()
            ));
        }
        if let Some(w) = &self.projected_width {
            if w.len() != self.n_phi || w.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!(
                    "field projected_width must hold {} positive values (got {})",
                    self.n_phi,
                    w.len()
                ));
            }
        }
        Ok(grid)
    }
}

pub(crate) enum Storage {
    Owned(Vec<f32>),
    Mapped {
        map: memmap2::Mmap,
        offset: usize,
        len: usize,
    },
}

/// A tabulated BCSDF's values and metadata.
pub struct Table {
    meta: TableMeta,
    grid: Grid,
    data: Storage,
}

impl std::fmt::Debug for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Table")
            .field("meta", &self.meta)
            .finish_non_exhaustive()
    }
}

/// Counts of invalid values found by [`Table::scan_values`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ValueScan {
    /// Values that are NaN or infinite.
    pub nan_cells: usize,
    /// Values below zero.
    pub negative_cells: usize,
    /// Flat index of the first non-finite value.
    pub first_nan: Option<usize>,
    /// Flat index of the first negative value.
    pub first_negative: Option<usize>,
}

impl Table {
    /// A table from its metadata and values (checked against each other).
    pub fn new(meta: TableMeta, values: Vec<f32>) -> Result<Self> {
        let grid = meta.validate().map_err(Error::input)?;
        let n: usize = meta.shape().iter().product();
        if values.len() != n {
            return Err(Error::input(format!(
                "table values: {} given, shape {:?} needs {n}",
                values.len(),
                meta.shape()
            )));
        }
        Ok(Table {
            meta,
            grid,
            data: Storage::Owned(values),
        })
    }

    pub(crate) fn from_map(meta: TableMeta, map: memmap2::Mmap, offset: usize) -> Result<Self> {
        let grid = meta.validate().map_err(Error::input)?;
        let len: usize = meta.shape().iter().product();
        debug_assert!(offset.is_multiple_of(4) && offset + 4 * len <= map.len());
        Ok(Table {
            meta,
            grid,
            data: Storage::Mapped { map, offset, len },
        })
    }

    /// Metadata.
    pub fn meta(&self) -> &TableMeta {
        &self.meta
    }

    /// Mutable metadata (the grid and channel fields must not change).
    pub fn meta_mut(&mut self) -> &mut TableMeta {
        &mut self.meta
    }

    /// The angular grid (the same for incoming and outgoing directions).
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.meta.channels
    }

    /// True when the values are memory-mapped from a file rather than held in memory.
    pub fn is_mapped(&self) -> bool {
        matches!(self.data, Storage::Mapped { .. })
    }

    /// All values, row-major `[t_i, p_i, t_o, p_o, c]`.
    pub fn values(&self) -> &[f32] {
        match &self.data {
            Storage::Owned(v) => v,
            Storage::Mapped { map, offset, len } => {
                // The data offset is a multiple of 64 in a page-aligned map, so the cast is aligned.
                bytemuck::cast_slice(&map[*offset..*offset + 4 * len])
            }
        }
    }

    /// Values per outgoing slice (`n_t * n_p * C`).
    pub fn slice_len(&self) -> usize {
        self.grid.cells() * self.meta.channels
    }

    /// The outgoing slice of incoming cell `(ti, pi)`: `[t_o, p_o, c]`.
    pub fn slice(&self, ti: usize, pi: usize) -> &[f32] {
        self.slice_flat(ti * self.grid.n_phi + pi)
    }

    /// The outgoing slice of flat incoming cell `k = ti * n_p + pi`.
    pub fn slice_flat(&self, k: usize) -> &[f32] {
        let n = self.slice_len();
        &self.values()[k * n..(k + 1) * n]
    }

    /// One value.
    pub fn get(&self, ti: usize, pi: usize, to: usize, po: usize, c: usize) -> f32 {
        let g = self.grid;
        let idx = (((ti * g.n_phi + pi) * g.n_theta + to) * g.n_phi + po) * self.meta.channels + c;
        self.values()[idx]
    }

    /// The multi-index `[t_i, p_i, t_o, p_o, c]` of a flat value index.
    pub fn unflatten(&self, mut idx: usize) -> [usize; 5] {
        let s = self.meta.shape();
        let mut out = [0; 5];
        for d in (0..5).rev() {
            out[d] = idx % s[d];
            idx /= s[d];
        }
        out
    }

    /// The albedo of one outgoing slice per channel: `sum f * cell solid angle`.
    pub fn slice_albedo(&self, slice: &[f32], out: &mut [f64]) {
        let g = self.grid;
        let c = self.meta.channels;
        out.iter_mut().for_each(|v| *v = 0.0);
        for to in 0..g.n_theta {
            let omega = g.cell_solid_angle(to);
            let row = &slice[to * g.n_phi * c..(to + 1) * g.n_phi * c];
            for (k, o) in out.iter_mut().enumerate() {
                let s: f64 = row.iter().skip(k).step_by(c).map(|&v| v as f64).sum();
                *o += s * omega;
            }
        }
    }

    /// Per-incoming-cell albedo, `[n_t * n_p][C]` flattened, computed in parallel.
    pub fn albedo_per_cell(&self) -> Vec<f64> {
        let c = self.meta.channels;
        let mut out = vec![0.0; self.grid.cells() * c];
        out.par_chunks_mut(c)
            .enumerate()
            .for_each(|(k, o)| self.slice_albedo(self.slice_flat(k), o));
        out
    }

    /// Counts NaN/infinite and negative values (parallel over slices).
    pub fn scan_values(&self) -> ValueScan {
        let n = self.slice_len();
        self.values()
            .par_chunks(n)
            .enumerate()
            .map(|(k, s)| {
                let mut r = ValueScan::default();
                for (i, &v) in s.iter().enumerate() {
                    if !v.is_finite() {
                        r.nan_cells += 1;
                        r.first_nan.get_or_insert(k * n + i);
                    } else if v < 0.0 {
                        r.negative_cells += 1;
                        r.first_negative.get_or_insert(k * n + i);
                    }
                }
                r
            })
            .reduce(ValueScan::default, |a, b| ValueScan {
                nan_cells: a.nan_cells + b.nan_cells,
                negative_cells: a.negative_cells + b.negative_cells,
                first_nan: a.first_nan.or(b.first_nan),
                first_negative: a.first_negative.or(b.first_negative),
            })
    }

    /// Fails on the first NaN or negative value, naming the cell `[t_i, p_i, t_o, p_o, c]`.
    pub fn validate_values(&self) -> std::result::Result<(), String> {
        let s = self.scan_values();
        let v = self.values();
        if let Some(i) = s.first_nan {
            return Err(format!(
                "{} non-finite value(s); first at cell [t_i, p_i, t_o, p_o, c] = {:?} ({})",
                s.nan_cells,
                self.unflatten(i),
                v[i]
            ));
        }
        if let Some(i) = s.first_negative {
            return Err(format!(
                "{} negative value(s); first at cell [t_i, p_i, t_o, p_o, c] = {:?} ({})",
                s.negative_cells,
                self.unflatten(i),
                v[i]
            ));
        }
        Ok(())
    }

    /// Relative projected width `D_proj / D` of phi column `j` (1 for a circular fiber).
    pub fn projected_width(&self, j: usize) -> f64 {
        self.meta.projected_width.as_ref().map_or(1.0, |w| w[j])
    }

    /// Bytes the values take in memory (or in the map).
    pub fn value_bytes(&self) -> usize {
        4 * self.values().len()
    }

    /// The flat incoming cell holding `wi`.
    pub fn incoming_cell(&self, wi: Dir) -> usize {
        self.grid.flat_of(wi)
    }

    /// Fills a table by evaluating `cell(ti, pi, out_slice)` for every incoming cell in parallel.
    pub fn from_fn(
        meta: TableMeta,
        cell: impl Fn(usize, usize, &mut [f32]) + Sync,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Self> {
        let grid = meta.validate().map_err(Error::input)?;
        let n = grid.cells() * meta.channels;
        let mut values = vec![0.0f32; grid.cells() * n];
        values.par_chunks_mut(n).enumerate().for_each(|(k, s)| {
            // After a stop request the remaining slices are skipped (the table is not used).
            if crate::interrupt::requested() {
                return;
            }
            cell(k / grid.n_phi, k % grid.n_phi, s);
            progress(1);
        });
        if crate::interrupt::requested() {
            return Err(Error::Interrupted(
                "stopped before the table was filled".into(),
            ));
        }
        Table::new(meta, values)
    }
}
