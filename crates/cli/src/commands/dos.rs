//! `filum dos`: depths of shade without a simulation each: sweeps, interpolation, the paper's
//! Figure 3 study, and recolouring a recolourable record (library: `filum-recolour`).

use super::{file_bytes, print_json};
use crate::progress;
use filum_core::{file, Error, Grid, Result};
use filum_recolour::dos::{dos_values, Spacing};
use filum_recolour::interpolate::{interpolate_models, interpolate_tables, Space};
use filum_recolour::recolourable::Recolourable;
use filum_recolour::{study, sweep};
use filum_simulate::fiber;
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
        Sub::Sweep(a) => output(sweep_cmd(&a)?, a.json, summary_sweep),
        Sub::Interpolate(a) => output(interpolate(&a)?, a.json, summary_interpolate),
        Sub::Study(a) => output(study_cmd(&a)?, a.json, summary_study),
        Sub::Recolour(a) => output(recolour(&a)?, a.json, summary_recolour),
        Sub::Family(a) => output(family(&a)?, a.json, summary_family),
    }
}

fn output(v: serde_json::Value, json: bool, summary: fn(&serde_json::Value)) -> Result<()> {
    if json {
        print_json(&v);
    } else {
        summary(&v);
    }
    Ok(())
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

fn sweep_cmd(a: &SweepArgs) -> Result<serde_json::Value> {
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
    Ok(serde_json::json!({
        "output": a.output,
        "fiber": fib.name,
        "dos": m.dos,
        "spacing": m.spacing,
        "tables": m.tables,
        "res_deg": m.res_deg,
        "samples": m.samples,
        "seed": m.seed,
        "seconds": seconds,
        "split_half_nrmse": m.reports.iter().map(|r| r.split_half_nrmse).collect::<Vec<_>>(),
        "reports": m.reports,
    }))
}

fn summary_sweep(v: &serde_json::Value) {
    println!(
        "wrote {} tables of {} into {} ({:.1} s); DoS {}",
        v["tables"].as_array().map_or(0, |t| t.len()),
        v["fiber"].as_str().unwrap_or(""),
        v["output"].as_str().unwrap_or(""),
        v["seconds"].as_f64().unwrap_or(f64::NAN),
        fmt_list(&v["dos"], 4),
    );
}

fn fmt_list(v: &serde_json::Value, digits: usize) -> String {
    v.as_array()
        .map(|a| {
            a.iter()
                .map(|x| format!("{:.*}", digits, x.as_f64().unwrap_or(f64::NAN)))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .unwrap_or_default()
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

fn interpolate(a: &InterpolateArgs) -> Result<serde_json::Value> {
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
    let kind = if kinds.iter().all(|k| *k == file::FileKind::GmmModel) {
        let models = a
            .anchors
            .iter()
            .map(|p| filum_compress::file::read_model(p))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = models.iter().collect();
        let m = interpolate_models(&names, &refs, a.dos, space, a.extrapolate)
            .map_err(|e| super::flag_error(e, &[("dos", "--dos"), ("space", "--space")]))?;
        filum_compress::file::write_model(&a.output, &m)?;
        serde_json::json!({"kind": "model", "components": m.meta().components})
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
        serde_json::json!({"kind": "table"})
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
    let mut v = kind;
    v["output"] = serde_json::json!(a.output);
    v["dos"] = serde_json::json!(a.dos);
    v["space"] = serde_json::json!(space);
    v["anchors"] = serde_json::json!(names);
    v["bytes"] = serde_json::json!(file_bytes(&a.output)?);
    Ok(v)
}

fn summary_interpolate(v: &serde_json::Value) {
    println!(
        "wrote {} {} at DoS {} ({} space, {} bytes)",
        v["kind"].as_str().unwrap_or(""),
        v["output"].as_str().unwrap_or(""),
        v["dos"],
        v["space"].as_str().unwrap_or(""),
        v["bytes"],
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

fn study_cmd(a: &StudyArgs) -> Result<serde_json::Value> {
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
    let first = &s.spaces[0];
    let mut v = serde_json::json!({
        "dir": a.dir,
        "fiber": m.fiber.name,
        "res_deg": m.res_deg,
        "samples": m.samples,
        "dos": s.dos,
        "nrmse": first.nrmse,
        "mean_nrmse_by_middle_anchor": first.mean_nrmse_by_middle_anchor,
        "best_middle_anchor": first.best_middle_anchor,
        "best_mean_nrmse": first.best_mean_nrmse,
        "noise_nrmse": s.noise_nrmse,
        "independent_reference": s.independent_reference,
        "reference": a.reference,
        "anchor_floats_per_cell": s.anchor_floats_per_cell,
        "anchor_bytes": tables.iter().map(|t| t.value_bytes()).next().unwrap_or(0) * 3,
        "spaces": s.spaces.iter().map(|sp| (sp.space.name().to_string(), serde_json::json!(sp))).collect::<serde_json::Map<_, _>>(),
        "recolourable": s.recolourable,
    });
    if let (Some(p), Some(r)) = (&a.recolourable, &rec) {
        v["recolourable_file"] = serde_json::json!(p);
        v["recolourable_bytes"] = serde_json::json!(file_bytes(p)?);
        v["recolourable_floats_per_cell"] = serde_json::json!(r.floats_per_cell());
    }
    if let Some(fdir) = &a.family {
        let fam = filum_recolour::family::DosFamily::open(fdir)?;
        let opts = filum_compress::fit::FitOptions {
            components: fam.models()[0].meta().components,
            ..Default::default()
        };
        let against = reference.as_ref().map_or(&tables, |(_, t)| t);
        let fs = study::family_study(&m.dos, against, &fam, a.fresh_fits.then_some(&opts))?;
        v["family"] = serde_json::json!(fs);
    }
    if let Some(dir) = &a.plot {
        let files = filum_report::figures::dos_study(dir, &m.fiber.name, &s)?;
        v["plots"] = serde_json::json!(files);
    }
    Ok(v)
}

fn summary_study(v: &serde_json::Value) {
    println!(
        "{} ({} deg, {} paths/cell), DoS {}",
        v["fiber"].as_str().unwrap_or(""),
        v["res_deg"],
        v["samples"],
        fmt_list(&v["dos"], 3)
    );
    println!("tables' own noise: {}", fmt_list(&v["noise_nrmse"], 4));
    if let Some(spaces) = v["spaces"].as_object() {
        for (name, sp) in spaces {
            println!(
                "{name:>13}: best middle anchor {:.3} (mean nrmse {:.4}); by middle anchor: {}",
                sp["best_middle_anchor"].as_f64().unwrap_or(f64::NAN),
                sp["best_mean_nrmse"].as_f64().unwrap_or(f64::NAN),
                sp["mean_nrmse_by_middle_anchor"]
                    .as_array()
                    .map(|a| a
                        .iter()
                        .map(|p| format!(
                            "{:.3}: {:.4}",
                            p[0].as_f64().unwrap_or(f64::NAN),
                            p[1].as_f64().unwrap_or(f64::NAN)
                        ))
                        .collect::<Vec<_>>()
                        .join(", "))
                    .unwrap_or_default()
            );
        }
    }
    if v["recolourable"].is_object() {
        let r = &v["recolourable"];
        println!(
            "  recoloured: mean nrmse {:.4} over every DoS, {:.4} at the non-anchor DoS ({} floats \
             per cell, three anchors {})",
            r["mean_nrmse"].as_f64().unwrap_or(f64::NAN),
            r["mean_nrmse_non_anchor"].as_f64().unwrap_or(f64::NAN),
            r["floats_per_cell"],
            v["anchor_floats_per_cell"]
        );
    }
    if v["family"].is_object() {
        let f = &v["family"];
        println!(
            "  family of {} mixtures (anchors {}), nrmse per DoS: {}",
            f["anchors"].as_array().map_or(0, |a| a.len()),
            fmt_list(&f["anchors"], 3),
            fmt_list(&f["nrmse"], 4)
        );
        if f["fresh_fit_nrmse"].is_array() {
            println!(
                "  fresh fits of each table ({:.1} s): {}",
                f["fresh_fit_seconds"].as_f64().unwrap_or(f64::NAN),
                fmt_list(&f["fresh_fit_nrmse"], 4)
            );
        }
    }
    if let Some(p) = v["plots"].as_array() {
        println!(
            "plots: {}",
            p.iter()
                .filter_map(|x| x.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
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

fn recolour(a: &RecolourArgs) -> Result<serde_json::Value> {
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
    Ok(serde_json::json!({
        "output": a.output,
        "record": a.record,
        "fiber": r.meta().fiber.name,
        "dos": a.dos,
        "epsilon": a.epsilon,
        "sigma_a": t.meta().source.params["sigma_a"],
        "res_deg": r.grid().res_deg(),
        "seconds": start.elapsed().as_secs_f64(),
        "albedo": albedo,
        "bytes": file_bytes(&a.output)?,
        "record_bytes": file_bytes(&a.record)?,
    }))
}

fn summary_recolour(v: &serde_json::Value) {
    println!(
        "wrote {} ({} bytes): {} at DoS {}, sigma_a {} 1/um, in {:.2} s; albedo mean {:.4}",
        v["output"].as_str().unwrap_or(""),
        v["bytes"],
        v["fiber"].as_str().unwrap_or(""),
        v["dos"],
        v["sigma_a"],
        v["seconds"].as_f64().unwrap_or(f64::NAN),
        v["albedo"]["mean"].as_f64().unwrap_or(f64::NAN),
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

fn family(a: &FamilyArgs) -> Result<serde_json::Value> {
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
    Ok(serde_json::json!({
        "output": a.output,
        "record": a.record,
        "fiber": m.fiber,
        "anchors": m.dos,
        "models": m.models,
        "components": m.components,
        "fit_seconds": m.fit_seconds,
        "bytes": bytes,
        "memory_bytes": fam.memory_bytes(),
    }))
}

fn summary_family(v: &serde_json::Value) {
    println!(
        "wrote a family of {} mixtures ({} components, {} bytes) of {} into {}: anchors {}",
        v["models"].as_array().map_or(0, |m| m.len()),
        v["components"],
        v["bytes"],
        v["fiber"].as_str().unwrap_or(""),
        v["output"].as_str().unwrap_or(""),
        fmt_list(&v["anchors"], 3),
    );
}
