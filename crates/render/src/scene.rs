//! Scene files (TOML): the camera, the lights, the cloth (a weave of procedural yarns) or a
//! single fiber, and the BCSDF of each yarn; the built-in scenes; and the built scene the
//! integrator traces (segments in a BVH, lights, materials).
//!
//! Every field is checked before any work, and a bad one is reported as
//! `FILE: FIELD = VALUE: what is wrong` (exit status 2 from the CLI). Paths inside a scene
//! (BCSDF files, environment maps) are relative to the scene file's folder.

use crate::bcsdf_file::{self, Loaded};
use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::geometry::{FiberCurve, Segment};
use crate::light::{EnvMap, Light};
use crate::weave::{self, Pattern};
use crate::yarn::{self, Centreline, YarnParams};
use filum_core::{Error, Result, Rgb, SamplerKind};
use filum_simulate::ChiangParams;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// The built-in scenes, by name, as TOML text.
pub const BUILTIN: &[(&str, &str, &str)] = &[
    (
        "cotton-patch",
        "a plain-weave patch of two-ply cotton yarns (about 330,000 segments) under a sky and a sun-like sphere",
        include_str!("../scenes/cotton-patch.toml"),
    ),
    (
        "cotton-stripes",
        "the cotton patch yarn-dyed in stripes: one family of mixtures (`filum dos family`) shades every DoS",
        include_str!("../scenes/cotton-stripes.toml"),
    ),
    (
        "twill-patch",
        "a 2/2 twill of single-ply yarns with flyaways, lit by an area light",
        include_str!("../scenes/twill-patch.toml"),
    ),
    (
        "one-fiber",
        "a single straight fiber across the view, lit by a sphere light and a dim environment",
        include_str!("../scenes/one-fiber.toml"),
    ),
];

/// A scene file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// The camera.
    pub camera: CameraSpec,
    /// The lights.
    #[serde(rename = "light")]
    pub lights: Vec<LightSpec>,
    /// A woven patch (exclusive with `fiber`).
    #[serde(default)]
    pub cloth: Option<ClothSpec>,
    /// A single straight fiber (exclusive with `cloth`).
    #[serde(default)]
    pub fiber: Option<FiberSpec>,
    /// The warp yarns (or the cloth's only yarn).
    #[serde(default)]
    pub warp: Option<YarnParams>,
    /// The weft yarns (default: as the warp).
    #[serde(default)]
    pub weft: Option<YarnParams>,
    /// The BCSDF of each kind of yarn: `warp`, `weft` (default: the warp's) or `fiber`.
    pub material: std::collections::BTreeMap<String, MaterialSpec>,
}

/// The camera.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Eye position, micrometres.
    pub position: [f64; 3],
    /// Point looked at.
    pub look_at: [f64; 3],
    /// Up direction.
    #[serde(default = "up")]
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
}

fn up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// A light.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LightSpec {
    /// Radiance from every escaping direction: constant, or an equirectangular EXR map.
    Environment {
        /// Constant radiance (RGB), used when there is no `file`.
        #[serde(default)]
        radiance: Option<[f64; 3]>,
        /// An equirectangular OpenEXR map (z up).
        #[serde(default)]
        file: Option<PathBuf>,
        /// Multiplies the map.
        #[serde(default = "one")]
        scale: f64,
    },
    /// An emitting sphere.
    Sphere {
        /// Centre, micrometres.
        center: [f64; 3],
        /// Radius.
        radius: f64,
        /// Radiance (RGB).
        radiance: [f64; 3],
    },
    /// An emitting parallelogram, one-sided (towards `edge_u x edge_v`).
    Quad {
        /// A corner.
        corner: [f64; 3],
        /// First edge.
        edge_u: [f64; 3],
        /// Second edge.
        edge_v: [f64; 3],
        /// Radiance (RGB).
        radiance: [f64; 3],
    },
}

fn one() -> f64 {
    1.0
}

/// A woven patch.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSpec {
    /// `plain` or `twill`.
    pub weave: Pattern,
    /// Warp yarns (along x).
    pub warp_yarns: usize,
    /// Weft yarns (along y).
    pub weft_yarns: usize,
    /// Distance between neighbouring yarns, micrometres.
    pub spacing_um: f64,
    /// Crimp: height of a yarn over (or under) a crossing, micrometres.
    pub crimp_um: f64,
    /// Seed of the fibers' random placement.
    #[serde(default)]
    pub seed: u64,
}

/// One straight fiber along x through the origin.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiberSpec {
    /// Length, micrometres.
    pub length_um: f64,
    /// Reference diameter D, micrometres.
    pub diameter_um: f64,
    /// Turns of the cross-section about the axis over the length (a twisted ribbon).
    #[serde(default)]
    pub turns: f64,
    /// Pieces along the length.
    #[serde(default = "default_pieces")]
    pub segments: usize,
}

fn default_pieces() -> usize {
    64
}

/// Where a yarn's BCSDF comes from.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// A table or model file, relative to the scene; or `"chiang"` for the analytic fiber.
    pub bcsdf: String,
    /// The analytic fiber's parameters (with `bcsdf = "chiang"`).
    #[serde(default)]
    pub chiang: Option<ChiangParams>,
    /// One depth of shade for the yarn (with a family of mixtures, `filum dos family`).
    #[serde(default)]
    pub dos: Option<f64>,
    /// Stripes of DoS across the patch (with a family).
    #[serde(default)]
    pub dos_stripes: Option<crate::dye::Stripes>,
    /// A grey-level image of the DoS over the patch, relative to the scene (with a family).
    #[serde(default)]
    pub dos_texture: Option<String>,
    /// `[lightest, darkest]`: the DoS of black and of white in `dos_texture`.
    #[serde(default)]
    pub dos_range: Option<[f64; 2]>,
}

impl MaterialSpec {
    /// Whether the scene gives this material a DoS.
    pub fn has_dye(&self) -> bool {
        self.dos.is_some() || self.dos_stripes.is_some() || self.dos_texture.is_some()
    }
}

/// Where a scene came from (for messages and relative paths).
#[derive(Debug, Clone)]
pub struct SceneSource {
    /// A name for messages: the file's path or `builtin:NAME`.
    pub name: String,
    /// The folder relative paths start from.
    pub dir: PathBuf,
}

impl SceneFile {
    /// Parses a scene's TOML; the message leads with the source, the field and the reason.
    pub fn parse(text: &str, source: &SceneSource) -> Result<SceneFile> {
        let scene: SceneFile = toml::from_str(text)
            .map_err(|e| filum_simulate::fiber::toml_error(&source.name, text, &e))?;
        scene
            .validate()
            .map_err(|e| Error::input(format!("{}: {e}", source.name)))?;
        Ok(scene)
    }

    /// A built-in scene by name, or the scene file at `arg`.
    pub fn load(arg: &str) -> Result<(SceneFile, SceneSource)> {
        if let Some((_, _, text)) = BUILTIN.iter().find(|(n, _, _)| *n == arg) {
            let src = SceneSource {
                name: format!("builtin:{arg}"),
                dir: PathBuf::from("."),
            };
            return Ok((SceneFile::parse(text, &src)?, src));
        }
        let path = Path::new(arg);
        if !path.exists() {
            let names: Vec<&str> = BUILTIN.iter().map(|b| b.0).collect();
            return Err(Error::input(format!(
                "scene {arg:?}: no such file and no built-in scene of that name (built-in: {})",
                names.join(", ")
            )));
        }
        if path.is_dir() {
            return Err(Error::bad_file(path, "is a folder, not a scene file"));
        }
        let bytes = filum_core::file::read_input(path, 16 << 20, "scene")?;
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::bad_file(path, "not UTF-8 text: a scene file is TOML"))?;
        let src = SceneSource {
            name: path.display().to_string(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
        };
        Ok((SceneFile::parse(&text, &src)?, src))
    }

    /// Checks every field; the message names it.
    pub fn validate(&self) -> std::result::Result<(), String> {
        self.validate_camera()?;
        self.validate_lights()?;
        match (&self.cloth, &self.fiber) {
            (Some(cl), None) => self.validate_cloth(cl)?,
            (None, Some(f)) => self.validate_fiber(f)?,
            _ => return Err("a scene holds exactly one of [cloth] and [fiber]".into()),
        }
        self.validate_materials()
    }

    fn validate_camera(&self) -> std::result::Result<(), String> {
        let c = &self.camera;
        finite3("camera.position", c.position)?;
        finite3("camera.look_at", c.look_at)?;
        finite3("camera.up", c.up)?;
        if !(c.fov_deg > 0.0 && c.fov_deg < 170.0) {
            return Err(format!(
                "camera.fov_deg = {}: must be in (0, 170)",
                c.fov_deg
            ));
        }
        for (name, v) in [("camera.width", c.width), ("camera.height", c.height)] {
            if !(1..=16384).contains(&v) {
                return Err(format!("{name} = {v}: must be 1 to 16384 pixels"));
            }
        }
        Camera::new(
            c.position.into(),
            c.look_at.into(),
            c.up.into(),
            c.fov_deg,
            c.width,
            c.height,
        )?;
        Ok(())
    }

    fn validate_lights(&self) -> std::result::Result<(), String> {
        if self.lights.is_empty() {
            return Err("light: a scene needs at least one [[light]]".into());
        }
        let mut envs = 0;
        for (k, l) in self.lights.iter().enumerate() {
            let at = |f: &str| format!("light[{k}].{f}");
            match l {
                LightSpec::Environment {
                    radiance,
                    file,
                    scale,
                } => {
                    envs += 1;
                    match (radiance, file) {
                        (Some(r), None) => radiance3(&at("radiance"), *r)?,
                        (None, Some(_)) => {}
                        _ => {
                            return Err(format!(
                                "light[{k}]: an environment takes either radiance or file"
                            ))
                        }
                    }
                    if !(scale.is_finite() && *scale >= 0.0) {
                        return Err(format!(
                            "{} = {scale}: must be finite and >= 0",
                            at("scale")
                        ));
                    }
                }
                LightSpec::Sphere {
                    center,
                    radius,
                    radiance,
                } => {
                    finite3(&at("center"), *center)?;
                    if !(radius.is_finite() && *radius > 0.0) {
                        return Err(format!("{} = {radius}: must be > 0", at("radius")));
                    }
                    radiance3(&at("radiance"), *radiance)?;
                }
                LightSpec::Quad {
                    corner,
                    edge_u,
                    edge_v,
                    radiance,
                } => {
                    finite3(&at("corner"), *corner)?;
                    finite3(&at("edge_u"), *edge_u)?;
                    finite3(&at("edge_v"), *edge_v)?;
                    let n = DVec3::from(*edge_u).cross(DVec3::from(*edge_v));
                    if n.length() <= 0.0 {
                        return Err(format!("light[{k}]: edge_u and edge_v span no area"));
                    }
                    radiance3(&at("radiance"), *radiance)?;
                }
            }
        }
        if envs > 1 {
            return Err("light: at most one environment".into());
        }
        Ok(())
    }

    fn validate_cloth(&self, cl: &ClothSpec) -> std::result::Result<(), String> {
        if !(1..=200).contains(&cl.warp_yarns) || !(1..=200).contains(&cl.weft_yarns) {
            return Err(format!(
                "cloth: warp_yarns = {}, weft_yarns = {}: each must be 1 to 200",
                cl.warp_yarns, cl.weft_yarns
            ));
        }
        if !(cl.spacing_um.is_finite() && cl.spacing_um > 0.0 && cl.spacing_um <= 1e5) {
            return Err(format!(
                "cloth.spacing_um = {}: must be in (0, 1e5]",
                cl.spacing_um
            ));
        }
        if !(cl.crimp_um.is_finite() && cl.crimp_um >= 0.0 && cl.crimp_um <= cl.spacing_um) {
            return Err(format!(
                "cloth.crimp_um = {}: must be in [0, spacing_um]",
                cl.crimp_um
            ));
        }
        let warp = self
            .warp
            .as_ref()
            .ok_or("warp: a cloth needs a [warp] yarn")?;
        warp.validate().map_err(|e| format!("warp.{e}"))?;
        if let Some(w) = &self.weft {
            w.validate().map_err(|e| format!("weft.{e}"))?;
        }
        if !self.material.contains_key("warp") {
            return Err("material.warp: a cloth needs [material.warp]".into());
        }
        let segs = self.segment_estimate();
        if segs > 20_000_000 {
            return Err(format!(
                "the cloth would have about {segs} segments (over 20 million, {} GB): fewer yarns, fibers or a longer segment_length_um",
                segs * 100 / 1_000_000_000
            ));
        }
        Ok(())
    }

    fn validate_fiber(&self, f: &FiberSpec) -> std::result::Result<(), String> {
        if !(f.length_um.is_finite() && f.length_um > 0.0 && f.length_um <= 1e6) {
            return Err(format!(
                "fiber.length_um = {}: must be in (0, 1e6]",
                f.length_um
            ));
        }
        if !(f.diameter_um.is_finite() && f.diameter_um > 0.0 && f.diameter_um <= 1e3) {
            return Err(format!(
                "fiber.diameter_um = {}: must be in (0, 1000]",
                f.diameter_um
            ));
        }
        if !f.turns.is_finite() || f.turns.abs() > 1e4 {
            return Err(format!(
                "fiber.turns = {}: must be finite, |turns| <= 1e4",
                f.turns
            ));
        }
        if !(1..=1_000_000).contains(&f.segments) {
            return Err(format!("fiber.segments = {}: must be 1 to 1e6", f.segments));
        }
        if !self.material.contains_key("fiber") {
            return Err("material.fiber: a fiber scene needs [material.fiber]".into());
        }
        Ok(())
    }

    fn validate_materials(&self) -> std::result::Result<(), String> {
        for (name, m) in &self.material {
            if !matches!(name.as_str(), "warp" | "weft" | "fiber") {
                return Err(format!(
                    "material.{name}: unknown; materials are warp, weft, fiber"
                ));
            }
            if m.bcsdf == "chiang" {
                if let Some(p) = &m.chiang {
                    p.validate()
                        .map_err(|e| format!("material.{name}.chiang.{e}"))?;
                }
            } else if m.chiang.is_some() {
                return Err(format!(
                    "material.{name}.chiang: only with bcsdf = \"chiang\" (bcsdf is {:?})",
                    m.bcsdf
                ));
            }
            crate::dye::validate(
                name,
                m.dos,
                m.dos_stripes.as_ref(),
                m.dos_texture.as_deref(),
                m.dos_range,
            )?;
            if m.bcsdf == "chiang" && m.has_dye() {
                return Err(format!(
                    "material.{name}: a DoS needs a family of mixtures as bcsdf (`filum dos \
                     family`), not the analytic fiber"
                ));
            }
        }
        Ok(())
    }

    /// About how many segments the cloth makes (before building it).
    pub fn segment_estimate(&self) -> usize {
        let Some(cl) = &self.cloth else {
            return self.fiber.as_ref().map_or(0, |f| f.segments);
        };
        let per = |y: &YarnParams, n_yarns: usize, n_cross: usize| {
            let len = (n_cross as f64) * cl.spacing_um * 1.05;
            let fibers = y.plies * y.fibers_per_ply;
            let fly =
                y.flyaways_per_mm * len / 1000.0 * (y.flyaway_length_um / y.segment_length_um);
            n_yarns * (fibers * (len / y.segment_length_um).ceil() as usize + fly as usize)
        };
        let warp = self.warp.as_ref();
        let weft = self.weft.as_ref().or(warp);
        match (warp, weft) {
            (Some(w), Some(f)) => {
                per(w, cl.warp_yarns, cl.weft_yarns) + per(f, cl.weft_yarns, cl.warp_yarns)
            }
            _ => 0,
        }
    }
}

fn finite3(name: &str, v: [f64; 3]) -> std::result::Result<(), String> {
    if v.iter().all(|x| x.is_finite() && x.abs() < 1e12) {
        Ok(())
    } else {
        Err(format!("{name} = {v:?}: must be finite"))
    }
}

fn radiance3(name: &str, v: [f64; 3]) -> std::result::Result<(), String> {
    if v.iter().all(|x| x.is_finite() && *x >= 0.0) {
        Ok(())
    } else {
        Err(format!("{name} = {v:?}: radiance must be finite and >= 0"))
    }
}

/// One BCSDF of a built scene.
pub struct Material {
    /// What shades the fibers of this material.
    pub bcsdf: Arc<Loaded>,
    /// Where it came from (a path or `chiang`).
    pub origin: String,
    /// The fiber is as wide from every side (its round proxy is exact and opaque).
    pub round: bool,
    /// Where the DoS of a shading point comes from, when the BCSDF is a family.
    pub dos: Option<crate::dye::DosSource>,
}

impl Material {
    fn new(bcsdf: Arc<Loaded>, origin: String) -> Material {
        let b = bcsdf.bcsdf();
        let max = b.max_projected_width();
        let round =
            (0..360).all(|k| (b.projected_width((k as f64).to_radians()) - max).abs() < 1e-12);
        Material {
            bcsdf,
            origin,
            round,
            dos: None,
        }
    }

    /// The BCSDF at shading point `p` of a dyed material: the family's blend at the DoS the
    /// scene gives there (None: the material's own BCSDF shades). No allocation.
    #[inline]
    pub fn dyed_at(&self, p: DVec3) -> Option<filum_recolour::blend::DosBlend<'_>> {
        let (family, src) = (self.bcsdf.family()?, self.dos.as_ref()?);
        let (lo, hi) = family.range();
        family.at(src.at(p).clamp(lo, hi)).ok()
    }
}

/// The xy bounding rectangle of the segments' axes, `[x0, y0, x1, y1]` (what a DoS texture
/// spans).
fn xy_extent(segs: &[Segment]) -> [f64; 4] {
    let mut e = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for s in segs {
        for p in [s.a, s.b] {
            e[0] = e[0].min(p.x as f64);
            e[1] = e[1].min(p.y as f64);
            e[2] = e[2].max(p.x as f64);
            e[3] = e[3].max(p.y as f64);
        }
    }
    if e[2] - e[0] < 1e-6 {
        e[2] = e[0] + 1.0;
    }
    if e[3] - e[1] < 1e-6 {
        e[3] = e[1] + 1.0;
    }
    e
}

/// Gives a material its DoS source from the scene's `spec`, and checks that a family has one
/// and that its DoS lie within the family's anchors.
fn attach_dye(
    m: &mut Material,
    key: &str,
    spec: Option<&MaterialSpec>,
    extent: [f64; 4],
    src: &SceneSource,
) -> Result<()> {
    use crate::dye::{DosSource, DosTexture};
    let bad = |msg: String| Error::input(format!("{}: material.{key}{msg}", src.name));
    let source = match spec {
        Some(s) if s.has_dye() => Some(if let Some(d) = s.dos {
            DosSource::Constant(d)
        } else if let Some(st) = &s.dos_stripes {
            DosSource::Stripes {
                width: st.width_um,
                dos: st.dos.clone(),
                along_y: st.axis == "y",
            }
        } else {
            let path = src.dir.join(s.dos_texture.as_deref().expect("has_dye"));
            let range = s.dos_range.expect("validated: a texture has a range");
            DosSource::Texture(Arc::new(
                DosTexture::open(&path, range, extent)
                    .map_err(|e| bad(format!(".dos_texture: {e}")))?,
            ))
        }),
        _ => None,
    };
    match (m.bcsdf.family(), source) {
        (None, None) => Ok(()),
        (Some(_), None) => Err(bad(format!(
            ": {} is a family of mixtures for any DoS; give the yarn's dos, dos_stripes or \
             dos_texture",
            m.origin
        ))),
        (None, Some(_)) => Err(bad(format!(
            ": the scene gives a DoS, but {} is a {}, not a family of mixtures (make one with \
             `filum dos family RECORD --anchors ...`)",
            m.origin,
            m.bcsdf.kind()
        ))),
        (Some(f), Some(d)) => {
            let (lo, hi) = f.range();
            let (a, b) = d.range();
            if a < lo || b > hi {
                return Err(bad(format!(
                    ": DoS {a}..{b} outside the family's anchors {lo}..{hi} ({})",
                    m.origin
                )));
            }
            m.dos = Some(d);
            Ok(())
        }
    }
}

/// Figures of a built scene.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SceneStats {
    /// Curve segments.
    pub segments: usize,
    /// Fibers.
    pub fibers: usize,
    /// Seconds to generate the fibers.
    pub geometry_seconds: f64,
    /// Seconds to build the BVH.
    pub bvh_build_seconds: f64,
    /// Bytes of the BVH and its segments.
    pub bvh_bytes: usize,
}

/// A scene ready to trace.
pub struct Scene {
    /// The camera.
    pub camera: Camera,
    /// Lights, the environment (if any) included.
    pub lights: Vec<Light>,
    /// Index of the environment in `lights`.
    pub environment: Option<usize>,
    /// The fibers.
    pub bvh: Bvh,
    /// BCSDFs, indexed by [`Segment::material`].
    pub materials: Vec<Material>,
    /// Figures.
    pub stats: SceneStats,
}

/// Options for building a scene.
#[derive(Debug, Clone, Default)]
pub struct BuildOptions {
    /// A BCSDF file that replaces every material of the scene.
    pub bcsdf: Option<PathBuf>,
    /// How tables sample.
    pub sampler: SamplerKind,
    /// Override of the image size.
    pub size: Option<(usize, usize)>,
}

impl Scene {
    /// Opens the materials and lights and builds the geometry and its BVH.
    pub fn build(file: &SceneFile, src: &SceneSource, opts: &BuildOptions) -> Result<Scene> {
        let (lights, environment) = build_lights(file, src)?;
        let c = &file.camera;
        let (w, h) = opts.size.unwrap_or((c.width, c.height));
        let camera = Camera::new(
            c.position.into(),
            c.look_at.into(),
            c.up.into(),
            c.fov_deg,
            w,
            h,
        )
        .map_err(|e| Error::input(format!("{}: {e}", src.name)))?;

        let t0 = Instant::now();
        let (materials, segments, fibers) = if let Some(f) = &file.fiber {
            let m = open_material(file, src, opts, "fiber")?;
            let segs = fiber_geometry(f, &m);
            (vec![m], segs, 1)
        } else {
            cloth_geometry(file, src, opts)?
        };
        let geometry_seconds = t0.elapsed().as_secs_f64();
        let mut materials = materials;
        let keys: &[&str] = if file.fiber.is_some() {
            &["fiber"]
        } else {
            &["warp", "weft"]
        };
        let extent = xy_extent(&segments);
        for (m, key) in materials.iter_mut().zip(keys) {
            let spec = file
                .material
                .get(*key)
                .or_else(|| file.material.get("warp"));
            attach_dye(m, key, spec, extent, src)?;
        }
        let t1 = Instant::now();
        let n_seg = segments.len();
        let bvh = Bvh::build(segments);
        let bvh_build_seconds = t1.elapsed().as_secs_f64();
        Ok(Scene {
            camera,
            lights,
            environment,
            stats: SceneStats {
                segments: n_seg,
                fibers,
                geometry_seconds,
                bvh_build_seconds,
                bvh_bytes: bvh.bytes(),
            },
            bvh,
            materials,
        })
    }

    /// The segment a BVH hit refers to.
    pub fn segment(&self, k: u32) -> &Segment {
        &self.bvh.segments()[k as usize]
    }
}

fn rgb(v: [f64; 3]) -> Rgb {
    Rgb([v[0] as f32, v[1] as f32, v[2] as f32])
}

/// The material of `key` ("fiber", "warp" or "weft"; the warp's when the scene has no weft
/// material), or the file every material is replaced by (`--bcsdf`).
fn open_material(
    file: &SceneFile,
    src: &SceneSource,
    opts: &BuildOptions,
    key: &str,
) -> Result<Material> {
    if let Some(p) = &opts.bcsdf {
        return Ok(Material::new(
            Arc::new(bcsdf_file::open(p, opts.sampler)?),
            p.display().to_string(),
        ));
    }
    let m = file
        .material
        .get(key)
        .or_else(|| file.material.get("warp"))
        .ok_or_else(|| Error::input(format!("{}: material.{key} missing", src.name)))?;
    if m.bcsdf == "chiang" {
        let p = m.chiang.unwrap_or_default();
        let analytic = bcsdf_file::analytic(p)
            .map_err(|e| Error::input(format!("{}: material.{key}.chiang: {e}", src.name)))?;
        return Ok(Material::new(Arc::new(analytic), "chiang".into()));
    }
    let path = src.dir.join(&m.bcsdf);
    let loaded = bcsdf_file::open(&path, opts.sampler)
        .map_err(|e| Error::input(format!("{}: material.{key}.bcsdf: {e}", src.name)))?;
    Ok(Material::new(Arc::new(loaded), path.display().to_string()))
}

/// The scene's lights, and the index of its environment if it has one.
fn build_lights(file: &SceneFile, src: &SceneSource) -> Result<(Vec<Light>, Option<usize>)> {
    let mut lights = Vec::new();
    let mut environment = None;
    for (k, l) in file.lights.iter().enumerate() {
        lights.push(match l {
            LightSpec::Environment {
                radiance,
                file: map,
                scale,
            } => {
                environment = Some(k);
                let map = match map {
                    Some(p) => Some(Box::new(EnvMap::open(&src.dir.join(p), *scale).map_err(
                        |e| Error::input(format!("{}: light[{k}].file: {e}", src.name)),
                    )?)),
                    None => None,
                };
                Light::Environment {
                    radiance: rgb(radiance.unwrap_or([0.0; 3])),
                    map,
                }
            }
            LightSpec::Sphere {
                center,
                radius,
                radiance,
            } => Light::Sphere {
                center: (*center).into(),
                radius: *radius,
                radiance: rgb(*radiance),
            },
            LightSpec::Quad {
                corner,
                edge_u,
                edge_v,
                radiance,
            } => Light::Quad {
                corner: (*corner).into(),
                edge_u: (*edge_u).into(),
                edge_v: (*edge_v).into(),
                radiance: rgb(*radiance),
            },
        });
    }
    Ok((lights, environment))
}

/// The segments of a single straight fiber along x (its cross-section turning `turns` times),
/// as thick as material `m`'s widest projection.
fn fiber_geometry(f: &FiberSpec, m: &Material) -> Vec<Segment> {
    let r = 0.5 * f.diameter_um * m.bcsdf.bcsdf().max_projected_width();
    let half = 0.5 * f.length_um;
    let n = f.segments;
    let mut curve = FiberCurve::default();
    for k in 0..=n {
        let s = k as f64 / n as f64;
        curve
            .points
            .push(glam::Vec3::new((-half + s * f.length_um) as f32, 0.0, 0.0));
        let a = std::f64::consts::TAU * f.turns * s;
        curve
            .x_axes
            .push(glam::Vec3::new(0.0, a.cos() as f32, a.sin() as f32));
    }
    let mut segs = Vec::new();
    curve.push_segments(r as f32, 0, 0, &mut 0, &mut segs);
    segs
}

/// The woven cloth's materials (warp, weft), segments and number of fibers.
fn cloth_geometry(
    file: &SceneFile,
    src: &SceneSource,
    opts: &BuildOptions,
) -> Result<(Vec<Material>, Vec<Segment>, usize)> {
    let cl = file.cloth.as_ref().expect("validated: cloth or fiber");
    let warp_p = file.warp.as_ref().expect("validated: warp");
    let weft_p = file.weft.as_ref().unwrap_or(warp_p);
    let warp_m = open_material(file, src, opts, "warp")?;
    // One BCSDF shared by both kinds of yarn unless the scene gives the weft its own.
    let same_file = match (file.material.get("warp"), file.material.get("weft")) {
        (Some(a), Some(b)) => a.bcsdf == b.bcsdf && a.bcsdf != "chiang",
        _ => false,
    };
    let weft_m = if file.material.contains_key("weft") && opts.bcsdf.is_none() && !same_file {
        open_material(file, src, opts, "weft")?
    } else {
        Material::new(warp_m.bcsdf.clone(), warp_m.origin.clone())
    };
    let paths = weave::centrelines(
        cl.weave,
        cl.warp_yarns,
        cl.weft_yarns,
        cl.spacing_um,
        cl.crimp_um,
        32,
    );
    let radius = |p: &YarnParams, m: &Material| {
        (0.5 * p.fiber_diameter_um * m.bcsdf.bcsdf().max_projected_width()) as f32
    };
    let (rw, rf) = (radius(warp_p, &warp_m), radius(weft_p, &weft_m));
    let per_yarn: Vec<Vec<FiberCurve>> = paths
        .par_iter()
        .enumerate()
        .map(|(k, y)| {
            let line = Centreline::new(y.points.clone(), y.normal);
            let p = if y.warp { warp_p } else { weft_p };
            yarn::generate(
                p,
                &line,
                cl.seed.wrapping_mul(1_000_003).wrapping_add(k as u64),
            )
        })
        .collect();
    let mut segs = Vec::with_capacity(file.segment_estimate());
    let (mut fiber_id, mut key) = (0u32, 0u32);
    for (y, fibers) in paths.iter().zip(&per_yarn) {
        let (r, m) = if y.warp { (rw, 0) } else { (rf, 1) };
        for f in fibers {
            f.push_segments(r, fiber_id, m, &mut key, &mut segs);
            fiber_id += 1;
        }
    }
    Ok((vec![warp_m, weft_m], segs, fiber_id as usize))
}

/// A built-in scene in the list.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneEntry {
    /// Its name.
    pub name: String,
    /// What it shows.
    pub description: String,
}

/// The built-in scenes: `filum scenes --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneList {
    /// The built-in scenes.
    pub scenes: Vec<SceneEntry>,
}

impl SceneList {
    /// Every entry of [`BUILTIN`].
    pub fn builtin() -> Self {
        SceneList {
            scenes: BUILTIN
                .iter()
                .map(|(n, d, _)| SceneEntry {
                    name: n.to_string(),
                    description: d.to_string(),
                })
                .collect(),
        }
    }
}

/// A scene's figures: `filum scenes NAME --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSummary {
    /// Where it came from.
    pub name: String,
    /// About how many segments it builds.
    pub segments_estimate: usize,
    /// The scene.
    pub scene: SceneFile,
}

impl SceneFile {
    /// Its figures, under the name it was loaded by.
    pub fn summary(&self, name: &str) -> SceneSummary {
        SceneSummary {
            name: name.to_string(),
            segments_estimate: self.segment_estimate(),
            scene: self.clone(),
        }
    }
}
