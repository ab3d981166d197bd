//! EM's E-step as one pass over the components per cell, in arrays (structure of arrays) and
//! without library calls in the inner loop, so that it vectorises.
//!
//! A component's weighted log-density at a cell is `t + ln(1 + e^(b - a))`: `t = ln w + ln
//! norm - du^2 / (2 var_u) + a`, with `a = -dp^2 / (2 var_phi)` at the phi image nearest the
//! component and `b` the same at the second image (`dp - 2 pi sign(dp)`), whose term counts
//! only for a wide component (the nearest image alone below a spread of 0.5,
//! `gaussian::WrappedNormal`). With `m` the largest `t` of the cell, the responsibilities are
//! `r_j = e^(t_j - m) (1 + wide_j e^(b_j - a_j)) / s` with `s` their sum, and the cell's
//! log-likelihood `m + ln s`: no logarithm per component (the earlier form took `ln(1 + e^x)`
//! for every wide one) and one per cell. `m` is the largest nearer-image term, not the largest
//! log-density; each factor `1 + e^(b - a)` is at most 2, so nothing overflows.
//!
//! The exponentials are [`exp_neg`], a polynomial with its own range reduction: libm's `exp`
//! and `floor` were 31% and 7% of a K = 32 fit, one call per component and cell. The pass
//! uses plain multiplies and adds (no fused multiply-add), so the build compiled for AVX2 and
//! the baseline one give the same bits: the fitted models do not depend on the processor.
//! Its results equal the libm form's to rounding (`e_step_agrees_with_the_library_form`).

use crate::em::Point;
use crate::gaussian::EmTerms;
use std::f64::consts::{LOG2_E, TAU};

/// The components of one E-step, one array per parameter.
#[derive(Default)]
pub(crate) struct Components {
    /// `ln w + ln norm`.
    c: Vec<f64>,
    mu_u: Vec<f64>,
    /// `-1 / (2 var_u)`.
    hu: Vec<f64>,
    mu_p: Vec<f64>,
    slope: Vec<f64>,
    /// `-1 / (2 var_phi)` of the conditional.
    hp: Vec<f64>,
    /// 1 where the second phi image counts, else 0.
    wide: Vec<f64>,
    /// Per cell: each component's `b - a`.
    gap: Vec<f64>,
    wraps: bool,
}

impl Components {
    /// Refills the arrays from `(terms, ln w)` per component (`Prepared::em_terms`).
    pub(crate) fn fill(&mut self, comps: impl Iterator<Item = (EmTerms, f64)>, wraps: bool) {
        for v in [
            &mut self.c,
            &mut self.mu_u,
            &mut self.hu,
            &mut self.mu_p,
            &mut self.slope,
            &mut self.hp,
            &mut self.wide,
        ] {
            v.clear();
        }
        for (t, ln_w) in comps {
            self.c.push(ln_w + t.ln_norm);
            self.mu_u.push(t.mean[0]);
            self.hu.push(-0.5 * t.inv_var_u);
            self.mu_p.push(t.mean[1]);
            self.slope.push(t.slope);
            self.hp.push(-0.5 * t.inv_var_phi);
            self.wide.push(if t.wide { 1.0 } else { 0.0 });
        }
        self.gap.resize(self.c.len(), 0.0);
        self.wraps = wraps;
    }
}

/// Responsibilities of every cell into `resp` (cell-major, `k` a cell), returning the
/// weighted mean log-likelihood and the worst-explained cell of positive weight.
pub(crate) fn e_step(
    points: &[Point],
    comps: &mut Components,
    resp: &mut [f64],
    total: f64,
) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        return unsafe { e_step_avx2(points, comps, resp, total) };
    }
    e_step_generic(points, comps, resp, total)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn e_step_avx2(
    points: &[Point],
    comps: &mut Components,
    resp: &mut [f64],
    total: f64,
) -> (f64, usize) {
    e_step_generic(points, comps, resp, total)
}

#[inline(always)]
fn e_step_generic(
    points: &[Point],
    comps: &mut Components,
    resp: &mut [f64],
    total: f64,
) -> (f64, usize) {
    let k = comps.c.len();
    let inv_total = 1.0 / total;
    let (mut ll, mut worst) = (0.0, (f64::INFINITY, 0usize));
    let Components {
        c,
        mu_u,
        hu,
        mu_p,
        slope,
        hp,
        wide,
        gap,
        wraps,
    } = comps;
    let (c, mu_u, hu, mu_p) = (&c[..k], &mu_u[..k], &hu[..k], &mu_p[..k]);
    let (slope, hp, wide, gap) = (&slope[..k], &hp[..k], &wide[..k], &mut gap[..k]);
    for (i, p) in points.iter().enumerate() {
        let (x, w) = (p.x, p.w);
        let r = &mut resp[i * k..(i + 1) * k];
        // The loops that vectorise hold no reduction (a sum or maximum in order would keep
        // them scalar); the maximum and the sum are short loops of their own.
        for j in 0..k {
            let du = x[0] - mu_u[j];
            let d = x[1] - mu_p[j] - slope[j] * du;
            let dp = if *wraps { wrap(d) } else { d };
            let a = hp[j] * dp * dp;
            let other = dp - TAU.copysign(dp);
            // At most 0 where the second image counts (|dp| <= pi); elsewhere unused.
            gap[j] = (hp[j] * other * other - a).min(0.0);
            r[j] = c[j] + hu[j] * du * du + a;
        }
        let mx = r.iter().fold(f64::NEG_INFINITY, |m, &t| m.max(t));
        for j in 0..k {
            r[j] = exp_neg(r[j] - mx) * (1.0 + wide[j] * exp_neg(gap[j]));
        }
        let s: f64 = r.iter().sum();
        let inv = 1.0 / s;
        r.iter_mut().for_each(|v| *v *= inv);
        let lp = mx + s.ln();
        ll += w * inv_total * lp;
        if w > 0.0 && lp < worst.0 {
            worst = (lp, i);
        }
    }
    (ll, worst.1)
}

/// `1.5 * 2^52`: added to and taken from an f64 below 2^51 in magnitude, it rounds it to the
/// nearest integer, which the sum's low mantissa bits then hold (casts would not vectorise).
const ROUND: f64 = 6_755_399_441_055_744.0;

/// An angle difference wrapped to about `[-pi, pi]`, branch-free. Either image of an exact
/// antipode gives the E-step the same density, so its rounding there does not matter.
#[inline(always)]
fn wrap(d: f64) -> f64 {
    let q = d * (1.0 / TAU);
    let n = (q + ROUND) - ROUND;
    d - TAU * n
}

/// `e^x` for `x <= 0` (1 above), 0 below -708 (where libm's result turns subnormal; a responsibility of
/// e^-708 of the largest is nothing): `x log2(e) = n + f` with `n` the nearest integer, `e^x =
/// 2^n e^r` with `r = x - n ln 2` (ln 2 in two parts, so that `n ln2_hi` is exact) in
/// `[-0.35, 0.35]`, `e^r` by its Taylor series to degree 13 (the next term is 4e-18 of it).
#[inline(always)]
pub(crate) fn exp_neg(x: f64) -> f64 {
    // fdlibm's split of ln 2: the high part's low 32 bits are zero, so `n ln2_hi` is exact.
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    let keep = x >= -708.0;
    let x = x.clamp(-708.0, 0.0);
    let y = x * LOG2_E + ROUND;
    let n = y - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Horner from the top: 1/13!, 1/12!, ..., 1/1!, 1.
    const C: [f64; 14] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let mut p = C[0];
    for c in &C[1..] {
        p = p * r + c;
    }
    // The integer n is in y's low mantissa bits, offset by ROUND's own.
    let bits = (y.to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(1023)) << 52;
    if keep {
        p * f64::from_bits(bits)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn exp_neg_is_the_exponential_to_rounding() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -708.0 * i as f64 / 200_000.0;
            let e = (exp_neg(x) - x.exp()).abs() / x.exp();
            worst = worst.max(e);
        }
        assert!(worst < 4e-16, "relative error {worst}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-709.0), 0.0);
        assert_eq!(exp_neg(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn the_avx2_pass_gives_the_baseline_bits() {
        // Wide and narrow components at cells all over the domain: the pass compiled for AVX2
        // (where the processor has it) and the baseline one agree bit for bit, so a model
        // file does not depend on the processor that fitted it.
        let k = 13;
        let mut comps = Components::default();
        comps.fill(
            (0..k).map(|j| {
                let f = j as f64;
                let wide = j % 3 == 0;
                let t = EmTerms {
                    mean: [0.1 * f, 0.45 * f],
                    inv_var_u: 1.0 + f,
                    slope: 0.1 - 0.02 * f,
                    inv_var_phi: if wide { 0.8 } else { 40.0 + f },
                    ln_norm: -f,
                    wide,
                };
                (t, -0.1 * f)
            }),
            true,
        );
        let points: Vec<Point> = (0..500)
            .map(|i| Point {
                x: [(i % 37) as f64 * 0.07, (i % 53) as f64 * 0.119],
                w: 1.0 + (i % 5) as f64,
                spread: [0.0; 2],
            })
            .collect();
        let (mut a, mut b) = (vec![0.0; 500 * k], vec![0.0; 500 * k]);
        let ra = e_step(&points, &mut comps, &mut a, 1500.0);
        let rb = e_step_generic(&points, &mut comps, &mut b, 1500.0);
        assert_eq!(ra.0.to_bits(), rb.0.to_bits());
        assert_eq!(ra.1, rb.1);
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn wrap_lands_within_half_a_turn() {
        for i in -4000..4000 {
            let d = i as f64 * 0.00731 + 1e-3;
            let w = wrap(d);
            assert!(w.abs() <= PI * (1.0 + 1e-15), "{d} -> {w}");
            let turns = (d - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{d} -> {w}");
        }
    }
}
