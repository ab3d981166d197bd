//! `filum fit`: Gaussian mixtures fitted to a table (and `--sweep`: the rate-distortion curve).

use super::{file_bytes, print_json};
use crate::progress;
use filum_compress::{fit_table, FitOptions, Param, Symmetry};
use filum_core::{compare, file, Error, Result, Table};
use filum_report::plot;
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

/// Fits one model; writes it if `out` is given; returns the figures.
fn fit_one(
    table: &Table,
    path: &Path,
    opts: FitOptions,
    out: Option<&Path>,
    a: &Args,
    quiet: bool,
) -> Result<serde_json::Value> {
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
    Ok(serde_json::json!({
        "output": out,
        "components": opts.components,
        "incoming_res_deg": model.meta().incoming_res_deg,
        "param": opts.param,
        "bytes": bytes,
        "table_bytes": table_bytes,
        "compression_ratio": table_bytes as f64 / bytes as f64,
        "nrmse": errors.nrmse,
        "nrmse_slice_mean": errors.nrmse_slice_mean,
        "edge_nrmse": errors.edge_nrmse,
        "edge_deg": errors.edge_deg,
        "seconds": report.seconds,
        "compare_seconds": t0.elapsed().as_secs_f64(),
        "stored_nodes": model.meta().stored_nodes(),
        "memory_bytes": model.memory_bytes(),
        "fit": report,
    }))
}

/// Runs `filum fit`.
pub fn run(a: Args) -> Result<()> {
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
    let table = file::open_table_checked(&a.table)?;
    let quiet = a.quiet || a.json;
    if !a.sweep {
        let out = a.output.as_deref().ok_or_else(|| {
            Error::input("-o/--output: name the model file to write (or use --sweep)")
        })?;
        if a.components.len() != 1 || a.incoming_res.len() > 1 {
            return Err(Error::input(
                "--components and --incoming-res take one value each without --sweep",
            ));
        }
        let v = fit_one(
            &table,
            &a.table,
            options(&a, a.components[0], a.incoming_res.first().copied()),
            Some(out),
            &a,
            quiet,
        )?;
        if a.json {
            print_json(&v);
        } else {
            println!(
                "wrote {} ({} bytes, {:.0}x smaller than the table) in {:.1} s: nrmse {:.4}, slice mean {:.4}, edge {}",
                out.display(),
                v["bytes"],
                v["compression_ratio"].as_f64().unwrap_or(0.0),
                v["seconds"].as_f64().unwrap_or(0.0),
                v["nrmse"].as_f64().unwrap_or(f64::NAN),
                v["nrmse_slice_mean"].as_f64().unwrap_or(f64::NAN),
                super::show_band(v["edge_nrmse"].as_f64())
            );
        }
        return Ok(());
    }
    let res: Vec<Option<f64>> = if a.incoming_res.is_empty() {
        vec![None]
    } else {
        a.incoming_res.iter().map(|r| Some(*r)).collect()
    };
    let mut points = Vec::new();
    for r in &res {
        for &k in &a.components {
            let v = fit_one(&table, &a.table, options(&a, k, *r), None, &a, quiet)?;
            if !a.json {
                println!(
                    "K {:>3}  incoming {:>4} deg: {:>9} bytes, nrmse {:.4}, edge {}, fit {:.1} s",
                    k,
                    v["incoming_res_deg"],
                    v["bytes"],
                    v["nrmse"].as_f64().unwrap_or(f64::NAN),
                    super::show_band(v["edge_nrmse"].as_f64()),
                    v["seconds"].as_f64().unwrap_or(0.0)
                );
            }
            points.push(v);
        }
    }
    let mut joint_points = Vec::new();
    for &k in &a.joint {
        let t0 = std::time::Instant::now();
        let j = filum_compress::joint::JointMixture::fit(&table, k, a.seed, a.max_iter).map_err(
            |e| match e {
                Error::Input(m) => Error::bad_file(&a.table, m),
                e => e,
            },
        )?;
        let seconds = t0.elapsed().as_secs_f64();
        let e = compare::compare(&table, &j, a.edge_deg);
        let v = serde_json::json!({
            "joint_components": k, "bytes": j.bytes(), "bytes_are": "f32 payload (no file format yet)",
            "nrmse": e.nrmse, "nrmse_slice_mean": e.nrmse_slice_mean, "edge_nrmse": e.edge_nrmse, "seconds": seconds,
        });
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
        joint_points.push(v);
    }
    if let Some(p) = &a.plot {
        let mut series: Vec<plot::Series> = res
            .iter()
            .map(|r| {
                let want = r.unwrap_or(table.grid().res_deg());
                plot::Series {
                    name: format!("incoming nodes every {want} deg"),
                    points: points
                        .iter()
                        .filter(|v| v["incoming_res_deg"].as_f64() == Some(want))
                        .map(|v| {
                            (
                                v["bytes"].as_f64().unwrap_or(0.0),
                                v["nrmse"].as_f64().unwrap_or(0.0),
                            )
                        })
                        .collect(),
                }
            })
            .collect();
        if !joint_points.is_empty() {
            let pts = joint_points.iter().map(|v| {
                (
                    v["bytes"].as_f64().unwrap_or(0.0),
                    v["nrmse"].as_f64().unwrap_or(0.0),
                )
            });
            series.push(plot::Series {
                name: "joint (t_i, t_o, dphi) mixture".into(),
                points: pts.collect(),
            });
        }
        plot::log_curves(
            p,
            "Rate-distortion of Gaussian-mixture fits",
            "model bytes",
            "nrmse",
            &series,
            &[0.1],
            true,
        )?;
        if !a.json {
            println!("plot: {}", p.display());
        }
    }
    if a.json {
        print_json(
            &serde_json::json!({ "table": a.table, "sweep": points, "joint": joint_points }),
        );
    }
    Ok(())
}
