//! `filum bench`: measured speed, side by side in one run (the machines are shared and noisy).
//!
//! `filum bench simulate`: paths per second per thread for every preset (one thread, then all
//! threads, same work), and the noise-against-time curve of one fiber at a chosen resolution
//! (`split_half_nrmse` against seconds for growing `--samples`), with the samples and time a
//! target noise needs, extrapolated by noise ~ 1/sqrt(paths).

use super::print_json;
use crate::progress;
use filum_core::{Error, Grid, Result};
use filum_report::plot;
use filum_simulate::fiber;
use filum_simulate::goniometer::{simulate_cells, Setup};
use filum_simulate::symmetry::FiberSymmetry;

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
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `filum bench render`'s report.
#[derive(serde::Serialize)]
struct RenderBench {
    scene: String,
    segments: usize,
    bvh_build_seconds: f64,
    bvh_bytes: usize,
    threads: usize,
    camera_rays: filum_render::bench::RayFigures,
    bounce_rays: filum_render::bench::RayFigures,
    renders: Vec<BcsdfRenders>,
}

#[derive(serde::Serialize)]
struct BcsdfRenders {
    bcsdf: String,
    kind: &'static str,
    strategies: Vec<filum_render::bench::StrategyFigures>,
}

fn render_bench(a: &RenderArgs) -> Result<RenderBench> {
    use filum_render::{BuildOptions, Scene, SceneFile, Strategy};
    if a.spp == 0 {
        return Err(filum_core::Error::input(
            "--spp 0: ask for at least one sample per pixel",
        ));
    }
    let size = a
        .size
        .as_deref()
        .map(super::render::parse_size)
        .transpose()?;
    let (file, src) = SceneFile::load(&a.scene)?;
    let sets: Vec<Option<std::path::PathBuf>> = if a.bcsdf.is_empty() {
        vec![None]
    } else {
        a.bcsdf.iter().cloned().map(Some).collect()
    };
    // Every file is opened before any work.
    let mut scenes = Vec::new();
    for b in &sets {
        scenes.push(Scene::build(
            &file,
            &src,
            &BuildOptions {
                bcsdf: b.clone(),
                size,
                ..Default::default()
            },
        )?);
    }
    let (camera_rays, bounce_rays) = filum_render::bench::rays(&scenes[0]);
    let mut renders = Vec::new();
    for (b, scene) in sets.iter().zip(&scenes) {
        let mut list = vec![(Strategy::Uniform, true)];
        if scene
            .materials
            .iter()
            .all(|m| m.bcsdf.bcsdf().flags().sampling)
        {
            list.push((Strategy::Bcsdf, false));
            list.push((Strategy::Bcsdf, true));
        }
        renders.push(BcsdfRenders {
            bcsdf: b
                .as_ref()
                .map_or_else(|| "scene materials".into(), |p| p.display().to_string()),
            kind: scene.materials[0].bcsdf.kind(),
            strategies: filum_render::bench::strategies(scene, &list, a.spp, 1)?,
        });
    }
    let s = &scenes[0].stats;
    Ok(RenderBench {
        scene: src.name,
        segments: s.segments,
        bvh_build_seconds: s.bvh_build_seconds,
        bvh_bytes: s.bvh_bytes,
        threads: rayon::current_num_threads(),
        camera_rays,
        bounce_rays,
        renders,
    })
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
    /// incoming cells from the pole to the equator, `splat` and `bin` side by side).
    #[arg(long, default_value_t = 4000)]
    pub noise_samples: u64,
    /// Write the curve as a PNG here.
    #[arg(long)]
    pub plot: Option<std::path::PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

fn run_sim(f: &fiber::Fiber, grid: Grid, samples: u64, threads: usize) -> Result<(f64, f64)> {
    let (cs, optics) = f.build(0.0)?;
    run_optics(&cs, &optics, grid, samples, threads)
}

/// The benchmarks' setup: seed 1, no symmetry, an RGB table.
fn bench_setup<'a>(
    cs: &'a filum_simulate::cross_section::CrossSection,
    optics: &'a filum_simulate::transport::Optics,
    grid: Grid,
    samples: u64,
    estimator: filum_simulate::goniometer::Estimator,
) -> Setup<'a> {
    Setup {
        cs,
        optics,
        grid,
        samples,
        seed: 1,
        symmetry: FiberSymmetry::none(),
        record: filum_simulate::goniometer::Record::Rgb,
        estimator,
    }
}

fn run_optics(
    cs: &filum_simulate::cross_section::CrossSection,
    optics: &filum_simulate::transport::Optics,
    grid: Grid,
    samples: u64,
    threads: usize,
) -> Result<(f64, f64)> {
    let setup = bench_setup(
        cs,
        optics,
        grid,
        samples,
        filum_simulate::goniometer::Estimator::Bin,
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Internal(format!("cannot start a pool of {threads} threads: {e}")))?;
    let part = pool.install(|| simulate_cells(&setup, 0..grid.cells(), &|_| {}, None))?;
    let r = part.sums.report(grid.cells());
    Ok((r.paths_per_s, r.split_half_nrmse))
}

/// Seconds and split-half noise of `samples` paths in each incoming cell of `cells`, by
/// `estimator` (one cell at a time, all threads).
fn cells_noise(
    cs: &filum_simulate::cross_section::CrossSection,
    optics: &filum_simulate::transport::Optics,
    grid: Grid,
    samples: u64,
    cells: &[usize],
    estimator: filum_simulate::goniometer::Estimator,
) -> Result<(f64, f64)> {
    let setup = bench_setup(cs, optics, grid, samples, estimator);
    let mut sums: Option<filum_simulate::goniometer::PartSums> = None;
    for &k in cells {
        let p = simulate_cells(
            &setup,
            k..k + 1,
            &|_| {},
            Some(filum_core::interrupt::flag()),
        )?;
        sums = Some(match sums {
            None => p.sums,
            Some(s) => s.add(&p.sums),
        });
    }
    let r = sums.expect("cells to trace").report(cells.len());
    Ok((r.seconds, r.split_half_nrmse))
}

/// Time to a table noise of `target` for every preset at `grid`, by splatting and by
/// binning, extrapolated from six incoming cells (noise^2 x paths is constant): the whole
/// table without symmetry takes `cells / 6` times their seconds, times `(noise / target)^2`.
fn time_to_noise(
    grid: Grid,
    samples: u64,
    target: f64,
    quiet: bool,
) -> Result<Vec<serde_json::Value>> {
    use filum_simulate::goniometer::Estimator;
    let cells: Vec<usize> = (0..6)
        .map(|k| {
            let row = ((k as f64 + 0.5) / 12.0 * grid.n_theta as f64) as usize;
            row * grid.n_phi + (7 * k) % grid.n_phi
        })
        .collect();
    let scale = grid.cells() as f64 / cells.len() as f64;
    let mut out = Vec::new();
    for f in fiber::presets() {
        let (cs, optics) = f.build(if f.name == "cotton" { 1.0 } else { 0.0 })?;
        let mut row = serde_json::json!({ "fiber": f.name, "cells": cells, "samples": samples });
        let mut t = [0.0; 2];
        for (i, e) in [Estimator::Splat, Estimator::Bin].into_iter().enumerate() {
            let (sec, noise) = cells_noise(&cs, &optics, grid, samples, &cells, e)?;
            t[i] = sec * scale * (noise / target).powi(2);
            row[e.name()] = serde_json::json!({
                "seconds": sec, "split_half_nrmse": noise,
                format!("time_to_noise_{target}_s"): t[i],
            });
        }
        row["splat_over_bin_time"] = serde_json::json!(t[0] / t[1]);
        if !quiet {
            eprintln!(
                "{:22} to noise {target} at {} deg: splat {:8.0} s, bin {:8.0} s (ratio {:.2})",
                f.name,
                grid.res_deg(),
                t[0],
                t[1],
                t[0] / t[1]
            );
        }
        out.push(row);
    }
    Ok(out)
}

fn simulate(a: &SimArgs) -> Result<serde_json::Value> {
    let threads = rayon::current_num_threads();
    // Every count before any work, each under its own flag.
    for (flag, n) in std::iter::once(("--speed-samples", a.speed_samples))
        .chain(std::iter::once(("--noise-samples", a.noise_samples)))
        .chain(a.samples.iter().map(|&n| ("--samples", n)))
    {
        if n < 2 {
            return Err(Error::input(format!(
                "{flag} {n}: need at least 2 paths per incoming cell"
            )));
        }
    }
    if !(a.target.is_finite() && a.target > 0.0) {
        return Err(Error::input(format!(
            "--target {}: need a positive split_half_nrmse",
            a.target
        )));
    }
    let speed_grid =
        Grid::from_res_deg(a.speed_res).map_err(|e| Error::input(format!("--speed-res: {e}")))?;
    // Every argument of the noise curve too, before the speed runs.
    let f = fiber::load(&a.fiber)?;
    let grid = Grid::from_res_deg(a.res).map_err(|e| Error::input(format!("--res: {e}")))?;
    super::check_memory(
        super::simulate::simulation_bytes(grid.cells(), grid),
        &format!("a {} degree noise curve", a.res),
        "use a coarser --res",
    )?;
    let quiet = a.json;
    let mut presets = Vec::new();
    for f in fiber::presets() {
        let (one, _) = run_sim(&f, speed_grid, a.speed_samples, 1)?;
        let (all, _) = run_sim(&f, speed_grid, a.speed_samples, threads)?;
        if !quiet {
            eprintln!(
                "{:22} {:6.3} M paths/s on 1 thread, {:6.3} M/s on {threads} ({:.2} per thread)",
                f.name,
                one / 1e6,
                all / 1e6,
                all / 1e6 / threads as f64
            );
        }
        presets.push(serde_json::json!({
            "fiber": f.name,
            "paths_per_s_1_thread": one,
            "paths_per_s_all_threads": all,
            "paths_per_s_per_thread": all / threads as f64,
        }));
    }
    // The cost of rough interfaces, one thread, side by side: smooth, single scattering, the
    // random walk on the microsurface.
    let mut interfaces = Vec::new();
    for name in ["polyester", "cotton"] {
        let f = fiber::preset(name)?;
        let (cs, o) = f.build(0.0)?;
        let mut row = serde_json::json!({ "fiber": name, "alpha": o.alpha });
        for (key, optics) in [
            (
                "smooth",
                filum_simulate::transport::Optics { alpha: 0.0, ..o },
            ),
            (
                "single_scattering",
                filum_simulate::transport::Optics {
                    multiple_scattering: false,
                    ..o
                },
            ),
            (
                "multiple_scattering",
                filum_simulate::transport::Optics {
                    multiple_scattering: true,
                    ..o
                },
            ),
        ] {
            let (pps, _) = run_optics(&cs, &optics, speed_grid, a.speed_samples, 1)?;
            row[key] = serde_json::json!(pps);
        }
        if !quiet {
            eprintln!("{name}: paths/s on 1 thread by interface model {row}");
        }
        interfaces.push(row);
    }
    let ttn = time_to_noise(grid, a.noise_samples, a.target, quiet)?;
    let (cs, optics) = f.build(0.0)?;
    let symmetry = match a.symmetry {
        super::simulate::SymmetryArg::None => FiberSymmetry::none(),
        super::simulate::SymmetryArg::Auto => FiberSymmetry::detect(&cs, &optics),
    };
    let mut curve = Vec::new();
    for &n in &a.samples {
        let setup = Setup {
            cs: &cs,
            optics: &optics,
            grid,
            samples: n,
            seed: 1,
            symmetry,
            record: filum_simulate::goniometer::Record::Rgb,
            estimator: filum_simulate::goniometer::Estimator::Bin,
        };
        let traced = setup.traced_cells(0..grid.cells());
        let pb = progress::paths_bar(n * traced as u64, &f.name, quiet);
        let part = simulate_cells(&setup, 0..grid.cells(), &|k| pb.inc(k as u64 * n), None)?;
        pb.finish_and_clear();
        let r = part.sums.report(grid.cells());
        if !quiet {
            eprintln!(
                "{} at {} deg, {n} paths/cell: {:.1} s, split_half_nrmse {:.4}",
                f.name, a.res, r.seconds, r.split_half_nrmse
            );
        }
        curve.push(serde_json::json!({
            "samples": n, "paths": r.paths, "seconds": r.seconds,
            "split_half_nrmse": r.split_half_nrmse, "paths_per_s": r.paths_per_s,
        }));
    }
    // Extrapolate from the largest run: noise^2 * samples is constant for a Monte Carlo mean.
    let last = curve.last().cloned().unwrap_or_default();
    let (e, n, s) = (
        last["split_half_nrmse"].as_f64().unwrap_or(f64::NAN),
        last["samples"].as_f64().unwrap_or(f64::NAN),
        last["seconds"].as_f64().unwrap_or(f64::NAN),
    );
    let need = n * (e / a.target).powi(2);
    let need_seconds = s * need / n;
    if let Some(p) = &a.plot {
        let pts = curve
            .iter()
            .map(|c| {
                (
                    c["seconds"].as_f64().unwrap_or(0.0),
                    c["split_half_nrmse"].as_f64().unwrap_or(0.0),
                )
            })
            .collect();
        plot::log_curves(
            p,
            &format!(
                "{} at {} deg: table noise against time ({threads} threads)",
                f.name, a.res
            ),
            "seconds",
            "split_half_nrmse",
            &[plot::Series {
                name: f.name.clone(),
                points: pts,
            }],
            &[a.target],
            true,
        )?;
    }
    Ok(serde_json::json!({
        "threads": threads,
        "speed_res_deg": a.speed_res,
        "speed_samples": a.speed_samples,
        "presets": presets,
        "interfaces": interfaces,
        "time_to_noise": ttn,
        "noise_curve": {
            "fiber": f.name, "res_deg": a.res, "points": curve, "symmetry": symmetry,
            "target_nrmse": a.target,
            "samples_for_target": need.ceil(),
            "seconds_for_target": need_seconds,
        },
    }))
}

/// Runs `filum bench`.
pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Simulate(s) => {
            let v = simulate(&s)?;
            if s.json {
                print_json(&v);
            } else {
                let c = &v["noise_curve"];
                println!(
                    "{}: split_half_nrmse {} needs about {} paths per cell, {:.0} s ({:.2} h) on {} threads",
                    c["fiber"].as_str().unwrap_or(""),
                    s.target,
                    c["samples_for_target"],
                    c["seconds_for_target"].as_f64().unwrap_or(f64::NAN),
                    c["seconds_for_target"].as_f64().unwrap_or(f64::NAN) / 3600.0,
                    v["threads"]
                );
            }
            Ok(())
        }
        What::Render(r) => {
            let b = render_bench(&r)?;
            if r.json {
                print_json(&serde_json::to_value(&b).expect("report serialises"));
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
                            "  {:>10} {:>10}: {:.2} s, {:.2} Mrays/s with shading, {:.0} ns per path",
                            r.kind, s.name, s.seconds, s.mrays_per_s, s.ns_per_path
                        );
                    }
                }
            }
            Ok(())
        }
    }
}
