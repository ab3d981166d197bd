//! `filum simulate`: the virtual goniometer on a fiber description into a table (or a shard).

use super::{file_bytes, print_report};
use crate::progress;
use filum_core::{check, file, Error, Grid, Result, Source};
use filum_simulate::goniometer::{
    assemble, simulate_cells, Estimator, Part, Setup, SimulationReport,
};
use filum_simulate::symmetry::FiberSymmetry;
use filum_simulate::{fiber, shard};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::PathBuf;

/// Arguments of `filum simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A preset name (`filum fibers` lists them) or a fiber description TOML file.
    #[arg(long)]
    pub fiber: String,
    /// Depth of shade: dye concentration in % on weight of fiber.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub dos: f64,
    /// Cell size in degrees (must divide 180).
    #[arg(long, default_value_t = 2.0)]
    pub res: f64,
    /// Paths per incoming cell.
    #[arg(long, default_value_t = 10_000)]
    pub samples: u64,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Only incoming cells A..B (flat index t_i * n_phi + p_i): writes a shard for `filum merge`.
    #[arg(long, value_parser = parse_range, conflicts_with = "shard")]
    pub cells: Option<Range<usize>>,
    /// Only shard I of N (0-based, equal ranges of incoming cells): writes a shard.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Exploit the fiber's exact symmetries (`auto`: z-mirror without tilt, the outline's
    /// mirrors, rotations of a circle): trace one incoming cell per orbit, copy the rest.
    /// Faster by the orbit size; the table is then exactly symmetric.
    #[arg(long, value_enum, default_value = "none")]
    pub symmetry: SymmetryArg,
    /// How exits reach the table: `bin` adds each exit to its one cell; `splat` integrates
    /// each rough exit's lobe over the cells it covers (next-event splatting: the same
    /// expectation, less noise per path, but 2-12x slower to a given noise for every preset,
    /// measured by `filum bench simulate`; docs/simulate.md).
    #[arg(long, value_enum, default_value = "bin")]
    pub estimator: EstimatorArg,
    /// Trace in rounds until the table's split_half_nrmse is at or below this (`--samples`
    /// is then the first round's paths per cell); the rounds are in `--json`.
    #[arg(long, conflicts_with_all = ["cells", "shard", "recolourable"])]
    pub target_noise: Option<f64>,
    /// With --target-noise: stop before a round that would end after this many seconds.
    #[arg(long, requires = "target_noise")]
    pub max_seconds: Option<f64>,
    /// Write a recolourable record of the clear fiber instead of a table: per cell, the
    /// paths' weights binned by their length inside the material, from which `filum dos
    /// recolour` makes the table of any DoS and dye (docs/recolour.md).
    #[arg(long)]
    pub recolourable: bool,
    /// Length bins of a recolourable record (9 floats per cell with 4, the storage of three
    /// RGB tables).
    #[arg(long, default_value_t = filum_recolour::recolourable::DEFAULT_BINS, requires = "recolourable")]
    pub length_bins: usize,
    /// Output file (a table, a shard with --cells/--shard, or a recolourable record).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--symmetry`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SymmetryArg {
    /// Trace every incoming cell.
    None,
    /// Every symmetry the fiber has.
    Auto,
}

/// `--estimator`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorArg {
    /// One exit, one cell.
    Bin,
    /// Next-event splatting of rough exits.
    Splat,
}

impl EstimatorArg {
    /// The library's estimator.
    pub fn estimator(self) -> Estimator {
        match self {
            EstimatorArg::Bin => Estimator::Bin,
            EstimatorArg::Splat => Estimator::Splat,
        }
    }
}

fn parse_range(s: &str) -> std::result::Result<Range<usize>, String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("{s:?}: expected A..B, e.g. 0..4050"))?;
    let a: usize = a
        .trim()
        .parse()
        .map_err(|_| format!("{a:?} is not a cell index"))?;
    let b: usize = b
        .trim()
        .parse()
        .map_err(|_| format!("{b:?} is not a cell index"))?;
    if a >= b {
        return Err(format!("{s:?}: the range is empty"));
    }
    Ok(a..b)
}

fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("{s:?}: expected I/N, e.g. 0/16"))?;
    let i: usize = i
        .trim()
        .parse()
        .map_err(|_| format!("{i:?} is not a shard index"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("{n:?} is not a shard count"))?;
    if n == 0 || i >= n {
        return Err(format!("{s:?}: need 0 <= I < N"));
    }
    Ok((i, n))
}

/// The incoming cells of shard `i` of `n` over `cells` cells: contiguous, sizes differ by <= 1.
pub fn shard_range(i: usize, n: usize, cells: usize) -> Range<usize> {
    (i * cells / n)..((i + 1) * cells / n)
}

/// Albedo statistics (mean of channels) of the slices of a part.
fn part_albedo(grid: Grid, part: &Part) -> check::Stats {
    let n = grid.cells() * 3;
    let omega: Vec<f64> = (0..grid.n_theta)
        .map(|t| grid.cell_solid_angle(t))
        .collect();
    check::Stats::of(part.values.chunks(n).map(|s| {
        s.iter()
            .enumerate()
            .map(|(o, v)| *v as f64 * omega[o / 3 / grid.n_phi])
            .sum::<f64>()
            / 3.0
    }))
}

/// Memory a simulation of `run_cells` incoming cells on `grid` holds: its part of the table in
/// f32 and the accumulators of the two halves of the noise estimate in f64, per channel.
pub fn simulation_bytes(run_cells: usize, grid: Grid) -> u128 {
    run_cells as u128 * grid.cells() as u128 * 3 * (4 + 2 * 8)
}

/// The incoming cells `--cells` or `--shard` selects on `grid` (all of them by default).
fn incoming_cells(a: &Args, grid: Grid) -> Result<Range<usize>> {
    match (&a.cells, a.shard) {
        (Some(r), _) => {
            if r.end > grid.cells() {
                return Err(Error::input(format!(
                    "--cells {}..{}: the {} degree grid has incoming cells 0..{}",
                    r.start,
                    r.end,
                    a.res,
                    grid.cells()
                )));
            }
            Ok(r.clone())
        }
        (None, Some((i, n))) => {
            if n > grid.cells() {
                return Err(Error::input(format!(
                    "--shard {i}/{n}: more shards than the {} incoming cells",
                    grid.cells()
                )));
            }
            Ok(shard_range(i, n, grid.cells()))
        }
        (None, None) => Ok(0..grid.cells()),
    }
}

/// The `--json` report of `filum simulate`: a table or a table's shard, or a recolourable
/// record or its shard.
#[derive(Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Report {
    /// A table or its shard.
    Table(TableRun),
    /// A recolourable record or its shard.
    Recolourable(RecolourableRun),
}

/// What a simulation of a table (or a shard of one) did.
#[derive(Debug, Serialize, Deserialize)]
pub struct TableRun {
    /// The file written.
    pub output: PathBuf,
    /// `table` or `shard`.
    pub kind: String,
    /// The fiber's name.
    pub fiber: String,
    /// Depth of shade, % owf.
    pub dos: f64,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell (all rounds).
    pub samples: Option<u64>,
    /// The seed.
    pub seed: u64,
    /// Incoming cells `[start, end)` simulated.
    pub cells: [usize; 2],
    /// The symmetries used.
    pub symmetry: FiberSymmetry,
    /// How exits reach the table.
    pub estimator: Estimator,
    /// Incoming cells traced (the others are symmetric copies).
    pub traced_cells: usize,
    /// Threads.
    pub threads: usize,
    /// The simulation's figures.
    #[serde(flatten)]
    pub simulation: SimulationReport,
    /// Paths per second per thread.
    pub paths_per_s_per_thread: f64,
    /// Albedo statistics over the simulated incoming cells.
    pub albedo: check::Stats,
    /// The asked noise (`--target-noise`).
    pub target_noise: Option<f64>,
    /// Whether it was reached (with `--target-noise`).
    pub reached: Option<bool>,
    /// The rounds (with `--target-noise`).
    pub rounds: Option<Vec<filum_simulate::rounds::Round>>,
    /// Bytes written.
    pub bytes: u64,
}

/// What a simulation of a recolourable record (or a shard of one) did.
#[derive(Debug, Serialize, Deserialize)]
pub struct RecolourableRun {
    /// The file written.
    pub output: PathBuf,
    /// `recolourable` or `recolourable shard`.
    pub kind: String,
    /// The fiber's name.
    pub fiber: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell.
    pub samples: u64,
    /// The seed.
    pub seed: u64,
    /// Incoming cells `[start, end)` simulated.
    pub cells: [usize; 2],
    /// The symmetries used.
    pub symmetry: FiberSymmetry,
    /// Incoming cells traced.
    pub traced_cells: usize,
    /// Length bins.
    pub length_bins: usize,
    /// Interior bin edges, um.
    pub length_edges_um: Vec<f64>,
    /// Floats stored per cell pair.
    pub floats_per_cell: usize,
    /// Threads.
    pub threads: usize,
    /// The simulation's figures (of the clear fiber).
    #[serde(flatten)]
    pub simulation: SimulationReport,
    /// Bytes written.
    pub bytes: u64,
}

/// Traces the incoming cells `cells` (`traced` of them traced, the rest symmetric copies) with
/// a progress bar: in rounds to `--target-noise`, or once with `--samples`.
fn trace(
    a: &Args,
    setup: &Setup,
    cells: Range<usize>,
    traced: usize,
    name: &str,
) -> Result<(Part, Option<filum_simulate::rounds::Outcome>)> {
    let quiet = a.quiet || a.json;
    let cancel = Some(filum_core::interrupt::flag());
    let Some(target) = a.target_noise else {
        let pb = progress::paths_bar(traced as u64 * a.samples, name, quiet);
        let samples = a.samples;
        let part = simulate_cells(setup, cells, &|n| pb.inc(n as u64 * samples), cancel)?;
        pb.finish_and_clear();
        return Ok((part, None));
    };
    // One bar, restarted for every round (its length is known only then).
    let bar = progress::paths_bar(traced as u64 * a.samples, name, quiet);
    let step = std::sync::atomic::AtomicU64::new(a.samples);
    let (part, outcome) = filum_simulate::rounds::simulate_to_noise(
        setup,
        target,
        a.max_seconds,
        &mut |r, n| {
            step.store(n, std::sync::atomic::Ordering::Relaxed);
            bar.set_length(traced as u64 * n);
            bar.set_position(0);
            bar.set_message(format!("{name} round {}", r + 1));
        },
        &|k| bar.inc(k as u64 * step.load(std::sync::atomic::Ordering::Relaxed)),
        cancel,
    )?;
    bar.finish_and_clear();
    Ok((part, Some(outcome)))
}

/// Simulates and writes; returns the figures.
pub fn simulate(a: &Args) -> Result<Report> {
    super::refuse_clobber(&[std::path::Path::new(&a.fiber)], &[("-o", &a.output)])?;
    super::check_output(&a.output)?;
    let fib = fiber::load(&a.fiber)?;
    if a.recolourable {
        return simulate_recolourable(a, &fib);
    }
    let (cs, optics) = fib
        .build(a.dos)
        .map_err(|e| super::flag_error(e, &[("dos", "--dos")]))?;
    let grid = Grid::from_res_deg(a.res).map_err(|e| Error::input(format!("--res: {e}")))?;
    if a.samples < 2 {
        return Err(Error::input(format!(
            "--samples {}: need at least 2 paths per incoming cell",
            a.samples
        )));
    }
    let cells = incoming_cells(a, grid)?;
    super::check_memory(
        simulation_bytes(cells.len(), grid),
        &format!(
            "a {} degree simulation of {} incoming cells",
            a.res,
            cells.len()
        ),
        "use a coarser --res, or split the work with --shard I/N",
    )?;
    let partial = cells.len() != grid.cells();
    let estimator = a.estimator.estimator();
    if let Some(t) = a.target_noise {
        filum_simulate::rounds::check_target(t)
            .map_err(|e| super::flag_error(e, &[("target_noise", "--target-noise")]))?;
        if let Some(m) = a.max_seconds {
            if !(m.is_finite() && m > 0.0) {
                return Err(Error::input(format!(
                    "--max-seconds {m}: need a positive number of seconds"
                )));
            }
        }
    }
    let symmetry = match a.symmetry {
        SymmetryArg::None => FiberSymmetry::none(),
        SymmetryArg::Auto => FiberSymmetry::detect(&cs, &optics),
    };
    let setup = Setup {
        cs: &cs,
        optics: &optics,
        grid,
        samples: a.samples,
        seed: a.seed,
        symmetry,
        record: filum_simulate::goniometer::Record::Rgb,
        estimator,
    };
    let source = Source {
        kind: "simulated".into(),
        model: fib.name.clone(),
        params: serde_json::json!({
            "fiber": fib, "dos": a.dos, "symmetry": symmetry, "estimator": estimator,
        }),
    };
    let mut meta = setup.table_meta(source);
    meta.depth_of_shade = Some(a.dos);
    let traced = setup.traced_cells(cells.clone());
    let (part, rounds) = trace(a, &setup, cells.clone(), traced, &fib.name)?;
    if let Some(o) = &rounds {
        meta.samples_per_cell = o.rounds.last().map(|r| r.total_samples);
    }
    let total_samples = meta.samples_per_cell;
    let albedo = part_albedo(grid, &part);
    let report = part.sums.report(cells.len());
    if partial {
        shard::write_shard(&a.output, &meta, &part, None)?;
    } else {
        let (table, _) = assemble(meta, vec![part])?;
        file::write_table(&a.output, &table)?;
    }
    let threads = rayon::current_num_threads();
    Ok(Report::Table(TableRun {
        output: a.output.clone(),
        kind: if partial { "shard" } else { "table" }.into(),
        fiber: fib.name.clone(),
        dos: a.dos,
        res_deg: grid.res_deg(),
        samples: total_samples,
        seed: a.seed,
        cells: [cells.start, cells.end],
        symmetry,
        estimator,
        traced_cells: traced,
        threads,
        paths_per_s_per_thread: report.paths_per_s / threads as f64,
        simulation: report,
        albedo,
        target_noise: a.target_noise,
        reached: rounds.as_ref().map(|r| r.reached),
        rounds: rounds.map(|r| r.rounds),
        bytes: file_bytes(&a.output)?,
    }))
}

/// `filum simulate --recolourable`: the clear fiber's record.
fn simulate_recolourable(a: &Args, fib: &fiber::Fiber) -> Result<Report> {
    use filum_recolour::recolourable::{self, Settings};
    if a.dos != 0.0 {
        return Err(Error::input(format!(
            "--dos {}: a recolourable record is of the clear fiber; give the DoS to `filum dos \
             recolour RECORD --dos {}`",
            a.dos, a.dos
        )));
    }
    let grid = Grid::from_res_deg(a.res).map_err(|e| Error::input(format!("--res: {e}")))?;
    if a.samples < 2 {
        return Err(Error::input(format!(
            "--samples {}: need at least 2 paths per incoming cell",
            a.samples
        )));
    }
    if a.length_bins == 0 || a.length_bins > 64 {
        return Err(Error::input(format!(
            "--length-bins {}: need 1 to 64 bins",
            a.length_bins
        )));
    }
    let cells = incoming_cells(a, grid)?;
    super::check_memory(
        recolourable::record_bytes(grid, a.length_bins) * cells.len() as u128
            / grid.cells() as u128,
        &format!(
            "a {} degree recolourable record of {} incoming cells with {} length bins",
            a.res,
            cells.len(),
            a.length_bins
        ),
        "use a coarser --res, fewer --length-bins, or split the work with --shard I/N",
    )?;
    let s = Settings {
        grid,
        samples: a.samples,
        seed: a.seed,
        symmetry: a.symmetry == SymmetryArg::Auto,
        bins: a.length_bins,
    };
    let (cs, optics) = fib.build(0.0)?;
    let sym = if s.symmetry {
        FiberSymmetry::detect(&cs, &optics)
    } else {
        FiberSymmetry::none()
    };
    let probe = Setup {
        cs: &cs,
        optics: &optics,
        grid,
        samples: a.samples,
        seed: a.seed,
        symmetry: sym,
        record: filum_simulate::goniometer::Record::Rgb,
        estimator: filum_simulate::goniometer::Estimator::Bin,
    };
    let traced = probe.traced_cells(cells.clone());
    let pb = progress::paths_bar(traced as u64 * a.samples, &fib.name, a.quiet || a.json);
    let samples = a.samples;
    let part = recolourable::simulate_part(
        fib,
        &s,
        cells.clone(),
        &|n| pb.inc(n as u64 * samples),
        Some(filum_core::interrupt::flag()),
    )?;
    pb.finish_and_clear();
    let (edges, floats) = (part.length_edges_um().to_vec(), part.floats_per_cell());
    let whole = part.is_whole();
    let report = if whole {
        let (rec, report) = part.into_record()?;
        rec.write(&a.output)?;
        report
    } else {
        part.write_shard(&a.output)?;
        part.report()
    };
    Ok(Report::Recolourable(RecolourableRun {
        output: a.output.clone(),
        kind: if whole {
            "recolourable"
        } else {
            "recolourable shard"
        }
        .into(),
        fiber: fib.name.clone(),
        res_deg: grid.res_deg(),
        samples: a.samples,
        seed: a.seed,
        cells: [cells.start, cells.end],
        symmetry: sym,
        traced_cells: traced,
        length_bins: a.length_bins,
        length_edges_um: edges,
        floats_per_cell: floats,
        threads: rayon::current_num_threads(),
        simulation: report,
        bytes: file_bytes(&a.output)?,
    }))
}

/// Runs `filum simulate`.
pub fn run(a: Args) -> Result<()> {
    let r = simulate(&a)?;
    if a.json {
        print_report(&r);
        return Ok(());
    }
    match &r {
        Report::Recolourable(v) => {
            println!(
            "wrote {} {} ({} bytes, {} floats per cell): {} paths in {:.1} s ({:.2} M/s), clear \
             split_half_nrmse {:.4}",
            if v.kind == "recolourable" { "recolourable record" } else { "recolourable shard" },
            v.output.display(),
            v.bytes,
            v.floats_per_cell,
            v.simulation.paths,
            v.simulation.seconds,
            v.simulation.paths_per_s / 1e6,
            v.simulation.split_half_nrmse,
        )
        }
        Report::Table(v) => println!(
            "wrote {} {} ({} bytes): {} paths in {:.1} s ({:.2} M/s), albedo mean {:.4} \
             [{:.4}, {:.4}], microfacet_loss {:.4}, energy_lost {:.1e}, split_half_nrmse {:.4}",
            v.kind,
            v.output.display(),
            v.bytes,
            v.simulation.paths,
            v.simulation.seconds,
            v.simulation.paths_per_s / 1e6,
            v.albedo.mean,
            v.albedo.min,
            v.albedo.max,
            v.simulation.microfacet_loss,
            v.simulation.energy_lost,
            v.simulation.split_half_nrmse,
        ),
    }
    Ok(())
}
