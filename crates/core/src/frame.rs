//! The fiber frame, directions and the angular grid of tables (docs/conventions.md, "Fiber frame").
//!
//! The fiber axis is +z. A direction is `w = (sin t cos p, sin t sin p, cos t)` with `t` in
//! [0, pi] measured from the axis and `p` in [0, 2 pi) from +x. `wi` points towards the light,
//! `wo` towards the viewer. This module also owns the two symmetries that tests use: the
//! z-mirror `t -> pi - t` and, for circular fibers, a common shift of both azimuths.

use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// A unit direction in the fiber frame, stored as its two angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dir {
    /// Angle to the fiber axis (+z), in [0, pi].
    pub theta: f64,
    /// Azimuth around the axis from +x, in [0, 2 pi).
    pub phi: f64,
}

/// Wraps an angle into [0, 2 pi).
#[inline]
pub fn wrap_phi(p: f64) -> f64 {
    // Nearly every caller is within a turn of the range: one compare and one add, exactly
    // what `rem_euclid` gives there (Sterbenz: `p - TAU` is exact for p in [TAU, 2 TAU]).
    // `rem_euclid` itself goes through a bit-serial `fmod` of a few hundred cycles.
    let w = if (0.0..TAU).contains(&p) {
        return p;
    } else if (-TAU..0.0).contains(&p) {
        p + TAU
    } else if (TAU..2.0 * TAU).contains(&p) {
        p - TAU
    } else {
        p.rem_euclid(TAU)
    };
    // rem_euclid can return exactly TAU for tiny negative inputs.
    if w >= TAU {
        0.0
    } else {
        w
    }
}

impl Dir {
    /// A direction from its angles; theta is clamped to [0, pi], phi wrapped to [0, 2 pi).
    pub fn new(theta: f64, phi: f64) -> Self {
        Dir {
            theta: theta.clamp(0.0, PI),
            phi: wrap_phi(phi),
        }
    }

    /// A direction from angles in degrees.
    pub fn from_degrees(theta_deg: f64, phi_deg: f64) -> Self {
        Dir::new(theta_deg.to_radians(), phi_deg.to_radians())
    }

    /// An incoming direction given in degrees, checked: `theta_i` in [0, 180], `phi_i` finite
    /// (the errors name those parameters).
    pub fn incoming_degrees(theta_i: f64, phi_i: f64) -> crate::Result<Self> {
        if !(0.0..=180.0).contains(&theta_i) {
            return Err(crate::Error::input(format!(
                "theta_i = {theta_i}: must be in [0, 180] degrees"
            )));
        }
        if !phi_i.is_finite() {
            return Err(crate::Error::input(format!(
                "phi_i = {phi_i}: must be a finite angle in degrees"
            )));
        }
        Ok(Dir::from_degrees(theta_i, phi_i))
    }

    /// The Cartesian unit vector.
    pub fn to_vec(self) -> DVec3 {
        let (st, ct) = self.theta.sin_cos();
        let (sp, cp) = self.phi.sin_cos();
        DVec3::new(st * cp, st * sp, ct)
    }

    /// The direction of a (not necessarily unit) vector; the zero vector maps to +z.
    pub fn from_vec(v: DVec3) -> Self {
        let len = v.length();
        if len == 0.0 {
            return Dir {
                theta: 0.0,
                phi: 0.0,
            };
        }
        let z = (v.z / len).clamp(-1.0, 1.0);
        Dir::new(z.acos(), v.y.atan2(v.x))
    }

    /// The z-mirror image `t -> pi - t` (same azimuth).
    pub fn mirror_z(self) -> Self {
        Dir {
            theta: PI - self.theta,
            phi: self.phi,
        }
    }

    /// The direction rotated about the fiber axis by `dphi`.
    pub fn rotate_phi(self, dphi: f64) -> Self {
        Dir::new(self.theta, self.phi + dphi)
    }

    /// Cosine of the angle to the axis.
    pub fn cos_theta(self) -> f64 {
        self.theta.cos()
    }

    /// Sine of the angle to the axis (>= 0): the fraction of the fiber's length seen from here.
    pub fn sin_theta(self) -> f64 {
        self.theta.sin()
    }
}

/// The local frame of a fiber at a point: `z` its tangent, `x` the cross-section's own reference
/// axis (which turns with the fiber's twist), `y = z x x`. Converting between world and fiber
/// coordinates is three dot products (no trigonometry); only the representations that are
/// parameterised by angles take [`Dir::from_vec`] of the local vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The cross-section's x axis (unit, orthogonal to `z`).
    pub x: DVec3,
    /// `z x x`.
    pub y: DVec3,
    /// The fiber's tangent (unit).
    pub z: DVec3,
}

impl Frame {
    /// The frame of tangent `t` whose x axis is `x_hint` made orthogonal to `t` (Gram-Schmidt).
    /// A hint (nearly) parallel to the tangent is replaced by any perpendicular direction.
    pub fn new(t: DVec3, x_hint: DVec3) -> Self {
        let z = t.normalize();
        let mut x = x_hint - z * z.dot(x_hint);
        if x.length_squared() < 1e-20 {
            x = z.any_orthonormal_vector();
        }
        let x = x.normalize();
        Frame {
            x,
            y: z.cross(x),
            z,
        }
    }

    /// World vector to fiber coordinates.
    #[inline]
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(self.x.dot(v), self.y.dot(v), self.z.dot(v))
    }

    /// Fiber coordinates to a world vector.
    #[inline]
    pub fn to_world(&self, v: DVec3) -> DVec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }
}

/// Fraction of a cell by which an angle may fall short of a cell boundary and still count as
/// on it: directions given in degrees convert to radians with rounding error.
const BOUNDARY_SLACK: f64 = 1e-9;

/// The uniform angular grid of a table: `n_theta = 180/res` rows in theta and
/// `n_phi = 2 n_theta` columns in phi (docs/conventions.md, "Tabulated BCSDF").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    /// Cells in theta.
    pub n_theta: usize,
    /// Cells in phi (always `2 * n_theta`).
    pub n_phi: usize,
}

impl Grid {
    /// The grid of a resolution in degrees, which must divide 180 into a whole number of cells.
    pub fn from_res_deg(res_deg: f64) -> crate::Result<Self> {
        if !(res_deg.is_finite() && res_deg > 0.0 && res_deg <= 90.0) {
            return Err(crate::Error::input(format!(
                "resolution {res_deg} degrees: must be in (0, 90] and divide 180"
            )));
        }
        let n = 180.0 / res_deg;
        let n_theta = n.round();
        if (n - n_theta).abs() > 1e-9 * n {
            return Err(crate::Error::input(format!(
                "resolution {res_deg} degrees does not divide 180 (180/{res_deg} = {n})"
            )));
        }
        Ok(Grid::with_theta_cells(n_theta as usize))
    }

    /// The grid with `n_theta` cells in theta.
    pub fn with_theta_cells(n_theta: usize) -> Self {
        assert!(n_theta > 0, "a grid needs at least one theta cell");
        Grid {
            n_theta,
            n_phi: 2 * n_theta,
        }
    }

    /// Cell size in degrees.
    pub fn res_deg(&self) -> f64 {
        180.0 / self.n_theta as f64
    }

    /// Cell size in theta, radians.
    pub fn dtheta(&self) -> f64 {
        PI / self.n_theta as f64
    }

    /// Cell size in phi, radians.
    pub fn dphi(&self) -> f64 {
        TAU / self.n_phi as f64
    }

    /// Number of cells on the sphere (`n_theta * n_phi`).
    pub fn cells(&self) -> usize {
        self.n_theta * self.n_phi
    }

    /// Theta bounds `[t_a, t_b)` of row `i`.
    pub fn theta_bounds(&self, i: usize) -> (f64, f64) {
        let dt = self.dtheta();
        (i as f64 * dt, ((i + 1) as f64 * dt).min(PI))
    }

    /// Phi bounds `[p_a, p_b)` of column `j`.
    pub fn phi_bounds(&self, j: usize) -> (f64, f64) {
        let dp = self.dphi();
        (j as f64 * dp, (j + 1) as f64 * dp)
    }

    /// Solid angle of any cell in row `i`: `dp * (cos t_a - cos t_b)`.
    pub fn cell_solid_angle(&self, i: usize) -> f64 {
        let (a, b) = self.theta_bounds(i);
        self.dphi() * (a.cos() - b.cos())
    }

    /// [`Self::cell_solid_angle`] of every row, for loops over all cells (two cosines a cell
    /// add up over a 2-degree table's 262 M cell pairs).
    pub fn row_solid_angles(&self) -> Vec<f64> {
        (0..self.n_theta)
            .map(|i| self.cell_solid_angle(i))
            .collect()
    }

    /// Mean of `sin t` over row `i` in theta: `(cos t_a - cos t_b) / dt`.
    pub fn row_mean_sin(&self, i: usize) -> f64 {
        let (a, b) = self.theta_bounds(i);
        (a.cos() - b.cos()) / self.dtheta()
    }

    /// The row holding `theta` (the last row holds pi). An angle within 1e-9 cells of a
    /// boundary (60 degrees given in degrees, say) belongs to the cell that starts there.
    pub fn theta_index(&self, theta: f64) -> usize {
        ((theta / self.dtheta() + BOUNDARY_SLACK).max(0.0) as usize).min(self.n_theta - 1)
    }

    /// The column holding `phi` (wrapped into [0, 2 pi)), with the same boundary rule.
    pub fn phi_index(&self, phi: f64) -> usize {
        ((wrap_phi(phi) / self.dphi() + BOUNDARY_SLACK) as usize) % self.n_phi
    }

    /// The (row, column) of the cell holding a direction.
    pub fn cell_of(&self, d: Dir) -> (usize, usize) {
        (self.theta_index(d.theta), self.phi_index(d.phi))
    }

    /// Flat index `i * n_phi + j` of the cell holding a direction.
    pub fn flat_of(&self, d: Dir) -> usize {
        let (i, j) = self.cell_of(d);
        i * self.n_phi + j
    }

    /// The direction through a cell's centre in angle (midpoints of its theta and phi ranges).
    pub fn cell_center(&self, i: usize, j: usize) -> Dir {
        Dir {
            theta: (i as f64 + 0.5) * self.dtheta(),
            phi: (j as f64 + 0.5) * self.dphi(),
        }
    }

    /// A point of cell (i, j) from `u` in [0,1)^2, uniform in solid angle (cos t linear in u0).
    pub fn point_in_cell(&self, i: usize, j: usize, u: [f64; 2]) -> Dir {
        // Keep clear of the boundaries, so that `cell_of` (with its slack) finds this cell again.
        let u = u.map(|v| v.clamp(1e-6, 1.0 - 1e-6));
        let (a, b) = self.theta_bounds(i);
        let (ca, cb) = (a.cos(), b.cos());
        let ct = ca + (cb - ca) * u[0];
        let (pa, pb) = self.phi_bounds(j);
        Dir::new(ct.clamp(-1.0, 1.0).acos(), pa + (pb - pa) * u[1])
    }

    /// The row mirrored by `t -> pi - t`.
    pub fn mirror_row(&self, i: usize) -> usize {
        self.n_theta - 1 - i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_phi_equals_rem_euclid() {
        let mut ps = vec![
            0.0,
            -0.0,
            TAU,
            -TAU,
            2.0 * TAU,
            -1e-300,
            -1e-17,
            1e-300,
            1e300,
            -1e300,
            3.0,
        ];
        ps.extend((-4000..4000).map(|i| i as f64 * 0.00731 + 1e-9 * i as f64));
        ps.extend([TAU.next_up(), TAU.next_down(), (2.0 * TAU).next_down()]);
        for p in ps {
            let want = p.rem_euclid(TAU);
            let want = if want >= TAU { 0.0 } else { want };
            let got = wrap_phi(p);
            // Equal as numbers (rem_euclid gives -0 for -TAU, the fast path +0).
            assert!(got == want, "wrap_phi({p:e}) = {got:e}, want {want:e}");
            assert!((0.0..TAU).contains(&got));
        }
    }

    #[test]
    fn direction_round_trip() {
        for &(t, p) in &[(0.3, 0.1), (1.5, 3.0), (2.9, 6.2), (0.0, 0.0), (PI, 1.0)] {
            let d = Dir::new(t, p);
            let e = Dir::from_vec(d.to_vec());
            assert!((d.to_vec() - e.to_vec()).length() < 1e-12);
            assert!((d.to_vec().length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn mirror_and_rotation() {
        let d = Dir::new(0.4, 1.0);
        let v = d.to_vec();
        let m = d.mirror_z().to_vec();
        assert!((m - DVec3::new(v.x, v.y, -v.z)).length() < 1e-12);
        let r = d.rotate_phi(7.0).to_vec();
        let (s, c) = 7.0f64.sin_cos();
        assert!((r - DVec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)).length() < 1e-12);
    }

    #[test]
    fn frame_is_orthonormal_and_round_trips() {
        let f = Frame::new(DVec3::new(0.3, -1.0, 0.5), DVec3::new(1.0, 0.2, 0.0));
        for (a, b) in [(f.x, f.y), (f.y, f.z), (f.z, f.x)] {
            assert!(a.dot(b).abs() < 1e-12);
        }
        for v in [f.x, f.y, f.z] {
            assert!((v.length() - 1.0).abs() < 1e-12);
        }
        assert!((f.x.cross(f.y) - f.z).length() < 1e-12, "right-handed");
        let w = DVec3::new(0.2, 0.7, -0.4);
        assert!((f.to_world(f.to_local(w)) - w).length() < 1e-12);
        assert!((f.to_local(f.z) - DVec3::Z).length() < 1e-12);
        // A hint along the tangent still gives a frame.
        let g = Frame::new(DVec3::Z, DVec3::Z);
        assert!(g.x.dot(DVec3::Z).abs() < 1e-12 && (g.x.length() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn grid_solid_angles_sum_to_sphere() {
        for res in [2.0, 5.0, 10.0, 1.5] {
            let g = Grid::from_res_deg(res).unwrap();
            let total: f64 = (0..g.n_theta)
                .map(|i| g.cell_solid_angle(i) * g.n_phi as f64)
                .sum();
            assert!((total - 4.0 * PI).abs() < 1e-9, "res {res}: {total}");
        }
        assert!(Grid::from_res_deg(7.0).is_err());
        assert!(Grid::from_res_deg(-1.0).is_err());
    }

    #[test]
    fn cell_lookup_matches_bounds() {
        let g = Grid::from_res_deg(10.0).unwrap();
        for i in 0..g.n_theta {
            for j in 0..g.n_phi {
                let d = g.point_in_cell(i, j, [0.37, 0.81]);
                assert_eq!(g.cell_of(d), (i, j));
            }
        }
        assert_eq!(g.cell_of(Dir::new(PI, 0.0)).0, g.n_theta - 1);
        // Angles given in degrees land in the cell that starts there.
        assert_eq!(g.cell_of(Dir::from_degrees(60.0, 350.0)), (6, 35));
        for (i, j) in [(0, 0), (5, 35), (17, 17)] {
            for u in [[0.0, 0.0], [1.0, 1.0], [1.0 - 1e-15, 1e-15]] {
                assert_eq!(g.cell_of(g.point_in_cell(i, j, u)), (i, j));
            }
        }
    }
}
