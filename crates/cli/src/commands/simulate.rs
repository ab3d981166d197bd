//! `filum simulate`: the virtual goniometer on a fiber description into a table (or a shard).

use super::print_report;
use crate::progress;
use filum_core::{Error, Result};
use filum_recolour::jobs::{RecordJob, RecordRun};
use filum_simulate::fiber::{self, Fiber};
use filum_simulate::goniometer::Estimator;
use filum_simulate::job::{Cells, Hooks, Job, TableRun, TraceSpec};
use filum_simulate::sampler::Sampler;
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
    #[command(flatten)]
    pub estimation: Estimation,
    /// Trace in rounds until the table's split_half_nrmse is at or below this (`--samples`
    /// is then the first round's paths per cell); the rounds are in `--json`.
    #[arg(long, conflicts_with_all = ["cells", "shard", "recolourable"])]
    pub target_noise: Option<f64>,
    /// With --target-noise: a time cap; a round is shortened to the paths that fit in 90% of
    /// the time left, or left out where under a quarter of the first round fits (the first
    /// round, --samples paths per cell, always runs: it measures the rate).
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
    #[command(flatten)]
    pub print: super::Print,
}

/// How a simulation estimates its table, three choices of the same expectation with
/// different noise: `--estimator`, `--reciprocity` and `--sampler` (shared by `filum simulate`
/// and `filum dos sweep`).
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Estimation {
    /// How exits reach the table (the same expectation, different noise per second, measured
    /// by `filum bench simulate`; docs/simulate.md): `bin` adds each exit to its one cell;
    /// `split` walks each rough interface where leaving is final several times and bins every
    /// copy that leaves; `splat` integrates each rough exit's lobe over the cells it covers
    /// (2-12x slower than binning for every preset); `auto` takes `split` where the rough
    /// lobes span a cell or more (cotton at 2 and 4 degrees, rough custom fibers), else `bin`.
    #[arg(long, value_enum, default_value = "auto")]
    pub estimator: EstimatorArg,
    /// Also let every path estimate the entry with its two directions swapped (Helmholtz
    /// reciprocity), and store each entry's fixed-weight mean of its two estimates: up to
    /// half the variance at no extra tracing (docs/simulate.md). `auto`: on for a whole table
    /// or record with binned or split exits (a shard cannot: its reciprocal estimates come
    /// from other shards, so merged shards are forward-only tables).
    #[arg(long, value_enum, default_value = "auto")]
    pub reciprocity: Switch,
    /// How each path's uniforms are drawn (the same expectation, different noise;
    /// docs/simulate.md): `sobol` spreads the first 16 of them (the launch and the first
    /// events) over the paths of each half as an Owen-scrambled Sobol sequence, which lowers
    /// the noise of smooth fibers most; `random` draws every one independently, as filum's
    /// earlier tables were made.
    #[arg(long, value_enum, default_value = "sobol")]
    pub sampler: SamplerArg,
}

impl Estimation {
    /// The trace of every incoming cell of `fiber` without symmetries, with these choices
    /// (`None` where they leave it to filum).
    pub fn spec(self, fiber: Fiber, res_deg: f64, samples: u64, seed: u64) -> TraceSpec {
        TraceSpec {
            fiber,
            res_deg,
            samples,
            seed,
            cells: Cells::All,
            symmetry: false,
            estimator: self.estimator.estimator(),
            reciprocity: self.reciprocity.choice(),
            sampler: self.sampler.into(),
        }
    }
}

/// `--symmetry`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SymmetryArg {
    /// Trace every incoming cell.
    None,
    /// Every symmetry the fiber has.
    Auto,
}

/// An option that is on, off, or left to filum's choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Switch {
    /// Wherever it applies.
    Auto,
    /// Always (an error where it cannot apply).
    On,
    /// Never.
    Off,
}

impl Switch {
    /// The library's choice: `None` for `auto`.
    pub fn choice(self) -> Option<bool> {
        match self {
            Switch::Auto => None,
            Switch::On => Some(true),
            Switch::Off => Some(false),
        }
    }
}

/// `--sampler`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplerArg {
    /// Owen-scrambled Sobol points for each path's first uniforms.
    Sobol,
    /// Independent pseudo-random numbers.
    Random,
}

impl From<SamplerArg> for Sampler {
    fn from(s: SamplerArg) -> Sampler {
        match s {
            SamplerArg::Sobol => Sampler::Sobol,
            SamplerArg::Random => Sampler::Random,
        }
    }
}

/// `--estimator`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorArg {
    /// The one measured faster for the fiber and grid.
    Auto,
    /// One exit, one cell.
    Bin,
    /// Next-event splatting of rough exits.
    Splat,
    /// Exit splitting where leaving is final: several walks, each exit binned.
    Split,
}

impl EstimatorArg {
    /// The library's estimator (`None`: the preferred one).
    pub fn estimator(self) -> Option<Estimator> {
        Some(match self {
            EstimatorArg::Auto => return None,
            EstimatorArg::Bin => Estimator::Bin,
            EstimatorArg::Splat => Estimator::Splat,
            EstimatorArg::Split => Estimator::Split,
        })
    }
}

fn parse_range(s: &str) -> std::result::Result<Range<usize>, String> {
    parse_pair(s, "..", "A..B, e.g. 0..4050", ["cell index", "cell index"]).map(|(a, b)| a..b)
}

fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    parse_pair(s, "/", "I/N, e.g. 0/16", ["shard index", "shard count"])
}

/// Two counts joined by `sep`, each named in the error that refuses it.
fn parse_pair(
    s: &str,
    sep: &str,
    expected: &str,
    names: [&str; 2],
) -> std::result::Result<(usize, usize), String> {
    let (a, b) = s
        .split_once(sep)
        .ok_or_else(|| format!("{s:?}: expected {expected}"))?;
    let count = |v: &str, name: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("{v:?} is not a {name}"))
    };
    Ok((count(a, names[0])?, count(b, names[1])?))
}

/// The `--json` report of `filum simulate`: a table or a table's shard, or a recolourable
/// record or its shard.
#[derive(Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Report {
    /// A table or its shard.
    Table(TableRun),
    /// A recolourable record or its shard.
    Recolourable(RecordRun),
}

impl Args {
    fn cells(&self) -> Cells {
        match (&self.cells, self.shard) {
            (Some(r), _) => Cells::Range(r.clone()),
            (None, Some((index, count))) => Cells::Shard { index, count },
            (None, None) => Cells::All,
        }
    }
}

/// Simulates and writes; returns the figures.
pub fn simulate(a: &Args) -> Result<Report> {
    let fl = |e| super::flag_error(e, &["simulate"]);
    super::refuse_clobber(&[std::path::Path::new(&a.fiber)], &[("-o", &a.output)])?;
    let fib = fiber::load(&a.fiber)?;
    let bar = progress::paths_bar(0, &fib.name, a.print.hide_progress());
    let quiet = a.print.hide_progress();
    let mut start = |msg: &str, paths: u64| progress::restart(&bar, msg, paths, quiet);
    let paths = |n| bar.inc(n);
    // One bar, restarted for every pass (every round of a target noise).
    let hooks = Hooks {
        start: &mut start,
        paths: &paths,
        cancel: Some(filum_core::interrupt::flag()),
    };
    let trace = TraceSpec {
        cells: a.cells(),
        symmetry: a.symmetry == SymmetryArg::Auto,
        ..a.estimation.spec(fib, a.res, a.samples, a.seed)
    };
    let report = if a.recolourable {
        if a.dos != 0.0 {
            return Err(Error::input(format!(
                "--dos {}: a recolourable record is of the clear fiber; give the DoS to `filum dos \
                 recolour RECORD --dos {}`",
                a.dos, a.dos
            )));
        }
        let job = RecordJob {
            trace,
            length_bins: a.length_bins,
            output: a.output.clone(),
        };
        Report::Recolourable(job.run(hooks).map_err(fl)?)
    } else {
        let job = Job {
            trace,
            dos: a.dos,
            target_noise: a.target_noise,
            max_seconds: a.max_seconds,
            output: a.output.clone(),
        };
        Report::Table(job.run(hooks).map_err(fl)?)
    };
    bar.finish_and_clear();
    Ok(report)
}

/// Runs `filum simulate`.
pub fn run(a: Args) -> Result<()> {
    let r = simulate(&a)?;
    if a.print.json {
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
            "wrote {} {} ({} bytes): {} paths ({}{}, {}) in {:.1} s ({:.2} M/s), albedo mean {:.4} \
             [{:.4}, {:.4}], microfacet_loss {:.4}, energy_lost {:.1e}, split_half_nrmse {:.4}",
            v.kind,
            v.output.display(),
            v.bytes,
            v.simulation.paths,
            v.traced.estimator.name(),
            if v.traced.reciprocal { ", reciprocal" } else { "" },
            v.traced.sampler.name(),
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
