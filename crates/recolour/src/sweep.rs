//! Brute-force tables over a range of depths of shade, with a manifest (`filum dos sweep`).
//!
//! Every DoS is simulated with the **same seed** (common random numbers): the paths of one
//! incoming cell start from the same uniforms at every DoS, and differ only where Russian
//! roulette (which looks at the weight, hence at the absorption) consumes a uniform. So a
//! sweep plays the faint rule ([`Roulette::Faint`]: only paths below 0.05 in every channel),
//! not `filum simulate`'s default, which ends dimmed paths much sooner and at a different
//! point at each DoS (measured on cotton at 10 degrees, 4000 paths: the study's best mean
//! nrmse in DoS space 0.061 with the faint rule, 0.101 with the default). The sweep's tables
//! are then correlated, so the difference between an interpolated table and the brute-force
//! one at the same DoS is mostly the interpolation's bias, not the noise of two independent
//! simulations; the study (`crate::study`) still quotes each table's own noise
//! (`split_half_nrmse`) as the floor below which its figures mean nothing. Independent seeds
//! would add that noise to every figure of the study.
//!
//! Otherwise each table is traced as `filum simulate` traces a whole table by default (the
//! estimator measured faster for the fiber and grid, with reciprocal estimates), so that a
//! sweep and a recolourable record of the same settings have the same noise per path; a
//! reciprocal table is still traced on the same paths at every DoS, and stays correlated the
//! same way.

use crate::dos::Spacing;
use filum_core::{file, Error, Result, Source, Table};
use filum_simulate::fiber::Fiber;
use filum_simulate::goniometer::{
    assemble, simulate_cells, Estimator, Record, Setup, SimulationReport,
};
use filum_simulate::job::Tracing;
use filum_simulate::transport::{Optics, Roulette};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// The file that describes a sweep's folder.
pub const MANIFEST: &str = "manifest.json";

/// What a sweep's folder holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// Always `"filum dos sweep"`.
    pub kind: String,
    /// The fiber.
    pub fiber: Fiber,
    /// DoS values, ascending, % owf.
    pub dos: Vec<f64>,
    /// Their spacing.
    pub spacing: Spacing,
    /// Table file names, relative to the folder, one per DoS.
    pub tables: Vec<String>,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell.
    pub samples: u64,
    /// The one seed of every table.
    pub seed: u64,
    /// Whether the fiber's symmetries were exploited.
    pub symmetry: bool,
    /// How the exits reached the tables (manifests older than this field were binned).
    #[serde(default = "binned")]
    pub estimator: Estimator,
    /// Whether each entry is the mean of its forward and reciprocal estimates (manifests
    /// older than this field were forward only).
    #[serde(default)]
    pub reciprocal: bool,
    /// Each table's simulation figures.
    pub reports: Vec<SimulationReport>,
}

fn binned() -> Estimator {
    Estimator::Bin
}

/// How to simulate each table of a sweep (the seed is the same for every DoS).
pub type Settings = Tracing;

/// The table file name of sweep entry `i`.
pub fn table_name(i: usize) -> String {
    format!("dos_{i:02}.filum")
}

/// Paths the sweep traces (for a progress bar).
pub fn paths(fiber: &Fiber, count: usize, s: &Settings) -> Result<u64> {
    let (cs, optics) = fiber.build(0.0)?;
    let setup = setup(s, &cs, &optics);
    Ok(setup.traced_cells(0..s.grid.cells()) as u64 * s.samples * count as u64)
}

/// The goniometer's setup of one sweep table (RGB record, the sweep's choices).
pub fn setup<'a>(
    s: &Settings,
    cs: &'a filum_simulate::cross_section::CrossSection,
    optics: &'a filum_simulate::transport::Optics,
) -> Setup<'a> {
    s.setup(cs, optics, Record::Rgb)
}

/// Simulates the table of `fiber` at depth of shade `dos` (what `filum simulate` does, with
/// the sweep's faint roulette).
pub fn simulate_at(
    fiber: &Fiber,
    dos: f64,
    s: &Settings,
    progress: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<(Table, SimulationReport)> {
    let (cs, optics) = fiber.build(dos)?;
    let optics = Optics {
        roulette: Roulette::Faint,
        ..optics
    };
    let setup = setup(s, &cs, &optics);
    let symmetry = setup.symmetry;
    let source = Source {
        kind: "simulated".into(),
        model: fiber.name.clone(),
        params: serde_json::json!({
            "fiber": fiber, "dos": dos, "symmetry": symmetry,
            "estimator": setup.estimator, "reciprocal": setup.reciprocal, "sampler": setup.sampler,
            "roulette": optics.roulette,
        }),
    };
    let mut meta = setup.table_meta(source);
    meta.depth_of_shade = Some(dos);
    let part = simulate_cells(&setup, 0..s.grid.cells(), progress, cancel)?;
    assemble(meta, vec![part])
}

/// Runs a sweep into `dir` (created if missing): one table per DoS, then the manifest. Each
/// file is written atomically, the manifest last, so a folder with a manifest is complete.
/// `progress(paths)` is called as cells finish.
pub fn run(
    fiber: &Fiber,
    dos: &[f64],
    spacing: Spacing,
    s: &Settings,
    dir: &Path,
    progress: &(dyn Fn(u64) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<Manifest> {
    if dos.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::input(format!(
            "DoS values {dos:?}: must ascend strictly"
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut reports = Vec::with_capacity(dos.len());
    let mut tables = Vec::with_capacity(dos.len());
    for (i, &d) in dos.iter().enumerate() {
        let samples = s.samples;
        let (t, r) = simulate_at(fiber, d, s, &|n| progress(n as u64 * samples), cancel)?;
        let name = table_name(i);
        file::write_table(&dir.join(&name), &t)?;
        tables.push(name);
        reports.push(r);
    }
    let m = Manifest {
        kind: "filum dos sweep".into(),
        fiber: fiber.clone(),
        dos: dos.to_vec(),
        spacing,
        tables,
        res_deg: s.grid.res_deg(),
        samples: s.samples,
        seed: s.seed,
        symmetry: s.symmetry,
        estimator: s.estimator,
        reciprocal: s.reciprocal,
        reports,
    };
    let json = serde_json::to_vec_pretty(&m).expect("a manifest serialises");
    file::atomic_write(&dir.join(MANIFEST), |w| {
        use std::io::Write;
        w.write_all(&json)
    })?;
    Ok(m)
}

/// Reads a sweep's manifest and opens its tables (structure and values checked; each must
/// be the fiber's table at the manifest's DoS).
pub fn open(dir: &Path) -> Result<(Manifest, Vec<Table>)> {
    let (path, text) =
        file::read_folder_manifest(dir, MANIFEST, "a sweep's", "filum dos sweep -o DIR")?;
    let m: Manifest =
        serde_json::from_slice(&text).map_err(|e| Error::bad_file(&path, e.to_string()))?;
    if m.kind != "filum dos sweep" {
        return Err(Error::bad_file(
            &path,
            format!("kind {:?}: not a sweep manifest", m.kind),
        ));
    }
    if m.tables.len() != m.dos.len() || m.dos.len() < 4 {
        return Err(Error::bad_file(
            &path,
            format!(
                "{} tables for {} DoS values: a study needs at least 4 of each (three anchors \
                 and one to measure), as many tables as values",
                m.tables.len(),
                m.dos.len()
            ),
        ));
    }
    if m.dos
        .windows(2)
        .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(Error::bad_file(
            &path,
            format!("dos {:?}: must ascend", m.dos),
        ));
    }
    let mut tables = Vec::with_capacity(m.tables.len());
    for (name, d) in m.tables.iter().zip(&m.dos) {
        if Path::new(name).components().count() != 1 {
            return Err(Error::bad_file(
                &path,
                format!("table {name:?}: must be a file name inside the sweep's folder"),
            ));
        }
        let p = dir.join(name);
        let t = file::open_table_checked(&p)?;
        if t.meta().depth_of_shade != Some(*d) {
            return Err(Error::bad_file(
                &p,
                format!(
                    "depth_of_shade {:?}, but the manifest says {d}",
                    t.meta().depth_of_shade
                ),
            ));
        }
        tables.push(t);
    }
    Ok((m, tables))
}
