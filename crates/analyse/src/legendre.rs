//! Normalised associated Legendre functions (and, re-exported from `filum_core::quadrature`,
//! Gauss-Legendre quadrature).
//!
//! `P̄_lm(x) = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!) P_lm(x)`, without the Condon-Shortley phase,
//! computed by the standard stable three-term recurrence on the normalised functions (no
//! factorials, which overflow near degree 20):
//!
//! - `P̄_00 = 1 / sqrt(4 pi)`
//! - `P̄_mm = sqrt((2m+1) / (2m)) sin(t) P̄_(m-1)(m-1)`
//! - `P̄_(m+1)m = sqrt(2m+3) x P̄_mm`
//! - `P̄_lm = a_lm (x P̄_(l-1)m - b_lm P̄_(l-2)m)`, `a_lm = sqrt((4l^2-1)/(l^2-m^2))`,
//!   `b_lm = sqrt(((l-1)^2-m^2)/(4(l-1)^2-1))`.
//!
//! With this normalisation `integral P̄_lm^2 dx = 1/(2 pi)`, so that the real spherical
//! harmonics `P̄_lm(cos t) * {1, sqrt2 cos(m p), sqrt2 sin(m p)}` are orthonormal on the sphere.

use std::f64::consts::PI;

/// Index of `(l, m)`, `0 <= m <= l`, in a triangular array: `l (l + 1) / 2 + m`.
#[inline]
pub fn tri_index(l: usize, m: usize) -> usize {
    l * (l + 1) / 2 + m
}

/// Length of a triangular array for degrees `0..levels`.
pub fn tri_len(levels: usize) -> usize {
    levels * (levels + 1) / 2
}

/// Fills `out[tri_index(l, m)]` with `P̄_lm(cos t)` for `l < levels`, given `x = cos t` and
/// `s = sin t >= 0`.
pub fn normalised_legendre(levels: usize, x: f64, s: f64, out: &mut [f64]) {
    debug_assert!(out.len() >= tri_len(levels));
    if levels == 0 {
        return;
    }
    let mut pmm = 1.0 / (4.0 * PI).sqrt();
    for m in 0..levels {
        if m > 0 {
            pmm *= ((2 * m + 1) as f64 / (2 * m) as f64).sqrt() * s;
        }
        out[tri_index(m, m)] = pmm;
        if m + 1 < levels {
            let mut p_prev = pmm;
            let mut p = (2.0 * m as f64 + 3.0).sqrt() * x * pmm;
            out[tri_index(m + 1, m)] = p;
            for l in m + 2..levels {
                let (lf, mf) = (l as f64, m as f64);
                let a = ((4.0 * lf * lf - 1.0) / (lf * lf - mf * mf)).sqrt();
                let b = (((lf - 1.0) * (lf - 1.0) - mf * mf)
                    / (4.0 * (lf - 1.0) * (lf - 1.0) - 1.0))
                    .sqrt();
                let next = a * (x * p - b * p_prev);
                p_prev = p;
                p = next;
                out[tri_index(l, m)] = p;
            }
        }
    }
}

pub use filum_core::quadrature::gauss_legendre;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_to_degree_64() {
        // integral of P̄_lm^2 over [-1, 1] is 1 / (2 pi), and P̄_lm is orthogonal to P̄_l'm.
        let levels = 65;
        let q = gauss_legendre(80);
        let mut tab = vec![0.0; tri_len(levels)];
        let mut gram = vec![0.0; tri_len(levels) * 3];
        let mut worst = 0.0f64;
        let samples: Vec<Vec<f64>> = q
            .iter()
            .map(|&(x, _)| {
                normalised_legendre(levels, x, (1.0 - x * x).sqrt(), &mut tab);
                tab.clone()
            })
            .collect();
        for m in [0usize, 1, 7, 30, 64] {
            for l in m..levels {
                for l2 in [l, l + 1, l + 2] {
                    if l2 >= levels {
                        continue;
                    }
                    let s: f64 = q
                        .iter()
                        .zip(&samples)
                        .map(|((_, w), t)| w * t[tri_index(l, m)] * t[tri_index(l2, m)])
                        .sum();
                    let want = if l == l2 { 1.0 / (2.0 * PI) } else { 0.0 };
                    worst = worst.max((s - want).abs() * 2.0 * PI);
                }
            }
        }
        gram.clear();
        assert!(worst < 1e-12, "worst orthonormality error {worst}");
    }
}
