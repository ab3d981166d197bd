//! `filum tabulate`: an analytic fiber model into a table file.

use super::parse_rgb;
use crate::progress;
use filum_core::Result;
use filum_simulate::tabulate::{TabulateJob, TabulateReport};
use filum_simulate::{ChiangParams, Quadrature};

use std::path::PathBuf;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Model {
    /// Chiang et al. 2016 (pbrt-v4's HairBxDF).
    Chiang,
}

/// Arguments of `filum tabulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The analytic model.
    #[arg(long, value_enum, default_value = "chiang")]
    pub model: Model,
    /// Cell size in degrees (must divide 180).
    #[arg(long, default_value_t = 2.0)]
    pub res: f64,
    /// Index of refraction.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1.55)]
    pub eta: f64,
    /// Longitudinal roughness beta_m in [1e-4, 1].
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.3)]
    pub beta_m: f64,
    /// Azimuthal roughness beta_n in (0, 1].
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.3)]
    pub beta_n: f64,
    /// Cuticle scale tilt, degrees.
    #[arg(long = "alpha", default_value_t = 0.0, allow_hyphen_values = true)]
    pub alpha_deg: f64,
    /// Absorption per unit fiber radius (pbrt convention): "r,g,b" or one value.
    #[arg(long, allow_hyphen_values = true, default_value = "0", value_parser = parse_rgb)]
    pub sigma_a: [f64; 3],
    /// Quadrature points per theta cell (more near the longitudinal lobes' crests where they
    /// are narrower than a cell: `--json`'s `theta_points_near_crests`).
    #[arg(long, default_value_t = 4)]
    pub theta_points: usize,
    /// Quadrature points per phi cell.
    #[arg(long, default_value_t = 4)]
    pub phi_points: usize,
    /// Quadrature points across the width (0: automatic).
    #[arg(long, default_value_t = 0)]
    pub h_points: usize,
    /// Output table file.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Print,
}

/// Tabulates and writes the table; returns the figures.
pub fn tabulate(a: &Args) -> Result<TabulateReport> {
    let job = TabulateJob {
        params: ChiangParams {
            eta: a.eta,
            beta_m: a.beta_m,
            beta_n: a.beta_n,
            alpha_deg: a.alpha_deg,
            sigma_a: a.sigma_a,
        },
        res_deg: a.res,
        quadrature: Quadrature {
            theta_points: a.theta_points,
            phi_points: a.phi_points,
            h_points: a.h_points,
        },
        output: a.output.clone(),
    };
    let fl = |e| super::flag_error(e, &["tabulate"]);
    let (_, grid) = job.check().map_err(fl)?;
    let pb = progress::bar(grid.n_theta as u64, "tabulate", a.print.hide_progress());
    let r = job.run(&|n| pb.inc(n as u64)).map_err(fl)?;
    pb.finish_and_clear();
    Ok(r)
}

/// Runs `filum tabulate`.
pub fn run(a: Args) -> Result<()> {
    let r = tabulate(&a)?;
    super::emit(&r, a.print.json, |r| {
        println!(
            "wrote {} ({} bytes, {:.1} s): albedo min {:.4} max {:.4} mean {:.4}",
            r.output.display(),
            r.bytes,
            r.seconds,
            r.albedo.min,
            r.albedo.max,
            r.albedo.mean
        );
    })
}
