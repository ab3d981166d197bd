//! `filum demo`: the pipeline on the built-in fibers, into one folder.
//!
//! It simulates every built-in fiber preset with the virtual goniometer (10-degree tables,
//! 2-degree ones with `--full`; their energy balance, noise and symmetry checks), then
//! tabulates two analytic reference fibers (a clear, untilted one and a dyed one with
//! tilted scales), prints their info and checks, writes slice pictures, plots how many SH
//! levels each needs, and compresses each into Gaussian mixtures with their error and a
//! comparison picture; then it studies depths of shade on polyester (a correlated sweep, an
//! independent reference sweep and one recolourable simulation: the paper's Figure 3 with
//! filum's exact recolouring on it); finally it fits the simulated cotton into a mixture and
//! renders the built-in cotton patch with it. Each later stage of filum adds its step here.

use super::print_json;
use super::tabulate::{self, Model};
use filum_core::{Error, Result};
use std::path::PathBuf;

/// Arguments of `filum demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder for every file the demo writes (created if missing).
    #[arg(long, default_value = "filum-demo")]
    pub out: PathBuf,
    /// Table resolution in degrees.
    #[arg(long, default_value_t = 5.0)]
    pub res: f64,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bars.
    #[arg(long, short)]
    pub quiet: bool,
    /// Samples per pixel of the cloth render.
    #[arg(long, default_value_t = 16)]
    pub render_spp: u32,
    /// Size of the cloth render, WIDTHxHEIGHT.
    #[arg(long, default_value = "240x180")]
    pub render_size: String,
    /// The quickest run that still shows every step (what the test suite runs): 10-degree
    /// tables, a 40x30 render at 1 spp.
    #[arg(long, conflicts_with_all = ["res", "render_spp", "render_size"])]
    pub quick: bool,
    /// Everything at 2 degrees, for those who have the time and the disk (the presets'
    /// simulations with their symmetries, 3.1 GB a table, about 30 GB in all), and a 480x360
    /// render at 64 spp.
    #[arg(long, conflicts_with_all = ["quick", "res", "render_spp", "render_size"])]
    pub full: bool,
}

impl Args {
    /// The resolution of the presets' simulations.
    fn sim_res(&self) -> f64 {
        if self.full {
            2.0
        } else {
            10.0
        }
    }
}

struct Fiber {
    name: &'static str,
    what: &'static str,
    beta_m: f64,
    beta_n: f64,
    alpha: f64,
    sigma_a: [f64; 3],
}

const FIBERS: [Fiber; 2] = [
    Fiber {
        name: "clear",
        what: "undyed, untilted (pbrt defaults, sigma_a = 0)",
        beta_m: 0.3,
        beta_n: 0.3,
        alpha: 0.0,
        sigma_a: [0.0; 3],
    },
    Fiber {
        name: "dyed",
        what: "red dye, 2 degree scale tilt",
        beta_m: 0.2,
        beta_n: 0.4,
        alpha: 2.0,
        sigma_a: [0.1, 0.9, 1.5],
    },
];

/// Runs `filum demo`.
pub fn run(mut a: Args) -> Result<()> {
    if a.quick {
        a.res = 10.0;
        a.render_spp = 1;
        a.render_size = "40x30".into();
    }
    if a.full {
        a.res = 2.0;
        a.render_spp = 64;
        a.render_size = "480x360".into();
    }
    // Every argument before any work.
    filum_core::Grid::from_res_deg(a.res).map_err(|e| Error::input(format!("--res: {e}")))?;
    let render_size = super::render::parse_size(&a.render_size)?;
    if a.render_spp == 0 {
        return Err(Error::input(
            "--render-spp 0: ask for at least one sample per pixel",
        ));
    }
    if a.out.exists() && !a.out.is_dir() {
        return Err(Error::input(format!(
            "--out {}: exists and is not a folder",
            a.out.display()
        )));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let start = std::time::Instant::now();
    let mut report = serde_json::Map::new();
    // Simulate: every preset through the virtual goniometer, checked.
    let mut simulated = serde_json::Map::new();
    if !a.json {
        println!(
            "== virtual goniometer: every preset at {} degrees, 1000 paths per cell ==",
            a.sim_res()
        );
    }
    for (name, _) in filum_simulate::fiber::PRESETS {
        let out = a.out.join(format!("{name}_sim.filum"));
        let sargs = super::simulate::Args {
            fiber: name.to_string(),
            dos: if *name == "cotton" { 1.0 } else { 0.0 },
            res: a.sim_res(),
            samples: 1000,
            seed: 1,
            cells: None,
            shard: None,
            // At 2 degrees the symmetries save 4x (cotton) to 180x (a round fiber).
            symmetry: if a.full {
                super::simulate::SymmetryArg::Auto
            } else {
                super::simulate::SymmetryArg::None
            },
            estimator: super::simulate::EstimatorArg::Bin,
            target_noise: None,
            max_seconds: None,
            recolourable: false,
            length_bins: filum_recolour::recolourable::DEFAULT_BINS,
            output: out.clone(),
            json: true,
            quiet: a.quiet || a.json,
        };
        let sim = super::simulate::simulate(&sargs)?;
        let check = super::check::report(&out)?;
        if !a.json {
            println!(
                "  {name:22} dos {:3}: albedo {:.4} + microfacet_loss {:.4} + lost {:.1e}; \
                 split_half_nrmse {:.3}, reciprocity {:.3}, mirror {:.3}; {:.2} M paths/s",
                sargs.dos,
                sim["albedo"]["mean"].as_f64().unwrap_or(f64::NAN),
                sim["microfacet_loss"].as_f64().unwrap_or(f64::NAN),
                sim["energy_lost"].as_f64().unwrap_or(f64::NAN),
                sim["split_half_nrmse"].as_f64().unwrap_or(f64::NAN),
                check["reciprocity_nrmse"].as_f64().unwrap_or(f64::NAN),
                check["mirror_nrmse"].as_f64().unwrap_or(f64::NAN),
                sim["paths_per_s"].as_f64().unwrap_or(0.0) / 1e6,
            );
        }
        simulated.insert(
            name.to_string(),
            serde_json::json!({ "simulate": sim, "check": check }),
        );
    }
    report.insert("simulated".into(), serde_json::Value::Object(simulated));
    for f in &FIBERS {
        let table = a.out.join(format!("{}.filum", f.name));
        if !a.json {
            println!("== {} fiber: Chiang model, {} ==", f.name, f.what);
        }
        let targs = tabulate::Args {
            model: Model::Chiang,
            res: a.res,
            eta: 1.55,
            beta_m: f.beta_m,
            beta_n: f.beta_n,
            alpha: f.alpha,
            sigma_a: f.sigma_a,
            theta_points: 4,
            phi_points: 4,
            h_points: 0,
            output: table.clone(),
            json: a.json,
            quiet: a.quiet,
        };
        let tab = tabulate::tabulate(&targs)?;
        let info = super::info::info(&table)?;
        let check = super::check::report(&table)?;
        let mut slices = Vec::new();
        for theta_i in [30.0, 60.0, 90.0] {
            let png = a
                .out
                .join(format!("{}_slice_theta{}.png", f.name, theta_i as u32));
            super::slice::slice(&super::slice::Args {
                file: table.clone(),
                theta_i,
                phi_i: 0.0,
                output: png.clone(),
                channel: super::slice::Channel::Mean,
                log: false,
                json: true,
            })?;
            slices.push(png);
        }
        if !a.json {
            println!(
                "  table {} ({} bytes) in {:.1} s",
                table.display(),
                info["bytes"],
                tab["seconds"].as_f64().unwrap_or(0.0)
            );
            println!(
                "  albedo min {:.4} max {:.4} mean {:.4}; reciprocity_nrmse {:.4}; mirror_nrmse {:.4}",
                check["albedo"]["min"].as_f64().unwrap_or(f64::NAN),
                check["albedo"]["max"].as_f64().unwrap_or(f64::NAN),
                check["albedo"]["mean"].as_f64().unwrap_or(f64::NAN),
                check["reciprocity_nrmse"].as_f64().unwrap_or(f64::NAN),
                check["mirror_nrmse"].as_f64().unwrap_or(f64::NAN)
            );
            let rows: Vec<String> = check["theta_deg"]
                .as_array()
                .map(|r| {
                    r.iter()
                        .enumerate()
                        .filter(|(i, _)| i % 3 == 1)
                        .map(|(i, t)| {
                            format!(
                                "{:.0}: {:.3}/{:.3}",
                                t.as_f64().unwrap_or(0.0),
                                check["albedo_by_theta_i"][i].as_f64().unwrap_or(f64::NAN),
                                check["furnace_by_theta_o"][i].as_f64().unwrap_or(f64::NAN)
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            println!("  albedo/furnace by theta: {}", rows.join("  "));
            for s in &slices {
                println!("  slice picture {}", s.display());
            }
        }
        report.insert(
            f.name.to_string(),
            serde_json::json!({ "table": table, "tabulate": tab, "info": info, "check": check, "slices": slices }),
        );
    }
    // Analyse: how many SH levels each fiber needs, one plot for both.
    let tables: Vec<PathBuf> = FIBERS
        .iter()
        .map(|f| a.out.join(format!("{}.filum", f.name)))
        .collect();
    let max_level = ((180.0 / a.res).round() as usize).min(30);
    let sh_plot = a.out.join("sh_levels.png");
    let results = super::sh::run_quiet(&tables, max_level, &sh_plot)?;
    for (f, r) in FIBERS.iter().zip(results) {
        if !a.json {
            println!(
                "== SH levels for {}: nrmse 0.1 at {}, 0.05 at {} (of {max_level}); {:.2} s",
                f.name,
                r["levels_for_nrmse"]["0.1"],
                r["levels_for_nrmse"]["0.05"],
                r["seconds"].as_f64().unwrap_or(0.0)
            );
        }
        if let Some(entry) = report.get_mut(f.name) {
            entry["sh"] = r;
        }
    }
    if !a.json {
        println!("  SH error curves {}", sh_plot.display());
    }
    // Compress: Gaussian mixtures of each table, their errors and a comparison picture.
    for f in &FIBERS {
        let table_path = a.out.join(format!("{}.filum", f.name));
        let model_path = a.out.join(format!("{}.gmm", f.name));
        let (table, model, fit_report, bytes) = fit8(&table_path, &model_path)?;
        let errors = filum_core::compare::compare(&table, &model, 10.0);
        let picture = a.out.join(format!("{}_gmm_theta60.png", f.name));
        super::compare::picture(
            &table,
            &model,
            filum_core::Dir::from_degrees(60.0, 0.0),
            &picture,
            &format!("{}: table vs 8-component mixtures, theta_i 60", f.name),
        )?;
        let table_bytes = super::file_bytes(&table_path)?;
        if !a.json {
            println!(
                "== GMM of {}: {} bytes ({:.0}x smaller), nrmse {:.4}, edge {}; fit {:.2} s; picture {}",
                f.name,
                bytes,
                table_bytes as f64 / bytes as f64,
                errors.nrmse,
                super::show_band(errors.edge_nrmse),
                fit_report.seconds,
                picture.display()
            );
        }
        if let Some(entry) = report.get_mut(f.name) {
            entry["gmm"] = serde_json::json!({
                "model": model_path, "bytes": bytes, "compression_ratio": table_bytes as f64 / bytes as f64,
                "errors": errors, "fit": fit_report, "picture": picture,
            });
        }
    }
    report.insert("recolour".into(), recolour_study(&a)?);
    report.insert("render".into(), render_cloth(&a, render_size)?);
    let seconds = start.elapsed().as_secs_f64();
    report.insert("seconds".into(), serde_json::json!(seconds));
    report.insert("out".into(), serde_json::json!(a.out));
    // The figures beside the files, then the page that shows them.
    let report = serde_json::Value::Object(report);
    let text = serde_json::to_vec_pretty(&report).expect("JSON serialises");
    filum_core::file::atomic_write(&a.out.join(super::report::DEMO_JSON), |w| {
        std::io::Write::write_all(w, &text)
    })?;
    let page = super::report::report(&super::report::Args {
        from: a.out.clone(),
        output: a.out.join("report"),
        json: true,
    })?;
    if a.json {
        let mut report = report;
        report["report"] = page;
        print_json(&report);
    } else {
        println!(
            "demo finished in {seconds:.1} s; everything is in {}; the report: {}",
            a.out.display(),
            page["index"].as_str().unwrap_or("")
        );
    }
    Ok(())
}

/// Depths of shade on polyester at 10 degrees: six brute-force tables from 0.1 to 5 % owf, an
/// independent reference sweep, one recolourable simulation with three times the paths of a
/// table, and the study of three-anchor interpolation against recolouring, with its plots.
fn recolour_study(a: &Args) -> Result<serde_json::Value> {
    use filum_recolour::{dos, interpolate::Space, recolourable, study, sweep};
    let fiber = filum_simulate::fiber::preset("polyester")?;
    let grid = filum_core::Grid::from_res_deg(10.0)?;
    let values = dos::dos_values(0.1, 5.0, 6, dos::Spacing::Geometric)?;
    let dir = a.out.join("recolour");
    let settings = |seed| sweep::Settings {
        grid,
        samples: 4000,
        seed,
        symmetry: true,
    };
    if !a.json {
        println!("== depths of shade: polyester, 6 DoS from 0.1 to 5 % owf, 10 degrees ==");
    }
    let cancel = Some(filum_core::interrupt::flag());
    let spacing = dos::Spacing::Geometric;
    let (sw, rf) = (dir.join("sweep"), dir.join("reference"));
    let m = sweep::run(&fiber, &values, spacing, &settings(1), &sw, &|_| {}, cancel)?;
    let r = sweep::run(&fiber, &values, spacing, &settings(2), &rf, &|_| {}, cancel)?;
    let rs = recolourable::Settings {
        grid,
        samples: 12_000,
        seed: 7,
        symmetry: true,
        bins: recolourable::DEFAULT_BINS,
    };
    let (rec, _) = recolourable::simulate(&fiber, &rs, &|_| {}, cancel)?;
    let rec_path = dir.join("polyester.rcl");
    rec.write(&rec_path)?;
    let (_, tables) = sweep::open(&sw)?;
    let (_, refs) = sweep::open(&rf)?;
    let split: Vec<f64> = r.reports.iter().map(|x| x.split_half_nrmse).collect();
    let st = study::study(
        &m.dos,
        &tables,
        Some(&refs),
        &split,
        &Space::ALL,
        Some(&rec),
    )?;
    let plots = super::dos::plot_study(&dir, &fiber.name, &st)?;
    if !a.json {
        for sp in &st.spaces {
            println!(
                "  three anchors, interpolation in {:>13}: best middle anchor {:.2} % owf, mean nrmse {:.4}",
                sp.space.name(),
                sp.best_middle_anchor,
                sp.best_mean_nrmse
            );
        }
        if let Some(rc) = &st.recolourable {
            println!(
                "  one recolourable simulation ({} floats per cell, as three tables): mean nrmse {:.4}; reference noise {:.4}",
                rc.floats_per_cell,
                rc.mean_nrmse_non_anchor,
                st.noise_nrmse.iter().sum::<f64>() / st.noise_nrmse.len() as f64
            );
        }
        println!(
            "  plots {}",
            plots
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(serde_json::json!({ "study": st, "record": rec_path, "plots": plots }))
}

/// Fits 8-component mixtures to a table file and writes the model: the table, the model, the
/// fit's report and the model's bytes.
fn fit8(
    table_path: &std::path::Path,
    model_path: &std::path::Path,
) -> Result<(
    filum_core::Table,
    filum_compress::GmmModel,
    filum_compress::FitReport,
    u64,
)> {
    let table = filum_core::file::open_table_checked(table_path)?;
    let (model, report) = filum_compress::fit_table(
        &table,
        &filum_compress::FitOptions {
            components: 8,
            ..Default::default()
        },
        &|_| {},
    )?;
    let bytes = filum_compress::file::write_model(model_path, &model)?;
    Ok((table, model, report, bytes))
}

/// Render: the simulated cotton's mixture on the built-in cotton patch.
fn render_cloth(a: &Args, size: (usize, usize)) -> Result<serde_json::Value> {
    use filum_render::{render, BuildOptions, RenderOptions, Scene, SceneFile, Settings, Strategy};
    let model_path = a.out.join("cotton_sim.gmm");
    let (_, _, fit, model_bytes) = fit8(&a.out.join("cotton_sim.filum"), &model_path)?;
    let (file, src) = SceneFile::load("cotton-patch")?;
    let scene = Scene::build(
        &file,
        &src,
        &BuildOptions {
            bcsdf: Some(model_path.clone()),
            size: Some(size),
            ..Default::default()
        },
    )?;
    let opts = RenderOptions {
        settings: Settings {
            strategy: Strategy::Bcsdf,
            mis: true,
            max_depth: 32,
        },
        spp: Some(a.render_spp),
        seconds: None,
        seed: 1,
    };
    let pb = crate::progress::bar(a.render_spp as u64, "spp", a.quiet || a.json);
    let (film, rep) = render(
        &scene,
        &opts,
        &std::sync::atomic::AtomicBool::new(false),
        &|d, _| pb.set_position(d as u64),
    )?;
    pb.finish_and_clear();
    let image = a.out.join("cotton_patch.png");
    film.write(&image, 1.0)?;
    film.write(&a.out.join("cotton_patch.exr"), 1.0)?;
    if !a.json {
        println!(
            "== render: cotton-patch ({} segments) with the simulated cotton's {} byte mixture (fit {:.1} s), {} spp in {:.1} s, {:.2} Mrays/s: {}",
            scene.stats.segments,
            model_bytes,
            fit.seconds,
            rep.spp,
            rep.seconds,
            rep.mrays_per_s,
            image.display()
        );
    }
    Ok(serde_json::json!({
        "image": image, "model": model_path, "model_bytes": model_bytes,
        "segments": scene.stats.segments, "bvh_build_seconds": scene.stats.bvh_build_seconds,
        "render": rep,
    }))
}
