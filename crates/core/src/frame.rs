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

/// A monotone stand-in for the angle of `(x, y)` in `[0, 2 pi)`, in `[0, 4)`: the position
/// along the unit diamond `|x| + |y| = 1`. It orders directions exactly as their angles do
/// (with `atan2`'s signed zeros: `(x < 0, -0)` sits at pi, as `wrap_phi(atan2(-0, x))` does),
/// which is all a search over angles needs, without an arctangent. The zero vector maps to
/// 0, or to 2 (pi) with a negative zero `x`, as `atan2` has it.
#[inline]
pub fn pseudo_angle(x: f64, y: f64) -> f64 {
    let l = x.abs() + y.abs();
    if l == 0.0 {
        return if x.is_sign_negative() { 2.0 } else { 0.0 };
    }
    let p = x / l;
    if y >= 0.0 {
        1.0 - p
    } else {
        3.0 + p
    }
}

/// Finds the cell of a direction vector as [`Grid::cell_of`] of [`Dir::from_vec`] does, by
/// comparisons with the cells' boundaries instead of an arccosine and an arctangent (the two
/// were 4% of a goniometer's time, which bins every exit). A row's boundaries are compared in
/// `cos t`, a column's in [`pseudo_angle`], each starting from a lookup table's first
/// candidate, so a call is a few comparisons. The boundaries are those of `cell_of`, slack
/// included; only a direction within rounding (~1e-16) of one can land on its other side.
#[derive(Debug, Clone)]
pub struct CellLocator {
    grid: Grid,
    /// `z_edge[k]`: rows `>= k` hold `z <= z_edge[k]` (`cos` of the row's start, less the slack).
    z_edge: Vec<f64>,
    /// Per bucket of `z`, the smallest row any `z` in it can have.
    z_first: Vec<u32>,
    /// `p_edge[j]`: columns `>= j` (modulo `n_phi`) hold pseudo-angles `>= p_edge[j]`.
    p_edge: Vec<f64>,
    /// Per bucket of the pseudo-angle, the smallest column any angle in it can have.
    p_first: Vec<u32>,
}

/// Buckets of the lookup tables: finer than any grid's cells but the 1-degree polar rows (in
/// `z` those are 1.5e-4 wide), so a lookup is followed by one or two comparisons.
const LOCATOR_BUCKETS: usize = 4096;

impl CellLocator {
    /// The locator of `grid`'s cells.
    pub fn new(grid: Grid) -> Self {
        let (dt, dp) = (grid.dtheta(), grid.dphi());
        // Row >= k iff t / dt + slack >= k iff t >= (k - slack) dt iff z <= cos((k - slack) dt).
        let z_edge: Vec<f64> = (0..grid.n_theta)
            .map(|k| {
                if k == 0 {
                    f64::INFINITY
                } else {
                    ((k as f64 - BOUNDARY_SLACK) * dt).cos()
                }
            })
            .collect();
        let row = |z: f64| z_edge[1..].iter().take_while(|e| z <= **e).count();
        let nb = LOCATOR_BUCKETS as f64;
        // A bucket's first candidate is the row at (a little above) its upper end: rows fall as
        // z grows, so no z of the bucket, nor one rounded into it from above, has a smaller row.
        let z_first = (0..LOCATOR_BUCKETS)
            .map(|b| row(-1.0 + 2.0 * (b + 1) as f64 / nb + 1e-9) as u32)
            .collect();
        // Column >= j iff phi >= (j - slack) dp, for j in 1..=n_phi (the last wraps to 0).
        let p_edge: Vec<f64> = (0..=grid.n_phi)
            .map(|j| {
                if j == 0 {
                    f64::NEG_INFINITY
                } else {
                    let a = (j as f64 - BOUNDARY_SLACK) * dp;
                    pseudo_angle(a.cos(), a.sin())
                }
            })
            .collect();
        let col = |p: f64| p_edge[1..].iter().take_while(|e| p >= **e).count();
        let p_first = (0..LOCATOR_BUCKETS)
            .map(|b| col(4.0 * b as f64 / nb - 1e-9) as u32)
            .collect();
        CellLocator {
            grid,
            z_edge,
            z_first,
            p_edge,
            p_first,
        }
    }

    /// The grid whose cells this locates.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// The (row, column) of the cell holding the direction of `v` (not necessarily unit; the
    /// zero vector is in cell (0, 0), as [`Dir::from_vec`] puts it at +z).
    #[inline]
    pub fn cell_of_vec(&self, v: DVec3) -> (usize, usize) {
        let len = v.length();
        if len == 0.0 {
            return (0, 0);
        }
        let z = (v.z / len).clamp(-1.0, 1.0);
        let nb = LOCATOR_BUCKETS as f64;
        let b = (((z + 1.0) * (0.5 * nb)) as usize).min(LOCATOR_BUCKETS - 1);
        let mut row = self.z_first[b] as usize;
        while row + 1 < self.grid.n_theta && z <= self.z_edge[row + 1] {
            row += 1;
        }
        let p = pseudo_angle(v.x, v.y);
        let b = ((p * (0.25 * nb)) as usize).min(LOCATOR_BUCKETS - 1);
        let mut col = self.p_first[b] as usize;
        while col < self.grid.n_phi && p >= self.p_edge[col + 1] {
            col += 1;
        }
        (row, col % self.grid.n_phi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_locator_finds_the_cells_that_the_angles_give() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
        for res in [0.5, 1.0, 2.0, 3.0, 10.0, 45.0, 90.0] {
            let grid = Grid::from_res_deg(res).unwrap();
            let loc = CellLocator::new(grid);
            let expect = |v: DVec3| grid.cell_of(Dir::from_vec(v));
            // Random directions, some not of unit length.
            for k in 0..200_000 {
                let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
                let p = TAU * rng.random::<f64>();
                let s = (1.0 - z * z).sqrt();
                let v =
                    DVec3::new(s * p.cos(), s * p.sin(), z) * if k % 3 == 0 { 7.5 } else { 1.0 };
                assert_eq!(loc.cell_of_vec(v), expect(v), "res {res}, {v:?}");
            }
            // Every cell boundary given in degrees (the slack's case: a boundary belongs to
            // the cell that starts there), a hair either side of it, the poles, and the axes
            // with both signs of zero.
            let mut special = vec![
                DVec3::Z,
                -DVec3::Z,
                DVec3::ZERO,
                DVec3::new(1e-300, 0.0, 1.0),
            ];
            for x in [1.0, -1.0, 0.0, -0.0] {
                for y in [1.0, -1.0, 0.0, -0.0, 1e-300, -1e-300] {
                    special.push(DVec3::new(x, y, 0.3));
                }
            }
            for i in 0..=grid.n_theta {
                for j in 0..=grid.n_phi {
                    for (dt, dp) in [(0.0, 0.0), (1e-7, -1e-7), (-1e-7, 1e-7)] {
                        let t = (i as f64 * res + dt).clamp(0.0, 180.0).to_radians();
                        let p = (j as f64 * res + dp).to_radians();
                        special.push(Dir { theta: t, phi: p }.to_vec());
                    }
                }
            }
            for v in special {
                assert_eq!(loc.cell_of_vec(v), expect(v), "res {res}, {v:?}");
            }
        }
    }

    #[test]
    fn the_pseudo_angle_orders_directions_as_their_angles() {
        let mut last = -1.0;
        for k in 0..10_000 {
            let a = TAU * k as f64 / 10_000.0;
            let p = pseudo_angle(a.cos(), a.sin());
            assert!(
                p > last && (0.0..4.0).contains(&p),
                "angle {a}: {p} after {last}"
            );
            last = p;
        }
        // atan2's seams: -0 below the negative x axis is pi, as wrap_phi(atan2) says.
        assert_eq!(pseudo_angle(-1.0, -0.0), 2.0);
        assert_eq!(pseudo_angle(1.0, -0.0), 0.0);
        assert_eq!(pseudo_angle(0.0, 0.0), 0.0);
        assert_eq!(pseudo_angle(-0.0, -0.0), 2.0);
    }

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
