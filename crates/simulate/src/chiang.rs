//! The analytic reference fiber: the hair model of Chiang, Bitterli, Tappan and Burley 2016
//! ("A Practical and Controllable Hair and Fur Model for Production Path Tracing"), with the
//! parameterisation of pbrt-v4's `HairBxDF` (eta, beta_m, beta_n, alpha, sigma_a; pMax = 3),
//! written in filum's frame and converted to the meaning of f in docs/conventions.md.
//!
//! pbrt's frame has the fiber along +x with `sin(theta_pbrt) = w.x` (theta measured from the
//! normal plane) and `phi_pbrt = atan2(w.z, w.y)`. Mapping pbrt's (x, y, z) to filum's (z, x, y)
//! gives `sin(theta_pbrt) = cos t`, `cos(theta_pbrt) = sin t` and `phi_pbrt = p`.
//!
//! pbrt returns `f_pbrt = fsum / |cos theta_i|`, and its integrator forms
//! `L_o = integral f_pbrt L_i |cos theta_i| dw_i = integral fsum L_i dw_i`: `fsum(h)` is a
//! radiance-to-radiance kernel for the camera ray at offset h. Averaged over h across the
//! width, it is the kernel `rho(wi, wo)` of the radiance the viewer sees. docs/conventions.md's f
//! counts power per intercepted power instead: power intercepted per unit length is
//! `E D sin t_i`, the viewer sees width `D sin t_o`, so `L_o = integral f sin t_i / sin t_o L_i dw_i`
//! and therefore
//!
//! `f(wi, wo) = <fsum>_h * sin t_o / sin t_i`.
//!
//! With this, pbrt's white-furnace test (`integral fsum dw_i = 1`) is exactly filum's
//! viewer-side furnace, and filum's albedo `integral f dw_o` is close to 1 wherever the
//! longitudinal lobes stay near the specular cone (the model is not exactly reciprocal).

use crate::interface::fresnel_dielectric;
use filum_core::{Dir, Error, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Number of explicit scattering orders (R, TT, TRT); higher orders are lumped.
pub const P_MAX: usize = 3;

/// The azimuthal lobes' half-width in logistic scales: each lobe is the logistic of scale `s`
/// trimmed to `[-min(pi, 20 s), min(pi, 20 s)]` and renormalised there. pbrt trims at `pi`; the
/// logistic's mass beyond `20 s` is `2 / (1 + e^20)`, 4e-9, so the model is pbrt's to that
/// relative amount, and a lobe is then exactly zero beyond a known distance from its centre,
/// which lets a far-field sum over thousands of offsets across the width skip exactly the
/// offsets whose lobes cannot reach a direction ([`crate::ChiangBcsdf`]).
pub const AZIMUTHAL_TRIM_SCALES: f64 = 20.0;

/// The smallest longitudinal roughness accepted. `M_p`'s exponent `ln I0(a) - b - 1/v` is a
/// difference of terms of size `1/v`, so its rounding error is about `1e-16 / v`: at
/// `beta_m = 1e-4` (TT's `v = 1.3e-9`) that is 1e-7 relative in `M_p`, at `beta_m = 1e-8` an
/// error of several units in the exponent (a factor of thousands in the lobe), and at
/// `beta_m = 1e-100` a render drew no light off the fiber.
pub const MIN_BETA_M: f64 = 1e-4;

/// Parameters of the Chiang et al. 2016 model, as in pbrt-v4 (missing fields take pbrt's
/// defaults when read).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChiangParams {
    /// Index of refraction of the fiber (pbrt's default 1.55).
    pub eta: f64,
    /// Longitudinal roughness in [[`MIN_BETA_M`], 1].
    pub beta_m: f64,
    /// Azimuthal roughness in (0, 1].
    pub beta_n: f64,
    /// Cuticle scale tilt, degrees (pbrt's alpha; 0 for untilted fibers).
    pub alpha_deg: f64,
    /// Absorption coefficient per channel, per unit fiber *radius* (pbrt's convention, not
    /// 1/µm): a path of length `l` radii inside the fiber is attenuated by `exp(-sigma_a l)`.
    pub sigma_a: [f64; 3],
}

impl Default for ChiangParams {
    fn default() -> Self {
        ChiangParams {
            eta: 1.55,
            beta_m: 0.3,
            beta_n: 0.3,
            alpha_deg: 0.0,
            sigma_a: [0.0; 3],
        }
    }
}

impl ChiangParams {
    /// Checks every parameter; the message names the one at fault.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, v: f64, why: &str| Err(Error::input(format!("{name} = {v}: {why}")));
        if !(self.eta.is_finite() && self.eta > 1.0) {
            return bad("eta", self.eta, "the index of refraction must be > 1");
        }
        if !(self.beta_m >= MIN_BETA_M && self.beta_m <= 1.0) {
            return bad(
                "beta_m",
                self.beta_m,
                "longitudinal roughness must be in [1e-4, 1] (a narrower lobe, under 0.004 \
                 degrees, is past what M_p's exponent resolves in double precision)",
            );
        }
        if !(self.beta_n > 0.0 && self.beta_n <= 1.0) {
            return bad(
                "beta_n",
                self.beta_n,
                "azimuthal roughness must be in (0, 1]",
            );
        }
        if !(self.alpha_deg.is_finite() && self.alpha_deg.abs() <= 20.0) {
            return bad(
                "alpha_deg",
                self.alpha_deg,
                "scale tilt must be within [-20, 20] degrees",
            );
        }
        for (c, &s) in self.sigma_a.iter().enumerate() {
            if !(s.is_finite() && s >= 0.0) {
                return bad(
                    "sigma_a",
                    s,
                    &format!("channel {c}: absorption must be finite and >= 0"),
                );
            }
        }
        Ok(())
    }
}

/// The quadrature of the far field's mean over the offset across the width,
/// `integral g(h) dh / 2` over [-1, 1], by `n` midpoints in `gamma = asin h`: `(h_k, w_k)` with
/// `h_k = sin gamma_k`, weights proportional to `cos gamma_k` and summing to 1. Each lobe's
/// azimuth `Phi(p, h)` moves at a bounded rate in `gamma` (-2 for R, within [-2, 2p/eta' - 2]
/// through the fiber), so the shifted lobes are evenly spread; midpoints in `h` crowd them at
/// the centre and leave gaps towards the edges, where `dgamma / dh` grows without bound
/// (docs/render.md has the measured errors of both).
pub fn width_offsets(n: usize) -> Vec<(f64, f64)> {
    let n = n.max(1);
    let gamma = |k: usize| -FRAC_PI_2 + (k as f64 + 0.5) * PI / n as f64;
    let total: f64 = (0..n).map(|k| gamma(k).cos()).sum();
    (0..n)
        .map(|k| (gamma(k).sin(), gamma(k).cos() / total))
        .collect()
}

/// The model with its derived constants (pbrt's `HairBxDF` constructor, without h).
#[derive(Debug, Clone)]
pub struct ChiangFiber {
    /// The parameters.
    pub params: ChiangParams,
    pub(crate) v: [f64; P_MAX + 1],
    s: f64,
    /// Where the azimuthal lobes are trimmed, `min(pi, 20 s)` ([`AZIMUTHAL_TRIM_SCALES`]).
    trim: f64,
    /// The logistic's mass on `[-trim, trim]`, the trimmed lobe's normalisation: it depends on
    /// `s` only, so it is computed once here (two exponentials per lobe and offset otherwise).
    trimmed_mass: f64,
    sin2k_alpha: [f64; 3],
    cos2k_alpha: [f64; 3],
}

/// Modified Bessel function of the first kind, order 0: the power series
/// `sum (x/2)^(2i) / (i!)^2`, summed to convergence. (pbrt stops after 10 terms, which is off by
/// about 1% near x = 10 and breaks the normalisation of narrow lobes; filum sums them all.)
pub fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let mut term = 1.0;
    let mut sum = 1.0;
    for i in 1..500 {
        term *= q / (i as f64 * i as f64);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// `ln I0(x)`: the series up to x = 50, the asymptotic expansion
/// `x - ln(2 pi x)/2 + ln(1 + 1/(8x) + 9/(128x^2) + 225/(3072x^3))` beyond (where I0 overflows
/// for large arguments: narrow longitudinal lobes).
pub fn log_bessel_i0(x: f64) -> f64 {
    if x > 50.0 {
        let r = 1.0 / x;
        x - 0.5 * (TAU * x).ln()
            + (1.0 + r / 8.0 + 9.0 * r * r / 128.0 + 225.0 * r * r * r / 3072.0).ln()
    } else {
        bessel_i0(x).ln()
    }
}

fn logistic(x: f64, s: f64) -> f64 {
    let x = x.abs();
    let e = (-x / s).exp();
    e / (s * (1.0 + e) * (1.0 + e))
}

pub(crate) fn logistic_cdf(x: f64, s: f64) -> f64 {
    1.0 / (1.0 + (-x / s).exp())
}

/// Longitudinal scattering `M_p` (d'Eon et al. 2011), in pbrt's angles.
pub fn mp(cos_i: f64, cos_o: f64, sin_i: f64, sin_o: f64, v: f64) -> f64 {
    let a = cos_i * cos_o / v;
    let b = sin_i * sin_o / v;
    if v <= 0.1 {
        (log_bessel_i0(a) - b - 1.0 / v + std::f64::consts::LN_2 + (1.0 / (2.0 * v)).ln()).exp()
    } else {
        ((-b).exp() * bessel_i0(a)) / ((1.0 / v).sinh() * 2.0 * v)
    }
}

/// An angle brought into [-pi, pi).
pub(crate) fn wrapped(x: f64) -> f64 {
    (x + PI).rem_euclid(TAU) - PI
}

/// The azimuthal angle of order p's outgoing direction relative to the incoming one.
pub(crate) fn big_phi(p: usize, gamma_o: f64, gamma_t: f64) -> f64 {
    2.0 * p as f64 * gamma_t - 2.0 * gamma_o + p as f64 * PI
}

/// The part of [`ChiangFiber::outgoing_terms`] that depends on the direction alone.
#[derive(Debug, Clone, Copy)]
pub struct SeenFrom {
    /// `|cos theta|` in pbrt's angles (`sin t`), at least 1e-12.
    pub cos_o: f64,
    /// The refracted ray's `cos theta_t`.
    pub cos_t: f64,
    /// Bravais' index `eta' = sqrt(eta^2 - cos^2 t) / sin t` of the cross-section seen from
    /// filum's `t` (pbrt's `sqrt(eta^2 - sin^2 theta) / cos theta`): at least `eta > 1`, so
    /// `sin gamma_t = h / eta'` and `Phi(p, h)` moves at most 2 radians per radian of `asin h`.
    pub eta_prime: f64,
}

/// Per-(theta_o, h) terms: attenuations `A_p` per channel and the azimuth centres of p < P_MAX.
#[derive(Debug, Clone, Copy)]
pub struct OutgoingTerms {
    /// `A_p` for p = 0..=P_MAX, per channel.
    pub ap: [[f64; 3]; P_MAX + 1],
    /// Azimuth `Phi(p, gamma_o, gamma_t)` of each explicit order.
    pub phi: [f64; P_MAX],
}

impl ChiangFiber {
    /// Derived constants of pbrt's constructor (variances from beta_m, logistic scale from
    /// beta_n, the tilt's double-angle terms).
    pub fn new(params: ChiangParams) -> Result<Self> {
        params.validate()?;
        let bm = params.beta_m;
        let v0 = (0.726 * bm + 0.812 * bm * bm + 3.7 * bm.powi(20)).powi(2);
        let v = [v0, 0.25 * v0, 4.0 * v0, 4.0 * v0];
        let bn = params.beta_n;
        let s = 0.626657069 * (0.265 * bn + 1.194 * bn * bn + 5.372 * bn.powi(22));
        let mut sin2k_alpha = [0.0; 3];
        let mut cos2k_alpha = [0.0; 3];
        sin2k_alpha[0] = params.alpha_deg.to_radians().sin();
        cos2k_alpha[0] = (1.0 - sin2k_alpha[0] * sin2k_alpha[0]).max(0.0).sqrt();
        for i in 1..3 {
            sin2k_alpha[i] = 2.0 * cos2k_alpha[i - 1] * sin2k_alpha[i - 1];
            cos2k_alpha[i] = cos2k_alpha[i - 1].powi(2) - sin2k_alpha[i - 1].powi(2);
        }
        let trim = (AZIMUTHAL_TRIM_SCALES * s).min(PI);
        Ok(ChiangFiber {
            params,
            v,
            s,
            trim,
            trimmed_mass: logistic_cdf(trim, s) - logistic_cdf(-trim, s),
            sin2k_alpha,
            cos2k_alpha,
        })
    }

    /// The logistic scale s of the azimuthal lobes (radians).
    pub fn azimuthal_scale(&self) -> f64 {
        self.s
    }

    /// The azimuthal lobes' half-width, `min(pi, 20 s)`: each is zero farther than this from
    /// its centre ([`AZIMUTHAL_TRIM_SCALES`]).
    pub fn azimuthal_trim(&self) -> f64 {
        self.trim
    }

    /// `(sin, cos)` of pbrt's theta_o for order p after the scale tilt (`sin = cos t_o`,
    /// `cos = sin t_o` untilted), rotated by the scale tilt as pbrt does for order p.
    pub(crate) fn tilted(&self, p: usize, sin_o: f64, cos_o: f64) -> (f64, f64) {
        match p {
            0 => (
                sin_o * self.cos2k_alpha[1] - cos_o * self.sin2k_alpha[1],
                cos_o * self.cos2k_alpha[1] + sin_o * self.sin2k_alpha[1],
            ),
            1 => (
                sin_o * self.cos2k_alpha[0] + cos_o * self.sin2k_alpha[0],
                cos_o * self.cos2k_alpha[0] - sin_o * self.sin2k_alpha[0],
            ),
            2 => (
                sin_o * self.cos2k_alpha[2] + cos_o * self.sin2k_alpha[2],
                cos_o * self.cos2k_alpha[2] - sin_o * self.sin2k_alpha[2],
            ),
            _ => (sin_o, cos_o),
        }
    }

    /// `M_p(theta_i, theta_o)` for p = 0..=P_MAX, with the scale tilt applied to theta_o as in
    /// pbrt. Arguments are filum's theta (from the axis).
    pub fn longitudinal(&self, t_i: f64, t_o: f64) -> [f64; P_MAX + 1] {
        // pbrt angles: sin(theta) = cos t, cos(theta) = sin t.
        let (sin_i, cos_i) = (t_i.cos(), t_i.sin().abs());
        let (sin_o, cos_o) = (t_o.cos(), t_o.sin().abs());
        let mut m = [0.0; P_MAX + 1];
        for (p, mp_out) in m.iter_mut().enumerate() {
            let (sp, cp) = self.tilted(p, sin_o, cos_o);
            *mp_out = mp(cos_i, cp.abs(), sin_i, sp, self.v[p]);
        }
        m
    }

    /// `M_p(theta_i, theta_o)` of one order p: one entry of [`Self::longitudinal`].
    pub fn longitudinal_order(&self, p: usize, t_i: f64, t_o: f64) -> f64 {
        let (sp, cp) = self.tilted(p, t_o.cos(), t_o.sin().abs());
        mp(t_i.sin().abs(), cp.abs(), t_i.cos(), sp, self.v[p])
    }

    /// The width `sqrt(v)` of the narrowest longitudinal lobe, TT's (its variance is a quarter
    /// of R's): what a quadrature over theta must resolve.
    pub fn narrowest_longitudinal_width(&self) -> f64 {
        self.v[1].sqrt()
    }

    /// Where order p's longitudinal lobe peaks for outgoing `t_o`, and its width: the filum
    /// theta_i of the specular cone (pbrt's `theta_i = -theta_o'`, theta_o' tilted for p) and
    /// `sqrt(v_p)`, the lobe's standard deviation in theta for narrow lobes (d'Eon et al. 2011:
    /// `M_p` tends to a Gaussian of variance `v` about the cone).
    pub fn longitudinal_peak(&self, p: usize, t_o: f64) -> (f64, f64) {
        let (sp, cp) = self.tilted(p, t_o.cos(), t_o.sin().abs());
        // theta_i = -atan2(sp, |cp|) in pbrt's angles, t = pi/2 - theta in filum's.
        (FRAC_PI_2 + sp.atan2(cp.abs()), self.v[p].sqrt())
    }

    /// What [`Self::outgoing_terms`] needs of the direction `t_o` alone, computed once for a
    /// sum over offsets.
    pub fn seen_from(&self, t_o: f64) -> SeenFrom {
        let eta = self.params.eta;
        let sin_o = t_o.cos();
        let cos_o = t_o.sin().abs().max(1e-12);
        let sin_t = sin_o / eta;
        SeenFrom {
            cos_o,
            cos_t: (1.0 - sin_t * sin_t).max(0.0).sqrt(),
            eta_prime: (eta * eta - sin_o * sin_o).max(0.0).sqrt() / cos_o,
        }
    }

    /// Attenuations and azimuth centres for the camera ray at offset `h` in [-1, 1] seen from
    /// `t_o` (pbrt's `Ap`, with the transmittance of one chord through the cylinder).
    pub fn outgoing_terms(&self, t_o: f64, h: f64) -> OutgoingTerms {
        self.terms_at(&self.seen_from(t_o), h)
    }

    /// [`Self::outgoing_terms`] with the direction's part given.
    pub fn terms_at(&self, seen: &SeenFrom, h: f64) -> OutgoingTerms {
        let eta = self.params.eta;
        let SeenFrom {
            cos_o,
            cos_t,
            eta_prime: etap,
        } = *seen;
        let sin_gt = (h / etap).clamp(-1.0, 1.0);
        let cos_gt = (1.0 - sin_gt * sin_gt).max(0.0).sqrt();
        let gamma_t = sin_gt.asin();
        let gamma_o = h.clamp(-1.0, 1.0).asin();
        let mut tr = [0.0; 3];
        for (c, t) in tr.iter_mut().enumerate() {
            *t = (-self.params.sigma_a[c] * (2.0 * cos_gt / cos_t)).exp();
        }
        let cos_gamma_o = (1.0 - h * h).max(0.0).sqrt();
        let f = fresnel_dielectric(cos_o * cos_gamma_o, eta);
        let mut ap = [[0.0; 3]; P_MAX + 1];
        for c in 0..3 {
            ap[0][c] = f;
            ap[1][c] = (1.0 - f) * (1.0 - f) * tr[c];
            for p in 2..P_MAX {
                ap[p][c] = ap[p - 1][c] * tr[c] * f;
            }
            let denom = 1.0 - tr[c] * f;
            ap[P_MAX][c] = if denom > 0.0 {
                ap[P_MAX - 1][c] * f * tr[c] / denom
            } else {
                0.0
            };
        }
        let mut phi = [0.0; P_MAX];
        for (p, v) in phi.iter_mut().enumerate() {
            *v = big_phi(p, gamma_o, gamma_t);
        }
        OutgoingTerms { ap, phi }
    }

    /// The trimmed-logistic azimuthal lobe of order p at azimuth difference `dphi` (pbrt's
    /// `phi_i - phi_o`), zero beyond [`Self::azimuthal_trim`].
    pub fn azimuthal(&self, dphi: f64, centre: f64) -> f64 {
        let d = wrapped(dphi - centre);
        if d.abs() > self.trim {
            return 0.0;
        }
        logistic(d, self.s) / self.trimmed_mass
    }

    /// pbrt's `fsum` (its `f * |cos theta_i|`) at offset h: the radiance kernel of one camera ray.
    pub fn fsum(&self, h: f64, wi: Dir, wo: Dir) -> [f64; 3] {
        let seen = self.seen_from(wo.theta);
        self.fsum_given(&self.longitudinal(wi.theta, wo.theta), &seen, h, wi, wo)
    }

    /// [`Self::fsum`] with its longitudinal lobes `m = longitudinal(t_i, t_o)` and `wo`'s
    /// [`SeenFrom`] given: they do not depend on `h`, so a mean over offsets computes them once.
    fn fsum_given(
        &self,
        m: &[f64; P_MAX + 1],
        seen: &SeenFrom,
        h: f64,
        wi: Dir,
        wo: Dir,
    ) -> [f64; 3] {
        let o = self.terms_at(seen, h);
        let dphi = wi.phi - wo.phi;
        let mut out = [0.0; 3];
        for p in 0..P_MAX {
            let n = self.azimuthal(dphi, o.phi[p]);
            for (c, v) in out.iter_mut().enumerate() {
                *v += m[p] * o.ap[p][c] * n;
            }
        }
        for (c, v) in out.iter_mut().enumerate() {
            *v += m[P_MAX] * o.ap[P_MAX][c] / TAU;
        }
        out
    }

    /// filum's `f(wi, wo)`: fsum averaged over the offsets `(h_k, w_k)` (weights summing to
    /// 1, a quadrature of `integral dh / 2` over [-1, 1]) times `sin t_o / sin t_i` (module
    /// docs).
    pub fn f(&self, wi: Dir, wo: Dir, offsets: &[(f64, f64)]) -> [f64; 3] {
        let m = self.longitudinal(wi.theta, wo.theta);
        let seen = self.seen_from(wo.theta);
        let mut acc = [0.0; 3];
        for &(h, w) in offsets {
            let v = self.fsum_given(&m, &seen, h, wi, wo);
            for c in 0..3 {
                acc[c] += w * v[c];
            }
        }
        let ratio = wo.sin_theta() / wi.sin_theta().max(1e-12);
        acc.map(|v| v * ratio)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_against_known_values() {
        // I0(1) = 1.2660658777520082, I0(5) = 27.239871823604442 (Abramowitz & Stegun 9.8).
        assert!((bessel_i0(1.0) - 1.2660658777520082).abs() < 1e-12);
        assert!((bessel_i0(5.0) - 27.239871823604442).abs() < 1e-6);
        assert!((log_bessel_i0(20.0) - 43558282.55955634f64.ln()).abs() < 1e-9);
        // Series and asymptotic branches meet smoothly.
        let (a, b) = (log_bessel_i0(50.0), log_bessel_i0(50.0 + 1e-9));
        assert!((a - b).abs() < 1e-7, "{a} {b}");
    }

    #[test]
    fn longitudinal_lobe_is_normalised() {
        // d'Eon et al.: integral of M_p(theta_i, theta_o) cos(theta_o) d theta_o = 1 over
        // [-pi/2, pi/2], i.e. integral over t_o in [0, pi] of M_p sin t_o dt_o = 1.
        let fib = ChiangFiber::new(ChiangParams {
            beta_m: 0.25,
            ..Default::default()
        })
        .unwrap();
        for t_i in [0.4f64, 1.2, 2.0] {
            let n = 20000;
            let mut s = [0.0; P_MAX + 1];
            for k in 0..n {
                let t_o = (k as f64 + 0.5) * PI / n as f64;
                let m = fib.longitudinal(t_i, t_o);
                for p in 0..=P_MAX {
                    s[p] += m[p] * t_o.sin() * PI / n as f64;
                }
            }
            for v in s {
                assert!((v - 1.0).abs() < 2e-3, "t_i {t_i}: {s:?}");
            }
        }
    }

    #[test]
    fn the_narrowest_lobe_accepted_is_still_normalised_and_peaks_at_its_crest() {
        // At MIN_BETA_M the exponent's rounding is still far below the lobe: each order's
        // M_p integrates to 1 over a window of 12 widths about the crest that
        // `longitudinal_peak` names, and the crest is the maximum (tilted scales move it).
        for alpha_deg in [0.0, 3.0] {
            let fib = ChiangFiber::new(ChiangParams {
                beta_m: MIN_BETA_M,
                alpha_deg,
                ..Default::default()
            })
            .unwrap();
            for t_o in [0.5f64, 1.3, 2.2] {
                for p in 0..=P_MAX {
                    let (crest, width) = fib.longitudinal_peak(p, t_o);
                    let n = 4000;
                    let (lo, hi) = (crest - 6.0 * width, crest + 6.0 * width);
                    let dt = (hi - lo) / n as f64;
                    // M_p is symmetric in its two directions' angles up to the tilt, so the
                    // normalisation over theta_i carries the weight sin t_i.
                    let s: f64 = (0..n)
                        .map(|k| {
                            let t_i = lo + (k as f64 + 0.5) * dt;
                            fib.longitudinal_order(p, t_i, t_o) * t_i.sin() * dt
                        })
                        .sum();
                    assert!(
                        (s - 1.0).abs() < 1e-3,
                        "alpha {alpha_deg} t_o {t_o} p {p}: {s}"
                    );
                    let at = |t: f64| fib.longitudinal_order(p, t, t_o);
                    assert!(at(crest) > at(crest + 0.5 * width));
                    assert!(at(crest) > at(crest - 0.5 * width));
                    assert_eq!(fib.longitudinal(crest, t_o)[p], at(crest));
                }
            }
        }
        let below = ChiangParams {
            beta_m: 0.5 * MIN_BETA_M,
            ..Default::default()
        };
        let e = ChiangFiber::new(below).unwrap_err().to_string();
        assert!(e.contains("beta_m"), "{e}");
    }

    #[test]
    fn pbrt_white_furnace_for_fsum() {
        // pbrt-v4's HairBxDF white furnace: integral of fsum over wi is 1 for sigma_a = 0.
        for &(bm, bn) in &[(0.2, 0.3), (0.5, 0.5), (0.3, 0.8)] {
            let fib = ChiangFiber::new(ChiangParams {
                beta_m: bm,
                beta_n: bn,
                ..Default::default()
            })
            .unwrap();
            let wo = Dir::new(1.1, 0.3);
            let (nt, np) = (200, 200);
            let mut sum = 0.0;
            for h in [-0.7, 0.1, 0.9] {
                for i in 0..nt {
                    let t = (i as f64 + 0.5) * PI / nt as f64;
                    for j in 0..np {
                        let p = (j as f64 + 0.5) * TAU / np as f64;
                        let v = fib.fsum(h, Dir::new(t, p), wo);
                        sum += (v[0] + v[1] + v[2]) / 3.0
                            * t.sin()
                            * (PI / nt as f64)
                            * (TAU / np as f64);
                    }
                }
            }
            let avg = sum / 3.0;
            assert!((avg - 1.0).abs() < 0.05, "beta_m {bm}, beta_n {bn}: {avg}");
        }
    }
}
