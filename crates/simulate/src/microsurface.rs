//! Multiple scattering on a rough dielectric interface: the random walk on a Smith
//! microsurface of Heitz, Hanika, d'Eon and Dachsbacher 2016 ("Multiple-scattering microfacet
//! BSDFs with the Smith model"), for GGX slopes and uniformly distributed heights.
//!
//! The macro surface is the plane z = 0 of a local frame whose +z faces the side the light
//! comes from ("upper"). A ray enters the microsurface from above; at each step the height of
//! its next intersection is sampled from Smith's masking (`G1(w, h) = C1(h)^Lambda(w)`), the
//! walk leaves when no intersection is found, and at an intersection a visible microfacet
//! normal is sampled and Fresnel chooses reflection or refraction about it. Every step keeps
//! the weight (a dielectric absorbs nothing), so the walk conserves energy exactly: the only
//! energy not returned is that of walks still on the surface after `MAX_ORDER` steps, counted
//! by the caller as `microfacet_loss`. The first step is the single-scattering model; the
//! rest is what single scattering loses.
//!
//! Heights: uniform on [-1, 1] (`C1(h) = (h + 1) / 2`), the choice of the paper, which makes
//! the BSDF independent of the height distribution.
//!
//! [`walk`] takes one walk; [`walk_many`] several independent ones from the same arrival (the
//! copies of exit splitting, `crate::split`), through their first facet side by side, which is
//! faster and gives each walk exactly as [`walk`] would; [`walk_nee`] adds next-event estimates.

use crate::interface::sample_visible_normal;
use crate::interface::{fresnel_dielectric, ggx_d, ggx_lambda as lambda};
use glam::DVec3;

/// Steps after which a walk is abandoned (its energy counted as lost).
pub const MAX_ORDER: u32 = 64;

/// The next intersection of a ray travelling along `w` (upper side) from the height whose
/// `ln C1` is `lc`: `ln C1` of the new height, or None when the ray leaves. Smith's masking at
/// height h is `G1(w, h) = C1(h)^Lambda(w)`: a rising ray escapes when `u > 1 - G1`, i.e.
/// `ln(1 - u) < Lambda lc`; otherwise, and always for a falling ray, the next height solves
/// `(C1(h) / C1(h'))^Lambda = 1 - u`: `lc' = lc - ln(1 - u) / Lambda`. Carrying `ln C1` makes a
/// step cost one logarithm (the direct form costs two powers).
fn next_log_c1(w: DVec3, lc: f64, alpha: f64, u: f64) -> Option<f64> {
    if w.z > 0.9999 {
        return None;
    }
    if w.z < -0.9999 {
        return Some(lc + u.ln());
    }
    if w.z.abs() < 1e-4 {
        return Some(lc);
    }
    let lam = lambda(w, alpha);
    let l = (1.0 - u).ln();
    if w.z > 0.0 && l < lam * lc {
        return None;
    }
    Some((lc - l / lam).min(0.0))
}

/// `ln C1(-h)` from `ln C1(h)`: the same height seen from the other side,
/// `C1(-h) = 1 - C1(h)`.
fn flip_log_c1(lc: f64) -> f64 {
    (-lc.exp_m1()).ln()
}

/// One step of the walk at an intersection: a visible microfacet for the ray travelling
/// along `w` on the `upper` (or lower) side, then Fresnel's choice about it. Returns the new
/// direction and whether it crossed to the other side. `eta`: index below over index above.
fn scatter_on_facet(
    w: DVec3,
    upper: bool,
    alpha: f64,
    eta: f64,
    u: &mut impl FnMut() -> f64,
) -> (DVec3, bool) {
    // `o` points back along the ray, away from the microfacet.
    let o = -w;
    let m = if upper {
        sample_visible_normal(o, alpha, u(), u())
    } else {
        -sample_visible_normal(-o, alpha, u(), u())
    };
    // Index of the far side over the near side for Fresnel.
    let ratio = if upper { eta } else { 1.0 / eta };
    fresnel_choice(o, m, ratio, u())
}

/// Fresnel's choice about the microfacet `m` for a ray arriving from `o` (pointing back along
/// it), `ratio` the index of the far side over the near side: the reflection, or with
/// probability `1 - F` (`uf >= F`) the refraction, and whether it crossed.
#[inline]
fn fresnel_choice(o: DVec3, m: DVec3, ratio: f64, uf: f64) -> (DVec3, bool) {
    let cos = o.dot(m);
    let f = fresnel_dielectric(cos.clamp(0.0, 1.0), ratio);
    if uf >= f {
        // Snell about m: relative index near / far.
        let e = 1.0 / ratio;
        let sin2 = e * e * (1.0 - cos * cos);
        if sin2 < 1.0 {
            let ct = (1.0 - sin2).sqrt();
            return (((e * cos - ct) * m - e * o).normalize(), true);
        }
    }
    (2.0 * cos * m - o, false)
}

/// The outcome of a walk: the direction it leaves along (local frame), and whether it left
/// on the upper side (a reflection) or the lower one (a transmission); None after
/// [`MAX_ORDER`] steps.
pub fn walk(wi: DVec3, alpha: f64, eta: f64, u: impl FnMut() -> f64) -> Option<(DVec3, bool)> {
    walk_inner(
        wi,
        alpha,
        eta,
        u,
        None::<(bool, fn(&Vertex, [f64; 2]))>,
        None,
    )
}

/// The most walks [`walk_many`] takes at once.
pub const MAX_WALKS: usize = 8;

/// `out.len()` (at most [`MAX_WALKS`]) independent walks from the same arrival `wi`, each
/// distributed as [`walk`]'s, into `out`. Why not `walk` in a loop: a walk's first facet is
/// one long chain of dependent square roots and divisions (the visible normal, Fresnel,
/// Snell, the escape), too long for the processor to start the next walk's while it waits,
/// so here each stage of the first facet runs for every walk before the next stage, which
/// lets the walks' chains overlap. Each walk draws its first five uniforms (the first height,
/// the facet's three, the next height) in turn before any stage runs; a walk that meets a
/// second facet then goes on where [`walk`] would, drawing the rest of its uniforms, walk
/// after walk. An arrival within 0.8 degrees of the normal or 0.006 of grazing (off the loop's
/// general case of the first height) is walked one walk after another.
pub fn walk_many(
    wi: DVec3,
    alpha: f64,
    eta: f64,
    u: &mut impl FnMut() -> f64,
    out: &mut [Option<(DVec3, bool)>],
) {
    let m = out.len();
    assert!(m <= MAX_WALKS, "{m} walks at once, at most {MAX_WALKS}");
    let w0 = -wi;
    // The loop's general case for the first height: a falling ray off the thresholds.
    if !(-0.9999..=-1e-4).contains(&w0.z) {
        for o in out.iter_mut() {
            *o = walk(wi, alpha, eta, &mut *u);
        }
        return;
    }
    let mut draws = [[0.0f64; 5]; MAX_WALKS];
    for d in &mut draws[..m] {
        for x in d.iter_mut() {
            *x = u();
        }
    }
    let draws = &draws[..m];
    let mut lc = [0.0f64; MAX_WALKS];
    for (l, d) in lc.iter_mut().zip(draws) {
        // A falling ray always meets a first facet.
        *l = next_log_c1(w0, 0.0, alpha, d[0]).unwrap_or(0.0);
    }
    let mut normals = [DVec3::ZERO; MAX_WALKS];
    for (n, d) in normals.iter_mut().zip(draws) {
        *n = sample_visible_normal(wi, alpha, d[1], d[2]);
    }
    let mut after = [(DVec3::ZERO, false); MAX_WALKS];
    for ((a, n), d) in after.iter_mut().zip(&normals).zip(draws) {
        *a = fresnel_choice(wi, *n, eta, d[3]);
    }
    for k in 0..m {
        let (w1, crossed) = after[k];
        let upper = !crossed;
        let lc1 = if crossed { flip_log_c1(lc[k]) } else { lc[k] };
        let ws = if upper { w1 } else { -w1 };
        out[k] = match next_log_c1(ws, lc1, alpha, draws[k][4]) {
            None => Some((w1, upper)),
            // Stays on the microsurface: the loop goes on from this height check (done again
            // there with the same uniform, which it repeats exactly).
            Some(_) => None,
        };
        lc[k] = lc1;
    }
    for k in 0..m {
        if out[k].is_none() {
            let (w1, crossed) = after[k];
            let resume = Resume {
                w: w1,
                upper: !crossed,
                lc: lc[k],
                u: draws[k][4],
            };
            out[k] = walk_inner(
                wi,
                alpha,
                eta,
                &mut *u,
                None::<(bool, fn(&Vertex, [f64; 2]))>,
                Some(resume),
            );
        }
    }
}

/// A walk after its first facet, where [`walk_inner`]'s loop takes it up: its direction, its
/// side, `ln C1` of its height, and the uniform already drawn for its next height.
struct Resume {
    w: DVec3,
    upper: bool,
    lc: f64,
    u: f64,
}

/// [`walk`] with next-event estimation towards one side (`upper`: the side the light came
/// from): at every intersection, before the facet is sampled, `nee` receives the density of
/// leaving right after that facet onto that side ([`Vertex`]) and two fresh uniforms for
/// evaluating it. The walk itself is sampled as in [`walk`] (two more uniforms per facet), so
/// its exits onto that side are exactly those the sum of the vertices' densities describes:
/// a caller that adds the densities must drop those exits (tested).
pub fn walk_nee(
    wi: DVec3,
    alpha: f64,
    eta: f64,
    upper: bool,
    u: impl FnMut() -> f64,
    nee: impl FnMut(&Vertex, [f64; 2]),
) -> Option<(DVec3, bool)> {
    walk_inner(wi, alpha, eta, u, Some((upper, nee)), None)
}

fn walk_inner(
    wi: DVec3,
    alpha: f64,
    eta: f64,
    mut u: impl FnMut() -> f64,
    mut nee: Option<(bool, impl FnMut(&Vertex, [f64; 2]))>,
    resume: Option<Resume>,
) -> Option<(DVec3, bool)> {
    // `eta`: index below the surface over index above.
    let mut w = -wi;
    // ln C1 of the height, in the frame of the current side; 0: above every microfacet.
    let mut lc = 0.0f64;
    let mut upper = true;
    let mut drawn = None;
    let mut steps = 0..MAX_ORDER;
    if let Some(r) = resume {
        (w, upper, lc, drawn) = (r.w, r.upper, r.lc, Some(r.u));
        steps.next();
    }
    for _ in steps {
        // On the lower side the walk sees the mirrored microsurface: direction -w.
        let ws = if upper { w } else { -w };
        let un = drawn.take().unwrap_or_else(&mut u);
        match next_log_c1(ws, lc, alpha, un) {
            None => return Some((w, upper)),
            Some(x) => lc = x,
        }
        if let Some((side, f)) = nee.as_mut() {
            let v = Vertex::new(
                -ws,
                alpha,
                if upper { eta } else { 1.0 / eta },
                lc,
                upper == *side,
                !upper,
            );
            let jitter = [u(), u()];
            f(&v, jitter);
        }
        let crossed;
        (w, crossed) = scatter_on_facet(w, upper, alpha, eta, &mut u);
        if crossed {
            upper = !upper;
            lc = flip_log_c1(lc);
        }
    }
    None
}

/// The probability that a ray at the height whose `ln C1` is `lc`, travelling along `w` on
/// the upper side, leaves the microsurface: Smith's `G1(w, h) = C1(h)^Lambda(w)`, with the
/// same thresholds as `next_log_c1` so that the two agree exactly.
fn escape_probability(w: DVec3, lc: f64, alpha: f64) -> f64 {
    if w.z > 0.9999 {
        1.0
    } else if w.z < 1e-4 {
        0.0
    } else {
        (lambda(w, alpha) * lc).exp()
    }
}

/// One intersection of the walk, as next-event estimation sees it: the density, per unit
/// solid angle of `wo`, that the walk leaves right after this facet onto a given side. This
/// is what next-event splatting adds to the table instead of binning the one direction the
/// walk samples (`crate::splat`).
///
/// In the frame of the side the walk is on (the lower side is seen point-mirrored, as the
/// walk sees it), with `o` pointing back along the ray (it may lie below the horizon after a
/// first step) and the visible normal density the walk samples,
/// `D_o(m) = max(0, o.m) D(m) / ((1 + Lambda(o)) o_z)` (Heitz et al. 2016, eq. 2; GGX `D`):
/// - leaving on the same side, a reflection `wo = 2 (o.m) m - o`:
///   `p(wo) = D_o(m) F(o.m) / (4 o.m) * G1(wo, h)` with `m = normalize(o + wo)` (Walter et
///   al. 2007, eq. 14);
/// - leaving on the other side, a refraction (relative index `eta`, far over near):
///   `p(wo) = D_o(m) (1 - F(o.m)) eta^2 |wo.m| / |o + eta wo|^2 * G1(-wo, -h)` with
///   `m = ±normalize(o + eta wo)` facing up (Walter et al. 2007, eq. 16-17), and the escape
///   seen from the other side, `C1(-h) = 1 - C1(h)`.
///
/// `G1(w, h) = C1(h)^Lambda(w)` is the walk's own escape probability from the facet's height,
/// so the density is exactly that of the walk's exits after this facet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertex {
    o: DVec3,
    alpha: f64,
    eta: f64,
    /// `ln C1` of the height, seen from the side of the exit.
    lc: f64,
    same_side: bool,
    /// The vertex's frame is the point mirror of the walk's (the walk is on the lower side).
    mirrored: bool,
    /// `1 / ((1 + Lambda(o)) o_z)`: the visible normals' normalisation (positive also for
    /// `o` below the horizon).
    norm: f64,
}

impl Vertex {
    /// A vertex in its side's frame: `o` away from the surface, `eta` far over near, `lc` the
    /// height's `ln C1`, exits on the `same_side` (reflections) or the other (refractions);
    /// `mirrored`: directions given to [`Vertex::density`] are in the walk's frame, the point
    /// mirror of this one.
    pub fn new(o: DVec3, alpha: f64, eta: f64, lc: f64, same_side: bool, mirrored: bool) -> Self {
        let z = if o.z.abs() < 1e-12 { 1e-12 } else { o.z };
        Vertex {
            o,
            alpha,
            eta,
            lc: if same_side { lc } else { flip_log_c1(lc) },
            same_side,
            mirrored,
            norm: 1.0 / ((1.0 + lambda(o, alpha)) * z),
        }
    }

    /// The GGX alpha of the interface.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// GGX `D(m)` of this interface.
    #[inline]
    fn ggx(&self, mz: f64) -> f64 {
        ggx_d(mz, self.alpha)
    }

    /// The density per unit solid angle of leaving along `wo` (unit, the walk's frame).
    #[inline]
    pub fn density(&self, wo: DVec3) -> f64 {
        let wo = if self.mirrored { -wo } else { wo };
        let o = self.o;
        if self.same_side {
            if wo.z <= 0.0 {
                return 0.0;
            }
            let h = o + wo;
            let len = h.length();
            if h.z <= 0.0 || len < 1e-12 {
                return 0.0;
            }
            let om = o.dot(h) / len;
            if om <= 0.0 {
                return 0.0;
            }
            let f = fresnel_dielectric(om.min(1.0), self.eta);
            // D_o(m) F / (4 o.m) = D(m) F / (4 (1 + Lambda(o)) o_z).
            0.25 * self.norm * self.ggx(h.z / len) * f * escape_probability(wo, self.lc, self.alpha)
        } else {
            if wo.z >= 0.0 {
                return 0.0;
            }
            let mut h = o + self.eta * wo;
            let len2 = h.length_squared();
            if len2 < 1e-24 {
                return 0.0;
            }
            if h.z < 0.0 {
                h = -h;
            }
            let m = h / len2.sqrt();
            let (om, wm) = (o.dot(m), wo.dot(m));
            if om <= 0.0 || wm >= 0.0 {
                return 0.0;
            }
            let f = fresnel_dielectric(om.min(1.0), self.eta);
            let jac = self.eta * self.eta * (-wm) / len2;
            om * self.norm
                * self.ggx(m.z)
                * (1.0 - f)
                * jac
                * escape_probability(-wo, self.lc, self.alpha)
        }
    }

    /// The exit direction (the walk's frame) that the facet `m` (`m_z > 0`, the vertex's
    /// frame) gives on the chosen side, if it gives one there: for the region a splat covers.
    pub fn direction(&self, m: DVec3) -> Option<DVec3> {
        let o = self.o;
        let cos = o.dot(m);
        if cos <= 0.0 {
            return None;
        }
        let d = if self.same_side {
            let r = 2.0 * cos * m - o;
            (r.z > 0.0).then_some(r)?
        } else {
            let e = 1.0 / self.eta;
            let sin2 = e * e * (1.0 - cos * cos);
            if sin2 >= 1.0 {
                return None;
            }
            let t = ((e * cos - (1.0 - sin2).sqrt()) * m - e * o).normalize();
            (t.z < 0.0).then_some(t)?
        };
        Some(if self.mirrored { -d } else { d })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn c1(h: f64) -> f64 {
        (0.5 * (h + 1.0)).clamp(0.0, 1.0)
    }

    fn inv_c1(u: f64) -> f64 {
        (2.0 * u - 1.0).clamp(-1.0, 1.0)
    }

    /// The height of the next intersection of a ray at height `h` travelling along `w` (upper
    /// side), or None when it leaves the microsurface. From `P(no hit above h') = (C1(h')/C1(h))^
    /// Lambda(w)` for a rising ray, and certain intersection for a falling one.
    fn next_height(w: DVec3, h: f64, alpha: f64, u: f64) -> Option<f64> {
        if w.z > 0.9999 {
            return None;
        }
        if w.z < -0.9999 {
            return Some(inv_c1(u * c1(h)));
        }
        if w.z.abs() < 1e-4 {
            return Some(h);
        }
        let lam = lambda(w, alpha);
        if w.z > 0.0 {
            let g1 = c1(h).powf(lam);
            if u > 1.0 - g1 {
                return None;
            }
        }
        Some(inv_c1(c1(h) / (1.0 - u).powf(1.0 / lam)))
    }

    /// The walk with heights in the direct form of Heitz et al.'s paper (two powers a step),
    /// the same uniforms in the same order: the reference for the log form.
    fn walk_reference(
        wi: DVec3,
        alpha: f64,
        eta: f64,
        mut u: impl FnMut() -> f64,
    ) -> Option<(DVec3, bool)> {
        let mut w = -wi;
        let mut h = 1.0 + inv_c1(0.999);
        let mut upper = true;
        for _ in 0..MAX_ORDER {
            let next = if upper {
                next_height(w, h, alpha, u())
            } else {
                next_height(-w, -h, alpha, u()).map(|x| -x)
            };
            match next {
                None => return Some((w, upper)),
                Some(x) => h = x,
            }
            let crossed;
            (w, crossed) = scatter_on_facet(w, upper, alpha, eta, &mut u);
            upper ^= crossed;
        }
        None
    }

    #[test]
    fn the_log_form_walks_like_the_direct_form() {
        // Same uniforms: the same outcome walk by walk, up to rounding at a decision.
        for alpha in [0.1, 0.6] {
            for cz in [0.8f64, 0.1] {
                let wi = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
                let (mut same, n) = (0, 20_000);
                for k in 0..n {
                    let mut r1 = rand_pcg::Pcg64Mcg::seed_from_u64(k);
                    let mut r2 = rand_pcg::Pcg64Mcg::seed_from_u64(k);
                    let a = walk(wi, alpha, 1.5, || r1.random());
                    let b = walk_reference(wi, alpha, 1.5, || r2.random());
                    if let (Some((wa, ua)), Some((wb, ub))) = (a, b) {
                        if ua == ub && (wa - wb).length() < 1e-9 {
                            same += 1;
                        }
                    }
                }
                assert!(
                    same as f64 > 0.999 * n as f64,
                    "alpha {alpha}, cos {cz}: {same}/{n}"
                );
            }
        }
    }

    #[test]
    fn walks_side_by_side_are_walks_one_after_another() {
        // `walk_many` on a stream of uniforms is, walk by walk and bit for bit, `walk` given
        // the same uniforms: each walk's first five from its own block, then the rest of the
        // walks that go on, in walk order, from where the blocks end (or, off the general
        // case of the first height, every walk from the stream in turn). Roughnesses, media
        // and directions as the transport meets them, grazing and normal included.
        // The trial's `i`-th uniform: splitmix64 of (trial, i), so a stream is as long as a
        // walk needs.
        let uniform = |trial: u64, i: usize| {
            let mut z = (trial << 32 ^ i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut on, mut total) = (0u32, 0u32);
        for alpha in [0.02f64, 0.1, 0.3, 1.0] {
            for eta in [1.55f64, 1.0 / 1.55] {
                for cz in [1.0f64, 0.99995, 0.9, 0.5, 0.1, 1e-3, 5e-5] {
                    for m in 1..=MAX_WALKS {
                        for _ in 0..200 {
                            let wi = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
                            let trial = total as u64;
                            let stream = |i: usize| uniform(trial, i);
                            let mut at = 0;
                            let mut many = [None; MAX_WALKS];
                            walk_many(
                                wi,
                                alpha,
                                eta,
                                &mut || {
                                    at += 1;
                                    stream(at - 1)
                                },
                                &mut many[..m],
                            );
                            let general = (-0.9999..=-1e-4).contains(&-wi.z);
                            let mut rest = if general { 5 * m } else { 0 };
                            for (k, want) in many[..m].iter().enumerate() {
                                let mut own = if general { 5 * k } else { usize::MAX };
                                let one = walk(wi, alpha, eta, || {
                                    if own < 5 * k + 5 {
                                        own += 1;
                                        stream(own - 1)
                                    } else {
                                        rest += 1;
                                        stream(rest - 1)
                                    }
                                });
                                assert_eq!(
                                    one, *want,
                                    "alpha {alpha}, eta {eta}, cos {cz}, walk {k} of {m}"
                                );
                            }
                            assert_eq!(rest, at, "uniforms drawn");
                            on += (rest > 5 * m) as u32;
                            total += 1;
                        }
                    }
                }
            }
        }
        // Walks that meet a second facet were among them (the loop's part is tested too).
        assert!(on > total / 20, "{on} of {total}");
    }

    /// The GGX normal distribution D(m) for alpha.
    fn d_ggx(m: DVec3, alpha: f64) -> f64 {
        if m.z <= 0.0 {
            return 0.0;
        }
        let a2 = alpha * alpha;
        let t = (m.x * m.x + m.y * m.y) / a2 + m.z * m.z;
        1.0 / (std::f64::consts::PI * a2 * t * t)
    }

    #[test]
    fn visible_normals_have_the_visible_ndf_also_below_the_horizon() {
        // Moments of m under the sampler against quadrature of
        // D_v(m) = max(0, v.m) D(m) / ((1 + Lambda(v)) v.z), v above and below the horizon.
        let alpha = 0.5;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        for vz in [0.8f64, 0.2, -0.3, -0.7] {
            let v = DVec3::new((1.0 - vz * vz).sqrt(), 0.0, vz);
            let n = 400_000;
            let mut mc = DVec3::ZERO;
            for _ in 0..n {
                mc += sample_visible_normal(v, alpha, rng.random(), rng.random());
            }
            mc /= n as f64;
            let (mut q, mut norm) = (DVec3::ZERO, 0.0);
            let (nt, np) = (800, 800);
            for i in 0..nt {
                let t = (i as f64 + 0.5) / nt as f64 * std::f64::consts::FRAC_PI_2;
                for j in 0..np {
                    let p = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
                    let m = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                    let w = v.dot(m).max(0.0) * d_ggx(m, alpha) * t.sin();
                    q += w * m;
                    norm += w;
                }
            }
            let da = std::f64::consts::FRAC_PI_2 / nt as f64 * std::f64::consts::TAU / np as f64;
            let area = (1.0 + lambda(v, alpha)) * v.z;
            assert!(
                (norm * da - area).abs() < 2e-3 * area.abs().max(0.1),
                "{vz}: {} vs {area}",
                norm * da
            );
            q /= norm;
            assert!(
                (mc - q).length() < 3e-3,
                "v.z {vz}: sampled mean {mc} vs {q}"
            );
        }
    }

    #[test]
    fn the_walk_conserves_energy_and_refracts_like_a_smooth_surface_when_alpha_is_small() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        for alpha in [0.1, 0.5, 1.0] {
            for cz in [0.9f64, 0.3, 0.05] {
                let wi = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
                let mut left = 0;
                let n = 50_000;
                for _ in 0..n {
                    if let Some((w, upper)) = walk(wi, alpha, 1.5, || rng.random()) {
                        left += 1;
                        assert!((w.length() - 1.0).abs() < 1e-9);
                        assert!(if upper { w.z > 0.0 } else { w.z < 0.0 }, "{w:?} {upper}");
                    }
                }
                // Everything leaves (the order cap is reached practically never).
                assert!(left as f64 > 0.9999 * n as f64, "alpha {alpha}: {left}/{n}");
            }
        }
        // Nearly smooth: the reflected fraction is Fresnel's.
        let wi = DVec3::new(0.6, 0.0, 0.8);
        let n = 200_000;
        let refl = (0..n)
            .filter(|_| walk(wi, 1e-3, 1.5, || rng.random()).unwrap().1)
            .count() as f64
            / n as f64;
        let f = fresnel_dielectric(0.8, 1.5);
        assert!((refl - f).abs() < 3e-3, "{refl} vs Fresnel {f}");
    }

    #[test]
    fn next_event_densities_sum_to_the_walks_exits() {
        // Per bin of one side's hemisphere: the fraction of walks leaving there (any order),
        // against the mean over the same walks of their vertices' densities integrated over
        // the bin (two random points per bin), for reflections and transmissions, entering
        // the denser and the lighter side, near-normal and grazing.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let (nt, np) = (6usize, 12usize);
        let omega = std::f64::consts::TAU / (nt * np) as f64;
        for (alpha, eta, cz) in [
            (0.1, 1.55, 0.8f64),
            (0.5, 1.55, 0.25),
            (0.1, 1.0 / 1.55, 0.9),
            (0.5, 1.0 / 1.55, 0.5),
        ] {
            let wi = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
            for upper in [true, false] {
                let n = 30_000usize;
                let mut hist = vec![0.0f64; nt * np];
                let (mut m1, mut m2) = (vec![0.0f64; nt * np], vec![0.0f64; nt * np]);
                let mut est = vec![0.0f64; nt * np];
                let mut pts = rand_pcg::Pcg64Mcg::seed_from_u64(9);
                for _ in 0..n {
                    est.iter_mut().for_each(|e| *e = 0.0);
                    let exit = walk_nee(
                        wi,
                        alpha,
                        eta,
                        upper,
                        || rng.random(),
                        |v, _| {
                            for b in 0..nt * np {
                                for _ in 0..2 {
                                    let z = ((b / np) as f64 + pts.random::<f64>()) / nt as f64;
                                    let p = ((b % np) as f64 + pts.random::<f64>()) / np as f64
                                        * std::f64::consts::TAU;
                                    let s = (1.0 - z * z).max(0.0).sqrt();
                                    let z = if upper { z } else { -z };
                                    let w = DVec3::new(s * p.cos(), s * p.sin(), z);
                                    est[b] += 0.5 * v.density(w) * omega;
                                }
                            }
                        },
                    );
                    if let Some((w, up)) = exit {
                        if up == upper {
                            let t = ((w.z.abs() * nt as f64) as usize).min(nt - 1);
                            let p = w.y.atan2(w.x).rem_euclid(std::f64::consts::TAU);
                            let p = ((p / std::f64::consts::TAU * np as f64) as usize).min(np - 1);
                            hist[t * np + p] += 1.0;
                        }
                    }
                    for b in 0..nt * np {
                        m1[b] += est[b];
                        m2[b] += est[b] * est[b];
                    }
                }
                let nf = n as f64;
                let (mut chi2, mut dof, mut th, mut te) = (0.0, 0, 0.0, 0.0);
                for b in 0..nt * np {
                    let (h, e) = (hist[b] / nf, m1[b] / nf);
                    let var = h / nf + (m2[b] / nf - e * e).max(0.0) / nf;
                    th += h;
                    te += e;
                    if var > 0.0 && hist[b] >= 20.0 {
                        chi2 += (h - e) * (h - e) / var;
                        dof += 1;
                    }
                }
                assert!(dof >= 4, "{alpha} {eta} {cz} {upper}: {dof} bins");
                // chi-square with dof degrees of freedom: mean dof, sd sqrt(2 dof).
                let bound = dof as f64 + 5.0 * (2.0 * dof as f64).sqrt();
                assert!(
                    chi2 < bound,
                    "alpha {alpha} eta {eta} cos {cz} upper {upper}: chi2 {chi2:.1} over {dof} bins"
                );
                // The histogram's total is binomial; the densities' total varies far less.
                assert!(
                    (th - te).abs() < 5.0 * (th / nf).sqrt() + 1e-3 * th,
                    "alpha {alpha} eta {eta} cos {cz} upper {upper}: mass {th} vs {te}"
                );
            }
        }
    }
}
