//! `filum render`: a scene (built-in or TOML) path-traced with a table, a mixture model or the
//! analytic fiber, into a linear OpenEXR or a tone-mapped PNG (and the other one beside it).

use super::check_output;
use crate::progress;
use filum_core::{Error, Result, SamplerKind};
use filum_render::film::Film;
use filum_render::{
    render, BuildOptions, RenderOptions, RenderReport, Scene, SceneFile, Settings, Strategy,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Direction sampling at each scattering event.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampler {
    /// Uniform directions on the sphere, the BCSDF only evaluated (the paper's baseline).
    Uniform,
    /// The table's own importance sampling (needs a table).
    Table,
    /// The Gaussian-mixture model's sampling (needs a model).
    Gmm,
    /// Whatever representation is loaded samples itself (the analytic fiber too).
    Bcsdf,
}

/// On or off.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    /// On.
    On,
    /// Off.
    Off,
}

/// `filum render`, or one of its subcommands.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Cmd {
    /// A subcommand instead of a render.
    #[command(subcommand)]
    pub sub: Option<Sub>,
    /// The render's arguments.
    #[command(flatten)]
    pub args: Option<Args>,
}

/// Subcommands of `filum render`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Equal-quality comparison of uniform, table and mixture sampling (the paper's Figure 1).
    Compare(super::render_compare::Args),
}

/// Runs `filum render` or its subcommand.
pub fn run_cmd(c: Cmd) -> Result<()> {
    match c.sub {
        Some(Sub::Compare(a)) => super::render_compare::run(a),
        None => match c.args {
            Some(a) => run(a),
            None => Err(Error::input(
                "filum render: give --scene and -o (see --help)",
            )),
        },
    }
}

/// Arguments of `filum render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A built-in scene name (`filum scenes` lists them) or a scene file (TOML).
    #[arg(long)]
    pub scene: String,
    /// A table, mixture model or analytic-fiber file shading every yarn (instead of the
    /// scene's materials).
    #[arg(long)]
    pub bcsdf: Option<PathBuf>,
    /// How each bounce picks its next direction.
    #[arg(long, value_enum, default_value = "bcsdf")]
    pub sampler: Sampler,
    /// Light sampling combined with the direction sampling by MIS (off: direction sampling
    /// alone).
    #[arg(long, value_enum, default_value = "on")]
    pub mis: Switch,
    /// Samples per pixel.
    #[arg(long)]
    pub spp: Option<u32>,
    /// Time budget in seconds (with --spp: whichever comes first).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Most scattering events on a path.
    #[arg(long, default_value_t = 32)]
    pub max_depth: u32,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image size WIDTHxHEIGHT (default: the scene's).
    #[arg(long)]
    pub size: Option<String>,
    /// Exposure multiplier for the PNG.
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f64,
    /// Output image: NAME.exr (linear; a tone-mapped NAME.png is written beside it) or
    /// NAME.png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The `--json` report of `filum render`.
#[derive(Debug, Serialize, Deserialize)]
pub struct Report {
    /// The render's figures.
    #[serde(flatten)]
    pub render: filum_render::RenderReport,
    /// The scene's geometry.
    #[serde(flatten)]
    pub scene: filum_render::scene::SceneStats,
    /// Where the scene came from.
    pub scene_name: String,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Each material's BCSDF.
    pub bcsdf: Vec<Bcsdf>,
    /// Bytes all of them hold.
    pub bcsdf_memory_bytes: usize,
    /// Dyed materials (a family of mixtures shading every DoS): the distinct DoS the scene
    /// asks for, and what one table per DoS would hold instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dye: Option<DyeReport>,
    /// Peak resident memory of the process, bytes (where the system says).
    pub peak_memory_bytes: Option<u64>,
    /// How tables sample.
    pub sampler: String,
    /// The images written.
    pub outputs: Vec<PathBuf>,
}

/// The dye figures of a scene.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DyeReport {
    /// Distinct DoS values over the dyed materials.
    pub distinct_dos: usize,
    /// Their lowest and highest.
    pub dos_range: [f64; 2],
    /// Bytes the families hold in memory.
    pub family_memory_bytes: usize,
    /// Bytes of one table (f32, RGB, the family's grid) per distinct DoS.
    pub one_table_per_dos_bytes: u128,
}

/// The dye figures of a scene, if any material is dyed.
fn dye_report(scene: &Scene) -> Option<DyeReport> {
    let mut dos: Vec<f64> = Vec::new();
    let mut table_bytes = 0u128;
    for m in &scene.materials {
        let (Some(f), Some(src)) = (m.bcsdf.family(), &m.dos) else {
            continue;
        };
        dos.extend(src.distinct());
        let src_meta = filum_recolour::interpolate::model_source_meta(f.models()[0].meta()).ok()?;
        let cells = (src_meta.n_theta * src_meta.n_phi) as u128;
        table_bytes = table_bytes.max(cells * cells * 3 * 4);
    }
    if dos.is_empty() {
        return None;
    }
    dos.sort_by(f64::total_cmp);
    dos.dedup();
    let family_memory_bytes = distinct_materials(scene)
        .iter()
        .filter(|m| m.bcsdf.family().is_some())
        .map(|m| m.bcsdf.bytes())
        .sum();
    Some(DyeReport {
        distinct_dos: dos.len(),
        dos_range: [dos[0], *dos.last().expect("non-empty")],
        family_memory_bytes,
        one_table_per_dos_bytes: dos.len() as u128 * table_bytes,
    })
}

/// A material's BCSDF in the report.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bcsdf {
    /// What it is (`table`, `model`, ...).
    pub kind: String,
    /// Its file or description.
    pub origin: String,
    /// Bytes it holds.
    pub memory_bytes: usize,
}

/// Parses WIDTHxHEIGHT.
pub fn parse_size(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::input(format!("--size {s}: expected WIDTHxHEIGHT, e.g. 640x480"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (usize, usize) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(Error::input(format!(
            "--size {s}: each side must be 1 to 16384 pixels"
        )));
    }
    Ok((w, h))
}

/// Checks every argument before any work; returns the images to write (the `-o` image, and
/// a tone-mapped PNG beside an EXR).
fn check_args(a: &Args) -> Result<Vec<PathBuf>> {
    if a.spp.is_none() && a.seconds.is_none() {
        return Err(Error::input("give --spp N or --seconds S (or both)"));
    }
    if a.spp == Some(0) {
        return Err(Error::input(
            "--spp 0: ask for at least one sample per pixel",
        ));
    }
    if let Some(s) = a.seconds {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::input(format!(
                "--seconds {s}: must be a positive time"
            )));
        }
    }
    if !(1..=10_000).contains(&a.max_depth) {
        return Err(Error::input(format!(
            "--max-depth {}: must be 1 to 10000",
            a.max_depth
        )));
    }
    if !(a.exposure.is_finite() && a.exposure > 0.0) {
        return Err(Error::input(format!(
            "--exposure {}: must be > 0",
            a.exposure
        )));
    }
    let ext = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let mut outputs = vec![a.output.clone()];
    match ext.as_deref() {
        Some("exr") => outputs.push(a.output.with_extension("png")),
        Some("png") => {}
        _ => {
            return Err(Error::input(format!(
                "-o {}: the image name must end in .exr (linear) or .png (tone-mapped)",
                a.output.display()
            )))
        }
    }
    let mut inputs: Vec<&std::path::Path> = vec![std::path::Path::new(&a.scene)];
    if let Some(b) = &a.bcsdf {
        inputs.push(b);
    }
    let outs: Vec<(&str, &std::path::Path)> = outputs.iter().map(|o| ("-o", o.as_path())).collect();
    super::refuse_clobber(&inputs, &outs)?;
    for o in &outputs {
        check_output(o)?;
    }
    Ok(outputs)
}

/// The sampling strategy `--sampler` asks for, refused where a material's BCSDF is not of the
/// kind it names.
fn strategy(a: &Args, scene: &Scene) -> Result<Strategy> {
    Ok(match a.sampler {
        Sampler::Uniform => Strategy::Uniform,
        Sampler::Bcsdf => Strategy::Bcsdf,
        Sampler::Table | Sampler::Gmm => {
            let want = if a.sampler == Sampler::Table {
                "table"
            } else {
                "gmm"
            };
            for m in &scene.materials {
                // A family of mixtures samples as a mixture does.
                let is_gmm_family = want == "gmm" && m.bcsdf.family().is_some();
                if m.bcsdf.kind() != want && !is_gmm_family {
                    return Err(Error::input(format!(
                        "--sampler {want}: {} is a {} BCSDF; give a {} with --bcsdf or use --sampler bcsdf",
                        m.origin,
                        m.bcsdf.kind(),
                        if want == "table" { "table" } else { "mixture model" }
                    )));
                }
            }
            Strategy::Bcsdf
        }
    })
}

/// Renders with a progress bar (passes, or seconds with a time budget).
fn render_with_progress(
    a: &Args,
    scene: &Scene,
    strategy: Strategy,
) -> Result<(Film, RenderReport)> {
    let quiet = a.quiet || a.json;
    let pb = match a.spp {
        Some(n) if a.seconds.is_none() => progress::bar(n as u64, "spp", quiet),
        _ => progress::bar(a.seconds.unwrap_or(0.0).ceil() as u64, "seconds", quiet),
    };
    let t0 = std::time::Instant::now();
    let timed = a.seconds.is_some() && a.spp.is_none();
    let opts = RenderOptions {
        settings: Settings {
            strategy,
            mis: a.mis == Switch::On,
            max_depth: a.max_depth,
        },
        spp: a.spp,
        seconds: a.seconds,
        seed: a.seed,
    };
    let r = render(scene, &opts, filum_core::interrupt::flag(), &|done, _| {
        if timed {
            pb.set_position(t0.elapsed().as_secs());
        } else {
            pb.set_position(done as u64);
        }
    })?;
    pb.finish_and_clear();
    Ok(r)
}

/// Runs `filum render`.
pub fn run(a: Args) -> Result<()> {
    let outputs = check_args(&a)?;
    let size = a.size.as_deref().map(parse_size).transpose()?;
    let (file, src) = SceneFile::load(&a.scene)?;
    let scene = Scene::build(
        &file,
        &src,
        &BuildOptions {
            bcsdf: a.bcsdf.clone(),
            sampler: SamplerKind::Cdf,
            size,
        },
    )?;
    let strategy = strategy(&a, &scene)?;
    // Ctrl-C or SIGTERM ends the render after the pass in progress; its image is kept.
    filum_core::interrupt::keep_writes_after_interrupt();
    let (film, report) = render_with_progress(&a, &scene, strategy)?;
    if film.spp == 0 {
        return Err(Error::Interrupted(
            "stopped before the first pass; nothing written".into(),
        ));
    }
    film.write(&outputs[0], a.exposure)?;
    if outputs.len() > 1 {
        film.write(&outputs[1], a.exposure)?;
    }
    let bcsdf: Vec<Bcsdf> = distinct_materials(&scene)
        .into_iter()
        .map(|m| Bcsdf {
            kind: m.bcsdf.kind().to_string(),
            origin: m.origin.clone(),
            memory_bytes: m.bcsdf.bytes(),
        })
        .collect();
    let out = Report {
        bcsdf_memory_bytes: bcsdf.iter().map(|b| b.memory_bytes).sum(),
        dye: dye_report(&scene),
        bcsdf,
        render: report,
        scene: scene.stats.clone(),
        scene_name: src.name.clone(),
        width: film.width,
        height: film.height,
        peak_memory_bytes: filum_render::render::peak_memory_bytes(),
        sampler: format!("{:?}", a.sampler).to_lowercase(),
        outputs: outputs.clone(),
    };
    if a.json {
        super::print_report(&out);
    } else {
        println!(
            "wrote {} ({}x{}, {} spp, {:.1} s, {:.2} Mrays/s, {} segments, BVH {:.2} s){}",
            outputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" and "),
            out.width,
            out.height,
            out.render.spp,
            out.render.seconds,
            out.render.mrays_per_s,
            out.scene.segments,
            out.scene.bvh_build_seconds,
            if out.render.interrupted {
                " - interrupted"
            } else {
                ""
            }
        );
    }
    if out.render.interrupted {
        return Err(Error::Interrupted(format!(
            "the image of the {} completed samples per pixel was written",
            out.render.spp
        )));
    }
    Ok(())
}

/// The scene's materials, each shared BCSDF once.
pub fn distinct_materials(scene: &Scene) -> Vec<&filum_render::scene::Material> {
    let mut out: Vec<&filum_render::scene::Material> = Vec::new();
    for m in &scene.materials {
        if !out
            .iter()
            .any(|o| std::sync::Arc::ptr_eq(&o.bcsdf, &m.bcsdf))
        {
            out.push(m);
        }
    }
    out
}
