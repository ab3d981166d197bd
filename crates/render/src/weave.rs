//! Weaves: the centrelines of the warp (along x) and weft (along y) yarns of a cloth patch
//! lying in the xy-plane, centred on the origin, z up.
//!
//! At the crossing of warp `j` and weft `i` the pattern says which yarn is on top; the warp's
//! height there is `+h` or `-h` (`h` the crimp amplitude) and the weft's the opposite, and
//! between crossings each centreline follows a half cosine, so it is smooth with zero slope at
//! every crossing. Plain weave: warp over where `i + j` is even; 2/2 twill: where
//! `(i + j) mod 4 < 2`, the diagonal rib of denim and gabardine.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The interlacing pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pattern {
    /// Over one, under one.
    Plain,
    /// Over two, under two, shifted by one each row.
    Twill,
}

impl Pattern {
    /// Whether warp `j` lies over weft `i`.
    pub fn warp_over(self, i: usize, j: usize) -> bool {
        match self {
            Pattern::Plain => (i + j).is_multiple_of(2),
            Pattern::Twill => (i + j) % 4 < 2,
        }
    }
}

/// One yarn of the patch: its centreline samples, whether it is warp, and its row.
#[derive(Debug, Clone)]
pub struct YarnPath {
    /// Dense points of the centreline.
    pub points: Vec<DVec3>,
    /// The normal at the first point (up, +z).
    pub normal: DVec3,
    /// True for a warp yarn (along x).
    pub warp: bool,
    /// Index among the yarns of its direction.
    pub index: usize,
}

/// Centrelines of `n_warp` warp and `n_weft` weft yarns `spacing` apart, with crimp `h`,
/// `per_spacing` points between crossings. Yarns extend half a spacing past the outer
/// crossings.
pub fn centrelines(
    pattern: Pattern,
    n_warp: usize,
    n_weft: usize,
    spacing: f64,
    h: f64,
    per_spacing: usize,
) -> Vec<YarnPath> {
    let pos = |k: usize, n: usize| (k as f64 + 0.5 - n as f64 / 2.0) * spacing;
    let height = |levels: &dyn Fn(usize) -> f64, n: usize, s: f64| {
        // s in crossing units: crossing k at s = k; half-cosine blend between neighbours.
        let s = s.clamp(0.0, (n - 1) as f64);
        let k = (s.floor() as usize).min(n.saturating_sub(2));
        if n == 1 {
            return levels(0);
        }
        let w = s - k as f64;
        let b = 0.5 - 0.5 * (std::f64::consts::PI * w).cos();
        levels(k) * (1.0 - b) + levels(k + 1) * b
    };
    let steps = |n: usize| (n + 1) * per_spacing.max(2);
    // A warp runs along x across the weft's crossings; a weft along y across the warp's, on
    // the other side of each crossing.
    let path = |warp: bool, j: usize| {
        let (n_cross, n_rows) = if warp {
            (n_weft, n_warp)
        } else {
            (n_warp, n_weft)
        };
        let levels = |i: usize| {
            let warp_on_top = if warp {
                pattern.warp_over(i, j)
            } else {
                pattern.warp_over(j, i)
            };
            if warp_on_top == warp {
                h
            } else {
                -h
            }
        };
        let m = steps(n_cross);
        let points = (0..=m)
            .map(|k| {
                let along = pos(0, n_cross) - 0.5 * spacing
                    + (n_cross as f64) * spacing * k as f64 / m as f64;
                let s = (along - pos(0, n_cross)) / spacing;
                let (x, y) = if warp {
                    (along, pos(j, n_rows))
                } else {
                    (pos(j, n_rows), along)
                };
                DVec3::new(x, y, height(&levels, n_cross, s))
            })
            .collect();
        YarnPath {
            points,
            normal: DVec3::Z,
            warp,
            index: j,
        }
    };
    let mut out: Vec<YarnPath> = (0..n_warp).map(|j| path(true, j)).collect();
    out.extend((0..n_weft).map(|i| path(false, i)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yarns_alternate_at_crossings() {
        let ys = centrelines(Pattern::Plain, 4, 4, 100.0, 20.0, 16);
        assert_eq!(ys.len(), 8);
        // Warp 0 at weft 0's crossing (x = -150) is over (+h), at weft 1 (x = -50) under.
        let z_at = |p: &YarnPath, x: f64| {
            p.points
                .iter()
                .min_by(|a, b| (a.x - x).abs().total_cmp(&(b.x - x).abs()))
                .unwrap()
                .z
        };
        assert!((z_at(&ys[0], -150.0) - 20.0).abs() < 1e-9);
        assert!((z_at(&ys[0], -50.0) + 20.0).abs() < 1e-9);
        // Where the warp is over, the weft is under.
        let weft0 = &ys[4];
        let z = weft0
            .points
            .iter()
            .min_by(|a, b| (a.y + 150.0).abs().total_cmp(&(b.y + 150.0).abs()))
            .unwrap()
            .z;
        assert!((z + 20.0).abs() < 1e-9);
        assert!(Pattern::Twill.warp_over(0, 1) && !Pattern::Twill.warp_over(1, 2));
    }
}
