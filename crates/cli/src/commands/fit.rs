//! `filum fit`: Gaussian mixtures fitted to a table (and `--sweep`: the rate-distortion curve).

use super::{file_bytes, print_report};
use crate::progress;
use filum_compress::{fit_table, FitOptions, FitReport, Param, Symmetry};
use filum_core::{compare, file, Error, Result, Table};
use filum_report::figures;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Parameter domains on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ParamArg {
    /// (theta, phi), wrapped in phi, truncated to [0, pi] (default: measured best).
    ThetaPhiWrapped,
    /// (cos theta, phi), equal-area, wrapped and truncated.
    CosTheta,
    /// (theta, phi) with plain Gaussians, as in the paper (not sampleable).
    ThetaPhi,
}

/// Symmetries on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SymmetryArg {
    /// Detect from the table.
    Auto,
    /// None.
    None,
    /// z-mirror only.
    Mirror,
    /// Circular only.
    Circular,
    /// Both.
    Both,
}

/// Arguments of `filum fit`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The table to fit.
    pub table: PathBuf,
    /// Components per incoming node (a comma-separated list with --sweep).
    #[arg(long, short = 'k', value_delimiter = ',', default_value = "8")]
    pub components: Vec<usize>,
    /// Spacing of the incoming nodes in degrees (default: the table's; a list with --sweep).
    #[arg(long, value_delimiter = ',')]
    pub incoming_res: Vec<f64>,
    /// Parameter domain of the mixtures.
    #[arg(long, value_enum, default_value = "theta-phi-wrapped")]
    pub param: ParamArg,
    /// Symmetries to exploit.
    #[arg(long, value_enum, default_value = "auto")]
    pub symmetry: SymmetryArg,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// EM iteration limit.
    #[arg(long, default_value_t = 200)]
    pub max_iter: usize,
    /// Width of the edge band for `edge_nrmse`, degrees from the axis.
    #[arg(long, default_value_t = 10.0)]
    pub edge_deg: f64,
    /// Output model file (required unless --sweep).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write the model as readable JSON.
    #[arg(long)]
    pub export_json: Option<PathBuf>,
    /// Fit every combination of --components and --incoming-res and report bytes against
    /// error (no model is written).
    #[arg(long)]
    pub sweep: bool,
    /// With --sweep: the rate-distortion plot (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// With --sweep: also fit joint (t_i, t_o, dphi) mixtures with these component counts
    /// (circular fibers only) and put them on the same curve.
    #[arg(long, value_delimiter = ',')]
    pub joint: Vec<usize>,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

fn options(a: &Args, k: usize, res: Option<f64>) -> FitOptions {
    FitOptions {
        components: k,
        incoming_res: res,
        param: match a.param {
            ParamArg::ThetaPhiWrapped => Param::ThetaPhiWrapped,
            ParamArg::CosTheta => Param::CosTheta,
            ParamArg::ThetaPhi => Param::ThetaPhi,
        },
        symmetry: match a.symmetry {
            SymmetryArg::Auto => Symmetry::Auto,
            SymmetryArg::None => Symmetry::None,
            SymmetryArg::Mirror => Symmetry::Mirror,
            SymmetryArg::Circular => Symmetry::Circular,
            SymmetryArg::Both => Symmetry::Both,
        },
        seed: a.seed,
        max_iter: a.max_iter,
        ..Default::default()
    }
}

/// The `--json` report of `filum fit` for one model.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitRun {
    /// The model written (none in a sweep).
    pub output: Option<PathBuf>,
    /// Components per node and channel.
    pub components: usize,
    /// Spacing of the incoming nodes, degrees.
    pub incoming_res_deg: f64,
    /// The parameterisation.
    pub param: Param,
    /// The model's bytes (on disk, or as it would be written).
    pub bytes: u64,
    /// The table's bytes on disk.
    pub table_bytes: u64,
    /// Table bytes over model bytes.
    pub compression_ratio: f64,
    /// nrmse against the table.
    pub nrmse: f64,
    /// nrmse per incoming cell, averaged.
    pub nrmse_slice_mean: f64,
    /// nrmse near the axis (null: the band has no cell or no energy).
    pub edge_nrmse: Option<f64>,
    /// The edge band's width, degrees.
    pub edge_deg: f64,
    /// Seconds of the fit.
    pub seconds: f64,
    /// Seconds of the comparison.
    pub compare_seconds: f64,
    /// Nodes stored.
    pub stored_nodes: usize,
    /// Bytes in memory.
    pub memory_bytes: usize,
    /// The fit's figures.
    pub fit: FitReport,
}

/// A joint (t_i, t_o, dphi) mixture's figures in a sweep.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointRun {
    /// Components.
    pub joint_components: usize,
    /// Bytes of its components.
    pub bytes: usize,
    /// What `bytes` counts.
    pub bytes_are: String,
    /// nrmse against the table.
    pub nrmse: f64,
    /// nrmse per incoming cell, averaged.
    pub nrmse_slice_mean: f64,
    /// nrmse near the axis (null: none).
    pub edge_nrmse: Option<f64>,
    /// Seconds of the fit.
    pub seconds: f64,
}

/// The `--json` report of `filum fit --sweep`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepReport {
    /// The table.
    pub table: PathBuf,
    /// One fit per (incoming spacing, components).
    pub sweep: Vec<FitRun>,
    /// The joint mixtures.
    pub joint: Vec<JointRun>,
}

/// Fits one model; writes it if `out` is given; returns the figures.
fn fit_one(
    table: &Table,
    path: &Path,
    opts: FitOptions,
    out: Option<&Path>,
    a: &Args,
    quiet: bool,
) -> Result<FitRun> {
    let g = table.grid();
    let nodes = opts
        .incoming_res
        .map_or(g.n_theta, |r| (180.0 / r).round() as usize);
    let pb = progress::bar(nodes as u64, "fit", quiet);
    let (model, report) = fit_table(table, &opts, &|n| pb.inc(n as u64)).map_err(|e| {
        match super::flag_error(
            e,
            &[
                ("incoming_res", "--incoming-res"),
                ("components", "--components"),
            ],
        ) {
            Error::Input(m) if !m.starts_with("--") => Error::bad_file(path, m),
            e => e,
        }
    })?;
    pb.finish_and_clear();
    let bytes = match out {
        Some(o) => filum_compress::file::write_model(o, &model)?,
        None => filum_compress::file::to_bytes(&model).len() as u64,
    };
    if let Some(j) = &a.export_json {
        if out.is_some() {
            filum_compress::file::export_json(j, &model)?;
        }
    }
    let t0 = std::time::Instant::now();
    let errors = compare::compare(table, &model, a.edge_deg);
    let table_bytes = file_bytes(path)?;
    Ok(FitRun {
        output: out.map(Path::to_path_buf),
        components: opts.components,
        incoming_res_deg: model.meta().incoming_res_deg,
        param: opts.param,
        bytes,
        table_bytes,
        compression_ratio: table_bytes as f64 / bytes as f64,
        nrmse: errors.nrmse,
        nrmse_slice_mean: errors.nrmse_slice_mean,
        edge_nrmse: errors.edge_nrmse,
        edge_deg: errors.edge_deg,
        seconds: report.seconds,
        compare_seconds: t0.elapsed().as_secs_f64(),
        stored_nodes: model.meta().stored_nodes(),
        memory_bytes: model.memory_bytes(),
        fit: report,
    })
}

/// Checks every argument before the work.
fn check_args(a: &Args) -> Result<()> {
    super::check_edge_deg(a.edge_deg)?;
    let mut outs: Vec<(&str, &std::path::Path)> = Vec::new();
    if let Some(o) = &a.output {
        outs.push(("-o", o));
    }
    if let Some(j) = &a.export_json {
        outs.push(("--export-json", j));
    }
    if let Some(p) = &a.plot {
        outs.push(("--plot", p));
    }
    super::refuse_clobber(&[&a.table], &outs)?;
    for &k in &a.components {
        if k == 0 || k > filum_compress::fit::MAX_COMPONENTS {
            return Err(Error::input(format!(
                "--components {k}: must be in 1..={}",
                filum_compress::fit::MAX_COMPONENTS
            )));
        }
    }
    if !a.sweep {
        if a.output.is_none() {
            return Err(Error::input(
                "-o/--output: name the model file to write (or use --sweep)",
            ));
        }
        if a.components.len() != 1 || a.incoming_res.len() > 1 {
            return Err(Error::input(
                "--components and --incoming-res take one value each without --sweep",
            ));
        }
    }
    Ok(())
}

/// Runs `filum fit`.
pub fn run(a: Args) -> Result<()> {
    check_args(&a)?;
    let table = file::open_table_checked(&a.table)?;
    let quiet = a.quiet || a.json;
    if let (false, Some(out)) = (a.sweep, a.output.as_deref()) {
        let options = options(&a, a.components[0], a.incoming_res.first().copied());
        let r = fit_one(&table, &a.table, options, Some(out), &a, quiet)?;
        if a.json {
            print_report(&r);
        } else {
            println!(
                "wrote {} ({} bytes, {:.0}x smaller than the table) in {:.1} s: nrmse {:.4}, slice mean {:.4}, edge {}",
                out.display(),
                r.bytes,
                r.compression_ratio,
                r.seconds,
                r.nrmse,
                r.nrmse_slice_mean,
                super::show_band(r.edge_nrmse)
            );
        }
        return Ok(());
    }
    let r = sweep(&a, &table, quiet)?;
    if let Some(p) = &a.plot {
        let curves = rate_distortion_curves(&a, &table, &r);
        figures::rate_distortion(p, &curves)?;
        if !a.json {
            println!("plot: {}", p.display());
        }
    }
    if a.json {
        print_report(&r);
    }
    Ok(())
}

/// Fits every (incoming spacing, components) pair and every joint mixture, printing a line
/// for each unless `--json`.
fn sweep(a: &Args, table: &Table, quiet: bool) -> Result<SweepReport> {
    let mut sweep = Vec::new();
    for r in sweep_spacings(a) {
        for &k in &a.components {
            let v = fit_one(table, &a.table, options(a, k, r), None, a, quiet)?;
            if !a.json {
                println!(
                    "K {:>3}  incoming {:>4} deg: {:>9} bytes, nrmse {:.4}, edge {}, fit {:.1} s",
                    k,
                    v.incoming_res_deg,
                    v.bytes,
                    v.nrmse,
                    super::show_band(v.edge_nrmse),
                    v.seconds
                );
            }
            sweep.push(v);
        }
    }
    let mut joint = Vec::new();
    for &k in &a.joint {
        let t0 = std::time::Instant::now();
        let j = filum_compress::joint::JointMixture::fit(table, k, a.seed, a.max_iter).map_err(
            |e| match e {
                Error::Input(m) => Error::bad_file(&a.table, m),
                e => e,
            },
        )?;
        let seconds = t0.elapsed().as_secs_f64();
        let e = compare::compare(table, &j, a.edge_deg);
        if !a.json {
            println!(
                "joint K {:>3}: {:>9} bytes, nrmse {:.4}, edge {}, fit {:.1} s",
                k,
                j.bytes(),
                e.nrmse,
                super::show_band(e.edge_nrmse),
                seconds
            );
        }
        joint.push(JointRun {
            joint_components: k,
            bytes: j.bytes(),
            bytes_are: "f32 payload (no file format yet)".into(),
            nrmse: e.nrmse,
            nrmse_slice_mean: e.nrmse_slice_mean,
            edge_nrmse: e.edge_nrmse,
            seconds,
        });
    }
    Ok(SweepReport {
        table: a.table.clone(),
        sweep,
        joint,
    })
}

/// The incoming node spacings a sweep fits (`None`: the table's own).
fn sweep_spacings(a: &Args) -> Vec<Option<f64>> {
    if a.incoming_res.is_empty() {
        vec![None]
    } else {
        a.incoming_res.iter().map(|r| Some(*r)).collect()
    }
}

/// One (bytes, nrmse) curve per incoming spacing, and one for the joint mixtures.
fn rate_distortion_curves(a: &Args, table: &Table, r: &SweepReport) -> Vec<figures::Curve> {
    let mut curves: Vec<figures::Curve> = sweep_spacings(a)
        .iter()
        .map(|res| {
            let want = res.unwrap_or(table.grid().res_deg());
            figures::Curve {
                name: format!("incoming nodes every {want} deg"),
                points: r
                    .sweep
                    .iter()
                    .filter(|v| v.incoming_res_deg == want)
                    .map(|v| (v.bytes as f64, v.nrmse))
                    .collect(),
            }
        })
        .collect();
    if !r.joint.is_empty() {
        curves.push(figures::Curve {
            name: "joint (t_i, t_o, dphi) mixture".into(),
            points: r.joint.iter().map(|v| (v.bytes as f64, v.nrmse)).collect(),
        });
    }
    curves
}
