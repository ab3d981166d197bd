//! Exact recolouring from one simulation: the recolourable record of a clear fiber.
//!
//! The transport applies Beer-Lambert as a path weight and nothing else in a path depends on
//! the absorption (Fresnel choices, microfacet walks and the scattering medium do not), so a
//! path that leaves a clear fiber with weight `w` after travelling a length `L` inside the
//! material would have left the dyed fiber with weight `w exp(-sigma L)` per channel. The
//! table of any absorption is therefore a Laplace transform of each cell's distribution of
//! `L`:
//!
//! ```text
//! f_c(cell; sigma) = 1 / (N Omega) sum_paths w_p exp(-sigma_c L_p)        (exact per path)
//! ```
//!
//! The record keeps that distribution in `K` length bins with their first moment: per cell,
//! `W_0` (the paths with `L = 0`, reflection off the outer surface: exact), and for each bin
//! `k` its weight `W_k` and moment `M_k = sum w L`. Recolouring evaluates
//!
//! ```text
//! f_c = W_0 + sum_k W_k exp(-sigma_c M_k / W_k)
//! ```
//!
//! which is exact at `sigma = 0`, exact in the first derivative, and for any `sigma` errs by
//! the Jensen gap of each bin, about `sigma^2 Var_k(L) / 2` relative to that bin's share: the
//! narrower the bins where the paths are, the smaller. Bins, rather than moments or fitted
//! exponential sums, because each channel is a plain sum over paths (halves, symmetric copies
//! and shards add exactly, the goniometer needs no change of estimator) and the result can
//! never go negative or grow with absorption. The default of 4 bins makes 9 floats per cell,
//! the storage of three RGB anchor tables; docs/recolour.md measures the error against bins.
//!
//! Every estimator of the goniometer deposits a record as it deposits a table, each exit with
//! its length: a split copy with its own, a splatted lobe with the path's length so far. So do
//! reciprocal estimates (`filum_simulate::reciprocity`): the reversed path crosses the same
//! material, so it has the same `L`, and `f(wi, wo; sigma) A(wi) = f(wo, wi; sigma) A(wo)`
//! holds at every `sigma`. Each entry's two estimates are combined with one weight for all its
//! channels, which keeps every channel a sum over paths.
//!
//! Since one function `F(sigma)` per cell serves every channel, any dye spectrum works:
//! `filum dos recolour --epsilon r,g,b` evaluates the fiber's own `sigma_a` plus another dye.

use crate::dos;
use filum_core::file::{open_trailed, write_trailed, RECOLOURABLE_MAGIC};
use filum_core::{Error, Grid, Result, Source, Table, TableMeta};
use filum_simulate::fiber::Fiber;
use filum_simulate::goniometer::{assemble, simulate_cells, Part, Record, SimulationReport};
use filum_simulate::job::Tracing;
use filum_simulate::shard::Merged;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Version of the recolourable file format.
pub const FORMAT_VERSION: u32 = 1;

/// Default length bins.
pub const DEFAULT_BINS: usize = 4;

/// What a recolourable file's trailer holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecolourableMeta {
    /// Version of the format.
    pub format_version: u32,
    /// The record's grid and channels (`[W0, W1, M1, ..., WK, MK]`).
    pub record: TableMeta,
    /// Interior edges of the length bins, um, ascending (the last bin is open).
    pub length_edges_um: Vec<f64>,
    /// The fiber (its own `sigma_a` and dye are applied when recolouring).
    pub fiber: Fiber,
    /// The simulation's figures (noise of the clear table).
    pub simulation: serde_json::Value,
}

impl RecolourableMeta {
    /// The structure a record needs: a valid grid, `1 + 2 K` channels for `K - 1` length edges,
    /// edges positive and ascending, a fiber that builds.
    fn check(&self) -> std::result::Result<(), String> {
        self.record.validate()?;
        let k = self.length_edges_um.len() + 1;
        if self.record.channels != 1 + 2 * k {
            return Err(format!(
                "{} channels, but {} length edges need {}",
                self.record.channels,
                k - 1,
                1 + 2 * k
            ));
        }
        let e = &self.length_edges_um;
        if e.iter().any(|x| !(x.is_finite() && *x > 0.0)) || e.windows(2).any(|w| w[0] >= w[1]) {
            return Err(format!(
                "length_edges_um {e:?} are not positive and ascending"
            ));
        }
        self.fiber
            .build(0.0)
            .map(|_| ())
            .map_err(|e| format!("fiber: {e}"))
    }
}

/// A recolourable record in memory.
pub struct Recolourable {
    meta: RecolourableMeta,
    record: Table,
}

/// How to simulate a recolourable record: as a whole table is traced (`Tracing::preferred`
/// takes filum's own choices), with length bins.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The grid, paths, seed and choices.
    pub tracing: Tracing,
    /// Number of length bins (besides the `L = 0` channel).
    pub bins: usize,
}

/// Interior bin edges for `bins` bins over a fiber of reference diameter `d` (um): equal
/// ratios from `d` (about one crossing, TT) to `6 d` (beyond two crossings, TRT, at grazing
/// angles; the open last bin holds the long paths trapped by total internal reflection).
/// Measured on shared paths (`examples/recolour_bins.rs`, docs/recolour.md) against other
/// placements of 4 bins: `[1, 2.45, 6] d` errs by 0.3-0.5% on cotton and 0.1-0.6% on
/// polyester from DoS 0.3 to 8, where `[0.75, 1.5, 3] d` errs by 0.6-1.1%.
pub fn default_edges(d: f64, bins: usize) -> Vec<f64> {
    match bins {
        0 | 1 => Vec::new(),
        2 => vec![d],
        _ => {
            let r = 6f64.powf(1.0 / (bins - 2) as f64);
            (0..bins - 1).map(|i| d * r.powi(i as i32)).collect()
        }
    }
}

/// Simulates the recolourable record of `fiber` (its absorption set to 0; cross-section,
/// index, roughness and medium as described).
pub fn simulate(
    fiber: &Fiber,
    s: &Settings,
    progress: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<(Recolourable, SimulationReport)> {
    simulate_part(fiber, s, 0..s.tracing.grid.cells(), progress, cancel)?.into_record()
}

/// The record's part over incoming cells `cells` (flat `t_i * n_phi + p_i`): the whole record
/// when they are all, else a shard that `filum merge` joins with the others
/// ([`Recolourable::from_merged`]). Each cell's paths depend only on (seed, cell), so merged
/// shards equal the whole run bit for bit.
pub fn simulate_part(
    fiber: &Fiber,
    s: &Settings,
    cells: Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<RecolourablePart> {
    if s.bins == 0 || s.bins > 64 {
        return Err(Error::input(format!(
            "bins = {}: need 1 to 64 length bins",
            s.bins
        )));
    }
    let (cs, optics) = fiber.build(0.0)?;
    let edges = default_edges(cs.reference_diameter(), s.bins);
    simulate_with(fiber, &cs, &optics, &edges, s, cells, progress, cancel)
}

/// The whole record of [`simulate_with`], without progress or cancel.
pub fn record_with(
    fiber: &Fiber,
    cs: &filum_simulate::cross_section::CrossSection,
    optics: &filum_simulate::transport::Optics,
    edges: &[f64],
    s: &Settings,
) -> Result<(Recolourable, SimulationReport)> {
    let cells = 0..s.tracing.grid.cells();
    simulate_with(fiber, cs, optics, edges, s, cells, &|_| {}, None)?.into_record()
}

/// [`simulate_part`] with the transport given: `cs` and `optics` of `fiber` (whose absorption
/// is set to 0 here) and the interior length-bin edges (um; `s.bins` is not used). Tests use it
/// to trace with roulette off, which makes the record's paths those of a dyed brute-force run
/// with the same seed.
#[allow(clippy::too_many_arguments)]
pub fn simulate_with(
    fiber: &Fiber,
    cs: &filum_simulate::cross_section::CrossSection,
    optics: &filum_simulate::transport::Optics,
    edges: &[f64],
    s: &Settings,
    cells: Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<RecolourablePart> {
    let optics = filum_simulate::transport::Optics {
        sigma_a: [0.0; 3],
        ..*optics
    };
    let setup = s.tracing.setup(cs, &optics, Record::LengthBins(edges));
    let symmetry = setup.symmetry;
    let source = Source {
        kind: "recolourable".into(),
        model: fiber.name.clone(),
        params: serde_json::json!({
            "fiber": fiber, "symmetry": symmetry,
            "estimator": setup.estimator, "reciprocal": setup.reciprocal, "sampler": setup.sampler,
        }),
    };
    let part = simulate_cells(&setup, cells, progress, cancel)?;
    Ok(RecolourablePart {
        meta: setup.table_meta(source),
        extra: ShardExtra {
            format_version: FORMAT_VERSION,
            length_edges_um: edges.to_vec(),
            fiber: fiber.clone(),
        },
        part,
    })
}

/// What a recolourable record's shards carry beyond the array's metadata (the shard's `extra`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShardExtra {
    format_version: u32,
    length_edges_um: Vec<f64>,
    fiber: Fiber,
}

/// The key under which a shard's `extra` holds a recolourable record's [`ShardExtra`].
const EXTRA_KEY: &str = "recolourable";

/// Some incoming cells of a recolourable record, as simulated.
pub struct RecolourablePart {
    meta: TableMeta,
    extra: ShardExtra,
    part: Part,
}

impl RecolourablePart {
    /// Incoming cells covered.
    pub fn cells(&self) -> Range<usize> {
        self.part.cells.clone()
    }

    /// Whether these are all the grid's incoming cells.
    pub fn is_whole(&self) -> bool {
        self.part.cells == (0..self.meta.n_theta * self.meta.n_phi)
    }

    /// The simulation's figures over these cells.
    pub fn report(&self) -> SimulationReport {
        self.part.sums.report(self.part.cells.len())
    }

    /// Interior length-bin edges, um.
    pub fn length_edges_um(&self) -> &[f64] {
        &self.extra.length_edges_um
    }

    /// Floats stored per (incoming, outgoing) cell pair.
    pub fn floats_per_cell(&self) -> usize {
        self.meta.channels
    }

    /// Writes these cells as a shard for `filum merge` (atomically).
    pub fn write_shard(&self, path: &Path) -> Result<()> {
        let extra = serde_json::json!({ EXTRA_KEY: self.extra });
        filum_simulate::shard::write_shard(path, &self.meta, &self.part, Some(&extra))
    }

    /// The whole record; refused for a part of the grid (write it as a shard).
    pub fn into_record(self) -> Result<(Recolourable, SimulationReport)> {
        let (record, report) = assemble(self.meta, vec![self.part])?;
        Ok((Recolourable::new(self.extra, record, &report)?, report))
    }
}

impl Recolourable {
    fn new(extra: ShardExtra, record: Table, report: &SimulationReport) -> Result<Recolourable> {
        let meta = RecolourableMeta {
            format_version: extra.format_version,
            record: record.meta().clone(),
            length_edges_um: extra.length_edges_um,
            fiber: extra.fiber,
            simulation: serde_json::to_value(report).expect("a report serialises"),
        };
        meta.check().map_err(Error::input)?;
        Ok(Recolourable { meta, record })
    }

    /// The record that merged shards of `simulate_part` make. Shards without a recolourable
    /// `extra` (a table's) or with another one are refused, naming `file` (the first shard).
    pub fn from_merged(m: Merged, file: &Path) -> Result<Recolourable> {
        let bad = |e: String| Error::bad_file(file, format!("shard metadata: extra: {e}"));
        let extra = m
            .extra
            .ok_or_else(|| bad("none: the shards are a table's".into()))?;
        let inner = extra
            .get(EXTRA_KEY)
            .ok_or_else(|| bad(format!("no `{EXTRA_KEY}` entry: not a shard filum wrote")))?;
        let extra: ShardExtra =
            serde_json::from_value(inner.clone()).map_err(|e| bad(e.to_string()))?;
        if extra.format_version != FORMAT_VERSION {
            return Err(bad(format!(
                "recolourable format version {} (this filum reads {FORMAT_VERSION})",
                extra.format_version
            )));
        }
        Recolourable::new(extra, m.table, &m.report).map_err(|e| bad(e.to_string()))
    }

    /// Metadata.
    pub fn meta(&self) -> &RecolourableMeta {
        &self.meta
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.record.grid()
    }

    /// Floats stored per (incoming, outgoing) cell pair.
    pub fn floats_per_cell(&self) -> usize {
        self.record.channels()
    }

    /// Writes the record (atomically).
    pub fn write(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec(&self.meta).expect("recolourable metadata serialises");
        write_trailed(
            path,
            &self.meta.record.shape(),
            self.record.values(),
            &json,
            RECOLOURABLE_MAGIC,
        )
    }

    /// Reads a record, checking its structure and values.
    pub fn open(path: &Path) -> Result<Recolourable> {
        let t = open_trailed(path, RECOLOURABLE_MAGIC, "filum recolourable record")?;
        let bad = |m: String| Error::bad_file(path, m);
        let meta: RecolourableMeta =
            serde_json::from_slice(t.json()).map_err(|e| bad(format!("metadata: {e}")))?;
        if meta.format_version != FORMAT_VERSION {
            return Err(bad(format!(
                "recolourable format version {} (this filum reads {FORMAT_VERSION})",
                meta.format_version
            )));
        }
        meta.check().map_err(|e| bad(format!("metadata: {e}")))?;
        if t.header.shape != meta.record.shape() {
            return Err(bad(format!(
                "shape mismatch: the array has shape {:?}, the metadata says {:?}",
                t.header.shape,
                meta.record.shape()
            )));
        }
        let values = t.values().to_vec();
        if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(bad(format!("holds an invalid value {v}")));
        }
        let record = Table::new(meta.record.clone(), values)?;
        Ok(Recolourable { meta, record })
    }

    /// The table of absorption `sigma` (1/um per channel), with `source` as its provenance.
    pub fn table(&self, sigma: [f64; 3], source: Source) -> Result<Table> {
        if let Some((c, s)) = sigma
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s >= 0.0))
        {
            return Err(Error::input(format!(
                "sigma_a[{c}] = {s}: an absorption coefficient is finite and >= 0 (1/um)"
            )));
        }
        let grid = self.grid();
        let nc = self.record.channels();
        let k = (nc - 1) / 2;
        let mut meta = TableMeta::rgb(grid, source);
        meta.samples_per_cell = self.meta.record.samples_per_cell;
        meta.seed = self.meta.record.seed;
        meta.projected_width = self.meta.record.projected_width.clone();
        let mut values = vec![0.0f32; grid.cells() * grid.cells() * 3];
        values
            .par_chunks_mut(grid.cells() * 3)
            .enumerate()
            .for_each(|(ki, out)| {
                let rec = self.record.slice_flat(ki);
                for (o, cell) in rec.chunks_exact(nc).enumerate() {
                    let mut f = [cell[0] as f64; 3];
                    for b in 0..k {
                        let (w, m) = (cell[1 + 2 * b] as f64, cell[2 + 2 * b] as f64);
                        if w > 0.0 {
                            let mean = m / w;
                            for c in 0..3 {
                                f[c] += w * (-sigma[c] * mean).exp();
                            }
                        }
                    }
                    for c in 0..3 {
                        out[3 * o + c] = f[c] as f32;
                    }
                }
            });
        Table::new(meta, values)
    }

    /// The table at depth of shade `dos` with the fiber's own dye, or with a dye of
    /// absorptivity `epsilon` (1/um per % owf).
    pub fn at_dos(&self, dos: f64, epsilon: Option<[f64; 3]>) -> Result<Table> {
        let sigma = dos::absorption(&self.meta.fiber, dos, epsilon)?;
        let mut params = serde_json::json!({
            "fiber": self.meta.fiber,
            "dos": dos,
            "sigma_a": sigma,
            "length_edges_um": self.meta.length_edges_um,
        });
        if let Some(e) = epsilon {
            params["epsilon"] = serde_json::json!(e);
        }
        // How the record was traced holds for every table made from it (`filum check` reads
        // `reciprocal` to tell whether reciprocity is built in).
        for key in ["estimator", "reciprocal", "sampler"] {
            if let Some(v) = self.meta.record.source.params.get(key) {
                params[key] = v.clone();
            }
        }
        let source = Source {
            kind: "recoloured".into(),
            model: self.meta.fiber.name.clone(),
            params,
        };
        let mut t = self.table(sigma, source)?;
        t.meta_mut().depth_of_shade = Some(dos);
        Ok(t)
    }
}

/// What a recolourable record holds (`filum info`).
#[derive(Debug, Serialize, Deserialize)]
pub struct RecordInfo {
    /// Its kind and grid.
    #[serde(flatten)]
    pub grid: filum_core::info::FileGrid,
    /// The fiber (its own absorption and dye are applied when recolouring).
    pub fiber: Fiber,
    /// Interior edges of the length bins, um.
    pub length_edges_um: Vec<f64>,
    /// Floats stored per cell pair.
    pub floats_per_cell: usize,
    /// Albedo statistics of the clear fiber (DoS 0, no absorption) over the incoming cells.
    pub clear_albedo: filum_core::check::Stats,
    /// The simulation's figures (noise of the clear table).
    pub simulation: serde_json::Value,
}

/// Opens the record at `path` and describes it.
pub fn record_info(path: &Path) -> Result<RecordInfo> {
    let r = Recolourable::open(path)?;
    let clear = r.table([0.0; 3], r.meta().record.source.clone())?;
    Ok(RecordInfo {
        grid: filum_core::info::FileGrid::of(
            path,
            "recolourable",
            r.grid(),
            r.meta().record.channels,
        )?,
        fiber: r.meta().fiber.clone(),
        length_edges_um: r.meta().length_edges_um.clone(),
        floats_per_cell: r.floats_per_cell(),
        clear_albedo: filum_core::check::Stats::of(filum_core::check::albedo_mean_per_cell(&clear)),
        simulation: r.meta().simulation.clone(),
    })
}
