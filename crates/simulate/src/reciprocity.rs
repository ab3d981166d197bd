//! Reciprocal estimates: every path of a whole-table run also estimates the table entry with
//! its two directions swapped, and each entry is the fixed-weight mean of its two estimates
//! (`filum simulate --reciprocity`).
//!
//! Helmholtz reciprocity for a fiber (docs/conventions.md) is `f(wi, wo) A(wi) = f(wo, wi)
//! A(wo)` with `A(w) = D_proj(p) sin t`, the projected width times the sine of the angle to the
//! axis. A path traced from incoming cell `O`, starting along `w_s` (uniform in `O`'s solid
//! angle, its offset uniform across the width `D_proj(p_s)`, so that each path carries an equal
//! share of the intercepted power) and leaving along `w_e` with weight `w`, is binned into the
//! entry `[O, I]` of its exit cell `I` with `w / (n Omega_I)`: the forward estimate. The same
//! exit, binned into the entry `[I, O]` with `w A(w_s) / (A(w_e) n Omega_I)`, estimates
//! `[I, O]` without bias:
//!
//! ```text
//! E[sum w A(w_s)/A(w_e) 1_I(w_e)] / n = 1/Omega_O int_O dw_s int_I f(w_s, w_e) A(w_s)/A(w_e) dw_e
//!                                     = 1/Omega_O int_O int_I f(w_e, w_s) dw_e dw_s
//!                                     = Omega_I * (the average of f over I x O),
//! ```
//!
//! which is the table's value of `[I, O]` (a cell average over both cells) times `Omega_I`.
//! The ratio uses the exact `A` of both directions, not cell averages, so nothing is lost to
//! the grid.
//!
//! Entry `[I, O]` then has two independent estimates (their paths start in different cells),
//! the forward one from `I`'s paths and the reciprocal one from `O`'s. Their mean with weights
//! fixed in advance stays unbiased. The weights follow the two variances: a binned entry's
//! variance is about `f / (n Omega_O)` forward and `f rho / (n Omega_I)` reciprocal, with
//! `rho = A_O / A_I`, so the forward estimate gets `P_O / (P_I + P_O)` with `P = Omega A`, a
//! cell's solid angle times its projected area (at its centre: the weights only need to be
//! fixed, not exact). Where that model holds, the mean's variance is `V_f V_r / (V_f + V_r)`:
//! below the smaller of the two, half of it where they are equal. Where it does not hold, the
//! mean can be noisier than the better estimate alone; over the test cases
//! (`tests/reciprocity.rs`) the tables' variance is 0.66x the forward tables'.
//!
//! Two kinds of entries keep their forward estimate alone (weight 1):
//! - `I` in a polar row (the first or last): there `A(w_e) -> 0` inside the cell and the
//!   reciprocal weight's variance is unbounded (`int dt / sin t` diverges);
//! - `I` and `O` in one orbit of the symmetries used ([`crate::symmetry`]): their two
//!   estimates come from the same traced paths (the z-mirror pairs the peak of the reflection
//!   with itself), so their mean removes nothing and its split-half noise would need their
//!   correlation.
//!
//! The noise estimate stays honest. Even paths feed the even half of both estimates, odd paths
//! the odd half. With the halves' differences `d_f` (forward) and `d_r` (reciprocal) of an
//! entry and its weight `l`, the difference of the combined halves is `l d_f + (1 - l) d_r`,
//! whose square has the expectation `l^2 E[d_f^2] + (1 - l)^2 E[d_r^2]` (the cross term has
//! mean 0: independent paths). So each traced cell sums `l^2 d_f^2` over its row and
//! `(1 - l)^2 d_r^2` over its column of reciprocal estimates, without keeping either half
//! table, and the mean of the halves' squares is `c^2 + d^2 / 4` for the combined value `c`.
//!
//! Only whole tables (every incoming cell in one run: a cell's reciprocal estimates come from
//! every other cell) with binned or split exits (a splatted lobe is integrated over a cell,
//! where `A(w_e)` varies).

use crate::cross_section::CrossSection;
use crate::symmetry::{CellMap, FiberSymmetry};
use filum_core::Grid;
use glam::DVec3;

/// The projected area per unit length, `D_proj(p) sin t` (um), of the fiber seen along `w`
/// (either sign: a beam along `-w` and one along `w` see the same width).
pub fn projected_area(cs: &CrossSection, w: DVec3) -> f64 {
    let s = (w.x * w.x + w.y * w.y).sqrt();
    if s <= 0.0 {
        return 0.0;
    }
    let (lo, hi) = cs.extent([w.x / s, w.y / s]);
    (hi - lo) * s
}

/// How the two estimates of every entry of a whole table combine, and where each entry's
/// reciprocal estimate lives.
#[derive(Debug, Clone)]
pub struct Pairing {
    grid: Grid,
    /// `Omega A` at each cell's centre (relative: only ratios are used).
    throughput: Vec<f64>,
    /// For each cell, its orbit's representative and a map `h` with `h(rep) = cell`.
    maps: Vec<(usize, CellMap)>,
}

impl Pairing {
    /// The pairing of `grid`'s cells for a fiber of cross-section `cs` traced with `symmetry`.
    pub fn new(cs: &CrossSection, grid: Grid, symmetry: FiberSymmetry) -> Self {
        let width = cs.projected_width_cells(grid.n_phi);
        let throughput = (0..grid.cells())
            .map(|k| {
                let (t, p) = (k / grid.n_phi, k % grid.n_phi);
                let sin = ((t as f64 + 0.5) * grid.res_deg()).to_radians().sin();
                grid.cell_solid_angle(t) * sin * width[p]
            })
            .collect();
        Pairing {
            grid,
            throughput,
            maps: symmetry.representatives(grid, 0..grid.cells()),
        }
    }

    /// The weight of the forward estimate of entry `[i, o]` (incoming `i`, outgoing `o`); the
    /// reciprocal estimate has the rest.
    #[inline]
    pub fn forward_weight(&self, i: usize, o: usize) -> f64 {
        let t = i / self.grid.n_phi;
        if t == 0 || t + 1 == self.grid.n_theta || self.maps[i].0 == self.maps[o].0 {
            return 1.0;
        }
        let (pi, po) = (self.throughput[i], self.throughput[o]);
        po / (pi + po)
    }

    /// Where the reciprocal estimate of entry `[r, x]` is: the representative `q` of `x`'s
    /// orbit, whose paths made it, and the exit cell `y` of `q`'s column that holds it
    /// (`[r, x] = h [y, q]` with `h(q) = x`).
    #[inline]
    pub fn partner(&self, r: usize, x: usize) -> (usize, usize) {
        let (q, h) = self.maps[x];
        (q, h.inverse().apply(self.grid, r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cross_section::shapes;

    #[test]
    fn the_area_is_the_width_times_the_sine() {
        let cs = CrossSection::new(shapes::ellipse(20.0, 10.0, 512), vec![]).unwrap();
        // Seen along x (p = 0) the ellipse shows its y extent, 10 um; along y its 20 um.
        let t = 0.7f64;
        let along_x = DVec3::new(t.sin(), 0.0, t.cos());
        let along_y = DVec3::new(0.0, -t.sin(), t.cos());
        assert!((projected_area(&cs, along_x) - 10.0 * t.sin()).abs() < 1e-3);
        assert!((projected_area(&cs, along_y) - 20.0 * t.sin()).abs() < 1e-3);
        assert_eq!(projected_area(&cs, DVec3::Z), 0.0);
    }

    #[test]
    fn weights_are_fixed_shares_and_partners_are_mutual() {
        let cs = CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![]).unwrap();
        let grid = Grid::from_res_deg(20.0).unwrap();
        for sym in [
            FiberSymmetry::none(),
            FiberSymmetry::detect(&cs, &crate::transport::Optics::smooth(1.5, [0.0; 3])),
        ] {
            let p = Pairing::new(&cs, grid, sym);
            let group = sym.group(grid);
            for i in 0..grid.cells() {
                for o in 0..grid.cells() {
                    let l = p.forward_weight(i, o);
                    assert!((0.0..=1.0).contains(&l));
                    let polar = [0, grid.n_theta - 1].contains(&(i / grid.n_phi))
                        || [0, grid.n_theta - 1].contains(&(o / grid.n_phi));
                    if l < 1.0 && !polar {
                        // The two shares of [i, o] and [o, i] are complementary.
                        assert!((l + p.forward_weight(o, i) - 1.0).abs() < 1e-12);
                    }
                    // The weights are the same on every symmetric image of the entry.
                    for g in &group {
                        let (gi, go) = (g.apply(grid, i), g.apply(grid, o));
                        assert!((p.forward_weight(gi, go) - l).abs() < 1e-9);
                    }
                    // [i, o]'s partner [y, q] is [o, i] moved by a symmetry.
                    let (q, y) = p.partner(i, o);
                    assert!(group
                        .iter()
                        .any(|g| g.apply(grid, o) == q && g.apply(grid, i) == y));
                }
            }
        }
    }
}
