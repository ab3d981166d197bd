//! The demo: every stage of filum on the built-in fibers, into one folder, with a typed report.
//!
//! It simulates every built-in fiber preset with the virtual goniometer (their energy balance,
//! noise and symmetry checks), tabulates two analytic reference fibers (a clear, untilted one
//! and a dyed one with tilted scales) with their checks and slice pictures, measures how many SH
//! levels each needs, compresses each into Gaussian mixtures with their error and a comparison
//! picture, studies depths of shade on polyester (a correlated sweep, an independent reference
//! sweep and one recolourable simulation: the paper's Figure 3 with filum's exact recolouring on
//! it), and finally fits the simulated cotton into a mixture and renders the built-in cotton
//! patch with it. Each later stage of filum adds its step here.
//!
//! Every step calls the stage's library; the figures are gathered in [`DemoReport`], written
//! beside the files as [`DEMO_JSON`], which [`crate::page`] reads back into the same type.

use crate::figures::{self, SliceFigure};
use filum_analyse::analyse_table;
use filum_compress::{fit_table, FitOptions, FitReport, GmmModel};
use filum_core::check::{self, CheckReport};
use filum_core::compare::ErrorReport;
use filum_core::{file, Dir, Error, Grid, Result, Table};
use filum_recolour::study::Study;
use filum_render::scene::SceneStats;
use filum_render::RenderReport;
use filum_simulate::goniometer::SimulationReport;
use filum_simulate::{tabulate_chiang, ChiangFiber, ChiangParams, Quadrature};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The demo's figures file in its folder.
pub const DEMO_JSON: &str = "demo.json";

/// Paths per incoming cell of the presets' simulations.
pub const PRESET_SAMPLES: u64 = 1000;

/// What to run.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Folder for every file (created if missing).
    pub out: PathBuf,
    /// Resolution of the reference fibers' tables, degrees.
    pub res: f64,
    /// Resolution of the presets' simulations, degrees.
    pub sim_res: f64,
    /// Use the presets' exact symmetries (at 2 degrees they save 4x for cotton to 180x for a
    /// round fiber).
    pub symmetry: bool,
    /// Samples per pixel of the cloth render.
    pub render_spp: u32,
    /// Size of the cloth render, pixels.
    pub render_size: (usize, usize),
}

impl DemoOptions {
    /// The default run: 5-degree reference tables, 10-degree simulations, a 240x180 render at
    /// 16 spp (about 80 s on 2 cores).
    pub fn new(out: PathBuf) -> DemoOptions {
        DemoOptions {
            out,
            res: 5.0,
            sim_res: 10.0,
            symmetry: false,
            render_spp: 16,
            render_size: (240, 180),
        }
    }

    /// The quickest run that still shows every step (what the test suite runs).
    pub fn quick(out: PathBuf) -> DemoOptions {
        DemoOptions {
            res: 10.0,
            render_spp: 1,
            render_size: (40, 30),
            ..DemoOptions::new(out)
        }
    }

    /// Everything at 2 degrees (3.1 GB a simulated table, about 30 GB in all), a 480x360 render
    /// at 64 spp.
    pub fn full(out: PathBuf) -> DemoOptions {
        DemoOptions {
            res: 2.0,
            sim_res: 2.0,
            symmetry: true,
            render_spp: 64,
            render_size: (480, 360),
            ..DemoOptions::new(out)
        }
    }

    /// Refuses, before any work, what cannot run (the parameter named).
    pub fn check(&self) -> Result<()> {
        for (name, r) in [("res", self.res), ("sim_res", self.sim_res)] {
            Grid::from_res_deg(r).map_err(|e| Error::input(format!("{name} = {r}: {e}")))?;
        }
        if self.render_spp == 0 {
            return Err(Error::input(
                "render_spp = 0: ask for at least one sample per pixel",
            ));
        }
        if self.out.exists() && !self.out.is_dir() {
            return Err(Error::input(format!(
                "out = {}: exists and is not a folder",
                self.out.display()
            )));
        }
        Ok(())
    }
}

/// What the caller sees while the demo runs.
pub struct Hooks<'a> {
    /// One line per step and figure, as the demo goes.
    pub log: &'a dyn Fn(&str),
    /// The render's passes: `(spp done, spp asked)`.
    pub render_progress: &'a (dyn Fn(u32, u32) + Sync),
    /// Set to stop the work (every step checks it).
    pub cancel: Option<&'a AtomicBool>,
}

/// A preset through the virtual goniometer.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulatedPreset {
    /// The table written.
    pub table: PathBuf,
    /// Its depth of shade, % owf.
    pub dos: f64,
    /// Its resolution, degrees.
    pub res_deg: f64,
    /// Its bytes on disk.
    pub bytes: u64,
    /// The simulation's figures (energy, noise, speed).
    pub simulation: SimulationReport,
    /// The table's physical checks.
    pub check: CheckReport,
}

/// SH levels of a table (`filum sh`'s headline figures).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShFigures {
    /// Levels 1..=L analysed.
    pub levels: Vec<usize>,
    /// nrmse of the projection at each level.
    pub nrmse: Vec<f64>,
    /// Fewest levels reaching each nrmse threshold ("0.1", "0.05", "0.01"; null: none).
    pub levels_for_nrmse: BTreeMap<String, Option<usize>>,
    /// Seconds of the analysis.
    pub seconds: f64,
}

/// A table's Gaussian mixtures.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixtureFigures {
    /// The model written.
    pub model: PathBuf,
    /// Its bytes on disk.
    pub bytes: u64,
    /// Table bytes over model bytes.
    pub compression_ratio: f64,
    /// Its errors against the table.
    pub errors: ErrorReport,
    /// The fit's figures.
    pub fit: FitReport,
    /// Table against mixture at theta_i 60.
    pub picture: PathBuf,
}

/// An analytic reference fiber, tabulated, analysed and compressed.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceFiber {
    /// What it is.
    pub what: String,
    /// Its parameters (Chiang et al. 2016).
    pub params: ChiangParams,
    /// The table written.
    pub table: PathBuf,
    /// Its bytes on disk.
    pub bytes: u64,
    /// Seconds to tabulate.
    pub tabulate_seconds: f64,
    /// The table's physical checks.
    pub check: CheckReport,
    /// Slice pictures at theta_i 30, 60 and 90 degrees.
    pub slices: Vec<SliceFigure>,
    /// Its SH levels.
    pub sh: ShFigures,
    /// Its mixtures.
    pub gmm: MixtureFigures,
}

/// The depth-of-shade study.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecolourFigures {
    /// The study (interpolation in three spaces, the recolourable record).
    pub study: Study,
    /// The recolourable record written.
    pub record: PathBuf,
    /// The study's two plots.
    pub plots: Vec<PathBuf>,
}

/// The cloth render.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderFigures {
    /// The picture (PNG; an EXR beside it).
    pub image: PathBuf,
    /// The simulated cotton's mixture that shades it.
    pub model: PathBuf,
    /// Its bytes.
    pub model_bytes: u64,
    /// Its fit.
    pub fit: FitReport,
    /// The scene's geometry.
    pub scene: SceneStats,
    /// The render's figures.
    pub render: RenderReport,
}

/// Everything the demo measured (its `--json` report and [`DEMO_JSON`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoReport {
    /// The folder.
    pub out: PathBuf,
    /// Wall-clock seconds of the whole demo.
    pub seconds: f64,
    /// Every preset, by name.
    pub simulated: BTreeMap<String, SimulatedPreset>,
    /// The analytic reference fibers, by name (`clear`, `dyed`).
    pub reference: BTreeMap<String, ReferenceFiber>,
    /// Both fibers' SH error curves.
    pub sh_plot: PathBuf,
    /// The depth-of-shade study.
    pub recolour: RecolourFigures,
    /// The cloth render.
    pub render: RenderFigures,
}

struct Reference {
    name: &'static str,
    what: &'static str,
    params: ChiangParams,
}

const REFERENCES: [Reference; 2] = [
    Reference {
        name: "clear",
        what: "undyed, untilted (pbrt defaults, sigma_a = 0)",
        params: ChiangParams {
            eta: 1.55,
            beta_m: 0.3,
            beta_n: 0.3,
            alpha_deg: 0.0,
            sigma_a: [0.0; 3],
        },
    },
    Reference {
        name: "dyed",
        what: "red dye, 2 degree scale tilt",
        params: ChiangParams {
            eta: 1.55,
            beta_m: 0.2,
            beta_n: 0.4,
            alpha_deg: 2.0,
            sigma_a: [0.1, 0.9, 1.5],
        },
    },
];

/// The demo's figures and the page written from them: `filum demo --json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct DemoRun {
    /// Everything the demo measured.
    #[serde(flatten)]
    pub demo: DemoReport,
    /// The HTML report.
    pub report: crate::page::PageReport,
}

/// [`run`], then the HTML page of its folder ([`crate::page::write`] into `out/report`).
pub fn run_with_page(o: &DemoOptions, hooks: &Hooks) -> Result<DemoRun> {
    let demo = run(o, hooks)?;
    let report = crate::page::write(&o.out, &o.out.join("report"))?;
    Ok(DemoRun { demo, report })
}

/// Runs the demo into `o.out`; writes [`DEMO_JSON`] last and returns the same figures.
pub fn run(o: &DemoOptions, hooks: &Hooks) -> Result<DemoReport> {
    o.check()?;
    std::fs::create_dir_all(&o.out).map_err(|e| Error::io(&o.out, e))?;
    let start = std::time::Instant::now();
    let simulated = simulate_presets(o, hooks)?;
    let mut reference = BTreeMap::new();
    let sh_plot = o.out.join("sh_levels.png");
    let mut curves = Vec::new();
    for r in &REFERENCES {
        let (fiber, sh) = reference_fiber(o, r, hooks)?;
        curves.push((format!("{}.filum", r.name), sh));
        reference.insert(r.name.to_string(), fiber);
    }
    let refs: Vec<(String, &filum_analyse::ShAnalysis)> =
        curves.iter().map(|(n, a)| (n.clone(), a)).collect();
    figures::sh_levels(&refs, &sh_plot)?;
    (hooks.log)(&format!("  SH error curves {}", sh_plot.display()));
    let recolour = recolour_study(o, hooks)?;
    let render = render_cloth(o, hooks)?;
    let report = DemoReport {
        out: o.out.clone(),
        seconds: start.elapsed().as_secs_f64(),
        simulated,
        reference,
        sh_plot,
        recolour,
        render,
    };
    let text = serde_json::to_vec_pretty(&report).expect("the demo's report serialises");
    file::atomic_write(&o.out.join(DEMO_JSON), |w| {
        std::io::Write::write_all(w, &text)
    })?;
    Ok(report)
}

/// Every preset through the virtual goniometer at `o.sim_res`, checked.
fn simulate_presets(o: &DemoOptions, hooks: &Hooks) -> Result<BTreeMap<String, SimulatedPreset>> {
    (hooks.log)(&format!(
        "== virtual goniometer: every preset at {} degrees, {PRESET_SAMPLES} paths per cell ==",
        o.sim_res
    ));
    let grid = Grid::from_res_deg(o.sim_res)?;
    let mut out = BTreeMap::new();
    for (name, _) in filum_simulate::fiber::PRESETS {
        let fiber = filum_simulate::fiber::preset(name)?;
        let settings = filum_recolour::sweep::Settings::preferred(
            &fiber,
            grid,
            PRESET_SAMPLES,
            1,
            o.symmetry,
        )?;
        let dos = if *name == "cotton" { 1.0 } else { 0.0 };
        let (table, simulation) =
            filum_recolour::sweep::simulate_at(&fiber, dos, &settings, &|_| {}, hooks.cancel)?;
        let path = o.out.join(format!("{name}_sim.filum"));
        file::write_table(&path, &table)?;
        let check = check::check(&table);
        (hooks.log)(&format!(
            "  {name:22} dos {dos:3}: albedo {:.4} + microfacet_loss {:.4} + lost {:.1e}; \
             split_half_nrmse {:.3}, reciprocity {:.3}{}, mirror {:.3}; {:.2} M paths/s",
            check.albedo.mean,
            simulation.microfacet_loss,
            simulation.energy_lost,
            simulation.split_half_nrmse,
            check.reciprocity_nrmse,
            if check.reciprocal_estimates {
                " (reciprocal estimates)"
            } else {
                ""
            },
            check.mirror_nrmse,
            simulation.paths_per_s / 1e6,
        ));
        out.insert(
            name.to_string(),
            SimulatedPreset {
                bytes: bytes_of(&path)?,
                table: path,
                dos,
                res_deg: o.sim_res,
                simulation,
                check,
            },
        );
    }
    Ok(out)
}

/// One analytic reference fiber: tabulated, checked, sliced, analysed, compressed.
fn reference_fiber(
    o: &DemoOptions,
    r: &Reference,
    hooks: &Hooks,
) -> Result<(ReferenceFiber, filum_analyse::ShAnalysis)> {
    let log = hooks.log;
    log(&format!("== {} fiber: Chiang model, {} ==", r.name, r.what));
    let grid = Grid::from_res_deg(o.res)?;
    let start = std::time::Instant::now();
    let fiber = ChiangFiber::new(r.params)?;
    let q = Quadrature {
        theta_points: 4,
        phi_points: 4,
        h_points: 0,
    };
    let table = tabulate_chiang(&fiber, grid, q, &|_| {})?;
    let path = o.out.join(format!("{}.filum", r.name));
    file::write_table(&path, &table)?;
    let tabulate_seconds = start.elapsed().as_secs_f64();
    let check = check::check(&table);
    let mut slices = Vec::new();
    for theta_i in [30.0, 60.0, 90.0] {
        let png = o
            .out
            .join(format!("{}_slice_theta{}.png", r.name, theta_i as u32));
        let wi = Dir::from_degrees(theta_i, 0.0);
        slices.push(figures::slice(&table, wi, None, false, &path, &png)?);
    }
    let bytes = bytes_of(&path)?;
    log(&format!(
        "  table {} ({bytes} bytes) in {tabulate_seconds:.1} s",
        path.display()
    ));
    log(&format!(
        "  albedo min {:.4} max {:.4} mean {:.4}; reciprocity_nrmse {:.4}; mirror_nrmse {:.4}",
        check.albedo.min,
        check.albedo.max,
        check.albedo.mean,
        check.reciprocity_nrmse,
        check.mirror_nrmse
    ));
    let rows: Vec<String> = (1..check.theta_deg.len())
        .step_by(3)
        .map(|i| {
            format!(
                "{:.0}: {:.3}/{:.3}",
                check.theta_deg[i], check.albedo_by_theta_i[i], check.furnace_by_theta_o[i]
            )
        })
        .collect();
    log(&format!("  albedo/furnace by theta: {}", rows.join("  ")));
    for s in &slices {
        log(&format!("  slice picture {}", s.output.display()));
    }
    let max_level = ((180.0 / o.res).round() as usize).min(30);
    let a = analyse_table(&table, max_level, &|_| {})?;
    log(&format!(
        "== SH levels for {}: nrmse 0.1 at {}, 0.05 at {} (of {max_level}); {:.2} s",
        r.name,
        show_level(a.levels_for_nrmse.get("0.1")),
        show_level(a.levels_for_nrmse.get("0.05")),
        a.seconds
    ));
    let sh = ShFigures {
        levels: a.levels.clone(),
        nrmse: a.nrmse.clone(),
        levels_for_nrmse: a.levels_for_nrmse.clone(),
        seconds: a.seconds,
    };
    let gmm = compress(o, r.name, &table, &path, hooks)?;
    let fiber = ReferenceFiber {
        what: r.what.to_string(),
        params: r.params,
        table: path,
        bytes,
        tabulate_seconds,
        check,
        slices,
        sh,
        gmm,
    };
    Ok((fiber, a))
}

fn show_level(l: Option<&Option<usize>>) -> String {
    l.copied()
        .flatten()
        .map_or_else(|| "none".into(), |l| l.to_string())
}

/// An 8-component mixture of a reference table, its errors and a comparison picture.
fn compress(
    o: &DemoOptions,
    name: &str,
    table: &Table,
    table_path: &Path,
    hooks: &Hooks,
) -> Result<MixtureFigures> {
    let model_path = o.out.join(format!("{name}.gmm"));
    let (model, fit, bytes) = fit8(table, &model_path)?;
    let errors = filum_core::compare::compare(table, &model, 10.0);
    let picture = o.out.join(format!("{name}_gmm_theta60.png"));
    figures::table_vs_approx(
        table,
        &model,
        Dir::from_degrees(60.0, 0.0),
        &picture,
        &format!("{name}: table vs 8-component mixtures, theta_i 60"),
    )?;
    let table_bytes = bytes_of(table_path)?;
    let compression_ratio = table_bytes as f64 / bytes as f64;
    (hooks.log)(&format!(
        "== GMM of {name}: {bytes} bytes ({compression_ratio:.0}x smaller), nrmse {:.4}, edge \
         {}; fit {:.2} s; picture {}",
        errors.nrmse,
        errors
            .edge_nrmse
            .map_or_else(|| "n/a".into(), |x| format!("{x:.4}")),
        fit.seconds,
        picture.display()
    ));
    Ok(MixtureFigures {
        model: model_path,
        bytes,
        compression_ratio,
        errors,
        fit,
        picture,
    })
}

/// Fits 8-component mixtures to a table and writes the model: the model, the fit's report and
/// the model's bytes.
fn fit8(table: &Table, model_path: &Path) -> Result<(GmmModel, FitReport, u64)> {
    let opts = FitOptions::with_components(8);
    let (model, report) = fit_table(table, &opts, &|_| {})?;
    let bytes = filum_compress::file::write_model(model_path, &model)?;
    Ok((model, report, bytes))
}

/// Depths of shade on polyester at 10 degrees: six brute-force tables from 0.1 to 5 % owf, an
/// independent reference sweep, one recolourable simulation with three times the paths of a
/// table, and the study of three-anchor interpolation against recolouring, with its plots.
fn recolour_study(o: &DemoOptions, hooks: &Hooks) -> Result<RecolourFigures> {
    use filum_recolour::{dos, interpolate::Space, recolourable, study, sweep};
    let log = hooks.log;
    let fiber = filum_simulate::fiber::preset("polyester")?;
    let grid = Grid::from_res_deg(10.0)?;
    let spacing = dos::Spacing::Geometric;
    let values = dos::dos_values(0.1, 5.0, 6, spacing)?;
    let dir = o.out.join("recolour");
    let settings = |seed| sweep::Settings::preferred(&fiber, grid, 4000, seed, true);
    log("== depths of shade: polyester, 6 DoS from 0.1 to 5 % owf, 10 degrees ==");
    let (sw, rf) = (dir.join("sweep"), dir.join("reference"));
    let m = sweep::run(
        &fiber,
        &values,
        spacing,
        &settings(1)?,
        &sw,
        &|_| {},
        hooks.cancel,
    )?;
    let r = sweep::run(
        &fiber,
        &values,
        spacing,
        &settings(2)?,
        &rf,
        &|_| {},
        hooks.cancel,
    )?;
    let rs = recolourable::Settings {
        tracing: sweep::Settings::preferred(&fiber, grid, 12_000, 7, true)?,
        bins: recolourable::DEFAULT_BINS,
    };
    let (rec, _) = recolourable::simulate(&fiber, &rs, &|_| {}, hooks.cancel)?;
    let record = dir.join("polyester.rcl");
    rec.write(&record)?;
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
    let plots = figures::dos_study(&dir, &fiber.name, &st)?;
    for sp in &st.spaces {
        log(&format!(
            "  three anchors, interpolation in {:>13}: best middle anchor {:.2} % owf, mean \
             nrmse {:.4}",
            sp.space.name(),
            sp.best_middle_anchor,
            sp.best_mean_nrmse
        ));
    }
    if let Some(rc) = &st.recolourable {
        log(&format!(
            "  one recolourable simulation ({} floats per cell, as three tables): mean nrmse \
             {:.4}; reference noise {:.4}",
            rc.floats_per_cell,
            rc.mean_nrmse_non_anchor,
            st.noise_nrmse.iter().sum::<f64>() / st.noise_nrmse.len() as f64
        ));
    }
    let names: Vec<String> = plots.iter().map(|p| p.display().to_string()).collect();
    log(&format!("  plots {}", names.join(", ")));
    Ok(RecolourFigures {
        study: st,
        record,
        plots,
    })
}

/// The simulated cotton's mixture on the built-in cotton patch.
fn render_cloth(o: &DemoOptions, hooks: &Hooks) -> Result<RenderFigures> {
    use filum_render::{render, BuildOptions, RenderOptions, Scene, SceneFile, Settings, Strategy};
    let model = o.out.join("cotton_sim.gmm");
    let table = file::open_table_checked(&o.out.join("cotton_sim.filum"))?;
    let (_, fit, model_bytes) = fit8(&table, &model)?;
    let (scene_file, src) = SceneFile::load("cotton-patch")?;
    let scene = Scene::build(
        &scene_file,
        &src,
        &BuildOptions {
            bcsdf: Some(model.clone()),
            size: Some(o.render_size),
            ..Default::default()
        },
    )?;
    let opts = RenderOptions {
        settings: Settings {
            strategy: Strategy::Bcsdf,
            mis: true,
            max_depth: 32,
        },
        spp: Some(o.render_spp),
        seconds: None,
        seed: 1,
    };
    let never = AtomicBool::new(false);
    let (film, render) = render(
        &scene,
        &opts,
        hooks.cancel.unwrap_or(&never),
        hooks.render_progress,
    )?;
    let image = o.out.join("cotton_patch.png");
    film.write(&image, 1.0)?;
    film.write(&o.out.join("cotton_patch.exr"), 1.0)?;
    (hooks.log)(&format!(
        "== render: cotton-patch ({} segments) with the simulated cotton's {model_bytes} byte \
         mixture (fit {:.1} s), {} spp in {:.1} s, {:.2} Mrays/s: {}",
        scene.stats.segments,
        fit.seconds,
        render.spp,
        render.seconds,
        render.mrays_per_s,
        image.display()
    ));
    Ok(RenderFigures {
        image,
        model,
        model_bytes,
        fit,
        scene: scene.stats.clone(),
        render,
    })
}

fn bytes_of(path: &Path) -> Result<u64> {
    Ok(std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len())
}
