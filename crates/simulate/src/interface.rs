//! The optics of one interface between two dielectrics, shared by the Monte Carlo transport
//! (`transport.rs`), the microsurface walk (`microsurface.rs`) and the analytic fiber
//! (`chiang.rs`): Fresnel reflectance, the reflected and refracted directions, and the GGX
//! microfacet distribution (its `D`, Smith's `Lambda` and `G1`, visible-normal sampling).

use glam::DVec3;

/// Unpolarised Fresnel reflectance of a dielectric interface (eta = inside / outside; a
/// negative `cos_i` comes from inside).
pub fn fresnel_dielectric(cos_i: f64, eta: f64) -> f64 {
    let (cos_i, eta) = if cos_i < 0.0 {
        (-cos_i, 1.0 / eta)
    } else {
        (cos_i, eta)
    };
    let cos_i = cos_i.min(1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

/// Mirror reflection of `d` about unit `n`.
pub fn reflect(d: DVec3, n: DVec3) -> DVec3 {
    d - 2.0 * d.dot(n) * n
}

/// Refraction of unit `d` through a surface with unit normal `n` facing the incident side,
/// relative index `eta = n_incident / n_transmitted`; None for total internal reflection.
pub fn refract(d: DVec3, n: DVec3, eta: f64) -> Option<DVec3> {
    let cos_i = -d.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * d + (eta * cos_i - cos_t) * n).normalize())
}

/// An orthonormal pair perpendicular to unit `n` (cheap when n is horizontal, as the fiber's
/// plain normals are).
pub fn tangent_frame(n: DVec3) -> (DVec3, DVec3) {
    let l2 = n.x * n.x + n.y * n.y;
    let t1 = if l2 > 0.01 {
        DVec3::new(-n.y, n.x, 0.0) / l2.sqrt()
    } else {
        DVec3::X.cross(n).normalize()
    };
    (t1, n.cross(t1))
}

/// GGX `D(m) = alpha^2 / (pi (1 + m_z^2 (alpha^2 - 1))^2)` for a unit `m` with `m_z > 0`
/// (local frame, macro normal +z).
#[inline]
pub fn ggx_d(mz: f64, alpha: f64) -> f64 {
    let a2 = alpha * alpha;
    let t = 1.0 + mz * mz * (a2 - 1.0);
    a2 / (std::f64::consts::PI * t * t)
}

/// Smith's Lambda of GGX for direction `w` (local frame, any hemisphere):
/// `(-1 + sign(cos) sqrt(1 + alpha^2 tan^2)) / 2`, so that `Lambda(-w) = -1 - Lambda(w)`.
pub fn ggx_lambda(w: DVec3, alpha: f64) -> f64 {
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

/// Smith masking of GGX for direction `w` against macro normal `n`:
/// `G1 = 1 / (1 + Lambda) = 2 / (1 + sqrt(1 + alpha^2 tan^2))`.
pub fn ggx_g1(w: DVec3, n: DVec3, alpha: f64) -> f64 {
    let c = w.dot(n).abs().min(1.0);
    if c <= 0.0 {
        return 0.0;
    }
    let tan2 = (1.0 - c * c) / (c * c);
    2.0 / (1.0 + (1.0 + alpha * alpha * tan2).sqrt())
}

/// `(sin 2 pi u, cos 2 pi u)` for a uniform `u` (turns): a path's azimuths are drawn this
/// way (visible normals, twice per microsurface step), and libm's `sin_cos` of `2 pi u` spent
/// most of its 20 ns on reducing an arbitrary argument. Here the reduction is exact: `4 u` and
/// its nearest integer `k` (the quadrant) are exact in binary, so `r = 4 u - k` in
/// `[-1/2, 1/2]` is too, and the angle `a = r pi / 2` within `[-pi/4, pi/4]` carries only the
/// rounding of `pi / 2`. Taylor series to `a^15` and `a^16` (the next terms are below 5e-17
/// of 1 there) give `sin a` and `cos a` within about 1e-16 (tested against `sin_cos`), and the
/// quadrant swaps them with exact sign changes. For `u` in `[0, 1]` (a negative `u` would
/// need a floor, which costs a libm call on baseline x86-64).
#[inline]
pub fn sin_cos_turns(u: f64) -> (f64, f64) {
    let q = 4.0 * u;
    // The nearest quadrant by truncation (`round` is a libm call on baseline x86-64).
    let ki = (q + 0.5) as i64;
    let a = (q - ki as f64) * std::f64::consts::FRAC_PI_2;
    let x2 = a * a;
    // 1/n! for the odd and the even powers (sin a = a (1 - x2/3! + x2^2/5! ...)).
    let s = a
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0
                    + x2 * (-1.0 / 5040.0
                        + x2 * (1.0 / 362_880.0
                            + x2 * (-1.0 / 39_916_800.0
                                + x2 * (1.0 / 6_227_020_800.0
                                    + x2 * (-1.0 / 1_307_674_368_000.0))))))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40_320.0
                        + x2 * (-1.0 / 3_628_800.0
                            + x2 * (1.0 / 479_001_600.0
                                + x2 * (-1.0 / 87_178_291_200.0
                                    + x2 * (1.0 / 20_922_789_888_000.0))))))));
    // sin(k pi/2 + a), cos(k pi/2 + a) by the quadrant q = k mod 4: (s, c), (c, -s), (-s, -c),
    // (-c, s). Chosen by bit masks, not a branch: the quadrant of a uniform is a coin toss
    // that a branch predictor loses three times in four (a `match` made this slower than libm).
    let q = (ki & 3) as u64;
    let swap = 0u64.wrapping_sub(q & 1);
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let sin = (sb & !swap) | (cb & swap);
    let cos = (cb & !swap) | (sb & swap);
    let sin_sign = (q >> 1) << 63;
    let cos_sign = ((q ^ (q >> 1)) & 1) << 63;
    (
        f64::from_bits(sin ^ sin_sign),
        f64::from_bits(cos ^ cos_sign),
    )
}

/// A visible GGX normal for the direction `v` (local frame, pointing away from the surface; it
/// may lie below the horizon, as it does after a step of a microsurface walk), in the
/// spherical-cap form of Dupuy & Benyoub 2023 ("Sampling Visible GGX Normals with Spherical
/// Caps"), Heitz 2018's distribution: in the configuration stretched to alpha = 1 the visible
/// normals of the hemisphere seen from `v` are `normalize(c + v)` with `c` uniform on the
/// spherical cap `z >= -v.z`, which holds for any `v` with `|v.z| < 1`.
pub fn sample_visible_normal(v: DVec3, alpha: f64, u1: f64, u2: f64) -> DVec3 {
    let vh = DVec3::new(alpha * v.x, alpha * v.y, v.z).normalize();
    let z = (1.0 - u2) * (1.0 + vh.z) - vh.z;
    let s = (1.0 - z * z).max(0.0).sqrt();
    let (sp, cp) = sin_cos_turns(u1);
    let h = DVec3::new(s * cp, s * sp, z) + vh;
    DVec3::new(alpha * h.x, alpha * h.y, h.z.max(1e-12)).normalize()
}

/// [`sample_visible_normal`] about the macro normal `n` (world frame, `v . n > 0`).
pub fn sample_visible_normal_about(v: DVec3, n: DVec3, alpha: f64, u1: f64, u2: f64) -> DVec3 {
    let (t1, t2) = tangent_frame(n);
    let vl = DVec3::new(v.dot(t1), v.dot(t2), v.dot(n));
    let ml = sample_visible_normal(vl, alpha, u1, u2);
    ml.x * t1 + ml.y * t2 + ml.z * n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_of_turns_agrees_with_libm() {
        let mut worst: f64 = 0.0;
        let check = |u: f64, worst: &mut f64| {
            let (s, c) = sin_cos_turns(u);
            let (es, ec) = (std::f64::consts::TAU * u).sin_cos();
            *worst = worst.max((s - es).abs()).max((c - ec).abs());
        };
        for k in 0..=1_000_000 {
            check(k as f64 / 1_000_000.0, &mut worst);
            check(k as f64 / 1_000_000.0 + 3.7e-7, &mut worst);
        }
        // The quadrants' seams and their neighbours.
        for k in 0..=8 {
            let u = k as f64 / 8.0;
            for d in [0.0, 1e-16, -1e-16, 1e-9, -1e-9] {
                check(u + d, &mut worst);
            }
        }
        // libm's own rounding of 2 pi u is up to 7e-16 at u near 1.
        assert!(worst < 1e-15, "largest difference {worst:e}");
        assert_eq!(sin_cos_turns(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_turns(0.25), (1.0, 0.0));
        assert_eq!(sin_cos_turns(0.5).1, -1.0);
        assert_eq!(sin_cos_turns(0.75), (-1.0, -0.0));
    }

    #[test]
    fn fresnel_limits() {
        let eta: f64 = 1.5;
        let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
        assert!((fresnel_dielectric(1.0, eta) - r0).abs() < 1e-12);
        assert!((fresnel_dielectric(0.0, eta) - 1.0).abs() < 1e-12);
        // Total internal reflection from inside, beyond the critical angle.
        assert_eq!(fresnel_dielectric(-0.1, eta), 1.0);
    }

    #[test]
    fn refraction_obeys_snell_and_reflection_keeps_the_angle() {
        let n = DVec3::Z;
        let d = DVec3::new(0.6, 0.0, -0.8);
        let t = refract(d, n, 1.0 / 1.5).unwrap();
        let (sin_i, sin_t) = (d.x.abs(), t.x.abs());
        assert!((sin_i - 1.5 * sin_t).abs() < 1e-12);
        let r = reflect(d, n);
        assert!((r.z - 0.8).abs() < 1e-12 && (r.x - 0.6).abs() < 1e-12);
        // From the dense side beyond the critical angle: none.
        assert!(refract(DVec3::new(0.8, 0.0, -0.6), n, 1.5).is_none());
    }

    #[test]
    fn g1_is_one_over_one_plus_lambda_and_d_is_normalised() {
        let alpha = 0.3;
        for z in [0.1f64, 0.4, 0.9] {
            let w = DVec3::new((1.0 - z * z).sqrt(), 0.0, z);
            let g = ggx_g1(w, DVec3::Z, alpha);
            assert!((g - 1.0 / (1.0 + ggx_lambda(w, alpha))).abs() < 1e-12);
        }
        // Projected area: the integral of D(m) m_z over the hemisphere is 1.
        let n = 4000;
        let s: f64 = (0..n)
            .map(|i| {
                let mz = (i as f64 + 0.5) / n as f64;
                ggx_d(mz, alpha) * mz * std::f64::consts::TAU / n as f64
            })
            .sum();
        assert!((s - 1.0).abs() < 1e-3, "{s}");
    }

    #[test]
    fn visible_normals_face_the_viewer_about_any_normal() {
        let n = DVec3::new(0.3, -0.4, 0.2).normalize();
        let v = (n + DVec3::new(0.2, 0.5, -0.1)).normalize();
        for i in 0..100 {
            let m = sample_visible_normal_about(v, n, 0.2, (i as f64 + 0.5) / 100.0, 0.37);
            assert!((m.length() - 1.0).abs() < 1e-12);
            assert!(m.dot(n) > 0.0 && m.dot(v) > -1e-12);
        }
    }
}
