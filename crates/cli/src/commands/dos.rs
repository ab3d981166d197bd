//! `filum dos`: depths of shade without a simulation each: sweeps, interpolation, the paper's
//! Figure 3 study, and recolouring a recolourable record (library: `filum-recolour`).

use super::{file_bytes, print_report};
use crate::progress;
use filum_core::{file, Error, Grid, Result};
use filum_recolour::dos::{dos_values, Spacing};
use filum_recolour::interpolate::{interpolate_models, interpolate_tables, Space};
use filum_recolour::recolourable::Recolourable;
use filum_recolour::{study, sweep};
use filum_simulate::fiber;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `filum dos` and its subcommands.
#[derive(clap::Args, Debug)]
pub struct Cmd {
    /// What to do.
    #[command(subcommand)]
    pub command: Sub,
}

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
pub fn run(c: Cmd) -> Result<()> {
    match c.command {
        Sub::Sweep(a) => output(&sweep_cmd(&a)?, a.json, summary_sweep),
        Sub::Interpolate(a) => output(&interpolate(&a)?, a.json, summary_interpolate),
        Sub::Study(a) => output(&study_cmd(&a)?, a.json, summary_study),
        Sub::Recolour(a) => output(&recolour(&a)?, a.json, summary_recolour),
        Sub::Family(a) => output(&family(&a)?, a.json, summary_family),
    }
}

fn output<T: Serialize>(r: &T, json: bool, summary: fn(&T)) -> Result<()> {
    if json {
        print_report(r);
    } else {
        summary(r);
    }
    Ok(())
}

/// The `--json` report of `filum dos sweep`: the folder's manifest, where it is, and the
/// simulations' time and noise.
#[derive(Debug, Serialize, Deserialize)]
pub struct SweepReport {
    /// The sweep's folder.
    pub output: PathBuf,
    /// Seconds of all simulations.
    pub seconds: f64,
    /// Each table's split-half noise.
    pub split_half_nrmse: Vec<f64>,
    /// What the folder's `manifest.json` holds.
    #[serde(flatten)]
    pub manifest: sweep::Manifest,
}

/// The `--json` report of `filum dos interpolate`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterpolateReport {
    /// `table` or `model`.
    pub kind: String,
    /// Components of a model (none for a table).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<usize>,
    /// The file written.
    pub output: PathBuf,
    /// Its DoS.
    pub dos: f64,
    /// The interpolation space.
    pub space: Space,
    /// The anchors.
    pub anchors: Vec<String>,
    /// Bytes written.
    pub bytes: u64,
}

/// The `--json` report of `filum dos study`: the study in the `dos` space at the top level
/// (the paper's figure), every space under `spaces`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyReport {
    /// The sweep's folder.
    pub dir: PathBuf,
    /// The fiber's name.
    pub fiber: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell of the sweep.
    pub samples: u64,
    /// DoS of the sweep.
    pub dos: Vec<f64>,
    /// Middle anchor -> nrmse at every DoS (space `dos`).
    pub nrmse: BTreeMap<String, Vec<f64>>,
    /// (middle anchor, mean nrmse over the non-anchor DoS) (space `dos`).
    pub mean_nrmse_by_middle_anchor: Vec<(f64, f64)>,
    /// The best middle anchor (space `dos`).
    pub best_middle_anchor: f64,
    /// Its mean nrmse.
    pub best_mean_nrmse: f64,
    /// The brute-force tables' own noise.
    pub noise_nrmse: Vec<f64>,
    /// Whether errors are against an independent sweep.
    pub independent_reference: bool,
    /// That sweep.
    pub reference: Option<PathBuf>,
    /// Floats per cell three RGB anchors store.
    pub anchor_floats_per_cell: usize,
    /// Bytes of three anchors' values.
    pub anchor_bytes: usize,
    /// The study in each space, by name.
    pub spaces: BTreeMap<String, study::SpaceStudy>,
    /// The recolourable record's figures.
    pub recolourable: Option<study::RecolourStudy>,
    /// Its file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recolourable_file: Option<PathBuf>,
    /// Its bytes on disk.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recolourable_bytes: Option<u64>,
    /// The family's figures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<study::FamilyStudy>,
    /// The plots written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plots: Option<Vec<PathBuf>>,
}

/// The `--json` report of `filum dos recolour`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecolourReport {
    /// The table written.
    pub output: PathBuf,
    /// The recolourable record.
    pub record: PathBuf,
    /// The fiber's name.
    pub fiber: String,
    /// The DoS, % owf.
    pub dos: f64,
    /// The other dye's absorptivity, if given.
    pub epsilon: Option<[f64; 3]>,
    /// The absorption applied, 1/um.
    pub sigma_a: [f64; 3],
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Seconds to read, recolour and write.
    pub seconds: f64,
    /// Albedo statistics.
    pub albedo: filum_core::check::Stats,
    /// Bytes written.
    pub bytes: u64,
    /// The record's bytes.
    pub record_bytes: u64,
}

/// The `--json` report of `filum dos family`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilyReport {
    /// The family's folder.
    pub output: PathBuf,
    /// The recolourable record.
    pub record: PathBuf,
    /// The fiber's name.
    pub fiber: String,
    /// Anchor DoS.
    pub anchors: Vec<f64>,
    /// The models' file names.
    pub models: Vec<String>,
    /// Components per node.
    pub components: usize,
    /// Seconds of each fit.
    pub fit_seconds: Vec<f64>,
    /// Bytes on disk.
    pub bytes: u64,
    /// Bytes in memory.
    pub memory_bytes: usize,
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
    /// Output folder (created if missing): one table per DoS and manifest.json.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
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

fn grid(res: f64) -> Result<Grid> {
    Grid::from_res_deg(res).map_err(|e| Error::input(format!("--res: {e}")))
}

fn sweep_cmd(a: &SweepArgs) -> Result<SweepReport> {
    let fib = fiber::load(&a.fiber)?;
    if fib.dye.is_none() {
        return Err(Error::input(format!(
            "--fiber {}: has no [dye] section; a DoS sweep doses the fiber's dye",
            a.fiber
        )));
    }
    let spacing = match a.spacing {
        SpacingArg::Linear => Spacing::Linear,
        SpacingArg::Geometric => Spacing::Geometric,
    };
    let dos = dos_values(a.dos_range.0, a.dos_range.1, a.count, spacing).map_err(|e| {
        Error::input(format!(
            "--dos-range {}..{} --count {}: {e}",
            a.dos_range.0, a.dos_range.1, a.count
        ))
    })?;
    let g = grid(a.res)?;
    if a.samples < 2 {
        return Err(Error::input(format!(
            "--samples {}: need at least 2 paths per incoming cell",
            a.samples
        )));
    }
    if a.output.is_file() {
        return Err(Error::input(format!(
            "-o {}: is a file; a sweep writes a folder",
            a.output.display()
        )));
    }
    if a.output.join(sweep::MANIFEST).exists() {
        return Err(Error::input(format!(
            "-o {}: already holds a sweep (manifest.json); choose another folder or remove it",
            a.output.display()
        )));
    }
    super::check_memory(
        super::simulate::simulation_bytes(g.cells(), g),
        &format!("a {} degree simulation", a.res),
        "use a coarser --res",
    )?;
    let settings = sweep::Settings {
        grid: g,
        samples: a.samples,
        seed: a.seed,
        symmetry: a.symmetry == super::simulate::SymmetryArg::Auto,
    };
    let total = sweep::paths(&fib, dos.len(), &settings)?;
    let pb = progress::paths_bar(total, &fib.name, a.quiet || a.json);
    let m = sweep::run(
        &fib,
        &dos,
        spacing,
        &settings,
        &a.output,
        &|n| pb.inc(n),
        Some(filum_core::interrupt::flag()),
    )?;
    pb.finish_and_clear();
    let seconds: f64 = m.reports.iter().map(|r| r.seconds).sum();
    Ok(SweepReport {
        output: a.output.clone(),
        seconds,
        split_half_nrmse: m.reports.iter().map(|r| r.split_half_nrmse).collect(),
        manifest: m,
    })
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
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

fn interpolate(a: &InterpolateArgs) -> Result<InterpolateReport> {
    let inputs: Vec<&Path> = a.anchors.iter().map(|p| p.as_path()).collect();
    super::refuse_clobber(&inputs, &[("-o", &a.output)])?;
    super::check_output(&a.output)?;
    let names: Vec<String> = a.anchors.iter().map(|p| p.display().to_string()).collect();
    let kinds = a
        .anchors
        .iter()
        .map(|p| file::detect(p))
        .collect::<Result<Vec<_>>>()?;
    let space = Space::from(a.space);
    let (kind, components) = if kinds.iter().all(|k| *k == file::FileKind::GmmModel) {
        let models = a
            .anchors
            .iter()
            .map(|p| filum_compress::file::read_model(p))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = models.iter().collect();
        let m = interpolate_models(&names, &refs, a.dos, space, a.extrapolate)
            .map_err(|e| super::flag_error(e, &[("dos", "--dos"), ("space", "--space")]))?;
        filum_compress::file::write_model(&a.output, &m)?;
        ("model", Some(m.meta().components))
    } else if kinds.iter().all(|k| *k == file::FileKind::Table) {
        let tables = a
            .anchors
            .iter()
            .map(|p| file::open_table_checked(p))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = tables.iter().collect();
        let t = interpolate_tables(&names, &refs, a.dos, space, a.extrapolate)
            .map_err(|e| super::flag_error(e, &[("dos", "--dos")]))?;
        file::write_table(&a.output, &t)?;
        ("table", None)
    } else {
        let (i, k) = kinds
            .iter()
            .enumerate()
            .find(|(_, k)| **k != file::FileKind::Table && **k != file::FileKind::GmmModel)
            .map_or((0, kinds[0]), |(i, k)| (i, *k));
        return Err(Error::input(format!(
            "{}: {}; the anchors must be all tables or all models",
            names[i],
            match k {
                file::FileKind::Table | file::FileKind::GmmModel => "tables and models mixed",
                file::FileKind::Recolourable =>
                    "a recolourable record: use `filum dos recolour` for it",
                _ => "neither a filum table nor a filum model",
            }
        )));
    };
    Ok(InterpolateReport {
        kind: kind.into(),
        components,
        output: a.output.clone(),
        dos: a.dos,
        space,
        anchors: names,
        bytes: file_bytes(&a.output)?,
    })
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
    /// Write the figure's two plots (per-DoS error, mean by middle anchor) into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

fn study_cmd(a: &StudyArgs) -> Result<StudyReport> {
    if let Some(p) = &a.plot {
        if !p.is_dir() {
            return Err(Error::input(format!(
                "--plot {}: not a folder (create it first)",
                p.display()
            )));
        }
    }
    let (m, tables) = sweep::open(&a.dir)?;
    let rec = a
        .recolourable
        .as_deref()
        .map(|p| {
            if file::detect(p)? != file::FileKind::Recolourable {
                return Err(Error::bad_file(
                    p,
                    "not a recolourable record (`filum simulate --recolourable` writes one)",
                ));
            }
            Recolourable::open(p)
        })
        .transpose()?;
    let reference = a.reference.as_deref().map(sweep::open).transpose()?;
    if let Some((rm, _)) = &reference {
        if rm.dos != m.dos || rm.res_deg != m.res_deg {
            return Err(Error::input(format!(
                "--reference {}: its DoS values or grid differ from the sweep's",
                a.reference.as_ref().expect("given").display()
            )));
        }
        if rm.seed == m.seed {
            return Err(Error::input(format!(
                "--reference {}: made with the sweep's own seed {}; an independent reference \
                 needs another --seed",
                a.reference.as_ref().expect("given").display(),
                m.seed
            )));
        }
    }
    let split: Vec<f64> = reference
        .as_ref()
        .map_or(&m, |(rm, _)| rm)
        .reports
        .iter()
        .map(|r| r.split_half_nrmse)
        .collect();
    let s = study::study(
        &m.dos,
        &tables,
        reference.as_ref().map(|(_, t)| t.as_slice()),
        &split,
        &Space::ALL,
        rec.as_ref(),
    )?;
    let recolourable_bytes = a.recolourable.as_deref().map(file_bytes).transpose()?;
    let family = match &a.family {
        Some(fdir) => {
            let fam = filum_recolour::family::DosFamily::open(fdir)?;
            let opts = filum_compress::fit::FitOptions {
                components: fam.models()[0].meta().components,
                ..Default::default()
            };
            let against = reference.as_ref().map_or(&tables, |(_, t)| t);
            let fresh = a.fresh_fits.then_some(&opts);
            Some(study::family_study(&m.dos, against, &fam, fresh)?)
        }
        None => None,
    };
    let plots = match &a.plot {
        Some(dir) => Some(filum_report::figures::dos_study(dir, &m.fiber.name, &s)?),
        None => None,
    };
    let first = &s.spaces[0];
    Ok(StudyReport {
        dir: a.dir.clone(),
        fiber: m.fiber.name.clone(),
        res_deg: m.res_deg,
        samples: m.samples,
        dos: s.dos.clone(),
        nrmse: first.nrmse.clone(),
        mean_nrmse_by_middle_anchor: first.mean_nrmse_by_middle_anchor.clone(),
        best_middle_anchor: first.best_middle_anchor,
        best_mean_nrmse: first.best_mean_nrmse,
        noise_nrmse: s.noise_nrmse.clone(),
        independent_reference: s.independent_reference,
        reference: a.reference.clone(),
        anchor_floats_per_cell: s.anchor_floats_per_cell,
        anchor_bytes: tables.iter().map(|t| t.value_bytes()).next().unwrap_or(0) * 3,
        spaces: s
            .spaces
            .iter()
            .map(|sp| (sp.space.name().to_string(), sp.clone()))
            .collect(),
        recolourable: s.recolourable.clone(),
        recolourable_file: a.recolourable.clone(),
        recolourable_bytes,
        family,
        plots,
    })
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
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

fn recolour(a: &RecolourArgs) -> Result<RecolourReport> {
    super::refuse_clobber(&[&a.record], &[("-o", &a.output)])?;
    super::check_output(&a.output)?;
    match file::detect(&a.record)? {
        file::FileKind::Recolourable => {}
        file::FileKind::Table => {
            return Err(Error::bad_file(
                &a.record,
                "a table, not a recolourable record: make one with `filum simulate \
                 --recolourable`, or interpolate tables with `filum dos interpolate`",
            ))
        }
        _ => {
            return Err(Error::bad_file(
                &a.record,
                "not a recolourable record (`filum simulate --recolourable` writes one)",
            ))
        }
    }
    let start = std::time::Instant::now();
    let r = Recolourable::open(&a.record)?;
    let t = r
        .at_dos(a.dos, a.epsilon)
        .map_err(|e| super::flag_error(e, &[("dos", "--dos"), ("epsilon[0]", "--epsilon[0]")]))?;
    file::write_table(&a.output, &t)?;
    let albedo = filum_core::check::Stats::of(filum_core::check::albedo_mean_per_cell(&t));
    let sigma_a = filum_recolour::dos::absorption(&r.meta().fiber, a.dos, a.epsilon)?;
    Ok(RecolourReport {
        output: a.output.clone(),
        record: a.record.clone(),
        fiber: r.meta().fiber.name.clone(),
        dos: a.dos,
        epsilon: a.epsilon,
        sigma_a,
        res_deg: r.grid().res_deg(),
        seconds: start.elapsed().as_secs_f64(),
        albedo,
        bytes: file_bytes(&a.output)?,
        record_bytes: file_bytes(&a.record)?,
    })
}

fn summary_recolour(v: &RecolourReport) {
    println!(
        "wrote {} ({} bytes): {} at DoS {}, sigma_a {:?} 1/um, in {:.2} s; albedo mean {:.4}",
        v.output.display(),
        v.bytes,
        v.fiber,
        v.dos,
        v.sigma_a,
        v.seconds,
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
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

fn family(a: &FamilyArgs) -> Result<FamilyReport> {
    if file::detect(&a.record)? != file::FileKind::Recolourable {
        return Err(Error::bad_file(
            &a.record,
            "not a recolourable record (`filum simulate --recolourable` writes one)",
        ));
    }
    if a.output.is_file() {
        return Err(Error::input(format!(
            "-o {}: is a file; a family is a folder",
            a.output.display()
        )));
    }
    if a.output.join(filum_recolour::family::MANIFEST).exists() {
        return Err(Error::input(format!(
            "-o {}: already holds a family (family.json); choose another folder or remove it",
            a.output.display()
        )));
    }
    if a.components == 0 || a.components > 64 {
        return Err(Error::input(format!(
            "--components {}: need 1 to 64",
            a.components
        )));
    }
    let r = Recolourable::open(&a.record)?;
    let opts = filum_compress::fit::FitOptions {
        components: a.components,
        ..Default::default()
    };
    let pb = progress::bar(a.anchors.len() as u64, "anchors", a.quiet || a.json);
    let (fam, secs) =
        filum_recolour::family::DosFamily::fit(&r, &a.anchors, a.epsilon, &opts, &|_| pb.inc(1))
            .map_err(|e| super::flag_error(e, &[("anchors", "--anchors"), ("dos", "--anchors")]))?;
    pb.finish_and_clear();
    let m = fam.write(&a.output, &r.meta().fiber.name, &secs)?;
    let bytes: u64 = m
        .models
        .iter()
        .map(|n| file_bytes(&a.output.join(n)))
        .sum::<Result<u64>>()?;
    Ok(FamilyReport {
        output: a.output.clone(),
        record: a.record.clone(),
        fiber: m.fiber,
        anchors: m.dos,
        models: m.models,
        components: m.components,
        fit_seconds: m.fit_seconds,
        bytes,
        memory_bytes: fam.memory_bytes(),
    })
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
