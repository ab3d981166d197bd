//! `filum fit`: Gaussian mixtures fitted to a table (and `--sweep`: the rate-distortion curve).

use super::print_report;
use crate::progress;
use filum_compress::jobs::{self, SweepStep};
use filum_compress::{FitOptions, Param, Symmetry};
use filum_core::{file, Error, Result};
use filum_report::figures;
use std::path::PathBuf;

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
    #[command(flatten)]
    pub print: super::Print,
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

/// Checks every argument before the work.
fn check_args(a: &Args) -> Result<()> {
    filum_core::compare::check_edge_deg(a.edge_deg).map_err(|e| super::flag_error(e, &["fit"]))?;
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
    let quiet = a.print.hide_progress();
    if let (false, Some(out)) = (a.sweep, a.output.as_deref()) {
        let opts = options(&a, a.components[0], a.incoming_res.first().copied());
        let pb = progress::bar(jobs::nodes(&table, &opts) as u64, "fit", quiet);
        let r = jobs::fit_file(
            &table,
            &a.table,
            &opts,
            Some(out),
            a.export_json.as_deref(),
            a.edge_deg,
            &|n| pb.inc(n as u64),
        )
        .map_err(|e| super::flag_error(e, &["fit"]))?;
        pb.finish_and_clear();
        if a.print.json {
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
    let sweep = jobs::Sweep {
        base: options(&a, 1, None),
        components: a.components.clone(),
        incoming_res: if a.incoming_res.is_empty() {
            vec![None]
        } else {
            a.incoming_res.iter().map(|r| Some(*r)).collect()
        },
        joint: a.joint.clone(),
        edge_deg: a.edge_deg,
    };
    let pb = progress::bar(0, "fit", quiet);
    let mut step = |s: SweepStep| match s {
        SweepStep::Begin(nodes) => {
            pb.set_length(nodes as u64);
            pb.set_position(0);
        }
        SweepStep::Fit(v) if !a.print.json => pb.suspend(|| {
            println!(
                "K {:>3}  incoming {:>4} deg: {:>9} bytes, nrmse {:.4}, edge {}, fit {:.1} s",
                v.components,
                v.incoming_res_deg,
                v.bytes,
                v.nrmse,
                super::show_band(v.edge_nrmse),
                v.seconds
            )
        }),
        SweepStep::Joint(v) if !a.print.json => pb.suspend(|| {
            println!(
                "joint K {:>3}: {:>9} bytes, nrmse {:.4}, edge {}, fit {:.1} s",
                v.joint_components,
                v.bytes,
                v.nrmse,
                super::show_band(v.edge_nrmse),
                v.seconds
            )
        }),
        _ => {}
    };
    let r = sweep
        .run(&table, &a.table, &mut step, &|n| pb.inc(n as u64))
        .map_err(|e| super::flag_error(e, &["fit"]))?;
    pb.finish_and_clear();
    if let Some(p) = &a.plot {
        let curves: Vec<figures::Curve> = sweep
            .curves(&table, &r)
            .into_iter()
            .map(|(name, points)| figures::Curve { name, points })
            .collect();
        figures::rate_distortion(p, &curves)?;
        if !a.print.json {
            println!("plot: {}", p.display());
        }
    }
    if a.print.json {
        print_report(&r);
    }
    Ok(())
}
