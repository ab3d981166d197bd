//! The analytic Chiang fiber behind the common [`Bcsdf`] interface, so that a renderer can
//! use it without a table.
//!
//! `eval` is filum's `f(wi, wo) = <fsum>_h sin t_o / sin t_i` ([`crate::chiang`]), the far
//! field's mean over the offset `h` across the width, `integral fsum dh / 2`, by a quadrature
//! over `n_h` offsets `(h_k, w_k)`, midpoints in `asin h` ([`crate::chiang::width_offsets`],
//! which says why not in `h`). Measured against 4096 offsets (`beta_n` 0.3, `alpha` 2 degrees,
//! `sigma_a` (0.1, 0.2, 0.4), green channel, 3000 random direction pairs, relative L2): 16
//! offsets give 0.013 where midpoints in `h` give 0.049, 32 give 0.0014 against 0.025. By
//! default `n_h` follows the lobes' logistic scale `s`, `clamp(ceil(2 / s), 8, 256)`
//! ([`ChiangBcsdf::offsets_for`]; 18 at the default, about 1%; 84 at `beta_n` 0.1, 197 at
//! 0.05, 0.3-0.4% each): fewer leave one glint per offset where the model is smooth. `M_p` does not depend on `h`: it is computed once per
//! evaluation, not once per offset.
//!
//! Sampling is pbrt-v4's `HairBxDF::Sample_f` with the fixed direction in pbrt's camera role,
//! made a mixture over the same offsets: `u[2]` picks an offset `h_k` (probability `w_k`),
//! then, remapped, the lobe `p` with probability proportional to the channel mean of
//! `A_p(h_k)`, then, remapped again, the azimuth from the trimmed logistic around
//! `Phi(p, h_k)`; `u[0]`, `u[1]` sample the longitudinal lobe `M_p` (d'Eon et al. 2011, as
//! pbrt). The density of the whole mixture is `pdf = sum_k w_k pdf_pbrt(w | h_k)`, exact, so
//! `weight = f / pdf` is unbiased.
//!
//! pbrt's sampler follows `fsum` with the *sampled* direction as the light; filum's `f(wi, ·)`
//! has the fixed one as the light. The two agree where the model is reciprocal (the Chiang
//! model is only approximately so): the pdf stays exact, only the variance pays.

use crate::chiang::{logistic_cdf, ChiangFiber, P_MAX};
use filum_core::{Bcsdf, BcsdfSample, Dir, Rgb, SampleError};
use std::f64::consts::{PI, TAU};

/// Fewest offsets across the width of the default quadrature ([`ChiangBcsdf::offsets_for`]).
pub const MIN_OFFSETS: usize = 8;

/// Most offsets of the default quadrature: an evaluation costs one `fsum` per offset (about
/// 0.2 us each; 4-5 us at the default 18, 50-70 us at 200-256), and a narrower azimuthal
/// roughness (`beta_n` under about 0.04, where 256 leave 2% at 0.03) is resolved by tabulating
/// the fiber (`filum tabulate` takes `max(64, 6 / s)` offsets) rather than at every shading
/// point.
pub const MAX_OFFSETS: usize = 256;

/// The Chiang et al. 2016 fiber as a [`Bcsdf`].
#[derive(Debug, Clone)]
pub struct ChiangBcsdf {
    fiber: ChiangFiber,
    /// `(h_k, w_k)`: the offsets and their weights (module docs).
    offsets: Vec<(f64, f64)>,
    /// `w_0 + ... + w_k`, for picking an offset.
    cumulative: Vec<f64>,
}

impl ChiangBcsdf {
    /// The model averaged over `n_h >= 1` offsets across the width (midpoints in `asin h`).
    pub fn new(fiber: ChiangFiber, n_h: usize) -> Self {
        let offsets = crate::chiang::width_offsets(n_h);
        let cumulative = offsets
            .iter()
            .scan(0.0, |acc, &(_, w)| {
                *acc += w;
                Some(*acc)
            })
            .collect();
        ChiangBcsdf {
            fiber,
            offsets,
            cumulative,
        }
    }

    /// The model with as many offsets as its azimuthal lobes need ([`Self::offsets_for`]).
    pub fn with_default_offsets(fiber: ChiangFiber) -> Self {
        let n = Self::offsets_for(&fiber);
        Self::new(fiber, n)
    }

    /// The default number of offsets: `clamp(ceil(2 / s), 8, 256)` for the azimuthal logistic
    /// scale `s` (about 1% from the converged far field where the clamp leaves it: module
    /// docs).
    pub fn offsets_for(fiber: &ChiangFiber) -> usize {
        let n = (2.0 / fiber.azimuthal_scale()).ceil();
        if n.is_finite() {
            (n as usize).clamp(MIN_OFFSETS, MAX_OFFSETS)
        } else {
            MAX_OFFSETS
        }
    }

    /// The number of offsets across the width.
    pub fn n_offsets(&self) -> usize {
        self.offsets.len()
    }

    /// The underlying model.
    pub fn fiber(&self) -> &ChiangFiber {
        &self.fiber
    }

    /// Lobe probabilities at offset `h` seen from the fixed direction `a` (channel means of
    /// `A_p`, normalised).
    fn lobe_pdf(ap: &[[f64; 3]; P_MAX + 1]) -> [f64; P_MAX + 1] {
        let mut w = [0.0; P_MAX + 1];
        for (p, v) in w.iter_mut().enumerate() {
            *v = (ap[p][0] + ap[p][1] + ap[p][2]) / 3.0;
        }
        let total: f64 = w.iter().sum();
        if total > 0.0 {
            w.iter_mut().for_each(|v| *v /= total);
        }
        w
    }

    /// pbrt's sampling density of `b` with `a` in the camera role, at offset `h`, given the
    /// longitudinal lobes `m = longitudinal(t_b, t_a)` (the same at every offset).
    fn pdf_at(&self, h: f64, a: Dir, b: Dir, m: &[f64; P_MAX + 1]) -> f64 {
        let o = self.fiber.outgoing_terms(a.theta, h);
        let lobe = Self::lobe_pdf(&o.ap);
        let dphi = b.phi - a.phi;
        let mut pdf = 0.0;
        for p in 0..P_MAX {
            pdf += m[p] * lobe[p] * self.fiber.azimuthal(dphi, o.phi[p]);
        }
        pdf + m[P_MAX] * lobe[P_MAX] / TAU
    }
}

/// Picks the bin of `w` (summing to 1) holding `u`; returns it and `u` remapped into [0, 1).
fn pick(w: &[f64], u: f64) -> (usize, f64) {
    let mut acc = 0.0;
    for (i, &p) in w.iter().enumerate() {
        if p > 0.0 && u < acc + p {
            return (i, ((u - acc) / p).clamp(0.0, 1.0 - f64::EPSILON));
        }
        acc += p;
    }
    let last = w.iter().rposition(|&p| p > 0.0).unwrap_or(0);
    (last, 1.0 - f64::EPSILON)
}

/// pbrt's inverse CDF of the logistic of scale `s` trimmed to [-pi, pi].
fn sample_trimmed_logistic(u: f64, s: f64) -> f64 {
    let (ca, cb) = (logistic_cdf(-PI, s), logistic_cdf(PI, s));
    let k = cb - ca;
    let x = -s * (1.0 / (u * k + ca) - 1.0).ln();
    x.clamp(-PI, PI)
}

impl Bcsdf for ChiangBcsdf {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        let f = self.fiber.f(wi, wo, &self.offsets);
        Rgb([f[0] as f32, f[1] as f32, f[2] as f32])
    }

    fn sample(&self, wi: Dir, u: [f64; 3]) -> Result<BcsdfSample, SampleError> {
        let last = self.offsets.len() - 1;
        let k = self.cumulative.partition_point(|&c| c <= u[2]).min(last);
        let (h, w) = self.offsets[k];
        let below = if k == 0 { 0.0 } else { self.cumulative[k - 1] };
        let uc = ((u[2] - below) / w).clamp(0.0, 1.0 - f64::EPSILON);
        let o = self.fiber.outgoing_terms(wi.theta, h);
        let lobe = Self::lobe_pdf(&o.ap);
        if lobe.iter().all(|&p| p <= 0.0) {
            return Err(SampleError::NoEnergy);
        }
        let (p, uc) = pick(&lobe, uc);
        // pbrt's angles of the fixed direction: sin(theta) = cos t, cos(theta) = sin t.
        let (sin_o, cos_o) = self.fiber.tilted(p, wi.theta.cos(), wi.theta.sin());
        let v = self.fiber.v[p];
        let u0 = u[0].max(1e-5);
        let cos_theta = 1.0 + v * (u0 + (1.0 - u0) * (-2.0 / v).exp()).ln();
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let sin_b = (-cos_theta * sin_o + sin_theta * (TAU * u[1]).cos() * cos_o).clamp(-1.0, 1.0);
        let dphi = if p < P_MAX {
            o.phi[p] + sample_trimmed_logistic(uc, self.fiber.azimuthal_scale())
        } else {
            TAU * uc
        };
        let wo = Dir::new(sin_b.acos(), wi.phi + dphi);
        let (f, pdf) = self.eval_pdf(wi, wo);
        BcsdfSample::from_eval(wo, f, pdf)
    }

    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        let m = self.fiber.longitudinal(wo.theta, wi.theta);
        self.offsets
            .iter()
            .map(|&(h, w)| w * self.pdf_at(h, wi, wo, &m))
            .sum::<f64>()
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        // `integral f dw_o` with the azimuth integrated exactly: each trimmed logistic `N_p`
        // integrates to 1 over a turn and the remainder is `1 / 2 pi`, so
        // `a = sum_k w_k integral sum_p M_p(t_i, t_o) A_p(t_o, h_k) sin^2 t_o / sin t_i dt_o`,
        // a 1D integral by the midpoint rule in t_o on steps of at most a 2.5th of the
        // narrowest longitudinal lobe (TT's `sqrt(v)`), and 512 at least. (A midpoint grid over
        // directions, 128 x 128 in (cos t, phi), as this was first written, missed lobes
        // narrower than its cells: 0.987 at beta_m = 0.02, 0.16 at 0.005, 0.74 at beta_n = 0.02
        // where the sampler's mean weight is 1.000, 1.000 and 0.96 +- 0.03.)
        let width = self.fiber.narrowest_longitudinal_width();
        let n = ((2.5 * PI / width).ceil() as usize).max(512);
        let dt = PI / n as f64;
        let mut a = [0.0f64; 3];
        for j in 0..n {
            let t_o = (j as f64 + 0.5) * dt;
            let m = self.fiber.longitudinal(wi.theta, t_o);
            let w = t_o.sin().powi(2) / wi.sin_theta().max(1e-12) * dt;
            for &(h, wk) in &self.offsets {
                let o = self.fiber.outgoing_terms(t_o, h);
                for (p, mp) in m.iter().enumerate() {
                    for (ac, ap) in a.iter_mut().zip(o.ap[p]) {
                        *ac += mp * ap * w * wk;
                    }
                }
            }
        }
        Rgb(a.map(|v| v as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ChiangParams;
    use rand::{RngExt, SeedableRng};

    fn model() -> ChiangBcsdf {
        let fib = ChiangFiber::new(ChiangParams {
            beta_m: 0.3,
            beta_n: 0.4,
            alpha_deg: 2.0,
            sigma_a: [0.2, 0.5, 1.0],
            ..Default::default()
        })
        .unwrap();
        ChiangBcsdf::new(fib, 4)
    }

    #[test]
    fn pdf_integrates_to_one() {
        let m = model();
        let wi = Dir::new(1.0, 0.4);
        let (nt, np) = (200usize, 200usize);
        let mut total = 0.0;
        for i in 0..nt {
            let ct = -1.0 + (i as f64 + 0.5) * 2.0 / nt as f64;
            for j in 0..np {
                let wo = Dir::new(ct.acos(), (j as f64 + 0.5) * TAU / np as f64);
                total += m.pdf(wi, wo) * (2.0 / nt as f64) * (TAU / np as f64);
            }
        }
        assert!((total - 1.0).abs() < 0.01, "pdf integrates to {total}");
    }

    #[test]
    fn sampled_weights_average_to_the_albedo() {
        // The sampler's weight f/pdf estimates the albedo for any exact pdf; pbrt's
        // consistency test, here against filum's quadrature albedo.
        let m = model();
        let wi = Dir::new(1.2, 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let n = 200_000;
        let mut acc = [0.0f64; 3];
        let mut acc2 = [0.0f64; 3];
        for _ in 0..n {
            if let Ok(s) = m.sample(wi, [rng.random(), rng.random(), rng.random()]) {
                for c in 0..3 {
                    let w = s.weight.0[c] as f64;
                    acc[c] += w;
                    acc2[c] += w * w;
                }
                // Returned pdf is the density pdf() reports.
                let p = m.pdf(wi, s.wo);
                assert!((p - s.pdf).abs() <= 1e-9 * p.max(1e-9), "{p} {}", s.pdf);
            }
        }
        let alb = m.albedo(wi);
        for c in 0..3 {
            let mean = acc[c] / n as f64;
            let se = ((acc2[c] / n as f64 - mean * mean) / n as f64).sqrt();
            let want = alb.0[c] as f64;
            assert!(
                (mean - want).abs() < 4.0 * se + 2e-3,
                "channel {c}: mean weight {mean} +- {se}, albedo {want}"
            );
        }
    }

    #[test]
    fn the_albedo_follows_narrow_lobes_and_agrees_with_quadrature_on_wide_ones() {
        // Rough: a dense midpoint quadrature over directions is accurate, and the albedo's
        // exact azimuth and 1D theta integral agree with it.
        let m = model();
        for wi in [Dir::new(1.2, 0.0), Dir::new(0.4, 1.0)] {
            let (nt, np) = (400usize, 400usize);
            let mut q = [0.0f64; 3];
            let dw = (2.0 / nt as f64) * (TAU / np as f64);
            for i in 0..nt {
                let ct = -1.0 + (i as f64 + 0.5) * 2.0 / nt as f64;
                for j in 0..np {
                    let wo = Dir::new(ct.acos(), (j as f64 + 0.5) * TAU / np as f64);
                    let f = m.eval(wi, wo);
                    for c in 0..3 {
                        q[c] += f.0[c] as f64 * dw;
                    }
                }
            }
            let a = m.albedo(wi);
            for c in 0..3 {
                let d = (a.0[c] as f64 - q[c]).abs();
                assert!(
                    d < 2e-3 * q[c],
                    "wi {wi:?} channel {c}: {} against {}",
                    a.0[c],
                    q[c]
                );
            }
        }
        // Glossy and clear: lobes of 0.1 degrees, which a direction grid misses; the model
        // keeps its energy near the cone, and the albedo is the random sampler's mean weight.
        let glossy = ChiangBcsdf::new(
            ChiangFiber::new(ChiangParams {
                beta_m: 0.005,
                ..Default::default()
            })
            .unwrap(),
            MIN_OFFSETS,
        );
        let wi = Dir::new(1.2, 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let n = 100_000;
        let mean: f64 = (0..n)
            .filter_map(|_| {
                glossy
                    .sample(wi, [rng.random(), rng.random(), rng.random()])
                    .ok()
            })
            .map(|s| s.weight.mean() as f64)
            .sum::<f64>()
            / n as f64;
        let a = glossy.albedo(wi).mean() as f64;
        assert!((a - mean).abs() < 2e-3, "albedo {a}, mean weight {mean}");
        assert!((a - 1.0).abs() < 0.01, "albedo {a}");
        // Neither A_p nor the azimuthal lobes' integrals depend on beta_n, so neither does
        // the albedo (for the same offsets): a direction grid read 0.74 at beta_n = 0.02 where
        // it is 0.99.
        let with_beta_n = |beta_n| {
            ChiangBcsdf::new(
                ChiangFiber::new(ChiangParams {
                    beta_n,
                    ..Default::default()
                })
                .unwrap(),
                16,
            )
            .albedo(wi)
        };
        assert_eq!(with_beta_n(0.02), with_beta_n(0.3));
    }

    /// The relative L2 distance of `f` from `reference` (green channel) over `n` random
    /// direction pairs.
    fn relative_l2(
        reference: &ChiangBcsdf,
        f: impl Fn(Dir, Dir) -> f64,
        n: usize,
        rng: &mut rand_pcg::Pcg64Mcg,
    ) -> f64 {
        let (mut d, mut norm) = (0.0, 0.0);
        for _ in 0..n {
            let mut dir = || {
                Dir::new(
                    (1.0 - 2.0 * rng.random::<f64>()).acos(),
                    TAU * rng.random::<f64>(),
                )
            };
            let (wi, wo) = (dir(), dir());
            let r = reference.eval(wi, wo).0[1] as f64;
            d += (f(wi, wo) - r).powi(2);
            norm += r * r;
        }
        (d / norm).sqrt()
    }

    #[test]
    fn the_default_offsets_resolve_the_far_field_where_midpoints_in_h_left_glints() {
        // The far field `integral fsum dh / 2` by 1024 offsets, against the default quadrature
        // and against as many midpoints in h, over random direction pairs.
        let fib = ChiangFiber::new(ChiangParams {
            alpha_deg: 2.0,
            sigma_a: [0.1, 0.2, 0.4],
            ..Default::default()
        })
        .unwrap();
        let m = ChiangBcsdf::with_default_offsets(fib.clone());
        let n = m.n_offsets();
        assert_eq!(n, 18, "2 / s at beta_n 0.3");
        let reference = ChiangBcsdf::new(fib.clone(), 1024);
        let h_midpoints: Vec<(f64, f64)> = (0..n)
            .map(|k| (-1.0 + (2 * k + 1) as f64 / n as f64, 1.0 / n as f64))
            .collect();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
        let e_default = relative_l2(&reference, |a, b| m.eval(a, b).0[1] as f64, 1000, &mut rng);
        let e_h = relative_l2(
            &reference,
            |a, b| fib.f(a, b, &h_midpoints)[1],
            1000,
            &mut rng,
        );
        assert!(e_default < 0.015, "default offsets: {e_default}");
        assert!(
            e_h > 2.0 * e_default,
            "midpoints in h: {e_h}, in asin h: {e_default}"
        );
        // A glossy fiber takes more offsets (197 at beta_n 0.05), and they resolve it too;
        // 64, the first cap, left 0.197.
        let glossy = ChiangFiber::new(ChiangParams {
            beta_n: 0.05,
            ..fib.params
        })
        .unwrap();
        let m = ChiangBcsdf::with_default_offsets(glossy.clone());
        assert_eq!(m.n_offsets(), 197);
        let reference = ChiangBcsdf::new(glossy, 1024);
        let e = relative_l2(&reference, |a, b| m.eval(a, b).0[1] as f64, 300, &mut rng);
        assert!(e < 0.015, "beta_n 0.05: {e}");
        // Narrower lobes take more offsets, up to the cap.
        let narrow = |beta_n| {
            ChiangBcsdf::offsets_for(
                &ChiangFiber::new(ChiangParams {
                    beta_n,
                    ..Default::default()
                })
                .unwrap(),
            )
        };
        assert_eq!(narrow(1.0), MIN_OFFSETS);
        assert_eq!(narrow(0.01), MAX_OFFSETS);
    }

    #[test]
    fn histogram_matches_pdf() {
        // pbrt-v4's chi-square test: 10^5 samples against the integrated pdf on a theta-phi
        // grid, cells expecting fewer than 5 samples pooled.
        let m = model();
        for wi in [Dir::new(0.8, 1.0), Dir::new(2.2, 4.0)] {
            let stat = filum_testing::chi_square(&m, wi, 16, 32, 100_000, 9);
            assert!(stat.p_value > 0.001, "wi {wi:?}: {stat:?}");
        }
    }
}
