//! The path tracer: unidirectional, with next-event estimation and multiple importance
//! sampling, Russian roulette, and the far-field coupling of a fiber BCSDF to a ray.
//!
//! # Coupling a far-field BCSDF to a ray
//!
//! filum's `f(wi, wo)` [1/sr] is the power a fiber scatters into `wo` per steradian per unit
//! power it *intercepts* from a beam from `wi` (docs/conventions.md). A fiber element of
//! length `dl` seen from `w = (t, p)` in its frame has projected area `A(w) dl` with
//! `A(w) = D_proj(p) sin t`. Under incident radiance `L_i`, the element intercepts
//! `dl integral L_i(wi) A(wi) dwi` and sends into `wo` the intensity
//! `dI(wo) = dl integral f(wi, wo) L_i(wi) A(wi) dwi`; seen from `wo` it covers `A(wo) dl`, so
//! its radiance is
//!
//! `L_o(wo) = integral f(wi, wo) L_i(wi) A(wi) / A(wo) dwi`
//!         ` = integral f(wo, wi) L_i(wi) dwi`   (reciprocity, `f(wi, wo) A(wi) = f(wo, wi) A(wo)`).
//!
//! The second form is what the renderer integrates: the BCSDF is called with the *viewer's*
//! direction first, `eval(wo, wi)`, and its own sampler draws the light direction,
//! `sample(wo, u)`, so every representation is importance-sampled the way it was built. The
//! projected-width factors cancel; a lossless fiber (`integral f(wo, wi) dwi = 1`) in a white
//! furnace shows radiance exactly 1 (the furnace tests).
//!
//! The geometry is a round proxy of diameter `D max_p w(p)`, `w(p) = D_proj(p) / D` the
//! BCSDF's projected width, so it contains the real outline from every side. A ray that
//! meets the proxy from azimuth `p_o` meets the real fiber with probability
//! `w(p_o) / max w`, and otherwise passes (stochastic transparency, an unbiased estimate of
//! the coverage); a shadow ray is attenuated by `1 - w(p) / max w` at each proxy it crosses.
//! For a circular fiber the proxy is the fiber and both are exact.
//!
//! After scattering, the path leaves from the fiber's axis (the far-field model has no
//! position across the width) and ignores its own fiber within two segments of that point;
//! rays never see a capsule they start inside.
//!
//! # Estimators
//!
//! `Strategy::Uniform` samples `wi` uniformly on the sphere (the paper's baseline);
//! `Strategy::Bcsdf` uses the representation's `sample`. With MIS on, each scattering event
//! also samples one light (chosen uniformly) and both estimates are weighted by the power
//! heuristic (Veach 1997); with MIS off, emitters are found only by the sampled directions.
//! Both estimate the same integral. After three bounces paths continue with probability
//! `min(0.95, max_c beta_c)` (Russian roulette, unbiased).
//!
//! Shadow rays are most of a bounce's cost in a cloth, and two more roulettes keep them
//! cheap, both unbiased: a light sample whose weighted BCSDF value is below `F_SHADOW`
//! traces its ray with probability `value / F_SHADOW` (a mixture's tails are never exactly 0,
//! a table's empty cells are), and a ray whose transmittance has fallen below `SHADOW_RR`
//! plays for each further crossing. Emitters are opaque to other lights' samples, as they
//! are to rays.

use crate::light::{uniform_sphere, Light};
use crate::scene::Scene;
use filum_core::{Bcsdf, Dir, Frame};
use glam::DVec3;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How the next direction of a path is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// Uniform directions on the sphere, the BCSDF only evaluated.
    Uniform,
    /// The BCSDF's own importance sampling.
    Bcsdf,
}

/// Settings of the estimator.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Direction sampling.
    pub strategy: Strategy,
    /// Next-event estimation combined by MIS (power heuristic).
    pub mis: bool,
    /// Most scattering events on a path.
    pub max_depth: u32,
}

const RR_DEPTH: u32 = 3;
/// Below this transmittance a shadow ray plays Russian roulette at each further crossing.
const SHADOW_RR: f64 = 0.1;
/// A light sample whose BCSDF value times MIS weight is below this (per steradian: a tenth
/// of a lossless fiber that scatters uniformly, `1 / 4 pi`) traces its shadow ray with
/// probability `value / F_SHADOW` and is weighted by its inverse (Russian roulette, unbiased).
const F_SHADOW: f64 = 0.1 / (4.0 * PI);
/// Neighbouring segments of its own fiber that a ray leaving a fiber ignores.
const OWN_FIBER_SKIP: u32 = 2;

/// Counters of one worker.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    /// Rays traced (camera, bounce, shadow and pass-through).
    pub rays: u64,
    /// Scattering events shaded (each one light sample and one BCSDF sample).
    pub bounces: u64,
}

/// The key of the segment a ray leaves from ([`crate::geometry::Segment::key`]).
type Origin = u32;

fn skips(from: Option<Origin>) -> impl Fn(u32) -> bool {
    move |k| from.is_some_and(|o| k.abs_diff(o) <= OWN_FIBER_SKIP)
}

fn rgb(c: filum_core::Rgb) -> DVec3 {
    DVec3::new(c.0[0] as f64, c.0[1] as f64, c.0[2] as f64)
}

fn power(a: f64, b: f64) -> f64 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// The closest area light along a ray, within `t_max`.
fn hit_area_light(lights: &[Light], o: DVec3, d: DVec3, t_max: f64) -> Option<(usize, f64, DVec3)> {
    let mut best: Option<(usize, f64, DVec3)> = None;
    for (k, l) in lights.iter().enumerate() {
        if let Some((t, le)) = l.intersect(o, d) {
            if t < t_max && best.is_none_or(|b| t < b.1) {
                best = Some((k, t, rgb(le)));
            }
        }
    }
    best
}

/// Fraction of light that reaches `o + dist d` from `o` through the fibers' proxies: the
/// product of `1 - w(p) / max w` over every fiber crossed (order does not matter, so one
/// traversal visits them all and stops at the first opaque one; below [`SHADOW_RR`] Russian
/// roulette decides whether it goes on, unbiased). A fiber crossed where two
/// of its pieces overlap (at a joint) counts once: hits within two pieces of one already
/// counted are skipped, as are the pieces next to the ray's origin.
fn transmittance(
    scene: &Scene,
    o: DVec3,
    d: DVec3,
    dist: f64,
    from: Origin,
    rng: &mut impl Rng,
    c: &mut Counters,
) -> f64 {
    c.rays += 1;
    let t_max = if dist.is_finite() {
        (dist * (1.0 - 1e-6)) as f32
    } else {
        f32::INFINITY
    };
    let mut tr = 1.0;
    let mut seen = [from; 16];
    let mut n_seen = 1usize;
    scene
        .bvh
        .any_hits(o.as_vec3(), d.as_vec3(), 0.0, t_max, |h| {
            let s = scene.segment(h.segment);
            if seen[..n_seen]
                .iter()
                .any(|&k| k.abs_diff(s.key) <= OWN_FIBER_SKIP)
                || inside_own_tube(scene, s, o + d * h.t as f64)
            {
                return true;
            }
            let m = &scene.materials[s.material as usize];
            let keep = if m.round {
                // The proxy is the fiber: opaque, no frame needed.
                1.0
            } else {
                let b = m.bcsdf.bcsdf();
                let wl = Dir::from_vec(s.frame(h.v).to_local(-d));
                (b.projected_width(wl.phi) / b.max_projected_width()).min(1.0)
            };
            tr *= 1.0 - keep;
            if tr > 0.0 && tr < SHADOW_RR {
                // Russian roulette on what is left: go on with probability tr / SHADOW_RR,
                // carrying SHADOW_RR, so the expectation stays tr and a shadow ray deep in a
                // yarn ends after a few crossings instead of visiting every fiber to the light.
                tr = if rng.random::<f64>() * SHADOW_RR < tr {
                    SHADOW_RR
                } else {
                    0.0
                };
            }
            if n_seen < seen.len() {
                seen[n_seen] = s.key;
                n_seen += 1;
            }
            tr > 0.0
        });
    tr
}

/// Whether a point where a ray enters segment `s` lies inside one of the neighbouring pieces
/// of the same fiber: then it is inside the fiber's tube, not on its surface, and only a ray
/// that left this fiber along its axis can get there.
fn inside_own_tube(scene: &Scene, s: &crate::geometry::Segment, p: DVec3) -> bool {
    let p = p.as_vec3();
    [s.key.wrapping_sub(1), s.key + 1].into_iter().any(|k| {
        scene
            .bvh
            .by_key(k)
            .is_some_and(|n| n.fiber == s.fiber && n.capsule().contains(p))
    })
}

/// Radiance arriving at the camera along the unit ray `(o, d)`.
pub fn radiance(
    scene: &Scene,
    mut o: DVec3,
    mut d: DVec3,
    set: &Settings,
    rng: &mut impl Rng,
    c: &mut Counters,
) -> DVec3 {
    let mut l = DVec3::ZERO;
    let mut beta = DVec3::ONE;
    let mut from: Option<Origin> = None;
    // Density of the last sampled direction and where it was sampled (for MIS on emitters).
    let mut last: Option<(f64, DVec3)> = None;
    let mut bounces = 0u32;
    let n_lights = scene.lights.len() as f64;
    loop {
        c.rays += 1;
        let hit = scene
            .bvh
            .intersect(o.as_vec3(), d.as_vec3(), 0.0, f32::INFINITY, skips(from));
        let t_hit = hit.map_or(f64::INFINITY, |h| h.t as f64);
        // An emitter before any fiber.
        let emitted = match hit_area_light(&scene.lights, o, d, t_hit) {
            Some((k, _, le)) => Some((k, le)),
            None if hit.is_none() => scene
                .environment
                .map(|k| (k, rgb(scene.lights[k].environment(d)))),
            None => None,
        };
        if let Some((k, le)) = emitted {
            let w = match last {
                Some((pdf_b, p)) if set.mis => power(pdf_b, scene.lights[k].pdf(p, d) / n_lights),
                _ => 1.0,
            };
            l += beta * le * w;
            return l;
        }
        let Some(h) = hit else {
            return l;
        };
        let s = *scene.segment(h.segment);
        if from.is_some() && inside_own_tube(scene, &s, o + d * h.t as f64) {
            // Still inside the fiber it left (a grazing ray along its axis): not a hit.
            o += d * h.t as f64;
            from = Some(s.key);
            continue;
        }
        let material = &scene.materials[s.material as usize];
        let frame = s.frame(h.v);
        let wo = Dir::from_vec(frame.to_local(-d));
        let keep = if material.round {
            1.0
        } else {
            let b = material.bcsdf.bcsdf();
            b.projected_width(wo.phi) / b.max_projected_width()
        };
        if keep < 1.0 && rng.random::<f64>() >= keep {
            // Through the proxy beside the real outline: the ray goes on unchanged.
            o += d * h.t as f64;
            from = Some(s.key);
            continue;
        }
        bounces += 1;
        if bounces > set.max_depth {
            return l;
        }
        c.bounces += 1;
        let p = s.axis_point(h.v);
        let here: Origin = s.key;
        // A dyed material shades with its family's BCSDF at this point's DoS.
        let dyed = material.dyed_at(p);
        let b: &dyn Bcsdf = match &dyed {
            Some(d) => d,
            None => material.bcsdf.bcsdf(),
        };
        if set.mis && !scene.lights.is_empty() {
            l += beta * light_sample(scene, b, &frame, wo, p, here, set, rng, c);
        }
        let Some((wi, weight, pdf)) = sample_direction(b, wo, set.strategy, rng) else {
            return l;
        };
        beta *= weight;
        if beta.max_element() <= 0.0 || !beta.is_finite() {
            return l;
        }
        if bounces >= RR_DEPTH {
            let q = beta.max_element().min(0.95);
            if rng.random::<f64>() >= q {
                return l;
            }
            beta /= q;
        }
        d = frame.to_world(wi).normalize();
        o = p;
        from = Some(here);
        last = Some((pdf, p));
    }
}

/// One light sample at fiber point `p` (segment `here`, local `frame`, viewer direction `wo`)
/// with its MIS weight: its contribution to the radiance before the path's throughput.
#[allow(clippy::too_many_arguments)]
fn light_sample(
    scene: &Scene,
    b: &dyn Bcsdf,
    frame: &Frame,
    wo: Dir,
    p: DVec3,
    here: Origin,
    set: &Settings,
    rng: &mut impl Rng,
    c: &mut Counters,
) -> DVec3 {
    let n_lights = scene.lights.len() as f64;
    let k = ((rng.random::<f64>() * n_lights) as usize).min(scene.lights.len() - 1);
    if let Some(ls) = scene.lights[k].sample(p, [rng.random(), rng.random()]) {
        let wl = Dir::from_vec(frame.to_local(ls.wi));
        let (f, pdf_b) = match set.strategy {
            Strategy::Uniform => (b.eval(wo, wl), 1.0 / (4.0 * PI)),
            Strategy::Bcsdf => b.eval_pdf(wo, wl),
        };
        let f = rgb(f);
        let pl = ls.pdf / n_lights;
        let w = if pl > 0.0 { power(pl, pdf_b) } else { 0.0 };
        // Russian roulette before the shadow ray, on the weighted value of the BCSDF:
        // f is per steradian of a normalised scatterer, so F_SHADOW is a fixed
        // fraction of a lossless uniform one. A smooth representation is never exactly
        // 0 (a mixture's tails), and without this every light sample in its tails
        // would pay a shadow ray through the cloth for almost nothing.
        let q = (f.max_element() * w / F_SHADOW).min(1.0);
        // Another emitter in front of the sampled one hides it (the environment
        // behind a sphere light, say): emitters are opaque, as a ray that hits one
        // ends there.
        let hidden = || {
            hit_area_light(&scene.lights, p, ls.wi, ls.dist * (1.0 - 1e-9))
                .is_some_and(|(j, _, _)| j != k)
        };
        if q > 0.0 && (q >= 1.0 || rng.random::<f64>() < q) && !hidden() {
            let tr = transmittance(scene, p, ls.wi, ls.dist, here, rng, c);
            if tr > 0.0 {
                return f * rgb(ls.radiance) * (tr * w / (pl * q));
            }
        }
    }
    DVec3::ZERO
}

/// The next direction from a fiber, sampled by `strategy`: the direction, the throughput
/// weight `f / pdf` per channel, and its density; `None` where the BCSDF has none.
fn sample_direction(
    b: &dyn Bcsdf,
    wo: Dir,
    strategy: Strategy,
    rng: &mut impl Rng,
) -> Option<(DVec3, DVec3, f64)> {
    match strategy {
        Strategy::Uniform => {
            let v = uniform_sphere([rng.random(), rng.random()]);
            let w = Dir::from_vec(v);
            Some((v, rgb(b.eval(wo, w)) * (4.0 * PI), 1.0 / (4.0 * PI)))
        }
        Strategy::Bcsdf => b
            .sample(wo, [rng.random(), rng.random(), rng.random()])
            .ok()
            .map(|smp| (smp.wo.to_vec(), rgb(smp.weight), smp.pdf)),
    }
}
