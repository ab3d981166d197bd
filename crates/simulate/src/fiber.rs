//! Fiber descriptions: what the virtual goniometer simulates, read from TOML files or taken
//! from the built-in presets (`crates/simulate/fibers/*.toml`, each documenting where its
//! numbers come from).
//!
//! A description holds the cross-section (a generated shape or given points, with optional
//! lumens), the optics (mean index, GGX roughness, cuticle tilt, the fiber's own absorption),
//! an optional dye (absorptivity per channel per % owf) and an optional internal scattering
//! medium. [`Fiber::build`] checks everything, naming the field at fault, and turns it into
//! the [`CrossSection`] and [`Optics`] the transport uses, with the depth of shade applied as
//! docs/conventions.md says: `sigma_a = sigma_a_fiber + DoS * epsilon_dye`.
//!
//! Birefringence is optional (`optics.birefringence = [n_par, n_perp]`, a two-polarisation
//! model, see [`crate::transport::Optics::material_index`]); the presets use the isotropic
//! mean `(n_par + 2 n_perp) / 3` of their two indices and show the option commented out. Only GGX microfacets are offered (its visible normals have a
//! closed-form sampler; Beckmann's do not).

use crate::cross_section::{shapes, CrossSection, Outline, P2};
use crate::transport::{Medium, Optics, Roulette};
use filum_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// A complete fiber description (the TOML file's top level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fiber {
    /// Short name (`cotton`).
    pub name: String,
    /// One line for listings.
    #[serde(default)]
    pub description: String,
    /// Where the numbers come from.
    #[serde(default)]
    pub references: Vec<String>,
    /// The outer boundary.
    pub cross_section: ShapeSpec,
    /// Holes in the material (cotton's lumen).
    #[serde(default)]
    pub lumen: Vec<ShapeSpec>,
    /// Optical constants.
    pub optics: OpticsSpec,
    /// The dye whose amount `--dos` sets.
    #[serde(default)]
    pub dye: Option<Dye>,
    /// Scatterers inside the material (delustering TiO2).
    #[serde(default)]
    pub medium: Option<MediumSpec>,
    /// Monte Carlo settings.
    #[serde(default)]
    pub transport: TransportSpec,
}

/// Generated outline kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// `diameter`.
    Circle,
    /// `width` (along x) and `height`.
    Ellipse,
    /// `width`, `height`, `depth` (dent of the upper side, fraction of the height, [0, 0.5)).
    Kidney,
    /// `diameter` (circumscribed) and `depth` (how far the sides are pulled in, [0, 0.5)).
    RoundedTriangle,
    /// `diameter` (circumscribed) and `depth` (lobe depth, (0, 0.6)).
    Trilobal,
    /// `diameter`, `depth` (tooth depth, fraction of the radius, (0, 0.5)) and `teeth`.
    Serrated,
    /// `points`: the vertices, in micrometres, in order.
    Polygon,
}

/// Which normals paths scatter about on a boundary's polygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalsKind {
    /// The points sample a smooth curve: normals interpolated between the curve's normals at
    /// the vertices ([`Outline::normals`]: a generated shape's exact ones, estimated from the
    /// neighbours for `polygon`). The default of every generated shape.
    Smooth,
    /// Each edge is a flat facet with its own normal. The default of `polygon`, whose corners
    /// may be real.
    Facet,
}

/// One boundary: a generated shape or given points, then rotated and moved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    /// Which shape.
    pub shape: ShapeKind,
    /// Diameter, um.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter: Option<f64>,
    /// Width along x, um.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    /// Height along y, um.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    /// The shape's relative depth (see [`ShapeKind`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<f64>,
    /// Teeth of a serrated outline.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teeth: Option<u32>,
    /// Vertices of a polygon outline.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact::points"
    )]
    pub points: Option<Vec<P2>>,
    /// Vertices generated for a smooth shape (default 256; a circle outer boundary is exact).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertices: Option<usize>,
    /// Smooth or facet normals (default: smooth for a generated shape, facet for `polygon`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normals: Option<NormalsKind>,
    /// Where the shape's centre goes, um.
    #[serde(
        default,
        skip_serializing_if = "is_origin",
        deserialize_with = "exact::array"
    )]
    pub center: P2,
    /// Rotation about the centre, degrees counter-clockwise.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rotation_deg: f64,
}

/// Fixed-length arrays read strictly: serde's own array impls let TOML give more numbers than
/// the array holds and drop the rest silently (`sigma_a = [0, 0, 0, 9]`, a 3D point).
mod exact {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer};

    fn of<E: Error, const N: usize>(v: Vec<f64>) -> Result<[f64; N], E> {
        let n = v.len();
        v.try_into()
            .map_err(|_| E::custom(format!("expected {N} numbers, got {n}")))
    }

    pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
        of(Vec::<f64>::deserialize(d)?)
    }

    pub fn option<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<Option<[f64; N]>, D::Error> {
        Option::<Vec<f64>>::deserialize(d)?.map(of).transpose()
    }

    pub fn points<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
        match Option::<Vec<Vec<f64>>>::deserialize(d)? {
            None => Ok(None),
            Some(v) => v
                .into_iter()
                .enumerate()
                .map(|(i, p)| {
                    of::<D::Error, 2>(p)
                        .map_err(|e| D::Error::custom(format!("point {i}: {e} (x, y in um)")))
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
        }
    }
}

fn is_origin(p: &P2) -> bool {
    p[0] == 0.0 && p[1] == 0.0
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Optical constants of the material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpticsSpec {
    /// Mean index of refraction (> 1); give it or `birefringence`, not both.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eta: Option<f64>,
    /// GGX alpha of every interface, [0, 1].
    #[serde(default)]
    pub roughness: f64,
    /// Tilt of the cuticle scales (outer surface normal towards +z), degrees.
    #[serde(default)]
    pub cuticle_tilt_deg: f64,
    /// The undyed fiber's absorption per channel, 1/um.
    #[serde(default, deserialize_with = "exact::array")]
    pub sigma_a: [f64; 3],
    /// Optional uniaxial birefringence `[n_parallel, n_perpendicular]` (optic axis along the
    /// fiber), replacing `eta` in the transport: each path is ordinary or extraordinary
    /// ([`crate::transport::Optics::material_index`]).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact::option"
    )]
    pub birefringence: Option<[f64; 2]>,
}

/// A dye: absorptivity per channel for 1 % owf, 1/um.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dye {
    /// Name for reports.
    #[serde(default)]
    pub name: String,
    /// `epsilon` per channel, 1/um per % owf.
    #[serde(deserialize_with = "exact::array")]
    pub epsilon: [f64; 3],
}

/// Internal scatterers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MediumSpec {
    /// Scattering coefficient, 1/um.
    pub sigma_s: f64,
    /// Henyey-Greenstein asymmetry in (-1, 1).
    #[serde(default)]
    pub g: f64,
}

/// Monte Carlo settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransportSpec {
    /// Events after which a path counts as lost (and is reported as `energy_lost`).
    #[serde(default = "default_max_events")]
    pub max_events: u32,
    /// How rough interfaces scatter: `multiple` (the random walk on the microsurface, Heitz et
    /// al. 2016: energy conserving) or `single` (single-scattering microfacets; what they lose
    /// is reported as `microfacet_loss`).
    #[serde(default)]
    pub microsurface: MicrosurfaceKind,
}

/// Rough-interface model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MicrosurfaceKind {
    /// Random walk on the microsurface (multiple scattering).
    #[default]
    Multiple,
    /// Single scattering (the loss is counted).
    Single,
}

fn default_max_events() -> u32 {
    1000
}

impl Default for TransportSpec {
    fn default() -> Self {
        TransportSpec {
            max_events: default_max_events(),
            microsurface: MicrosurfaceKind::Multiple,
        }
    }
}

/// The built-in presets: name and TOML source.
pub const PRESETS: &[(&str, &str)] = &[
    ("cotton", include_str!("../fibers/cotton.toml")),
    ("silk", include_str!("../fibers/silk.toml")),
    ("polyester", include_str!("../fibers/polyester.toml")),
    (
        "polyester_delustered",
        include_str!("../fibers/polyester_delustered.toml"),
    ),
    ("nylon", include_str!("../fibers/nylon.toml")),
    ("wool", include_str!("../fibers/wool.toml")),
    ("viscose", include_str!("../fibers/viscose.toml")),
];

/// The TOML source of a preset.
pub fn preset_source(name: &str) -> Result<&'static str> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .ok_or_else(|| {
            Error::input(format!(
                "unknown fiber {name:?}: the presets are {} (or give a TOML file)",
                PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")
            ))
        })
}

/// A preset by name.
pub fn preset(name: &str) -> Result<Fiber> {
    Fiber::from_toml(preset_source(name)?, &format!("preset {name}"))
}

/// Every preset.
pub fn presets() -> Vec<Fiber> {
    PRESETS
        .iter()
        .map(|(n, _)| preset(n).expect("built-in presets are valid"))
        .collect()
}

/// A preset name or a TOML file path.
pub fn load(name_or_path: &str) -> Result<Fiber> {
    if PRESETS.iter().any(|(n, _)| *n == name_or_path) {
        return preset(name_or_path);
    }
    let path = std::path::Path::new(name_or_path);
    if !path.exists() {
        // Neither: say both.
        preset_source(name_or_path)?;
    }
    let bytes = filum_core::file::read_input(path, 16 << 20, "fiber description")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| Error::bad_file(path, "not UTF-8 text: a fiber description is TOML"))?;
    Fiber::from_toml(&text, &path.display().to_string())
}

/// A TOML error on one line: the file, the line and its text (which shows the field), then the
/// reason; the toml crate's own rendering takes four or five lines with the reason last.
pub fn toml_error(origin: &str, text: &str, e: &toml::de::Error) -> Error {
    let reason = e.message().lines().next().unwrap_or("invalid TOML").trim();
    let Some(span) = e.span() else {
        return Error::input(format!("{origin}: {reason}"));
    };
    let start = span.start.min(text.len());
    let line = text[..start].matches('\n').count() + 1;
    let shown = text.lines().nth(line - 1).unwrap_or("").trim();
    let shown: String = shown.chars().take(80).collect();
    Error::input(format!("{origin}: line {line} `{shown}`: {reason}"))
}

/// Largest length a fiber description may give, micrometres: textile fibers are 5-50 um
/// across, and a thousand-fold margin still keeps every path length far from overflow (a
/// diameter of 1e200 made every path miss and reported success).
const MAX_LENGTH_UM: f64 = 1e4;

/// Most vertices of a polygon outline (the generated shapes' `vertices` limit).
const MAX_POINTS: usize = 65536;

fn positive(v: Option<f64>, field: &str) -> Result<f64> {
    match v {
        None => Err(Error::input(format!("{field}: missing"))),
        Some(x) if x.is_finite() && x > 0.0 && x <= MAX_LENGTH_UM => Ok(x),
        Some(x) => {
            // Huge values in scientific notation, not two hundred digits.
            let shown = if x.abs() >= 1e6 {
                format!("{x:e}")
            } else {
                format!("{x}")
            };
            Err(Error::input(format!(
                "{field} = {shown}: must be a positive number of micrometres, at most {MAX_LENGTH_UM}"
            )))
        }
    }
}

fn fraction(v: Option<f64>, field: &str, lo: f64, hi: f64) -> Result<f64> {
    match v {
        None => Err(Error::input(format!("{field}: missing"))),
        Some(x) if x.is_finite() && x >= lo && x < hi => Ok(x),
        Some(x) => Err(Error::input(format!(
            "{field} = {x}: must be in [{lo}, {hi})"
        ))),
    }
}

impl ShapeSpec {
    /// The outline, checked; `field` names it in messages (`cross_section`, `lumen[0]`).
    pub fn outline(&self, field: &str) -> Result<Outline> {
        use ShapeKind::*;
        let f = |name: &str| format!("{field}.{name}");
        self.check_parameters(&f)?;
        let n = self.vertices.unwrap_or(256);
        if !(16..=65536).contains(&n) {
            return Err(Error::input(format!(
                "{} = {n}: must be in [16, 65536]",
                f("vertices")
            )));
        }
        let o = match self.shape {
            Circle => shapes::circle(positive(self.diameter, &f("diameter"))?, n),
            Ellipse => shapes::ellipse(
                positive(self.width, &f("width"))?,
                positive(self.height, &f("height"))?,
                n,
            ),
            Kidney => shapes::kidney(
                positive(self.width, &f("width"))?,
                positive(self.height, &f("height"))?,
                fraction(self.depth, &f("depth"), 0.0, 0.5)?,
                n,
            ),
            RoundedTriangle => shapes::rounded_triangle(
                0.5 * positive(self.diameter, &f("diameter"))?,
                fraction(self.depth, &f("depth"), 0.0, 0.5)?,
                n,
            ),
            Trilobal => shapes::trilobal(
                0.5 * positive(self.diameter, &f("diameter"))?,
                fraction(self.depth, &f("depth"), 0.0, 0.6)?,
                n,
            ),
            Serrated => self.serrated(&f, n)?,
            Polygon => self.polygon(&f)?,
        };
        let (c, r) = (self.center, self.rotation_deg);
        if !(c[0].abs() <= MAX_LENGTH_UM && c[1].abs() <= MAX_LENGTH_UM && r.is_finite()) {
            return Err(Error::input(format!(
                "{}/{}: must be finite (the centre within +-{MAX_LENGTH_UM} um)",
                f("center"),
                f("rotation_deg")
            )));
        }
        let (sn, cs) = r.to_radians().sin_cos();
        let turn = |p: &P2| [cs * p[0] - sn * p[1], sn * p[0] + cs * p[1]];
        let points: Vec<P2> = o
            .points
            .iter()
            .map(|p| {
                let q = turn(p);
                [c[0] + q[0], c[1] + q[1]]
            })
            .collect();
        Ok(match (self.normals, &o.normals) {
            (Some(NormalsKind::Facet), _) | (None, None) => Outline::new(points),
            (_, Some(normals)) => Outline::with_normals(points, normals.iter().map(turn).collect()),
            (Some(NormalsKind::Smooth), None) => Outline::new(points).smoothed(),
        })
    }

    /// Refuses a parameter the shape does not take.
    fn check_parameters(&self, f: &dyn Fn(&str) -> String) -> Result<()> {
        use ShapeKind::*;
        let used: &[&str] = match self.shape {
            Circle => &["diameter"],
            Ellipse => &["width", "height"],
            Kidney => &["width", "height", "depth"],
            RoundedTriangle | Trilobal => &["diameter", "depth"],
            Serrated => &["diameter", "depth", "teeth"],
            Polygon => &["points"],
        };
        for (name, given) in [
            ("diameter", self.diameter.is_some()),
            ("width", self.width.is_some()),
            ("height", self.height.is_some()),
            ("depth", self.depth.is_some()),
            ("teeth", self.teeth.is_some()),
            ("points", self.points.is_some()),
            ("vertices", self.vertices.is_some() && self.shape == Polygon),
        ] {
            if given && !used.contains(&name) {
                return Err(Error::input(format!(
                    "{}: not a parameter of shape {:?} (it takes {})",
                    f(name),
                    self.shape,
                    used.join(", ")
                )));
            }
        }
        Ok(())
    }

    /// A serrated outline of `n` vertices, its teeth checked.
    fn serrated(&self, f: &dyn Fn(&str) -> String, n: usize) -> Result<Outline> {
        let teeth = match self.teeth {
            Some(t) if (3..=1000).contains(&t) => t as usize,
            Some(t) => {
                return Err(Error::input(format!(
                    "{} = {t}: must be in [3, 1000]",
                    f("teeth")
                )))
            }
            None => return Err(Error::input(format!("{}: missing", f("teeth")))),
        };
        if n < 8 * teeth {
            return Err(Error::input(format!(
                "{} = {n}: a serrated outline needs at least 8 per tooth ({})",
                f("vertices"),
                8 * teeth
            )));
        }
        Ok(shapes::serrated(
            positive(self.diameter, &f("diameter"))?,
            fraction(self.depth, &f("depth"), 0.0, 0.5)?,
            teeth,
            n,
        ))
    }

    /// A polygon outline from its points, checked for count and range.
    fn polygon(&self, f: &dyn Fn(&str) -> String) -> Result<Outline> {
        match &self.points {
            Some(p) => {
                if p.len() > MAX_POINTS {
                    return Err(Error::input(format!(
                        "{}: {} points, at most {MAX_POINTS}",
                        f("points"),
                        p.len()
                    )));
                }
                if let Some((i, q)) = p
                    .iter()
                    .enumerate()
                    .find(|(_, q)| !(q[0].abs() <= MAX_LENGTH_UM && q[1].abs() <= MAX_LENGTH_UM))
                {
                    return Err(Error::input(format!(
                        "{}[{i}] = {q:?}: coordinates must be finite and within +-{MAX_LENGTH_UM} um",
                        f("points")
                    )));
                }
                Ok(Outline::new(p.clone()))
            }
            None => Err(Error::input(format!("{}: missing", f("points")))),
        }
    }
}

impl Fiber {
    /// Parses a TOML description; `origin` (a file name) prefixes messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Fiber> {
        let f: Fiber = toml::from_str(text).map_err(|e| toml_error(origin, text, &e))?;
        f.build(0.0)
            .map_err(|e| Error::input(format!("{origin}: {e}")))?;
        Ok(f)
    }

    /// The description as TOML (without the comments of a preset's file).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a fiber description serialises")
    }

    /// The cross-section and optics at depth of shade `dos` (% owf), every field checked.
    pub fn build(&self, dos: f64) -> Result<(CrossSection, Optics)> {
        let cs = self.build_cross_section()?;
        let eta = self.checked_optics()?;
        let sigma_a = self.sigma_a_at(dos)?;
        let medium = self.checked_medium()?;
        if self.transport.max_events == 0 {
            return Err(Error::input("transport.max_events = 0: must be at least 1"));
        }
        let o = &self.optics;
        Ok((
            cs,
            Optics {
                eta,
                alpha: o.roughness,
                tilt: o.cuticle_tilt_deg.to_radians(),
                sigma_a,
                medium,
                max_events: self.transport.max_events,
                roulette: Roulette::Dimmed,
                multiple_scattering: self.transport.microsurface == MicrosurfaceKind::Multiple,
                birefringence: o.birefringence.map(|b| (b[0], b[1])),
            },
        ))
    }

    /// The outline with its lumens (an exact circle where the fiber is one).
    fn build_cross_section(&self) -> Result<CrossSection> {
        Ok(
            if self.cross_section.shape == ShapeKind::Circle
                && self.lumen.is_empty()
                && is_origin(&self.cross_section.center)
            {
                self.cross_section.outline("cross_section")?;
                CrossSection::circle(positive(
                    self.cross_section.diameter,
                    "cross_section.diameter",
                )?)?
            } else {
                let outer = self.cross_section.outline("cross_section")?;
                let inner = self
                    .lumen
                    .iter()
                    .enumerate()
                    .map(|(i, l)| l.outline(&format!("lumen[{i}]")))
                    .collect::<Result<Vec<_>>>()?;
                // CrossSection names the outer boundary `cross_section.outline` and holes
                // `cross_section.inner[i]`; here they are `cross_section` and `lumen[i]`.
                CrossSection::new(outer, inner).map_err(|e| {
                    Error::input(
                        e.to_string()
                            .replace("cross_section.inner[", "lumen[")
                            .replace("cross_section.outline", "cross_section"),
                    )
                })?
            },
        )
    }

    /// The optics section checked; returns the index of refraction (the isotropic mean of
    /// the two indices of a birefringent fiber).
    fn checked_optics(&self) -> Result<f64> {
        let o = &self.optics;
        let eta =
            match (o.eta, o.birefringence) {
                (Some(_), Some(_)) => return Err(Error::input(
                    "optics.eta and optics.birefringence: give one (birefringence replaces the \
                     mean index eta)",
                )),
                (None, None) => {
                    return Err(Error::input(
                        "optics.eta: missing (the index of refraction, or birefringence = [n_par, \
                     n_perp])",
                    ))
                }
                (Some(e), None) => e,
                // The isotropic mean of the two indices (what reports and checks show).
                (None, Some(b)) => (b[0] + 2.0 * b[1]) / 3.0,
            };
        if !(eta.is_finite() && eta > 1.0 && eta < 4.0) {
            return Err(Error::input(format!(
                "optics.eta = {eta}: must be in (1, 4) (a dielectric denser than air)"
            )));
        }
        if !(o.roughness.is_finite() && (0.0..=1.0).contains(&o.roughness)) {
            return Err(Error::input(format!(
                "optics.roughness = {}: the GGX alpha must be in [0, 1]",
                o.roughness
            )));
        }
        if !(o.cuticle_tilt_deg.is_finite() && o.cuticle_tilt_deg.abs() <= 20.0) {
            return Err(Error::input(format!(
                "optics.cuticle_tilt_deg = {}: must be within [-20, 20] degrees",
                o.cuticle_tilt_deg
            )));
        }
        non_negative(&o.sigma_a, "optics.sigma_a")?;
        if let Some(b) = o.birefringence {
            for (i, v) in b.iter().enumerate() {
                if !(v.is_finite() && *v > 1.0 && *v < 4.0) {
                    return Err(Error::input(format!(
                        "optics.birefringence[{i}] = {v}: an index must be in (1, 4)"
                    )));
                }
            }
        }
        Ok(eta)
    }

    /// The bulk absorption at depth of shade `dos`: `sigma_a + dos * epsilon` per channel.
    fn sigma_a_at(&self, dos: f64) -> Result<[f64; 3]> {
        let o = &self.optics;
        if !(dos.is_finite() && dos >= 0.0) {
            return Err(Error::input(format!(
                "dos = {dos}: a depth of shade is a dye concentration in % owf, >= 0"
            )));
        }
        let mut sigma_a = o.sigma_a;
        match &self.dye {
            Some(d) => {
                non_negative(&d.epsilon, "dye.epsilon")?;
                for c in 0..3 {
                    sigma_a[c] += dos * d.epsilon[c];
                }
            }
            None if dos > 0.0 => {
                return Err(Error::input(format!(
                    "dos = {dos}: fiber {:?} has no [dye] section to dose",
                    self.name
                )))
            }
            None => {}
        }
        Ok(sigma_a)
    }

    /// The scattering medium inside the fiber, if it has one (none when sigma_s is 0).
    fn checked_medium(&self) -> Result<Option<Medium>> {
        Ok(match &self.medium {
            None => None,
            Some(m) => {
                if !(m.sigma_s.is_finite() && m.sigma_s >= 0.0) {
                    return Err(Error::input(format!(
                        "medium.sigma_s = {}: must be a finite number >= 0 (1/um)",
                        m.sigma_s
                    )));
                }
                if !(m.g.is_finite() && m.g > -1.0 && m.g < 1.0) {
                    return Err(Error::input(format!(
                        "medium.g = {}: the Henyey-Greenstein asymmetry must be in (-1, 1)",
                        m.g
                    )));
                }
                (m.sigma_s > 0.0).then_some(Medium {
                    sigma_s: m.sigma_s,
                    g: m.g,
                })
            }
        })
    }
}

fn non_negative(v: &[f64; 3], field: &str) -> Result<()> {
    match v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
        Some(c) => Err(Error::input(format!(
            "{field}[{c}] = {}: must be a finite number >= 0 (1/um)",
            v[c]
        ))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_parses_builds_and_round_trips() {
        assert!(PRESETS.len() >= 7);
        for f in presets() {
            let (cs, o) = f.build(1.0).unwrap();
            assert!(cs.area() > 0.0 && o.eta > 1.4, "{}", f.name);
            assert!(!f.references.is_empty() && !f.description.is_empty());
            let back = Fiber::from_toml(&f.to_toml(), "round trip").unwrap();
            assert_eq!(back, f);
        }
        let (_, o) = preset("cotton").unwrap().build(2.0).unwrap();
        assert!((o.sigma_a[1] - (0.0007 + 2.0 * 0.06)).abs() < 1e-12);
        assert!(preset("polyester")
            .unwrap()
            .build(0.0)
            .unwrap()
            .0
            .is_convex());
        assert!(preset("polyester_delustered")
            .unwrap()
            .build(0.0)
            .unwrap()
            .1
            .medium
            .is_some());
        assert!(preset("wool").unwrap().build(0.0).unwrap().1.tilt > 0.05);
    }

    fn err(toml: &str) -> String {
        Fiber::from_toml(toml, "f.toml").unwrap_err().to_string()
    }

    const BASE: &str = "name = \"x\"\n[cross_section]\nshape = \"circle\"\ndiameter = 10.0\n";

    #[test]
    fn normals_default_by_shape_and_can_be_chosen() {
        let smooth = |toml: &str| {
            let f = Fiber::from_toml(toml, "f").unwrap();
            f.cross_section
                .outline("cross_section")
                .unwrap()
                .is_smooth()
        };
        let ellipse =
            "name = \"x\"\n[cross_section]\nshape = \"ellipse\"\nwidth = 10\nheight = 8\n";
        let square = "name = \"x\"\n[cross_section]\nshape = \"polygon\"\npoints = [[0,0],[10,0],[10,10],[0,10]]\n";
        let optics = "[optics]\neta = 1.5\n";
        assert!(smooth(&format!("{ellipse}{optics}")));
        assert!(!smooth(&format!("{ellipse}normals = \"facet\"\n{optics}")));
        assert!(!smooth(&format!("{square}{optics}")));
        assert!(smooth(&format!("{square}normals = \"smooth\"\n{optics}")));
        // The cross-section built keeps the choice, the lumen's too.
        let cotton = preset("cotton").unwrap();
        assert!(cotton.build_cross_section().unwrap().inner[0].is_smooth());
        let e = err(&format!("{ellipse}normals = \"round\"\n{optics}"));
        assert!(e.contains("normals") && e.contains("round"), "{e}");
    }

    #[test]
    fn bad_optics_name_the_field() {
        let e = err(&format!("{BASE}[optics]\neta = 1.0\n"));
        assert!(e.starts_with("f.toml: optics.eta = 1"), "{e}");
        let e = err(&format!("{BASE}[optics]\neta = 1.5\nroughness = -0.1\n"));
        assert!(e.contains("optics.roughness = -0.1"), "{e}");
        let e = err(&format!(
            "{BASE}[optics]\neta = 1.5\nsigma_a = [0, -1, 0]\n"
        ));
        assert!(e.contains("optics.sigma_a[1] = -1"), "{e}");
        let e = err(&format!("{BASE}[optics]\nbirefringence = [1.7, 0.9]\n"));
        assert!(e.contains("optics.birefringence[1] = 0.9"), "{e}");
        // eta and birefringence together: which one did the user mean?
        let e = err(&format!(
            "{BASE}[optics]\neta = 1.5\nbirefringence = [1.7, 1.5]\n"
        ));
        assert!(
            e.contains("optics.eta and optics.birefringence: give one"),
            "{e}"
        );
        let e = err(&format!("{BASE}[optics]\nroughness = 0.1\n"));
        assert!(e.contains("optics.eta: missing"), "{e}");
        let b = Fiber::from_toml(
            &format!("{BASE}[optics]\nbirefringence = [1.7, 1.5]\n"),
            "f",
        )
        .unwrap();
        assert!((b.build(0.0).unwrap().1.eta - 4.7 / 3.0).abs() < 1e-12);
        // Arrays of the wrong length are refused, not truncated.
        let e = err(&format!(
            "{BASE}[optics]\neta = 1.5\nsigma_a = [0, 0, 0, 9]\n"
        ));
        assert!(e.contains("expected 3 numbers, got 4"), "{e}");
        let e = err("name = \"x\"\n[cross_section]\nshape = \"polygon\"\npoints = [[0,0,1],[10,0,1],[0,10,1]]\n[optics]\neta = 1.5\n");
        assert!(e.contains("point 0: expected 2 numbers, got 3"), "{e}");
    }

    #[test]
    fn bad_outlines_name_the_field() {
        // A polygon that touches itself (a vertex on a non-adjacent edge), huge coordinates,
        // a repeated point, too many points.
        let poly = |pts: &str| {
            err(&format!("name = \"x\"\n[cross_section]\nshape = \"polygon\"\npoints = {pts}\n[optics]\neta = 1.5\n"))
        };
        let e = poly("[[0,0],[10,0],[10,10],[5,0],[0,10]]");
        assert!(e.contains("crosses or touches itself"), "{e}");
        let e = poly("[[0,0],[1e300,0],[0,10]]");
        assert!(
            e.contains("cross_section.points[1]") && e.contains("within"),
            "{e}"
        );
        let e = poly("[[0,0],[10,0],[10,0],[0,10]]");
        assert!(e.contains("repeats the next one"), "{e}");
        let many: Vec<String> = (0..70_000)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 70_000.0;
                format!("[{},{}]", 10.0 * a.cos(), 10.0 * a.sin())
            })
            .collect();
        let e = poly(&format!("[{}]", many.join(",")));
        assert!(e.contains("70000 points, at most 65536"), "{e}");
        // The largest allowed polygon is checked quickly (the sweep, not every pair).
        let t = std::time::Instant::now();
        let ok: Vec<String> = (0..65_536)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 65_536.0;
                format!("[{},{}]", 10.0 * a.cos(), 10.0 * a.sin())
            })
            .collect();
        Fiber::from_toml(
            &format!("name = \"x\"\n[cross_section]\nshape = \"polygon\"\npoints = [{}]\n[optics]\neta = 1.5\n", ok.join(",")),
            "f",
        )
        .unwrap();
        assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
        // TOML errors on one line: file, line and its text, reason.
        let e = err("name = \"x\"\n[cross_section]\nshape = \"circle\"\ndiameter = \"ten\"\n[optics]\neta = 1.5\n");
        assert!(
            e.starts_with("f.toml: line 4 `diameter = \"ten\"`: invalid type") && !e.contains('\n'),
            "{e}"
        );
        let e = err(&format!("{BASE}[optics]\neta = 1.5\ncolour = 3\n"));
        assert!(e.contains("unknown field") && e.contains("colour"), "{e}");
        let e = err(&format!(
            "{BASE}[optics]\neta = 1.5\n[medium]\nsigma_s = 0.1\ng = 1.0\n"
        ));
        assert!(e.contains("medium.g = 1"), "{e}");
        let e = err("name = \"x\"\n[cross_section]\nshape = \"circle\"\ndiameter = -3.0\n[optics]\neta = 1.5\n");
        assert!(e.contains("cross_section.diameter = -3"), "{e}");
        let e = err(
            "name = \"x\"\n[cross_section]\nshape = \"circle\"\nwidth = 3.0\n[optics]\neta = 1.5\n",
        );
        assert!(
            e.contains("cross_section.width: not a parameter of shape Circle"),
            "{e}"
        );
        let e = err("name = \"x\"\n[cross_section]\nshape = \"hexagon\"\n[optics]\neta = 1.5\n");
        assert!(
            e.contains("unknown variant") && e.contains("hexagon"),
            "{e}"
        );
        // A bow-tie polygon intersects itself.
        let e = err("name = \"x\"\n[cross_section]\nshape = \"polygon\"\npoints = [[0,0],[10,10],[10,0],[0,10]]\n[optics]\neta = 1.5\n");
        assert!(
            e.contains("cross_section: the outline crosses or touches itself"),
            "{e}"
        );
        // An open outline (fewer than three points).
        let e = err("name = \"x\"\n[cross_section]\nshape = \"polygon\"\npoints = [[0,0],[10,10]]\n[optics]\neta = 1.5\n");
        assert!(e.contains("at least 3 points"), "{e}");
        let e = err("name = \"x\"\n[cross_section]\nshape = \"circle\"\ndiameter = 10.0\n[[lumen]]\nshape = \"circle\"\ndiameter = 4.0\ncenter = [20.0, 0.0]\n[optics]\neta = 1.5\n");
        assert!(
            e.contains("lumen[0]: the inner boundary is not inside"),
            "{e}"
        );
        let f = Fiber::from_toml(&format!("{BASE}[optics]\neta = 1.5\n"), "f").unwrap();
        let e = f.build(1.0).unwrap_err().to_string();
        assert!(e.contains("no [dye] section"), "{e}");
        let e = preset("cotton")
            .unwrap()
            .build(-1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dos = -1"), "{e}");
        let e = load("satin").unwrap_err().to_string();
        assert!(
            e.contains("unknown fiber \"satin\"") && e.contains("cotton"),
            "{e}"
        );
    }
}

/// A fiber's figures: `filum fibers NAME --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiberSummary {
    /// Its name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// Its cross-section's shape.
    pub shape: ShapeKind,
    /// Reference diameter, um.
    pub reference_diameter_um: f64,
    /// Cross-section area, um^2.
    pub area_um2: f64,
    /// Lumens.
    pub lumens: usize,
    /// Index of refraction (isotropic mean).
    pub eta: f64,
    /// GGX roughness alpha.
    pub roughness: f64,
    /// Cuticle tilt, degrees.
    pub cuticle_tilt_deg: f64,
    /// Absorption of the clear fiber, 1/um.
    pub sigma_a: [f64; 3],
    /// Its dye.
    pub dye: Option<Dye>,
    /// Its scattering medium.
    pub medium: Option<MediumSpec>,
    /// Sources of its figures.
    pub references: Vec<String>,
    /// The whole description.
    pub fiber: Fiber,
}

/// Every preset's figures: `filum fibers --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiberList {
    /// The presets.
    pub fibers: Vec<FiberSummary>,
}

impl Fiber {
    /// Its figures: the built cross-section's size and the clear fiber's optics.
    pub fn summary(&self) -> Result<FiberSummary> {
        let (cs, o) = self.build(0.0)?;
        Ok(FiberSummary {
            name: self.name.clone(),
            description: self.description.clone(),
            shape: self.cross_section.shape,
            reference_diameter_um: cs.reference_diameter(),
            area_um2: cs.area(),
            lumens: self.lumen.len(),
            eta: o.eta,
            roughness: o.alpha,
            cuticle_tilt_deg: self.optics.cuticle_tilt_deg,
            sigma_a: o.sigma_a,
            dye: self.dye.clone(),
            medium: self.medium.clone(),
            references: self.references.clone(),
            fiber: self.clone(),
        })
    }
}
