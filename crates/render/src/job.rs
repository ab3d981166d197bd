//! `filum render` as one library call: a scene (built-in name or TOML file), the BCSDF it
//! shades with and the sampling asked for in; the images on disk and a typed [`Report`] out.

use crate::film::Film;
use crate::render::{peak_memory_bytes, render, RenderOptions, RenderReport};
use crate::scene::{BuildOptions, Material, Scene, SceneFile, SceneStats};
use crate::{Settings, Strategy};
use filum_core::{output, Error, Result, SamplerKind};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// How directions are sampled at each bounce.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampler {
    /// Uniformly on the sphere.
    Uniform,
    /// The table's own importance sampling (every material must be a table).
    Table,
    /// The mixture's importance sampling (every material must be a mixture or a family).
    Gmm,
    /// Whatever each material's BCSDF samples with.
    Bcsdf,
}

impl Sampler {
    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Sampler::Uniform => "uniform",
            Sampler::Table => "table",
            Sampler::Gmm => "gmm",
            Sampler::Bcsdf => "bcsdf",
        }
    }
}

/// A render to do.
#[derive(Debug, Clone)]
pub struct RenderJob {
    /// A built-in scene's name or a scene TOML file.
    pub scene: String,
    /// A BCSDF file for every material instead of the scene's.
    pub bcsdf: Option<PathBuf>,
    /// Image size instead of the scene's.
    pub size: Option<(usize, usize)>,
    /// Samples per pixel.
    pub spp: Option<u32>,
    /// Time budget, seconds.
    pub seconds: Option<f64>,
    /// Seed.
    pub seed: u64,
    /// Longest path, in bounces.
    pub max_depth: u32,
    /// Multiple importance sampling of lights and BCSDF.
    pub mis: bool,
    /// The sampling strategy.
    pub sampler: Sampler,
    /// Exposure of the tone-mapped PNG.
    pub exposure: f64,
    /// The image: `.exr` (linear, with a tone-mapped `.png` beside it) or `.png`.
    pub output: PathBuf,
}

/// The report of a render.
#[derive(Debug, Serialize, Deserialize)]
pub struct Report {
    /// The render's figures.
    #[serde(flatten)]
    pub render: RenderReport,
    /// The scene's geometry.
    #[serde(flatten)]
    pub scene: SceneStats,
    /// Where the scene came from.
    pub scene_name: String,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Each material's BCSDF.
    pub bcsdf: Vec<BcsdfFigures>,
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

/// A material's BCSDF in the report.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcsdfFigures {
    /// What it is (`table`, `model`, ...).
    pub kind: String,
    /// Its file or description.
    pub origin: String,
    /// Bytes it holds.
    pub memory_bytes: usize,
}

/// Checks an image size: each side 1 to 16384 pixels.
pub fn check_size((w, h): (usize, usize)) -> Result<()> {
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(Error::input(format!(
            "size = {w}x{h}: each side must be 1 to 16384 pixels"
        )));
    }
    Ok(())
}

impl RenderJob {
    /// Every check that needs no scene; returns the images to write (the output, and a
    /// tone-mapped PNG beside an EXR).
    pub fn check(&self) -> Result<Vec<PathBuf>> {
        if self.spp.is_none() && self.seconds.is_none() {
            return Err(Error::input(
                "spp: give a number of samples per pixel, a time in seconds, or both",
            ));
        }
        if self.spp == Some(0) {
            return Err(Error::input(
                "spp = 0: ask for at least one sample per pixel",
            ));
        }
        if let Some(s) = self.seconds {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::input(format!(
                    "seconds = {s}: must be a positive time"
                )));
            }
        }
        if !(1..=10_000).contains(&self.max_depth) {
            return Err(Error::input(format!(
                "max_depth = {}: must be 1 to 10000",
                self.max_depth
            )));
        }
        if !(self.exposure.is_finite() && self.exposure > 0.0) {
            return Err(Error::input(format!(
                "exposure = {}: must be > 0",
                self.exposure
            )));
        }
        if let Some(s) = self.size {
            check_size(s)?;
        }
        let ext = self
            .output
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let mut outputs = vec![self.output.clone()];
        match ext.as_deref() {
            Some("exr") => outputs.push(self.output.with_extension("png")),
            Some("png") => {}
            _ => {
                return Err(Error::input(format!(
                    "output = {}: the image name must end in .exr (linear) or .png (tone-mapped)",
                    self.output.display()
                )))
            }
        }
        let mut inputs: Vec<&Path> = vec![Path::new(&self.scene)];
        if let Some(b) = &self.bcsdf {
            inputs.push(b);
        }
        let outs: Vec<(&str, &Path)> = outputs.iter().map(|o| ("output", o.as_path())).collect();
        output::refuse_clobber(&inputs, &outs)?;
        for o in &outputs {
            output::check_file("output", o)?;
        }
        Ok(outputs)
    }

    /// Loads and builds the scene (with the job's BCSDF and size).
    pub fn scene(&self) -> Result<(Scene, String)> {
        let (file, src) = SceneFile::load(&self.scene)?;
        let scene = Scene::build(
            &file,
            &src,
            &BuildOptions {
                bcsdf: self.bcsdf.clone(),
                sampler: SamplerKind::Cdf,
                size: self.size,
            },
        )?;
        Ok((scene, src.name))
    }

    /// The strategy the sampler asks for, refused where a material's BCSDF is not of the kind
    /// it names.
    pub fn strategy(&self, scene: &Scene) -> Result<Strategy> {
        let want = match self.sampler {
            Sampler::Uniform => return Ok(Strategy::Uniform),
            Sampler::Bcsdf => return Ok(Strategy::Bcsdf),
            Sampler::Table => "table",
            Sampler::Gmm => "gmm",
        };
        for m in &scene.materials {
            // A family of mixtures samples as a mixture does.
            let is_gmm_family = want == "gmm" && m.bcsdf.family().is_some();
            if m.bcsdf.kind() != want && !is_gmm_family {
                return Err(Error::input(format!(
                    "sampler = {want}: {} is a {} BCSDF; give a {} as the BCSDF or sample with \
                     the BCSDF's own sampler",
                    m.origin,
                    m.bcsdf.kind(),
                    if want == "table" {
                        "table"
                    } else {
                        "mixture model"
                    }
                )));
            }
        }
        Ok(Strategy::Bcsdf)
    }

    /// Renders and writes the images. `progress(passes done)` is called after each pass;
    /// `cancel` ends the render after the pass in progress (its image is written, and the
    /// report says `interrupted`).
    pub fn run(&self, progress: &(dyn Fn(u32) + Sync), cancel: &AtomicBool) -> Result<Report> {
        let outputs = self.check()?;
        let (scene, scene_name) = self.scene()?;
        let strategy = self.strategy(&scene)?;
        let opts = RenderOptions {
            settings: Settings {
                strategy,
                mis: self.mis,
                max_depth: self.max_depth,
            },
            spp: self.spp,
            seconds: self.seconds,
            seed: self.seed,
        };
        let (film, report) = render(&scene, &opts, cancel, &|done, _| progress(done))?;
        self.write(&film, &outputs)?;
        let bcsdf: Vec<BcsdfFigures> = distinct_materials(&scene)
            .into_iter()
            .map(|m| BcsdfFigures {
                kind: m.bcsdf.kind().to_string(),
                origin: m.origin.clone(),
                memory_bytes: m.bcsdf.bytes(),
            })
            .collect();
        Ok(Report {
            bcsdf_memory_bytes: bcsdf.iter().map(|b| b.memory_bytes).sum(),
            dye: dye_report(&scene),
            bcsdf,
            render: report,
            scene: scene.stats.clone(),
            scene_name,
            width: film.width,
            height: film.height,
            peak_memory_bytes: peak_memory_bytes(),
            sampler: self.sampler.name().into(),
            outputs,
        })
    }

    /// Writes the film's images; a render stopped before its first pass writes none.
    fn write(&self, film: &Film, outputs: &[PathBuf]) -> Result<()> {
        if film.spp == 0 {
            return Err(Error::Interrupted(
                "stopped before the first pass; nothing written".into(),
            ));
        }
        for o in outputs {
            film.write(o, self.exposure)?;
        }
        Ok(())
    }
}

/// The scene's materials, each shared BCSDF once.
pub fn distinct_materials(scene: &Scene) -> Vec<&Material> {
    let mut out: Vec<&Material> = Vec::new();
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

/// The dye figures of a scene, if any material is dyed.
pub fn dye_report(scene: &Scene) -> Option<DyeReport> {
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

/// `filum render compare`: one scene rendered with a table (uniform and table sampling) and
/// its mixture (mixture sampling) to equal quality against converged references.
#[derive(Debug, Clone)]
pub struct CompareJob {
    /// A built-in scene's name or a scene TOML file.
    pub scene: String,
    /// The table.
    pub table: PathBuf,
    /// Its mixture model.
    pub model: PathBuf,
    /// Image size instead of the scene's.
    pub size: Option<(usize, usize)>,
    /// Target, time caps, MIS and seed.
    pub options: crate::compare::CompareOptions,
    /// The folder of the images (EXR, one per strategy and reference) and of the figure.
    pub output: PathBuf,
}

/// The report of a comparison.
#[derive(Debug, Serialize, Deserialize)]
pub struct CompareReport {
    /// The comparison's figures.
    #[serde(flatten)]
    pub comparison: crate::compare::Comparison,
    /// Where the paper's Figure 1 goes, as PNG (drawn by the report stage from the images).
    pub figure: PathBuf,
    /// Peak resident memory of the process, bytes (where the system says).
    pub peak_memory_bytes: Option<u64>,
}

impl CompareJob {
    /// Checks, renders every reference and strategy, and writes their images into the
    /// folder; `log(what)` is told what is being rendered.
    pub fn run(
        &self,
        log: &dyn Fn(&str),
        cancel: &AtomicBool,
    ) -> Result<(CompareReport, crate::compare::CompareImages)> {
        if self.output.exists() && !self.output.is_dir() {
            return Err(Error::input(format!(
                "output = {}: exists and is not a folder",
                self.output.display()
            )));
        }
        if let Some(s) = self.size {
            check_size(s)?;
        }
        self.options.check()?;
        let (file, src) = SceneFile::load(&self.scene)?;
        let build = |p: &PathBuf| {
            Scene::build(
                &file,
                &src,
                &BuildOptions {
                    bcsdf: Some(p.clone()),
                    sampler: SamplerKind::Cdf,
                    size: self.size,
                },
            )
        };
        let (table, model) = (build(&self.table)?, build(&self.model)?);
        for (param, path, scene, kind, what) in [
            ("table", &self.table, &table, "table", "a table"),
            ("model", &self.model, &model, "gmm", "a mixture model"),
        ] {
            let got = scene.materials[0].bcsdf.kind();
            if got != kind {
                return Err(Error::input(format!(
                    "{param} = {}: is a {got} BCSDF, not {what}",
                    path.display()
                )));
            }
        }
        std::fs::create_dir_all(&self.output).map_err(|e| Error::io(&self.output, e))?;
        let figure = self.output.join("figure1.png");
        output::check_file("output", &figure)?;
        let (tb, mb) = (
            output::file_bytes(&self.table)? as usize,
            output::file_bytes(&self.model)? as usize,
        );
        let (cmp, images) =
            crate::compare::compare(&table, &model, tb, mb, &self.options, cancel, log)?;
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(Error::Interrupted(
                "comparison stopped; nothing written".into(),
            ));
        }
        for (s, f) in cmp.strategies.iter().zip(&images.strategies) {
            f.write_exr(&self.output.join(format!("{}.exr", s.name)))?;
        }
        images
            .reference
            .write_exr(&self.output.join("reference_table.exr"))?;
        images
            .model_reference
            .write_exr(&self.output.join("reference_gmm.exr"))?;
        let report = CompareReport {
            comparison: cmp,
            figure,
            peak_memory_bytes: peak_memory_bytes(),
        };
        Ok((report, images))
    }
}
