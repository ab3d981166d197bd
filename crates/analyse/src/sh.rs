//! Real, orthonormal spherical harmonics in filum's frame (theta from the fiber axis, phi
//! from +x), as in the paper: "L levels" are degrees `0..L`, `L^2` functions.
//!
//! `Y_l0 = P̄_l0(cos t)`, `Y_lm = sqrt2 P̄_lm(cos t) cos(m p)` and
//! `Y_l(-m) = sqrt2 P̄_lm(cos t) sin(m p)` for `m > 0` (no Condon-Shortley phase); see
//! [`crate::legendre`] for `P̄`. Index of `(l, m)` is `l^2 + l + m`.

use crate::legendre::{normalised_legendre, tri_index, tri_len};
use filum_core::Dir;
use std::f64::consts::SQRT_2;

/// Index of `Y_lm` in an array of `L^2` coefficients.
#[inline]
pub fn sh_index(l: usize, m: i64) -> usize {
    ((l * l + l) as i64 + m) as usize
}

/// Scratch space for [`eval_basis`] (keeps the evaluation allocation-free).
#[derive(Debug, Clone)]
pub struct ShScratch {
    legendre: Vec<f64>,
    cos_m: Vec<f64>,
    sin_m: Vec<f64>,
}

impl ShScratch {
    /// Scratch for up to `levels` levels.
    pub fn new(levels: usize) -> Self {
        ShScratch {
            legendre: vec![0.0; tri_len(levels)],
            cos_m: vec![0.0; levels],
            sin_m: vec![0.0; levels],
        }
    }

    /// The most levels this scratch serves.
    pub fn levels(&self) -> usize {
        self.cos_m.len()
    }
}

/// Fills `out[0..L^2]` with `Y_lm(d)` for `l < levels`.
pub fn eval_basis(levels: usize, d: Dir, scratch: &mut ShScratch, out: &mut [f64]) {
    let (s, x) = d.theta.sin_cos();
    normalised_legendre(levels, x, s.abs(), &mut scratch.legendre);
    // cos(m p), sin(m p) by the angle-addition recurrence.
    let (sp, cp) = d.phi.sin_cos();
    let (mut c, mut sn) = (1.0, 0.0);
    for m in 0..levels {
        scratch.cos_m[m] = c;
        scratch.sin_m[m] = sn;
        let nc = c * cp - sn * sp;
        sn = sn * cp + c * sp;
        c = nc;
    }
    for l in 0..levels {
        out[sh_index(l, 0)] = scratch.legendre[tri_index(l, 0)];
        for m in 1..=l {
            let p = SQRT_2 * scratch.legendre[tri_index(l, m)];
            out[sh_index(l, m as i64)] = p * scratch.cos_m[m];
            out[sh_index(l, -(m as i64))] = p * scratch.sin_m[m];
        }
    }
}

/// `sum c_lm Y_lm(d)` for the `L^2` coefficients `c` (degrees `0..levels`).
pub fn eval_sum(levels: usize, coeffs: &[f32], d: Dir, scratch: &mut ShScratch) -> f64 {
    let (s, x) = d.theta.sin_cos();
    normalised_legendre(levels, x, s.abs(), &mut scratch.legendre);
    let (sp, cp) = d.phi.sin_cos();
    let (mut c, mut sn) = (1.0, 0.0);
    let mut acc = 0.0;
    for m in 0..levels {
        for l in m..levels {
            let p = scratch.legendre[tri_index(l, m)];
            if m == 0 {
                acc += coeffs[sh_index(l, 0)] as f64 * p;
            } else {
                let p = SQRT_2 * p;
                acc += p
                    * (coeffs[sh_index(l, m as i64)] as f64 * c
                        + coeffs[sh_index(l, -(m as i64))] as f64 * sn);
            }
        }
        let nc = c * cp - sn * sp;
        sn = sn * cp + c * sp;
        c = nc;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::legendre::gauss_legendre;
    use std::f64::consts::PI;

    #[test]
    fn spot_values_against_closed_forms() {
        // Independent closed forms (e.g. Wikipedia's table of real spherical harmonics, without
        // the Condon-Shortley phase).
        let mut s = ShScratch::new(4);
        let mut y = vec![0.0; 16];
        for &(t, p) in &[(0.3, 0.7), (1.2, 4.0), (2.8, 2.2)] {
            eval_basis(4, Dir::new(t, p), &mut s, &mut y);
            let (x, st) = (f64::cos(t), f64::sin(t));
            let forms = [
                (0, 0, 0.5 / PI.sqrt()),
                (1, 0, (3.0 / (4.0 * PI)).sqrt() * x),
                (1, 1, (3.0 / (4.0 * PI)).sqrt() * st * p.cos()),
                (1, -1, (3.0 / (4.0 * PI)).sqrt() * st * p.sin()),
                (2, 0, (5.0 / (16.0 * PI)).sqrt() * (3.0 * x * x - 1.0)),
                (2, 1, (15.0 / (4.0 * PI)).sqrt() * st * x * p.cos()),
                (
                    2,
                    -2,
                    (15.0 / (16.0 * PI)).sqrt() * st * st * (2.0 * p).sin(),
                ),
                (
                    3,
                    0,
                    (7.0 / (16.0 * PI)).sqrt() * (5.0 * x * x * x - 3.0 * x),
                ),
                (
                    3,
                    3,
                    (35.0 / (32.0 * PI)).sqrt() * st * st * st * (3.0 * p).cos(),
                ),
                (
                    3,
                    -2,
                    (105.0 / (16.0 * PI)).sqrt() * st * st * x * (2.0 * p).sin(),
                ),
            ];
            for (l, m, want) in forms {
                let got = y[sh_index(l, m)];
                assert!(
                    (got - want).abs() < 1e-13,
                    "Y_{l},{m}({t},{p}) = {got}, closed form {want}"
                );
            }
        }
    }

    #[test]
    fn orthonormal_on_the_sphere_to_degree_64() {
        let levels = 65;
        let n = levels * levels;
        let gl = gauss_legendre(70);
        let np = 140;
        let mut s = ShScratch::new(levels);
        let mut y = vec![0.0; n];
        let mut gram = vec![0.0; n * n];
        for &(x, w) in &gl {
            for j in 0..np {
                let d = Dir::new(x.acos(), (j as f64 + 0.5) * 2.0 * PI / np as f64);
                eval_basis(levels, d, &mut s, &mut y);
                let wt = w * 2.0 * PI / np as f64;
                for a in (0..n).step_by(37) {
                    for b in 0..n {
                        gram[a * n + b] += wt * y[a] * y[b];
                    }
                }
            }
        }
        let mut worst = 0.0f64;
        for a in (0..n).step_by(37) {
            for b in 0..n {
                let want = if a == b { 1.0 } else { 0.0 };
                worst = worst.max((gram[a * n + b] - want).abs());
            }
        }
        assert!(worst < 1e-11, "{worst}");
    }

    #[test]
    fn eval_sum_matches_basis() {
        let levels = 12;
        let coeffs: Vec<f32> = (0..levels * levels)
            .map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.1)
            .collect();
        let mut s = ShScratch::new(levels);
        let mut y = vec![0.0; levels * levels];
        for &(t, p) in &[(0.1, 0.2), (1.7, 5.9), (3.0, 1.0)] {
            let d = Dir::new(t, p);
            eval_basis(levels, d, &mut s, &mut y);
            let want: f64 = y.iter().zip(&coeffs).map(|(a, b)| a * *b as f64).sum();
            let got = eval_sum(levels, &coeffs, d, &mut s);
            assert!(
                (got - want).abs() < 1e-12 * want.abs().max(1.0),
                "{got} {want}"
            );
        }
    }
}
