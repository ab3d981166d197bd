//! Gaussian components on the parameter domain of an outgoing slice.
//!
//! filum fits in the equal-area domain `x = (u, p) = (cos t, phi)`: its measure `du dp` *is*
//! the solid angle, so a normalised density in (u, p) is directly a pdf per steradian, with no
//! Jacobian and no `1/sin t` blow-up at the poles. Each Gaussian is **wrapped** in phi (its
//! density is the sum over images `p + 2 pi k`, so lobes that cross phi = 0 need one
//! component, not two) and **truncated** to `u in [-1, 1]` (divided by its mass `Z` there, so
//! the mixture is a normalised pdf on the sphere). Sampling is exact: u from the truncated
//! marginal by inverse CDF, then phi from the conditional Gaussian, then wrapped.
//!
//! The same wrapping and truncation work in `(t, phi)` ([`Param::ThetaPhiWrapped`], density per
//! steradian `p / sin t`), which measures better on fiber tables (filum's f vanishes like
//! `sin t_o` at the poles, a square-root cusp in cos t but smooth in t). The paper's
//! parameterisation, `(t, phi)` with plain Gaussians, is kept as [`Param::ThetaPhi`] to measure
//! what the above fixes: nothing is wrapped or renormalised there, and sampling is not offered.

use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// The parameter domain of the mixtures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Param {
    /// `(t, phi)`, wrapped in phi, truncated to t in [0, pi] and renormalised; density per
    /// steradian `p / sin t` (filum's default: measured best, see docs/compress.md).
    #[default]
    ThetaPhiWrapped,
    /// `(cos t, phi)`, equal-area: wrapped in phi, truncated to cos t in [-1, 1]; density per
    /// steradian `p`.
    CosTheta,
    /// `(t, phi)` with plain Gaussians, as in the paper: nothing wrapped or renormalised
    /// (for comparison; not normalised on the sphere, so not sampled).
    ThetaPhi,
}

impl Param {
    /// The domain coordinates of a direction's angles.
    #[inline]
    pub fn coords(self, theta: f64, phi: f64) -> [f64; 2] {
        match self {
            Param::CosTheta => [theta.cos(), phi],
            Param::ThetaPhi | Param::ThetaPhiWrapped => [theta, phi],
        }
    }

    /// The direction's theta from its first domain coordinate.
    #[inline]
    pub fn theta(self, x0: f64) -> f64 {
        match self {
            Param::CosTheta => x0.clamp(-1.0, 1.0).acos(),
            Param::ThetaPhi | Param::ThetaPhiWrapped => x0.clamp(0.0, PI),
        }
    }

    /// Density per steradian from density per unit domain area at theta.
    #[inline]
    pub fn jacobian(self, theta: f64) -> f64 {
        match self {
            Param::CosTheta => 1.0,
            Param::ThetaPhi | Param::ThetaPhiWrapped => theta.sin().max(1e-12),
        }
    }

    /// Whether phi is treated as periodic and components renormalised on the domain (the
    /// mixture is then an exact pdf on the sphere and can be sampled).
    pub fn wraps(self) -> bool {
        self != Param::ThetaPhi
    }

    /// The bounds of the first coordinate.
    pub fn bounds(self) -> (f64, f64) {
        match self {
            Param::CosTheta => (-1.0, 1.0),
            Param::ThetaPhi | Param::ThetaPhiWrapped => (0.0, PI),
        }
    }
}

/// A 2D Gaussian: mean and covariance `[xx, xy, yy]` in domain coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gauss2 {
    /// Mean `(u or t, phi)`.
    pub mean: [f64; 2],
    /// Covariance `[s_xx, s_xy, s_yy]`.
    pub cov: [f64; 3],
}

impl Gauss2 {
    /// Determinant of the covariance.
    pub fn det(&self) -> f64 {
        self.cov[0] * self.cov[2] - self.cov[1] * self.cov[1]
    }

    /// True when the covariance is symmetric positive definite and everything is finite.
    pub fn is_valid(&self) -> bool {
        self.mean.iter().chain(&self.cov).all(|v| v.is_finite())
            && self.cov[0] > 0.0
            && self.cov[2] > 0.0
            && self.det() > 0.0
    }
}

/// Standard normal CDF.
#[inline]
pub fn norm_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// Inverse standard normal CDF (Acklam's rational approximation, relative error < 1.2e-9:
/// far below what any histogram test can see, and cheaper than a refined inverse).
#[allow(clippy::excessive_precision)] // the published coefficients, as printed
pub fn norm_inv_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let plow = 0.02425;
    if p < plow {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - plow {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    }
}

/// Largest conditional phi spread a wrapped component may have (EM caps it): up to here the
/// wrapped normal is the sum of its two nearest images (the others lie 2 pi away or more and
/// weigh < e^-13.7 = 1e-6 of the peak), which keeps evaluation to two exponentials. Broader,
/// band-like lobes take several components.
pub const MAX_WRAP_SD: f64 = 1.2;

/// The wrapped normal density on the circle, `sum_k N(x + 2 pi k; 0, sd)`, by images: the
/// nearest one alone below `sd = 0.5` (others < e^-19.7 relative), the nearest two up to
/// [`MAX_WRAP_SD`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct WrappedNormal {
    sd: f64,
    inv_var: f64,
    norm: f64,
    /// `ln norm`, kept so that EM's log-densities take no logarithm per point.
    ln_norm: f64,
    wraps: bool,
}

impl WrappedNormal {
    fn new(sd: f64, wraps: bool) -> Self {
        let sd = if wraps { sd.min(MAX_WRAP_SD) } else { sd };
        let norm = 1.0 / ((TAU).sqrt() * sd);
        WrappedNormal {
            sd,
            inv_var: 1.0 / (sd * sd),
            norm,
            ln_norm: norm.ln(),
            wraps,
        }
    }

    #[inline]
    fn density(&self, x: f64) -> f64 {
        if !self.wraps {
            return self.norm * (-0.5 * x * x * self.inv_var).exp();
        }
        let x = wrap_diff(x);
        let g = |d: f64| (-0.5 * d * d * self.inv_var).exp();
        if self.sd < 0.5 {
            self.norm * g(x)
        } else {
            // The nearest two images; the third lies 2 pi away or more (< 1e-6 of the peak).
            self.norm * (g(x) + g(x - TAU.copysign(x)))
        }
    }

    #[inline]
    fn log_density(&self, x: f64) -> f64 {
        if !self.wraps || self.sd < 0.5 {
            let x = if self.wraps { wrap_diff(x) } else { x };
            return self.ln_norm - 0.5 * x * x * self.inv_var;
        }
        // ln of the two images' sum as the nearer's exponent plus ln(1 + e^(b - a)): one
        // exponential and no underflow in the far tail.
        let x = wrap_diff(x);
        let other = x - TAU.copysign(x);
        let a = -0.5 * x * x * self.inv_var;
        let b = -0.5 * other * other * self.inv_var;
        // Below -37, e^(b - a) < 2^-53 and 1 + e^(b - a) rounds to 1: the same result
        // without an exponential and a logarithm.
        if b - a < -37.0 {
            return self.ln_norm + a;
        }
        self.ln_norm + a + (1.0 + (b - a).exp()).ln()
    }
}

/// A prepared component as EM's E-step reads it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EmTerms {
    pub(crate) mean: [f64; 2],
    pub(crate) inv_var_u: f64,
    /// Of phi on u.
    pub(crate) slope: f64,
    /// Of the phi conditional.
    pub(crate) inv_var_phi: f64,
    /// The log of the untruncated normalisers' product.
    pub(crate) ln_norm: f64,
    /// The phi conditional sums two images (else the nearest alone).
    pub(crate) wide: bool,
}

/// A component prepared for fast evaluation and sampling: the truncated marginal in u (or t)
/// and the wrapped conditional in phi, `N(u) / Z * WN(phi - mean_phi - slope (u - mean_u))`,
/// which is the 2D Gaussian wrapped in phi and truncated in u.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prepared {
    mean: [f64; 2],
    inv_var_u: f64,
    /// `1 / (sqrt(2 pi) sd_u Z)`.
    norm_u: f64,
    /// `ln norm_u`.
    ln_norm_u: f64,
    sd_u: f64,
    cdf_lo: f64,
    cdf_hi: f64,
    slope: f64,
    cond: WrappedNormal,
    param: Param,
}

impl Prepared {
    /// Prepares `g` for the domain `param` (truncated to u in [-1, 1] for `CosTheta`).
    pub fn new(g: &Gauss2, param: Param) -> Self {
        Self::build(g, param, true)
    }

    /// Prepares `g` without the truncation normaliser (the density EM's closed-form M-step
    /// assumes).
    pub fn untruncated(g: &Gauss2, param: Param) -> Self {
        Self::build(g, param, false)
    }

    fn build(g: &Gauss2, param: Param, truncate: bool) -> Self {
        let sd_u = g.cov[0].sqrt();
        let (cdf_lo, cdf_hi) = if param.wraps() {
            let (lo, hi) = param.bounds();
            (
                norm_cdf((lo - g.mean[0]) / sd_u),
                norm_cdf((hi - g.mean[0]) / sd_u),
            )
        } else {
            (0.0, 1.0)
        };
        let z = if truncate {
            (cdf_hi - cdf_lo).max(1e-300)
        } else {
            1.0
        };
        let cond_sd = (g.det() / g.cov[0]).max(1e-300).sqrt();
        let norm_u = 1.0 / (TAU.sqrt() * sd_u * z);
        Prepared {
            mean: g.mean,
            inv_var_u: 1.0 / g.cov[0],
            norm_u,
            ln_norm_u: norm_u.ln(),
            sd_u,
            cdf_lo,
            cdf_hi,
            slope: g.cov[1] / g.cov[0],
            cond: WrappedNormal::new(cond_sd, param.wraps()),
            param,
        }
    }

    /// The Gaussian's mass in the domain's range of u (or t) before truncation (1 where
    /// nothing is truncated).
    pub fn domain_mass(&self) -> f64 {
        self.cdf_hi - self.cdf_lo
    }

    /// Density in domain coordinates at `x` (normalised over the domain for `CosTheta`).
    #[inline]
    pub fn density(&self, x: [f64; 2]) -> f64 {
        let du = x[0] - self.mean[0];
        let e = -0.5 * du * du * self.inv_var_u;
        // Beyond 9 standard deviations in u the component is < e^-40 of its peak: skip phi.
        if e < -40.0 {
            return 0.0;
        }
        self.norm_u * e.exp() * self.cond.density(x[1] - self.mean[1] - self.slope * du)
    }

    /// `ln` of [`Self::density`], accurate far in the tails.
    #[inline]
    pub fn log_density(&self, x: [f64; 2]) -> f64 {
        let du = x[0] - self.mean[0];
        self.ln_norm_u - 0.5 * du * du * self.inv_var_u
            + self.cond.log_density(x[1] - self.mean[1] - self.slope * du)
    }

    /// What EM's vectorised E-step needs of the component ([`crate::estep`]).
    pub(crate) fn em_terms(&self) -> EmTerms {
        EmTerms {
            mean: self.mean,
            inv_var_u: self.inv_var_u,
            slope: self.slope,
            inv_var_phi: self.cond.inv_var,
            ln_norm: self.ln_norm_u + self.cond.ln_norm,
            wide: self.cond.wraps && self.cond.sd >= 0.5,
        }
    }

    /// The parameters of the fast evaluation path: `(mean, inv_var_u, slope, inv_var_phi,
    /// norm)` with `norm = norm_u * norm_phi`, so that
    /// `density = norm exp(-du^2 inv_var_u / 2) sum_images exp(-dp^2 inv_var_phi / 2)`.
    pub fn fast_params(&self) -> ([f64; 2], f64, f64, f64, f64) {
        (
            self.mean,
            self.inv_var_u,
            self.slope,
            self.cond.inv_var,
            self.norm_u * self.cond.norm,
        )
    }

    /// Draws a point of the domain from two uniforms (exact inversion; wrapped domains only).
    pub fn sample(&self, v: [f64; 2]) -> [f64; 2] {
        let p = self.cdf_lo + (self.cdf_hi - self.cdf_lo) * v[0];
        let (lo, hi) = self.param.bounds();
        let u = (self.mean[0] + self.sd_u * norm_inv_cdf(p)).clamp(lo, hi);
        let phi =
            self.mean[1] + self.slope * (u - self.mean[0]) + self.cond.sd * norm_inv_cdf(v[1]);
        [u, filum_core::frame::wrap_phi(phi)]
    }
}

/// Wraps an angle difference to [-pi, pi).
#[inline]
pub fn wrap_diff(d: f64) -> f64 {
    // The turns to take off, `floor(q)`, are 0 for most differences: tested on `q` itself (not
    // on `d`, whose rounding near +-pi can differ), so that the result is bit for bit the
    // formula's while most calls skip libm's `floor` (7% of an EM fit; x86-64's baseline has no
    // rounding instruction).
    let q = (d + PI) / TAU;
    if (0.0..1.0).contains(&q) {
        d
    } else {
        d - TAU * q.floor()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapped_differences_land_in_range() {
        for i in -4000..4000 {
            let d = i as f64 * 0.00731 + 1e-3;
            let w = wrap_diff(d);
            let turns = (d - w) / TAU;
            assert!((-PI..PI).contains(&w), "{d} -> {w}");
            assert!((turns - turns.round()).abs() < 1e-12, "{d} -> {w}");
        }
        // Bit for bit the formula, at the seams too (the image an exact antipode takes
        // decides EM's fits on coarse grids), where the in-range test skips `floor`.
        let formula = |d: f64| d - TAU * ((d + PI) / TAU).floor();
        let mut ds = vec![0.0, -0.0, f64::NAN, f64::INFINITY, 1e300, -1e300];
        for c in [-3.0 * PI, -PI, PI, 3.0 * PI, TAU, -TAU] {
            let mut x = c;
            let mut y = c;
            for _ in 0..64 {
                ds.extend([x, y]);
                x = f64::from_bits(x.to_bits() + 1);
                y = f64::from_bits(y.to_bits() - 1);
            }
        }
        ds.extend((-4000..4000).map(|i| i as f64 * 0.00731 + 1e-3));
        for d in ds {
            assert_eq!(wrap_diff(d).to_bits(), formula(d).to_bits(), "{d}");
        }
    }

    #[test]
    fn log_density_is_the_log_of_the_density() {
        // Narrow (one image) and wide (two images) conditionals, near and far from the mean:
        // EM's log-sum-exp form must agree with the density the model evaluates.
        for cov in [[0.01, 0.0, 0.04], [0.05, 0.01, 0.5], [0.2, -0.05, 1.4]] {
            let g = Gauss2 {
                mean: [0.3, 5.9],
                cov,
            };
            let p = Prepared::untruncated(&g, Param::ThetaPhiWrapped);
            for i in 0..200 {
                for j in 0..200 {
                    let x = [-1.0 + 0.01 * i as f64, TAU * j as f64 / 200.0];
                    let d = p.density(x);
                    if d > 1e-200 {
                        let e = (p.log_density(x) - d.ln()).abs();
                        assert!(e < 1e-9 * d.ln().abs().max(1.0), "{cov:?} {x:?}: {e}");
                    }
                }
            }
        }
    }

    #[test]
    fn inverse_cdf_inverts() {
        for &p in &[1e-12, 1e-6, 0.01, 0.2, 0.5, 0.77, 0.99, 1.0 - 1e-9] {
            let x = norm_inv_cdf(p);
            assert!(
                (norm_cdf(x) - p).abs() < 2e-9 * p.min(1.0 - p).max(1e-3),
                "{p}: {}",
                norm_cdf(x)
            );
        }
    }

    #[test]
    fn truncated_wrapped_density_is_normalised() {
        for g in [
            Gauss2 {
                mean: [0.95, 0.1],
                cov: [0.01, 0.003, 0.5],
            },
            Gauss2 {
                mean: [-0.2, 6.0],
                cov: [0.3, -0.1, 4.0],
            },
            Gauss2 {
                mean: [0.0, 3.0],
                cov: [0.001, 0.0, 0.002],
            },
            Gauss2 {
                mean: [0.5, 1.0],
                cov: [0.02, 0.05, 9.0],
            },
        ] {
            let p = Prepared::new(&g, Param::CosTheta);
            let q = Prepared::new(
                &Gauss2 {
                    mean: [(g.mean[0] + 1.0) * 1.5, g.mean[1]],
                    cov: g.cov,
                },
                Param::ThetaPhiWrapped,
            );
            let (nu, np) = (800, 1600);
            let (mut s, mut st) = (0.0, 0.0);
            for i in 0..nu {
                for j in 0..np {
                    let x = [
                        -1.0 + 2.0 * (i as f64 + 0.5) / nu as f64,
                        TAU * (j as f64 + 0.5) / np as f64,
                    ];
                    s += p.density(x) * (2.0 / nu as f64) * (TAU / np as f64);
                    let xt = [PI * (i as f64 + 0.5) / nu as f64, x[1]];
                    st += q.density(xt) * (PI / nu as f64) * (TAU / np as f64);
                }
            }
            assert!((s - 1.0).abs() < 1e-4, "{g:?}: {s}");
            assert!((st - 1.0).abs() < 1e-4, "theta-phi {g:?}: {st}");
            // The Fourier and image forms agree where they meet.
            let (a, b) = (
                WrappedNormal::new(1.2 - 1e-9, true),
                WrappedNormal::new(1.2, true),
            );
            for x in [0.0, 1.0, 3.0] {
                assert!((a.density(x) - b.density(x)).abs() < 1e-8, "{x}");
            }
        }
    }
}
