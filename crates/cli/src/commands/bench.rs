//! `filum bench`: measured speed, side by side in one run (the machines are shared and noisy).
//!
//! `filum bench simulate`: paths per second per thread for every preset (one thread, then all
//! threads, same work), and the noise-against-time curve of one fiber at a chosen resolution
//! (`split_half_nrmse` against seconds for growing `--samples`), with the samples and time a
//! target noise needs, extrapolated by noise ~ 1/sqrt(paths).

use super::print_report;
use crate::progress;
use filum_core::{Error, Grid, Result};
pub use filum_render::bench::RenderBench;
use filum_report::plot;
pub use filum_simulate::bench::SimBench;
use filum_simulate::bench::{Hooks, Settings};

/// Arguments of `filum bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

/// What to measure.
#[derive(clap::Subcommand, Debug)]
pub enum What {
    /// The virtual goniometer: paths/s per preset and a noise-against-time curve.
    Simulate(SimArgs),
    /// The renderer: BVH throughput and each BCSDF and strategy rendered side by side.
    Render(RenderArgs),
}

/// Arguments of `filum bench render`.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// A built-in scene or a scene file.
    #[arg(long, default_value = "cotton-patch")]
    pub scene: String,
    /// BCSDF files to render with, each with every strategy (default: the scene's own).
    #[arg(long = "bcsdf")]
    pub bcsdf: Vec<std::path::PathBuf>,
    /// Samples per pixel of each render.
    #[arg(long, default_value_t = 4)]
    pub spp: u32,
    /// Image size WIDTHxHEIGHT (default: the scene's).
    #[arg(long)]
    pub size: Option<String>,
    #[command(flatten)]
    pub print: super::Json,
}

/// Arguments of `filum bench simulate`.
#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// Resolution of the per-preset speed runs, degrees.
    #[arg(long, default_value_t = 10.0)]
    pub speed_res: f64,
    /// Paths per incoming cell of the speed runs.
    #[arg(long, default_value_t = 1000)]
    pub speed_samples: u64,
    /// Fiber of the noise-against-time curve.
    #[arg(long, default_value = "cotton")]
    pub fiber: String,
    /// Resolution of the noise curve, degrees.
    #[arg(long, default_value_t = 2.0)]
    pub res: f64,
    /// Paths per incoming cell of the curve's points.
    #[arg(long, value_delimiter = ',', default_value = "16,64,256")]
    pub samples: Vec<u64>,
    /// Exploit the fiber's symmetries in the noise curve (`filum simulate --symmetry`).
    #[arg(long, value_enum, default_value = "auto")]
    pub symmetry: super::simulate::SymmetryArg,
    /// Target noise for the extrapolation.
    #[arg(long, default_value_t = 0.05)]
    pub target: f64,
    /// Paths per incoming cell of the time-to-noise runs (every preset at `--res`, six
    /// incoming cells from the pole to the equator, `splat`, `bin` and `split` side by side).
    #[arg(long, default_value_t = 4000)]
    pub noise_samples: u64,
    /// Write the curve as a PNG here.
    #[arg(long)]
    pub plot: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub print: super::Print,
}

/// Checks every argument of `bench simulate` before any work, each under its own flag.
fn settings(a: &SimArgs) -> Result<Settings> {
    let speed_grid =
        Grid::from_res_deg(a.speed_res).map_err(|e| Error::input(format!("--speed-res: {e}")))?;
    let grid = Grid::from_res_deg(a.res).map_err(|e| Error::input(format!("--res: {e}")))?;
    let s = Settings {
        speed_grid,
        speed_samples: a.speed_samples,
        fiber: filum_simulate::fiber::load(&a.fiber)?,
        grid,
        samples: a.samples.clone(),
        symmetry: a.symmetry == super::simulate::SymmetryArg::Auto,
        target: a.target,
        noise_samples: a.noise_samples,
    };
    s.check()
        .map_err(|e| super::flag_error(e, &["bench", "simulate"]))?;
    super::check_memory(
        filum_simulate::job::simulation_bytes(grid.cells(), grid),
        &format!("a {} degree noise curve", a.res),
        "use a coarser --res",
    )?;
    Ok(s)
}

fn simulate(a: &SimArgs) -> Result<SimBench> {
    let s = settings(a)?;
    let pb = progress::paths_bar(0, &s.fiber.name, a.print.hide_progress());
    let log = |line: &str| {
        if !a.print.hide_progress() {
            eprintln!("{line}");
        }
    };
    let hooks = Hooks {
        log: &log,
        begin: &|n| {
            pb.set_length(n);
            pb.set_position(0);
        },
        advance: &|n| pb.inc(n),
        cancel: Some(filum_core::interrupt::flag()),
    };
    let b = filum_simulate::bench::run(&s, &hooks)?;
    pb.finish_and_clear();
    if let Some(p) = &a.plot {
        let points = b
            .noise_curve
            .points
            .iter()
            .map(|c| (c.seconds, c.split_half_nrmse))
            .collect();
        plot::log_curves(
            p,
            &format!(
                "{} at {} deg: table noise against time ({} threads)",
                s.fiber.name, a.res, b.threads
            ),
            "seconds",
            "split_half_nrmse",
            &[plot::Series {
                name: s.fiber.name.clone(),
                points,
            }],
            &[a.target],
            true,
        )?;
    }
    Ok(b)
}

/// Runs `filum bench`.
pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Simulate(s) => {
            let v = simulate(&s)?;
            if s.print.json {
                print_report(&v);
            } else {
                let c = &v.noise_curve;
                println!(
                    "{} ({}{}): split_half_nrmse {} needs about {} paths per cell, {:.0} s ({:.2} h) on {} threads",
                    c.fiber,
                    c.estimator.name(),
                    if c.reciprocal { ", reciprocal" } else { "" },
                    s.target,
                    c.samples_for_target,
                    c.seconds_for_target,
                    c.seconds_for_target / 3600.0,
                    v.threads
                );
            }
            Ok(())
        }
        What::Render(r) => {
            let size = r
                .size
                .as_deref()
                .map(super::render::parse_size)
                .transpose()?;
            let b = filum_render::bench::run(&r.scene, &r.bcsdf, size, r.spp)
                .map_err(|e| super::flag_error(e, &["bench", "render"]))?;
            if r.print.json {
                print_report(&b);
            } else {
                println!(
                    "{}: {} segments, BVH {:.2} s ({} MB); closest hit: camera {:.2} Mrays/s, bounce {:.2} Mrays/s ({} threads)",
                    b.scene,
                    b.segments,
                    b.bvh_build_seconds,
                    b.bvh_bytes / 1_000_000,
                    b.camera_rays.mrays_per_s,
                    b.bounce_rays.mrays_per_s,
                    b.threads
                );
                for r in &b.renders {
                    for s in &r.strategies {
                        println!(
                            "  {:>10} {:>10}: {:.2} s, {:.2} Mrays/s with shading, {:.0} ns per path, {:.0} per bounce",
                            r.kind, s.name, s.seconds, s.mrays_per_s, s.ns_per_path, s.ns_per_bounce
                        );
                    }
                }
            }
            Ok(())
        }
    }
}
