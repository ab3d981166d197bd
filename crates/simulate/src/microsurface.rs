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

use crate::chiang::fresnel_dielectric;
use glam::DVec3;

/// Steps after which a walk is abandoned (its energy counted as lost).
pub const MAX_ORDER: u32 = 64;

/// Smith's Lambda of GGX for direction `w` (local frame, any hemisphere):
/// `(-1 + sign(cos) sqrt(1 + alpha^2 tan^2)) / 2`, so that `Lambda(-w) = -1 - Lambda(w)`.
fn lambda(w: DVec3, alpha: f64) -> f64 {
    let z = w.z;
    if z > 0.9999 {
        return 0.0;
    }
    if z < -0.9999 {
        return -1.0;
    }
    let t2 = (1.0 - z * z).max(0.0) / (z * z);
    0.5 * (-1.0 + z.signum() * (1.0 + alpha * alpha * t2).sqrt())
}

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

/// A visible GGX normal for the direction `v` (pointing away from the surface; it may lie
/// below the horizon, as it does after a step of the walk), in the spherical-cap form of
/// Dupuy & Benyoub 2023: in the configuration stretched to alpha = 1 the visible normals of
/// the hemisphere seen from `v` are `normalize(c + v)` with `c` uniform on the spherical cap
/// `z >= -v.z`, which holds for any `v` with `|v.z| < 1`.
pub fn sample_visible_normal(v: DVec3, alpha: f64, u1: f64, u2: f64) -> DVec3 {
    let vh = DVec3::new(alpha * v.x, alpha * v.y, v.z).normalize();
    let phi = std::f64::consts::TAU * u1;
    let z = (1.0 - u2) * (1.0 + vh.z) - vh.z;
    let s = (1.0 - z * z).max(0.0).sqrt();
    let (sp, cp) = phi.sin_cos();
    let h = DVec3::new(s * cp, s * sp, z) + vh;
    DVec3::new(alpha * h.x, alpha * h.y, h.z.max(1e-12)).normalize()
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
    let cos = o.dot(m);
    // Index of the far side over the near side for Fresnel.
    let ratio = if upper { eta } else { 1.0 / eta };
    let f = fresnel_dielectric(cos.clamp(0.0, 1.0), ratio);
    if u() >= f {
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
pub fn walk(wi: DVec3, alpha: f64, eta: f64, mut u: impl FnMut() -> f64) -> Option<(DVec3, bool)> {
    // `eta`: index below the surface over index above.
    let mut w = -wi;
    // ln C1 of the height, in the frame of the current side; 0: above every microfacet.
    let mut lc = 0.0f64;
    let mut upper = true;
    for _ in 0..MAX_ORDER {
        // On the lower side the walk sees the mirrored microsurface: direction -w.
        let ws = if upper { w } else { -w };
        match next_log_c1(ws, lc, alpha, u()) {
            None => return Some((w, upper)),
            Some(x) => lc = x,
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
                let (mut left, mut refl) = (0, 0);
                let n = 50_000;
                for _ in 0..n {
                    if let Some((w, upper)) = walk(wi, alpha, 1.5, || rng.random()) {
                        left += 1;
                        refl += upper as usize;
                        assert!((w.length() - 1.0).abs() < 1e-9);
                        assert!(if upper { w.z > 0.0 } else { w.z < 0.0 }, "{w:?} {upper}");
                    }
                }
                // Everything leaves (the order cap is reached practically never).
                assert!(left as f64 > 0.9999 * n as f64, "alpha {alpha}: {left}/{n}");
                let _ = refl;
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
}
