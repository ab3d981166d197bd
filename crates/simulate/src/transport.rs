//! Light transport through a straight, extruded fiber: one Monte Carlo path at a time.
//!
//! A path is traced exactly in 3D: between events it is a straight line whose projection
//! onto the cross-section plane is a 2D ray, so intersections are 2D problems and 3D lengths
//! are 2D lengths divided by `sin t` of the current direction. At each interface (a dielectric
//! step between the fiber's index `eta` and air, the outer boundary or a lumen's) the 3D
//! direction is reflected or refracted by Snell's law about the 3D normal `(n_xy, 0)`,
//! choosing reflection with the unpolarised Fresnel probability (total internal reflection:
//! always), so a path's weight never grows. Rough interfaces scatter by the random walk on
//! their microsurface ([`crate::microsurface`]); wool's cuticle scales are walked explicitly on
//! a sawtooth profile (`scales_walk`). Inside the material
//! the weight is multiplied by the Beer-Lambert transmittance `exp(-sigma_a L)` per channel,
//! and an optional scattering medium (delustering particles) redirects it after exponential
//! free flights with a Henyey-Greenstein phase function. Russian roulette ends paths that
//! absorption has dimmed, without bias ([`Roulette`]). A path still inside after `max_events`
//! events is counted as lost energy, never dropped silently.

use crate::cross_section::{CrossSection, P2};
use crate::interface::{
    fresnel_dielectric, ggx_g1, reflect, refract, sample_visible_normal_about, tangent_frame,
};
use crate::microsurface;
use glam::DVec3;

/// What happened to one path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathEnd {
    /// It left the fiber in `wo` (pointing away from the fiber) with this weight per channel,
    /// after `internal` segments inside the material (0: R, 1: TT, 2: TRT, ...).
    Exit {
        /// Outgoing direction (unit).
        wo: DVec3,
        /// Weight per channel.
        weight: [f64; 3],
        /// Segments travelled inside the material.
        internal: u32,
        /// 3D length travelled inside the absorbing material, um (lumens are air, so they do
        /// not count): the weight carries `exp(-sigma_a L)` per channel, which is what makes
        /// a table recolourable afterwards (`crate::goniometer::Record::LengthBins`).
        length: f64,
    },
    /// The beam missed the fiber (an offset outside the outline).
    Missed,
    /// Ended by Russian roulette (its expected energy is carried by the survivors).
    Absorbed,
    /// It left into the air through a rough outer interface whose walk's expected exits the
    /// [`ExitSink`] had already received (next-event splatting, [`crate::splat`]): counted
    /// there, not again. Also the end of a path split at such an interface
    /// ([`crate::split`]) when no copy goes on: the sink has its copies into the air, and the
    /// staying ones' roulette carries the rest.
    Splatted,
    /// Still inside after the event limit; its weight is the lost energy.
    Lost {
        /// Weight per channel at the limit.
        weight: [f64; 3],
    },
    /// A rough interface sent it to the wrong side of the macro surface (a microsurface
    /// multiple-scattering event that single-scattering microfacets do not simulate).
    MicrofacetLost {
        /// Weight per channel at that moment.
        weight: [f64; 3],
    },
}

/// The expected exits into the open air after one facet of a rough outer interface's
/// microsurface walk, handed to an [`ExitSink`] (next-event splatting, [`crate::splat`]).
#[derive(Debug, Clone, Copy)]
pub struct Lobe {
    /// The density of the exits in the local frame `(t1, t2, n)`.
    pub vertex: microsurface::Vertex,
    /// The local frame: two tangents and the macro normal facing the incoming path.
    pub frame: [DVec3; 3],
    /// The path's weight per channel when it met the interface.
    pub weight: [f64; 3],
    /// Its length inside the absorbing material so far, um.
    pub length: f64,
    /// Two uniforms for the points at which the splat evaluates its cells.
    pub jitter: [f64; 2],
}

impl Lobe {
    /// A world direction in the lobe's local frame.
    #[inline]
    pub fn to_local(&self, w: DVec3) -> DVec3 {
        DVec3::new(
            w.dot(self.frame[0]),
            w.dot(self.frame[1]),
            w.dot(self.frame[2]),
        )
    }

    /// A local direction in the world frame.
    #[inline]
    pub fn to_world(&self, l: DVec3) -> DVec3 {
        l.x * self.frame[0] + l.y * self.frame[1] + l.z * self.frame[2]
    }
}

/// Where [`trace_with`] sends the expected exits of rough outer interfaces into the air. A
/// sink that is enabled receives every facet of such an interface's walk and must account
/// for its whole density (every outgoing direction, in expectation): the path's own exit into
/// the air from that walk is then dropped ([`PathEnd::Splatted`]), which is what keeps the
/// estimator unbiased.
pub trait ExitSink {
    /// Whether lobes are wanted at all (false: every exit is sampled and binned).
    fn enabled(&self) -> bool;
    /// Whether the walk that starts at `first` (its first facet; the height there is not
    /// known yet) should be splatted; false: it is sampled and binned. Asked before the walk,
    /// so the choice cannot depend on its outcome.
    fn takes(&self, first: &microsurface::Vertex) -> bool;
    /// Adds the lobe's expected contribution to the outgoing cells.
    fn splat(&mut self, lobe: &Lobe);
    /// Into how many walks an interface through which leaving into the air is final is split
    /// (exit splitting, [`crate::split`]); 0: none. A sink that splits receives every
    /// copy that leaves through [`ExitSink::exit`].
    fn splits(&self) -> u32 {
        0
    }
    /// One copy of a split interface that left into the air along `wo` with `weight` (the
    /// path's share), after `length` um inside the absorbing material.
    fn exit(&mut self, _wo: DVec3, _weight: &[f64; 3], _length: f64) {}
}

/// The sink of plain binning: takes no lobe.
pub struct NoSplat;

impl ExitSink for NoSplat {
    fn enabled(&self) -> bool {
        false
    }
    fn takes(&self, _: &microsurface::Vertex) -> bool {
        false
    }
    fn splat(&mut self, _: &Lobe) {}
}

/// A scattering medium inside the fiber material (delustering TiO2 particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Medium {
    /// Scattering coefficient, 1/um.
    pub sigma_s: f64,
    /// Henyey-Greenstein asymmetry in (-1, 1).
    pub g: f64,
}

/// Optical parameters of a fiber.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Optics {
    /// Index of refraction of the material.
    pub eta: f64,
    /// GGX roughness of every interface (0: smooth).
    pub alpha: f64,
    /// Tilt of the outer surface's normal towards +z, radians (wool's cuticle scales; 0 for
    /// a plain extruded fiber). Lumen walls are not tilted.
    pub tilt: f64,
    /// Bulk absorption per channel, 1/um (docs/conventions.md units).
    pub sigma_a: [f64; 3],
    /// Internal scattering medium, if any.
    pub medium: Option<Medium>,
    /// Events (interfaces and scatterings) after which a path counts as lost.
    pub max_events: u32,
    /// When a path plays Russian roulette (unbiased in every case).
    pub roulette: Roulette,
    /// Rough interfaces scatter by the random walk on the microsurface (Heitz et al. 2016),
    /// which conserves energy; false: single scattering, whose loss is counted.
    pub multiple_scattering: bool,
    /// Uniaxial birefringence with the optic axis along the fiber: `(n_parallel,
    /// n_perpendicular)`, replacing `eta` in the transport (see [`Optics::material_index`]).
    pub birefringence: Option<(f64, f64)>,
}

impl Optics {
    /// A smooth, untilted, non-scattering fiber with roulette on and a generous event limit.
    pub fn smooth(eta: f64, sigma_a: [f64; 3]) -> Self {
        Optics {
            eta,
            alpha: 0.0,
            tilt: 0.0,
            sigma_a,
            medium: None,
            max_events: 1000,
            roulette: Roulette::Dimmed,
            multiple_scattering: true,
            birefringence: None,
        }
    }

    /// The material's index for a path travelling along `d` inside it, or (`entering`)
    /// arriving along `d` from air. Birefringent fibers (optic axis z): a path is ordinary or
    /// extraordinary for its whole life (drawn 50/50 at its start; the exchange between the two
    /// at interfaces is not modelled, and Fresnel is the unpolarised average). The ordinary
    /// index is `n_perp`; the extraordinary one depends on the angle to the axis,
    /// `1 / n^2 = cos^2 / n_perp^2 + sin^2 / n_par^2`. Entering from air the wave's axial
    /// component `k_z = d_z` is kept (z lies in every interface of an extruded fiber), which
    /// gives the refracted index in closed form: `n^2 = n_par^2 + d_z^2 (1 - n_par^2 / n_perp^2)`.
    pub fn material_index(&self, extraordinary: bool, d: DVec3, entering: bool) -> f64 {
        match self.birefringence {
            None => self.eta,
            Some((_, n_perp)) if !extraordinary => n_perp,
            Some((n_par, n_perp)) => {
                let z2 = d.z * d.z;
                if entering {
                    (n_par * n_par + z2 * (1.0 - n_par * n_par / (n_perp * n_perp))).sqrt()
                } else {
                    1.0 / (z2 / (n_perp * n_perp) + (1.0 - z2) / (n_par * n_par)).sqrt()
                }
            }
        }
    }
}

/// When a path plays Russian roulette: at every internal segment and scattering event whose
/// weight is below the rule's threshold it survives with probability `q = w / threshold` and
/// is scaled by `1 / q`, so `E[w'] = q w / q = w` whatever the rule (every rule is unbiased).
/// The rules differ in which paths they end, which sets a table's cost and its noise.
///
/// The weights only fall by absorption (Fresnel's choices are sampled, not weighted), so a
/// dyed fiber's long paths (trapped by total internal reflection, through a lumen and back)
/// keep the weakly absorbed channel near 1 while the others fade: dyed cotton at DoS 1 keeps
/// 64% of its red after 100 um, 0.2% of its green. Counted on 400,000 random launches into
/// cotton DoS 1, paths with six or more internal segments were 13% of the paths and about 45%
/// of the time, and carried 11% of the red energy and 1-2% of green and blue. The faint rule
/// (on the largest channel) hardly reaches them; the dimmed rule (on the mean) does, and takes
/// cotton at 2 degrees to a given noise 1.15x sooner, dyed silk, nylon and polyester about
/// 1.3-1.45x (docs/simulate.md, "Russian roulette"), so it is the default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Roulette {
    /// Never: every path is followed to its end, so the books balance path by path (tests).
    Off,
    /// Once every channel's weight is below 0.05. So little is ended that runs of one seed at
    /// several depths of shade draw nearly the same uniforms: their tables stay on common
    /// random numbers (`filum dos sweep`).
    Faint,
    /// Once the channels' mean weight is below 0.8, the survivors scaled back to a mean of
    /// 0.8 (so no channel exceeds 2.4). The default.
    Dimmed,
}

impl Roulette {
    /// The weight the rule compares with its threshold, and the threshold.
    #[inline]
    fn measure(self, weight: &[f64; 3]) -> Option<(f64, f64)> {
        match self {
            Roulette::Off => None,
            Roulette::Faint => Some((weight[0].max(weight[1]).max(weight[2]), 0.05)),
            Roulette::Dimmed => Some(((weight[0] + weight[1] + weight[2]) / 3.0, 0.8)),
        }
    }
}

/// A new propagation direction after scattering, from the Henyey-Greenstein phase function
/// about the old one `d` (its inverse CDF in the cosine, e.g. pbrt-v4's `SampleHenyeyGreenstein`).
fn sample_hg(d: DVec3, g: f64, u1: f64, u2: f64) -> DVec3 {
    let cos = if g.abs() < 1e-3 {
        1.0 - 2.0 * u1
    } else {
        let sq = (1.0 - g * g) / (1.0 + g - 2.0 * g * u1);
        ((1.0 + g * g - sq * sq) / (2.0 * g)).clamp(-1.0, 1.0)
    };
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = std::f64::consts::TAU * u2;
    let (a, b) = d.any_orthonormal_pair();
    (cos * d + sin * (phi.cos() * a + phi.sin() * b)).normalize()
}

/// Traces one path: light arriving along `-wi` (so `wi` points towards the light) at offset `h`
/// (um, across the width the fiber shows along the beam's azimuth, measured from the line
/// through the origin). `u` supplies the uniforms.
///
/// Also returns the path's microfacet loss per channel: the energy a rough interface keeps on
/// its microsurface (a walk over its step limit; with `multiple_scattering` off, the masking
/// `G1` of single scattering and its wrong-side directions) and that of walks on the scale
/// profile that do not end, so that `albedo + microfacet_loss + lost = 1` for a lossless fiber.
pub fn trace(
    cs: &CrossSection,
    optics: &Optics,
    wi: DVec3,
    h: f64,
    u: impl FnMut() -> f64,
) -> (PathEnd, [f64; 3]) {
    trace_with(cs, optics, wi, h, u, &mut NoSplat)
}

/// [`trace`] with next-event splatting: where the path meets a rough outer interface through
/// which an exit is final (an edge of the outline's convex hull; no scales; the microsurface
/// walk), the interface's expected first-order exits into the air go to `sink` first
/// ([`crate::splat`] derives why this stays unbiased).
pub fn trace_with(
    cs: &CrossSection,
    optics: &Optics,
    wi: DVec3,
    h: f64,
    mut u: impl FnMut() -> f64,
    sink: &mut impl ExitSink,
) -> (PathEnd, [f64; 3]) {
    let mut mf_loss = [0.0f64; 3];
    let end = trace_inner(cs, optics, wi, h, &mut u, &mut mf_loss, sink);
    (end, mf_loss)
}

fn trace_inner(
    cs: &CrossSection,
    optics: &Optics,
    wi: DVec3,
    h: f64,
    u: &mut impl FnMut() -> f64,
    mf_loss: &mut [f64; 3],
    sink: &mut impl ExitSink,
) -> PathEnd {
    let splat_here =
        sink.enabled() && optics.alpha > 0.0 && optics.multiple_scattering && optics.tilt == 0.0;
    let splits = if optics.tilt == 0.0 && (optics.alpha == 0.0 || optics.multiple_scattering) {
        sink.splits()
    } else {
        0
    };
    let mut d = -wi;
    let Some((mut o, eps)) = launch(cs, d, h) else {
        return PathEnd::Missed;
    };
    let mut inside = false;
    let mut started = false;
    // The edge the ray starts on (the last hit's), whose views list what it can meet.
    let mut from = crate::cross_section::NO_EDGE;
    let mut weight = [1.0f64; 3];
    let mut internal = 0u32;
    let mut length = 0.0f64;
    let extraordinary = optics.birefringence.is_some() && u() < 0.5;
    for _ in 0..optics.max_events {
        let s = (d.x * d.x + d.y * d.y).sqrt();
        let dir2: P2 = if s > 0.0 {
            [d.x / s, d.y / s]
        } else {
            [1.0, 0.0]
        };
        // A path along the axis (s = 0) never meets a boundary.
        let hit = if s > 1e-12 {
            if started {
                cs.intersect_from(from, o, dir2, eps)
            } else {
                cs.intersect(o, dir2, 0.0)
            }
        } else {
            None
        };
        // 3D distance to the boundary.
        let l_b = hit.map_or(f64::INFINITY, |h| h.t / s);
        if inside {
            if let Some(m) = optics.medium {
                let l_s = -(1.0 - u()).ln() / m.sigma_s;
                if l_s < l_b {
                    attenuate(&mut weight, &optics.sigma_a, l_s);
                    length += l_s;
                    o = [o[0] + l_s * s * dir2[0], o[1] + l_s * s * dir2[1]];
                    from = crate::cross_section::NO_EDGE;
                    d = sample_hg(d, m.g, u(), u());
                    if !roulette(optics, &mut weight, u) {
                        return PathEnd::Absorbed;
                    }
                    continue;
                }
            }
        }
        let Some(hit) = hit else {
            return if !started {
                PathEnd::Missed
            } else if inside {
                // Cannot happen for a closed outline: inside without a boundary ahead.
                PathEnd::Lost { weight }
            } else {
                PathEnd::Exit {
                    wo: d,
                    weight,
                    internal,
                    length,
                }
            };
        };
        started = true;
        if inside {
            attenuate(&mut weight, &optics.sigma_a, l_b);
            length += l_b;
        }
        let p: P2 = [o[0] + hit.t * dir2[0], o[1] + hit.t * dir2[1]];
        let here = Interface {
            hit: &hit,
            inside,
            extraordinary,
            splat: splat_here,
            splits,
            length,
        };
        let scattered = match at_interface(&here, d, optics, u, &mut weight, mf_loss, sink) {
            Walked::Splatted => return PathEnd::Splatted,
            Walked::On(x) => x,
        };
        let Some((new_d, crosses)) = scattered else {
            for c in 0..3 {
                mf_loss[c] += weight[c];
            }
            return PathEnd::MicrofacetLost { weight };
        };
        d = new_d;
        o = p;
        from = hit.edge;
        if crosses {
            inside = !inside;
        }
        if inside {
            internal += 1;
            if !roulette(optics, &mut weight, u) {
                return PathEnd::Absorbed;
            }
        } else if hit.final_exit {
            // Left the outline outwards through an edge of its convex hull: gone for good.
            return PathEnd::Exit {
                wo: d,
                weight,
                internal,
                length,
            };
        }
    }
    PathEnd::Lost { weight }
}

/// Where a path along `d` (with a component across the axis) starting at offset `h` across
/// the fiber enters the cross-section's plane: far upstream, with the distance tolerance of
/// later intersections; `None` for a path along the axis, which meets nothing.
fn launch(cs: &CrossSection, d: DVec3, h: f64) -> Option<(P2, f64)> {
    let s = (d.x * d.x + d.y * d.y).sqrt();
    if s < 1e-12 {
        return None;
    }
    let dir2: P2 = [d.x / s, d.y / s];
    let perp: P2 = [-dir2[1], dir2[0]];
    let d_ref = cs.reference_diameter().max(1.0);
    let far = 1e3 * d_ref;
    let eps = 1e-9 * d_ref;
    Some((
        [h * perp[0] - far * dir2[0], h * perp[1] - far * dir2[1]],
        eps,
    ))
}

/// A path's state where it meets a boundary.
struct Interface<'a> {
    hit: &'a crate::cross_section::Hit,
    inside: bool,
    /// The path is the extraordinary ray of a birefringent fiber.
    extraordinary: bool,
    /// Rough exits may be splatted by the sink.
    splat: bool,
    /// Interfaces through which leaving is final are split into this many walks (0: none).
    splits: u32,
    /// Path length inside so far (for the sink's attenuation).
    length: f64,
}

/// The event at a boundary: cuticle scales (an explicit walk on the sawtooth profile, see
/// `scales_walk`), a splatted rough exit, or scattering at the interface (`scatter`).
#[inline]
fn at_interface(
    at: &Interface<'_>,
    d: DVec3,
    optics: &Optics,
    u: &mut impl FnMut() -> f64,
    weight: &mut [f64; 3],
    mf_loss: &mut [f64; 3],
    sink: &mut impl ExitSink,
) -> Walked {
    let hit = at.hit;
    let facet = DVec3::new(hit.facet[0], hit.facet[1], 0.0);
    // The normal out of the material: a smooth outline's interpolated one, unless the path
    // grazes the edge so closely (within the turn between the facet and that normal) that
    // the two disagree on which side it comes from; the polygon's side is the true one for
    // the path, so the facet scatters it then.
    let n_smooth = DVec3::new(hit.normal[0], hit.normal[1], 0.0);
    let n_out = if d.dot(n_smooth) * d.dot(facet) > 0.0 {
        n_smooth
    } else {
        facet
    };
    let sign = if d.dot(n_out) > 0.0 { -1.0 } else { 1.0 };
    let n_geo = sign * n_out;
    let eta_rel = if at.inside {
        optics.material_index(at.extraordinary, d, false)
    } else {
        1.0 / optics.material_index(at.extraordinary, d, true)
    };
    let walked = if hit.boundary == 0 && optics.tilt != 0.0 {
        let on = scales_walk(
            d,
            n_out,
            at.inside,
            at.extraordinary,
            optics,
            u,
            weight,
            mf_loss,
        );
        Walked::On(on)
    } else if at.splits > 0 && hit.boundary == 0 && hit.final_exit {
        let arrival = crate::split::Arrival {
            d,
            n: n_geo,
            eta_rel,
            inside: at.inside,
            length: at.length,
        };
        crate::split::split_scatter(&arrival, at.splits, optics, u, weight, mf_loss, sink)
    } else if at.splat && hit.boundary == 0 && hit.final_exit {
        splat_walk(
            d, n_geo, eta_rel, at.inside, optics, u, weight, at.length, sink,
        )
    } else {
        Walked::On(scatter(d, n_geo, eta_rel, optics, u, weight, mf_loss))
    };
    match walked {
        Walked::On(Some((w, crosses))) => {
            Walked::On(Some((on_its_side(w, crosses, d, facet), crosses)))
        }
        other => other,
    }
}

/// A direction `w` scattered about a smooth outline's interpolated normal, kept on the side
/// of the polygon's edge (normal `facet`) that the event says: the side of the arrival `d`
/// for a reflection, the other for a refraction. Within the small turn between the two
/// normals of grazing, a direction can fall on the wrong side of the flat edge, and would
/// then travel through the material it was meant to leave (or the air it was meant to enter);
/// it is mirrored in the edge's plane instead, which keeps its weight (the white furnace
/// holds) and moves it by at most twice that turn. Directions from a facet or an exact circle
/// are on their side already and come back unchanged.
#[inline]
fn on_its_side(w: DVec3, crosses: bool, d: DVec3, facet: DVec3) -> DVec3 {
    let (arrival, leaving) = (d.dot(facet), w.dot(facet));
    // A reflection leaves with the opposite sign of its arrival's, a refraction the same.
    let wrong = if crosses {
        leaving * arrival <= 0.0
    } else {
        leaving * arrival >= 0.0
    };
    if wrong && leaving != 0.0 {
        w - 2.0 * leaving * facet
    } else {
        w
    }
}

/// Scattering at a dielectric interface with (macro) normal `n` facing the incoming direction
/// `d`, relative index `eta_rel = n_incident / n_transmitted`: the new direction and whether it
/// crossed. Smooth: Fresnel's choice. Rough: the random walk on the microsurface, or single
/// scattering whose masking `G1` is taken from `weight` into `mf_loss`. None: the energy left
/// on the microsurface (a walk over its step limit, or a single-scattering direction on the
/// wrong side), which the caller counts.
pub(crate) fn scatter(
    d: DVec3,
    n: DVec3,
    eta_rel: f64,
    optics: &Optics,
    u: &mut impl FnMut() -> f64,
    weight: &mut [f64; 3],
    mf_loss: &mut [f64; 3],
) -> Option<(DVec3, bool)> {
    let rough = optics.alpha > 0.0;
    if rough && optics.multiple_scattering {
        // The random walk on the microsurface (Heitz et al. 2016) in a frame around n.
        let (t1, t2) = tangent_frame(n);
        let wi_l = DVec3::new(-d.dot(t1), -d.dot(t2), -d.dot(n));
        let (w, upper) = microsurface::walk(wi_l, optics.alpha, 1.0 / eta_rel, &mut *u)?;
        return Some((w.x * t1 + w.y * t2 + w.z * n, !upper));
    }
    let m = if rough {
        sample_visible_normal_about(-d, n, optics.alpha, u(), u())
    } else {
        n
    };
    let cos_i = (-d.dot(m)).clamp(0.0, 1.0);
    // fresnel_dielectric takes the index of the far side over the near side.
    let f = fresnel_dielectric(cos_i, 1.0 / eta_rel);
    let refracted = if u() < f {
        None
    } else {
        refract(d, m, eta_rel)
    };
    let (new_d, crosses) = match refracted {
        Some(t) => (t, true),
        None => (reflect(d, m), false),
    };
    if rough {
        // A reflection must stay on the incident side of the macro surface, a refraction
        // cross it; then the way out is masked.
        let side = new_d.dot(n);
        if (crosses && side >= 0.0) || (!crosses && side <= 0.0) {
            return None;
        }
        let g1 = ggx_g1(new_d, n, optics.alpha);
        for c in 0..3 {
            mf_loss[c] += weight[c] * (1.0 - g1);
            weight[c] *= g1;
        }
    }
    Some((new_d, crosses))
}

/// What [`splat_walk`] or [`crate::split::split_scatter`] did with the path.
pub(crate) enum Walked {
    /// Its sampled exit was already counted by the sink (splatting), or nothing of it goes
    /// on (splitting: every copy left or stayed on the microsurface).
    Splatted,
    /// It goes on (or leaves to be binned) as [`scatter`] would say.
    On(Option<(DVec3, bool)>),
}

/// The microsurface walk at a rough outer interface on the convex hull, every facet of which
/// hands its expected exits into the air to `sink` (next-event estimation); the walk's own
/// exit into the air is then already counted. `inside`: whether the path arrives from the
/// material (then the air is below the local frame's surface, and its exits are
/// transmissions).
#[allow(clippy::too_many_arguments)]
fn splat_walk(
    d: DVec3,
    n: DVec3,
    eta_rel: f64,
    inside: bool,
    optics: &Optics,
    u: &mut impl FnMut() -> f64,
    weight: &[f64; 3],
    length: f64,
    sink: &mut impl ExitSink,
) -> Walked {
    let (t1, t2) = tangent_frame(n);
    let wi_l = DVec3::new(-d.dot(t1), -d.dot(t2), -d.dot(n));
    let air_upper = !inside;
    let eta = 1.0 / eta_rel;
    let probe = microsurface::Vertex::new(wi_l, optics.alpha, eta, -1.0, air_upper, false);
    if !sink.takes(&probe) {
        let mut mf_loss = [0.0; 3];
        let mut w = *weight;
        return Walked::On(scatter(d, n, eta_rel, optics, u, &mut w, &mut mf_loss));
    }
    let frame = [t1, t2, n];
    let exit = microsurface::walk_nee(wi_l, optics.alpha, eta, air_upper, &mut *u, |v, jitter| {
        sink.splat(&Lobe {
            vertex: *v,
            frame,
            weight: *weight,
            length,
            jitter,
        })
    });
    match exit {
        None => Walked::On(None),
        Some((_, upper)) if upper == air_upper => Walked::Splatted,
        Some((w, upper)) => Walked::On(Some((w.x * t1 + w.y * t2 + w.z * n, !upper))),
    }
}

/// Periods a ray may cross on the scale profile before the walk gives up (grazing rays).
const MAX_SCALE_PERIODS: i64 = 100_000;
/// Facet events on the scale profile before the walk gives up.
const MAX_SCALE_EVENTS: u32 = 64;

/// Wool's cuticle scales, walked explicitly. Along the axis the outer surface is a sawtooth
/// (period 1, the scale length; the lateral scale of the fiber does not enter): faces whose
/// outward normal is tilted by `tau` towards +z, from height 0 down to `-tan(tau)`, then a
/// riser (outward normal -z) back up to 0. A path meeting the outer boundary starts at a
/// uniformly random point of a period (parallel rays cross a line above the profile
/// uniformly), is traced against the profile in the (z, n) plane, scatters at every facet it
/// meets ([`scatter`], rough facets included), and leaves when it clears the profile:
/// upwards into the air or downwards into the fiber. This is exact for a sawtooth small
/// against the fiber's curvature and conserves energy (nothing is masked away); the profile's
/// mean normal is the plain one, so the scales cannot pump paths along the axis.
///
/// `n_out`: the plain outward normal (horizontal); `inside`: whether the path arrives from
/// within the fiber; `extraordinary`: its polarisation in a birefringent fiber. Returns the new direction and whether it crossed the surface.
#[allow(clippy::too_many_arguments)]
fn scales_walk(
    d: DVec3,
    n_out: DVec3,
    inside: bool,
    extraordinary: bool,
    optics: &Optics,
    u: &mut impl FnMut() -> f64,
    weight: &mut [f64; 3],
    mf_loss: &mut [f64; 3],
) -> Option<(DVec3, bool)> {
    // Work with |tau| and mirror z for a negative tilt.
    let s = optics.tilt.signum();
    let (sin_t, cos_t) = optics.tilt.abs().sin_cos();
    let tan_t = sin_t / cos_t;
    let zhat = DVec3::new(0.0, 0.0, s);
    let face = sin_t * zhat + cos_t * n_out;
    let riser = -zhat;
    // Profile coordinates: along the axis (mirrored) and along the plain normal.
    let uv = |w: DVec3| (w.dot(zhat), w.dot(n_out));
    let mut above = !inside;
    let mut p = (u(), if above { 0.0 } else { -tan_t });
    let mut d = d;
    let mut last: Option<(bool, i64)> = None;
    for _ in 0..MAX_SCALE_EVENTS {
        let (wu, wv) = uv(d);
        let Some((t, is_face, k)) = profile_hit(p, (wu, wv), tan_t, last) else {
            // Cleared the profile: it must be heading away from it.
            return if (above && wv > 0.0) || (!above && wv < 0.0) {
                Some((d, above == inside))
            } else {
                None
            };
        };
        p = (p.0 + t * wu, p.1 + t * wv);
        last = Some((is_face, k));
        let m_air = if is_face { face } else { riser };
        let (n, eta_rel) = if above {
            (m_air, 1.0 / optics.material_index(extraordinary, d, true))
        } else {
            (-m_air, optics.material_index(extraordinary, d, false))
        };
        let (nd, crosses) = scatter(d, n, eta_rel, optics, u, weight, mf_loss)?;
        d = nd;
        if crosses {
            above = !above;
        }
    }
    None
}

/// The first crossing of the ray `p + t w` (profile coordinates) with the sawtooth of depth
/// `tan_t`, other than the facet `last` just left: `(t, is_face, period)`.
fn profile_hit(
    p: (f64, f64),
    w: (f64, f64),
    tan_t: f64,
    last: Option<(bool, i64)>,
) -> Option<(f64, bool, i64)> {
    let (wu, wv) = w;
    // The stretch of the ray inside the band -tan_t <= v <= 0.
    let (t_lo, t_hi) = if wv.abs() < 1e-300 {
        if p.1 < -tan_t || p.1 > 0.0 {
            return None;
        }
        (0.0, f64::INFINITY)
    } else {
        let (a, b) = ((0.0 - p.1) / wv, (-tan_t - p.1) / wv);
        (a.min(b).max(0.0), a.max(b))
    };
    if t_hi <= 0.0 {
        return None;
    }
    let u_lo = p.0 + t_lo * wu;
    let step: i64 = if wu >= 0.0 { 1 } else { -1 };
    let mut k = u_lo.floor() as i64;
    let u_hi = if t_hi.is_finite() {
        p.0 + t_hi * wu
    } else {
        u_lo + step as f64 * MAX_SCALE_PERIODS as f64
    };
    let k_end = u_hi.floor() as i64;
    let eps = 1e-12;
    for _ in 0..MAX_SCALE_PERIODS {
        let mut best: Option<(f64, bool, i64)> = None;
        let mut take = |t: f64, is_face: bool, kk: i64| {
            if t > eps && last != Some((is_face, kk)) && best.is_none_or(|b| t < b.0) {
                best = Some((t, is_face, kk));
            }
        };
        // Face k: v = -(u - k) tan_t for u in [k, k + 1].
        let den = wv + wu * tan_t;
        if den.abs() > 1e-300 {
            let t = (-(p.0 - k as f64) * tan_t - p.1) / den;
            let uh = p.0 + t * wu;
            if uh >= k as f64 && uh <= (k + 1) as f64 {
                take(t, true, k);
            }
        }
        // Risers at u = k and u = k + 1 (riser j joins face j - 1's foot to face j's top).
        if wu.abs() > 1e-300 {
            for j in [k, k + 1] {
                let t = (j as f64 - p.0) / wu;
                let vh = p.1 + t * wv;
                if (-tan_t..=0.0).contains(&vh) {
                    take(t, false, j);
                }
            }
        }
        if best.is_some() {
            return best;
        }
        if k == k_end {
            return None;
        }
        k += step;
    }
    None
}

/// Beer-Lambert over a 3D length `l` (clear channels skip the exponential).
#[inline]
fn attenuate(weight: &mut [f64; 3], sigma_a: &[f64; 3], l: f64) {
    for c in 0..3 {
        if sigma_a[c] > 0.0 {
            weight[c] *= (-sigma_a[c] * l).exp();
        }
    }
}

/// Russian roulette by the optics' rule ([`Roulette`]): false when the path ends here.
#[inline]
fn roulette(optics: &Optics, weight: &mut [f64; 3], u: &mut impl FnMut() -> f64) -> bool {
    let Some((w, threshold)) = optics.roulette.measure(weight) else {
        return true;
    };
    if w >= threshold {
        return true;
    }
    let q = w / threshold;
    if u() >= q {
        return false;
    }
    for c in 0..3 {
        weight[c] /= q;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cross_section::shapes;
    use rand::{RngExt, SeedableRng};

    fn circle() -> CrossSection {
        CrossSection::new(shapes::circle(20.0, 1024), vec![]).unwrap()
    }

    /// Exact smooth-cylinder energies of R and TT at incidence t_i (Bravais' law, Fresnel,
    /// Beer-Lambert), integrated over the offset h by the midpoint rule.
    fn exact_r_tt(t_i: f64, eta: f64, sigma: f64, radius: f64) -> (f64, f64) {
        let (r, tt, _) = exact_lobes(t_i, eta, sigma, radius);
        (r, tt)
    }

    /// R, TT and TRT: per offset `F`, `(1 - F)^2 T` and `(1 - F)^2 F T^2` (the internal
    /// Fresnel factor equals the external one on a circle), integrated over h.
    fn exact_lobes(t_i: f64, eta: f64, sigma: f64, radius: f64) -> (f64, f64, f64) {
        let n = 20000;
        let (st, ct) = (t_i.sin(), t_i.cos());
        let eta_p = (eta * eta - ct * ct).sqrt() / st;
        let sin_tt = (1.0 - ct * ct / (eta * eta)).sqrt();
        let (mut r, mut tt, mut trt) = (0.0, 0.0, 0.0);
        for k in 0..n {
            let x = -1.0 + (2.0 * k as f64 + 1.0) / n as f64; // h / R
            let g = x.asin();
            let f = fresnel_dielectric(st * g.cos(), eta);
            let gt = (x / eta_p).asin();
            let len = 2.0 * radius * gt.cos() / sin_tt;
            let t = (-sigma * len).exp();
            r += f / n as f64;
            tt += (1.0 - f) * (1.0 - f) * t / n as f64;
            trt += (1.0 - f) * (1.0 - f) * f * t * t / n as f64;
        }
        (r, tt, trt)
    }

    #[test]
    fn nearly_smooth_microfacets_tend_to_the_smooth_result() {
        let cs = circle();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(8);
        let t = 60f64.to_radians();
        let wi = DVec3::new(t.sin(), 0.0, t.cos());
        let optics = Optics {
            alpha: 1e-4,
            ..Optics::smooth(1.55, [0.0; 3])
        };
        let n = 40_000;
        let (mut r, mut loss) = (0.0, 0.0);
        for k in 0..n {
            let h = 10.0 * (-1.0 + (2.0 * k as f64 + 1.0) / n as f64);
            let (end, l) = trace(&cs, &optics, wi, h, || rng.random());
            loss += l[0] / n as f64;
            if let PathEnd::Exit {
                weight,
                internal: 0,
                ..
            } = end
            {
                r += weight[0] / n as f64;
            }
        }
        let (er, _) = exact_r_tt(t, 1.55, 0.0, 10.0);
        assert!(
            (r - er).abs() < 5e-3 && loss < 1e-3,
            "R {r} vs exact {er}, microfacet loss {loss}"
        );
    }

    #[test]
    fn smooth_circle_matches_the_exact_solution_lobe_by_lobe() {
        // An exact circle; sigma_a 0, s, 2s: the doubling shows Beer-Lambert lobe by lobe.
        let cs = CrossSection::circle(20.0).unwrap();
        let optics = Optics {
            roulette: Roulette::Off,
            ..Optics::smooth(1.55, [0.0, 0.03, 0.06])
        };
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        for t_deg in [30.0f64, 60.0, 90.0] {
            let t = t_deg.to_radians();
            let wi = DVec3::new(t.sin(), 0.0, t.cos());
            let n = 40_000;
            let (mut r, mut tt, mut trt, mut total, mut lost) = (0.0, [0.0; 3], [0.0; 3], 0.0, 0.0);
            for k in 0..n {
                let h = 10.0 * (-1.0 + (2.0 * k as f64 + 1.0) / n as f64);
                match trace(&cs, &optics, wi, h, || rng.random()).0 {
                    PathEnd::Exit {
                        wo,
                        weight,
                        internal,
                        length,
                    } => {
                        // All light leaves on the specular cone t_o = pi - t_i.
                        assert!((wo.z + wi.z).abs() < 1e-9, "off the cone: {wo:?}");
                        // Beer-Lambert is the path's only dependence on sigma_a (roulette
                        // off): the clear channel's weight times exp(-sigma L), exactly.
                        for c in 1..3 {
                            let w = weight[0] * (-optics.sigma_a[c] * length).exp();
                            assert!((weight[c] - w).abs() <= 1e-12 * w.max(1e-300));
                        }
                        assert_eq!(internal == 0, length == 0.0);
                        total += weight[0];
                        if internal == 0 {
                            r += weight[0] / n as f64;
                        }
                        for c in 0..3 {
                            if internal == 1 {
                                tt[c] += weight[c] / n as f64;
                            }
                            if internal == 2 {
                                trt[c] += weight[c] / n as f64;
                            }
                        }
                    }
                    PathEnd::Lost { weight } => lost += weight[0],
                    PathEnd::Missed => panic!("an offset inside the circle missed it"),
                    PathEnd::MicrofacetLost { .. } => {
                        panic!("a smooth fiber has no microfacet loss")
                    }
                    PathEnd::Absorbed => panic!("roulette is off"),
                    PathEnd::Splatted => panic!("plain tracing splats nothing"),
                }
            }
            // White furnace in the unabsorbed channel: everything leaves or is counted lost.
            assert!(((total + lost) / n as f64 - 1.0).abs() < 1e-12);
            let (er, _, _) = exact_lobes(t, 1.55, 0.0, 10.0);
            // Tolerance: Monte Carlo noise (R about 1.5e-3, TT about 2.5e-3, TRT about 1e-3).
            assert!((r - er).abs() < 5e-3, "t_i {t_deg}: R {r} vs exact {er}");
            for c in 0..3 {
                let (_, ett, etrt) = exact_lobes(t, 1.55, optics.sigma_a[c], 10.0);
                assert!(
                    (tt[c] - ett).abs() < 6e-3,
                    "t_i {t_deg}, channel {c}: TT {} vs exact {ett}",
                    tt[c]
                );
                assert!(
                    (trt[c] - etrt).abs() < 3e-3,
                    "t_i {t_deg}, channel {c}: TRT {} vs exact {etrt}",
                    trt[c]
                );
            }
        }
    }

    #[test]
    fn scales_tilt_the_reflection_as_their_faces_do() {
        // At t_i = 90 degrees an incoming ray meets no riser: an R path reflects off a face tilted by
        // tau, so its exit has w_z = cos(gamma) sin(2 tau), gamma the angle of incidence in the
        // cross-section (h = R sin gamma), and the lobe moves towards +z.
        let cs = CrossSection::circle(20.0).unwrap();
        let tau = 3.5f64.to_radians();
        let optics = Optics {
            tilt: tau,
            ..Optics::smooth(1.55, [0.0; 3])
        };
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(4);
        let wi = DVec3::new(1.0, 0.0, 0.0);
        let (mut r, mut face, mut total, n) = (0, 0, 0.0, 20_000);
        for k in 0..n {
            let h = 10.0 * (-1.0 + (2.0 * k as f64 + 1.0) / n as f64);
            let (end, loss) = trace(&cs, &optics, wi, h, || rng.random());
            assert_eq!(loss, [0.0; 3]);
            if let PathEnd::Exit {
                wo,
                weight,
                internal,
                ..
            } = end
            {
                total += weight[0];
                if internal == 0 {
                    // One face reflection, unless the reflected ray meets the next riser (a
                    // reflection close to the riser's foot) or the path passes through the
                    // scale and out again.
                    let cos_g = (1.0 - (h / 10.0) * (h / 10.0)).sqrt();
                    if (wo.z - cos_g * (2.0 * tau).sin()).abs() < 1e-9 {
                        face += 1;
                    }
                    r += 1;
                }
            }
        }
        assert!(
            r > 500 && (total / n as f64 - 1.0).abs() < 1e-3,
            "{r} R paths, {total}"
        );
        assert!(
            face as f64 > 0.97 * r as f64,
            "{face} of {r} R paths off one face"
        );
    }

    #[test]
    fn birefringent_paths_stay_on_the_cone_and_keep_their_energy() {
        // k_z is kept at every interface of an extruded fiber, for both polarisations: every
        // exit lies on the specular cone. The extraordinary index follows the direction.
        let cs = CrossSection::circle(15.0).unwrap();
        let optics = Optics {
            birefringence: Some((1.725, 1.537)),
            roulette: Roulette::Off,
            ..Optics::smooth(1.6, [0.0; 3])
        };
        let o = Optics { eta: 0.0, ..optics };
        assert_eq!(o.material_index(false, DVec3::X, false), 1.537);
        assert!((o.material_index(true, DVec3::X, false) - 1.725).abs() < 1e-12);
        assert!((o.material_index(true, DVec3::Z, false) - 1.537).abs() < 1e-12);
        // Entering at t_i = 60: the refracted index is the extraordinary index of the
        // refracted direction, whose axial component is cos(t_i) / n.
        let dz = 60f64.to_radians().cos();
        let n = o.material_index(true, DVec3::new(0.0, 0.0, dz), true);
        let inside = DVec3::new((1.0 - (dz / n).powi(2)).sqrt(), 0.0, dz / n);
        assert!((o.material_index(true, inside, false) - n).abs() < 1e-12);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(6);
        for t_deg in [20.0f64, 60.0, 90.0] {
            let t = t_deg.to_radians();
            let wi = DVec3::new(t.sin(), 0.0, t.cos());
            let (mut total, mut lost, n) = (0.0, 0.0, 20_000);
            for k in 0..n {
                let h = 7.5 * (-1.0 + (2.0 * k as f64 + 1.0) / n as f64);
                match trace(&cs, &optics, wi, h, || rng.random()).0 {
                    PathEnd::Exit { wo, weight, .. } => {
                        assert!((wo.z + wi.z).abs() < 1e-9, "off the cone: {wo:?}");
                        total += weight[0];
                    }
                    PathEnd::Lost { weight } => lost += weight[0],
                    other => panic!("{other:?}"),
                }
            }
            assert!(((total + lost) / n as f64 - 1.0).abs() < 1e-12);
        }
    }
}
