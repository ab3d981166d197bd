//! `filum dos`: depths of shade without a simulation each: sweeps, interpolation, the paper's
//! Figure 3 study, and recolouring a recolourable record (library: `filum-recolour`).

use super::emit;
use crate::progress;
use filum_core::{Error, Result};
use filum_recolour::dos::Spacing;
use filum_recolour::interpolate::Space;
use filum_recolour::jobs::{
    self, FamilyJob, FamilyReport, InterpolateReport, RecolourReport, StudyJob, StudyReport,
    SweepJob, SweepReport,
};
use filum_simulate::fiber;
use filum_simulate::job::TraceSpec;
use std::path::PathBuf;

/// Subcommands of `filum dos`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Brute-force tables for a range of depths of shade, with a manifest.
    Sweep(SweepArgs),
    /// A table or model at a new DoS, between anchors of other DoS.
    Interpolate(InterpolateArgs),
    /// The paper's Figure 3: three-anchor interpolation error over a sweep.
    Study(StudyArgs),
    /// The table of any DoS and dye from a recolourable record (`filum simulate --recolourable`).
    Recolour(RecolourArgs),
    /// Mixtures fitted at a few DoS of a recolourable record: the compact model of any DoS.
    Family(FamilyArgs),
}

/// Runs `filum dos ...`.
pub fn run(c: Sub) -> Result<()> {
    match c {
        Sub::Sweep(a) => emit(&sweep_cmd(&a)?, a.print.json, summary_sweep),
        Sub::Interpolate(a) => emit(&interpolate(&a)?, a.print.json, summary_interpolate),
        Sub::Study(a) => emit(&study_cmd(&a)?, a.print.json, summary_study),
        Sub::Recolour(a) => emit(&recolour(&a)?, a.print.json, summary_recolour),
        Sub::Family(a) => emit(&family(&a)?, a.print.json, summary_family),
    }
}

/// `--spacing`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SpacingArg {
    /// Equal differences.
    Linear,
    /// Equal ratios (a range starting above 0).
    Geometric,
}

/// `--space`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SpaceArg {
    /// Linear in DoS (the paper's).
    Dos,
    /// Linear in log f (tables only).
    Log,
    /// Linear in the transmittance over the fiber's mean chord, per channel.
    Transmittance,
}

impl From<SpaceArg> for Space {
    fn from(s: SpaceArg) -> Space {
        match s {
            SpaceArg::Dos => Space::Dos,
            SpaceArg::Log => Space::Log,
            SpaceArg::Transmittance => Space::Transmittance,
        }
    }
}

/// Arguments of `filum dos sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// A preset name or a fiber description TOML file (it needs a [dye] section).
    #[arg(long)]
    pub fiber: String,
    /// DoS range A..B in % owf, both ends included.
    #[arg(long, value_parser = parse_dos_range, default_value = "0.1..5")]
    pub dos_range: (f64, f64),
    /// Number of DoS values (the paper's study uses 10).
    #[arg(long, default_value_t = 10)]
    pub count: usize,
    /// Spacing of the DoS values.
    #[arg(long, value_enum, default_value = "geometric")]
    pub spacing: SpacingArg,
    /// Cell size in degrees (must divide 180).
    #[arg(long, default_value_t = 10.0)]
    pub res: f64,
    /// Paths per incoming cell, for every table.
    #[arg(long, default_value_t = 10_000)]
    pub samples: u64,
    /// Seed, the same for every DoS (a correlated sweep: docs/recolour.md).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Exploit the fiber's exact symmetries (trace one incoming cell per orbit).
    #[arg(long, value_enum, default_value = "auto")]
    pub symmetry: super::simulate::SymmetryArg,
    #[command(flatten)]
    pub estimation: super::simulate::Estimation,
    /// Output folder (created if missing): one table per DoS and manifest.json.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Print,
}

fn parse_dos_range(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("{s:?}: expected A..B, e.g. 0.1..5"))?;
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .map_err(|_| format!("{t:?} is not a number"))
    };
    Ok((num(a)?, num(b)?))
}

/// Retells a library error with the flags of `filum dos SUB`.
fn fl(sub: &'static str) -> impl Fn(Error) -> Error {
    move |e| super::flag_error(e, &["dos", sub])
}

fn sweep_cmd(a: &SweepArgs) -> Result<SweepReport> {
    let job = SweepJob {
        trace: TraceSpec {
            symmetry: a.symmetry == super::simulate::SymmetryArg::Auto,
            ..a.estimation
                .spec(fiber::load(&a.fiber)?, a.res, a.samples, a.seed)
        },
        dos_range: a.dos_range,
        count: a.count,
        spacing: match a.spacing {
            SpacingArg::Linear => Spacing::Linear,
            SpacingArg::Geometric => Spacing::Geometric,
        },
        output: a.output.clone(),
    };
    let total = job.paths().map_err(fl("sweep"))?;
    let pb = progress::paths_bar(total, &job.trace.fiber.name, a.print.hide_progress());
    let r = job
        .run(&|n| pb.inc(n), Some(filum_core::interrupt::flag()))
        .map_err(fl("sweep"))?;
    pb.finish_and_clear();
    Ok(r)
}

fn summary_sweep(v: &SweepReport) {
    println!(
        "wrote {} tables of {} into {} ({:.1} s); DoS {}",
        v.manifest.tables.len(),
        v.manifest.fiber.name,
        v.output.display(),
        v.seconds,
        fmt_list(&v.manifest.dos, 4),
    );
}

fn fmt_list(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Arguments of `filum dos interpolate`.
#[derive(clap::Args, Debug)]
pub struct InterpolateArgs {
    /// Anchor tables, or anchor models (all of one kind), of one fiber at distinct DoS.
    #[arg(required = true, num_args = 2..)]
    pub anchors: Vec<PathBuf>,
    /// The DoS to make, % owf.
    #[arg(long, allow_hyphen_values = true)]
    pub dos: f64,
    /// Interpolation space.
    #[arg(long, value_enum, default_value = "dos")]
    pub space: SpaceArg,
    /// Allow a DoS outside the anchors' range (tables: the outer segment prolonged, values
    /// clamped at 0; models cannot be extrapolated).
    #[arg(long)]
    pub extrapolate: bool,
    /// Output file (a table for table anchors, a model for model anchors).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
}

fn interpolate(a: &InterpolateArgs) -> Result<InterpolateReport> {
    jobs::interpolate_files(
        &a.anchors,
        a.dos,
        Space::from(a.space),
        a.extrapolate,
        &a.output,
    )
    .map_err(fl("interpolate"))
}

fn summary_interpolate(v: &InterpolateReport) {
    println!(
        "wrote {} {} at DoS {} ({} space, {} bytes)",
        v.kind,
        v.output.display(),
        v.dos,
        v.space.name(),
        v.bytes,
    );
}

/// Arguments of `filum dos study`.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// A sweep's folder (`filum dos sweep -o DIR`).
    pub dir: PathBuf,
    /// Also measure a recolourable record of the same fiber and grid against the sweep.
    #[arg(long)]
    pub recolourable: Option<PathBuf>,
    /// Measure every method against this independent sweep (same fiber and DoS, another
    /// --seed) instead of the sweep itself, whose tables share the anchors' random numbers.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Also measure a family of mixtures (`filum dos family -o DIR`) at every DoS of the sweep.
    #[arg(long)]
    pub family: Option<PathBuf>,
    /// With --family: also fit each brute-force table afresh with the family's options and
    /// report those fits' errors (the cost a family avoids).
    #[arg(long, requires = "family")]
    pub fresh_fits: bool,
    /// Write the figure's two plots (per-DoS error, mean by middle anchor) into this folder
    /// (created if missing).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub print: super::Json,
}

fn study_cmd(a: &StudyArgs) -> Result<StudyReport> {
    if let Some(p) = a.plot.as_ref().filter(|p| p.exists() && !p.is_dir()) {
        return Err(Error::input(format!(
            "--plot {}: is a file, not a folder for the plots",
            p.display()
        )));
    }
    let job = StudyJob {
        dir: a.dir.clone(),
        recolourable: a.recolourable.clone(),
        reference: a.reference.clone(),
        family: a.family.clone(),
        fresh_fits: a.fresh_fits,
    };
    let (mut r, s) = job.run().map_err(fl("study"))?;
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        r.plots = Some(filum_report::figures::dos_study(dir, &r.fiber, &s)?);
    }
    Ok(r)
}

fn summary_study(v: &StudyReport) {
    println!(
        "{} ({} deg, {} paths/cell), DoS {}",
        v.fiber,
        v.res_deg,
        v.samples,
        fmt_list(&v.dos, 3)
    );
    println!("tables' own noise: {}", fmt_list(&v.noise_nrmse, 4));
    for (name, sp) in &v.spaces {
        let by: Vec<String> = sp
            .mean_nrmse_by_middle_anchor
            .iter()
            .map(|(x, e)| format!("{x:.3}: {e:.4}"))
            .collect();
        println!(
            "{name:>13}: best middle anchor {:.3} (mean nrmse {:.4}); by middle anchor: {}",
            sp.best_middle_anchor,
            sp.best_mean_nrmse,
            by.join(", ")
        );
    }
    if let Some(r) = &v.recolourable {
        println!(
            "  recoloured: mean nrmse {:.4} over every DoS, {:.4} at the non-anchor DoS ({} floats \
             per cell, three anchors {})",
            r.mean_nrmse, r.mean_nrmse_non_anchor, r.floats_per_cell, v.anchor_floats_per_cell
        );
    }
    if let Some(f) = &v.family {
        println!(
            "  family of {} mixtures (anchors {}), nrmse per DoS: {}",
            f.anchors.len(),
            fmt_list(&f.anchors, 3),
            fmt_list(&f.nrmse, 4)
        );
        if let (Some(e), Some(t)) = (&f.fresh_fit_nrmse, f.fresh_fit_seconds) {
            println!("  fresh fits of each table ({t:.1} s): {}", fmt_list(e, 4));
        }
    }
    if let Some(p) = &v.plots {
        let names: Vec<String> = p.iter().map(|x| x.display().to_string()).collect();
        println!("plots: {}", names.join(", "));
    }
}

/// Arguments of `filum dos recolour`.
#[derive(clap::Args, Debug)]
pub struct RecolourArgs {
    /// A recolourable record (`filum simulate --recolourable`).
    pub record: PathBuf,
    /// Depth of shade, % owf.
    #[arg(long, allow_hyphen_values = true)]
    pub dos: f64,
    /// Another dye's absorptivity per channel (1/um per % owf), instead of the fiber's own:
    /// r,g,b.
    #[arg(long, value_parser = super::parse_rgb, allow_hyphen_values = true)]
    pub epsilon: Option<[f64; 3]>,
    /// Output table.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
}

fn recolour(a: &RecolourArgs) -> Result<RecolourReport> {
    jobs::recolour_file(&a.record, a.dos, a.epsilon, &a.output).map_err(fl("recolour"))
}

fn summary_recolour(v: &RecolourReport) {
    let RecolourReport {
        bytes,
        fiber,
        dos,
        sigma_a,
        seconds,
        ..
    } = v;
    println!(
        "wrote {} ({bytes} bytes): {fiber} at DoS {dos}, sigma_a {sigma_a:?} 1/um, in {seconds:.2} \
         s; albedo mean {:.4}",
        v.output.display(),
        v.albedo.mean,
    );
}

/// Arguments of `filum dos family`.
#[derive(clap::Args, Debug)]
pub struct FamilyArgs {
    /// A recolourable record (`filum simulate --recolourable`).
    pub record: PathBuf,
    /// Anchor DoS values, % owf, comma-separated (at least two; the range a renderer may use).
    #[arg(long, value_delimiter = ',', required = true)]
    pub anchors: Vec<f64>,
    /// Another dye's absorptivity per channel (1/um per % owf), instead of the fiber's own.
    #[arg(long, value_parser = super::parse_rgb, allow_hyphen_values = true)]
    pub epsilon: Option<[f64; 3]>,
    /// Gaussian components per incoming node of each anchor's mixture.
    #[arg(long, short = 'k', default_value_t = 8)]
    pub components: usize,
    /// Output folder: one model per anchor and family.json.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Print,
}

fn family(a: &FamilyArgs) -> Result<FamilyReport> {
    let job = FamilyJob {
        record: a.record.clone(),
        anchors: a.anchors.clone(),
        epsilon: a.epsilon,
        components: a.components,
        output: a.output.clone(),
    };
    let pb = progress::bar(a.anchors.len() as u64, "anchors", a.print.hide_progress());
    let r = job.run(&|_| pb.inc(1)).map_err(fl("family"))?;
    pb.finish_and_clear();
    Ok(r)
}

fn summary_family(v: &FamilyReport) {
    println!(
        "wrote a family of {} mixtures ({} components, {} bytes) of {} into {}: anchors {}",
        v.models.len(),
        v.components,
        v.bytes,
        v.fiber,
        v.output.display(),
        fmt_list(&v.anchors, 3),
    );
}
