//! Next-event splatting: a rough exit's expected contribution, integrated over every outgoing
//! cell its lobe covers, instead of the one cell its sampled direction falls in.
//!
//! # The estimator
//!
//! The goniometer estimates, for an incoming cell and an outgoing cell `C` of solid angle
//! `Omega_C`, the cell average of the scattered radiance, `E[w 1{wo in C}] / (N Omega_C)` over
//! `N` paths of weight `w` ("binning"). When a path meets a rough outer interface through
//! which an exit is final (an edge of the outline's convex hull, so nothing can block the way
//! out; exact circles everywhere), the microsurface walk that follows leaves into the air, if
//! it does, right after one of its facets. Given the walk up to facet `k` (its direction and
//! height there), the density of leaving right after that facet, `p_k(wo)`, is known in closed
//! form ([`crate::microsurface::Vertex`]: the visible-normal density, Fresnel, the reflection
//! or refraction Jacobian and the walk's own escape probability `G1(wo, h_k)`).
//!
//! Next-event estimation: at every facet `k` of such a walk the sink adds `w * integral over C
//! of p_k(wo) dwo` to every outgoing cell `C`, the walk is sampled as usual, and if it leaves
//! into the air the path ends there unbinned ([`PathEnd::Splatted`]); a walk that sends the
//! path back into the material (or in from outside) goes on as before. Summed over `k`, the
//! deposits' expectation is `w P(the walk leaves into the air in C)`, the expectation of the
//! binned exit they replace, so the table's expectation is unchanged: unbiased, with the
//! walk's multiple scattering kept in full (each order is estimated where it happens). The
//! estimate of a path does not depend on the other paths, so even and odd paths still fill
//! independent halves and `split_half_nrmse` stays honest. Smooth interfaces (delta lobes),
//! wool's scales, concave edges and lumens keep binning.
//!
//! # The cell integrals
//!
//! Every cell of the sphere must receive its integral in expectation, or the dropped exits
//! would bias the table; cost and noise decide how. Around the lobe (the *core*: the cells
//! of the spherical cap whose radius is the spread of the exits of 9 facet normals, the macro
//! normal and 8 tilted to `tan = K alpha`, plus a cell's half-diagonal) each cell's integral is
//! estimated at `n x n` stratified points of equal solid angle shifted by one random offset per
//! splat, `integral over C ~ Omega_C mean_k p(wo_k)`: unbiased whatever `n`, not the value at
//! the cell's centre (lobes at alpha 0.02 are as narrow as a 2-degree cell), and `n` grows (up
//! to 4) as the lobe narrows against the cell. Elsewhere (GGX's long tails, which hold
//! `1 / (1 + K^2)` of the normals) the sphere is tiled by *super-cells* of `s x s` cells: one
//! point `x`, uniform in each super-cell's solid angle `Omega_S`, and `Omega_S p(x)` goes to the
//! cell holding `x` unless that cell is in the core. For a cell `C` outside the core the
//! expected deposit is `(Omega_C / Omega_S) Omega_S E[p | x in C] = integral over C of p`,
//! unbiased, at the cost of one evaluation per super-cell and with the variance of a tail's
//! small mass rather than that of a binned path's whole weight.
//!
//! [`PathEnd::Splatted`]: crate::transport::PathEnd::Splatted

use crate::transport::Lobe;
use filum_core::{Dir, Grid};
use glam::DVec3;
use std::f64::consts::PI;

/// The tilt of the facets that outline a lobe's region, in units of alpha.
pub const REGION_K: f64 = 2.0;

/// Largest number of stratified points per cell and axis.
const MAX_SUB: usize = 4;

/// The grid's trigonometry, super-cells and cell locator, computed once per simulation (the
/// locator serves every estimator: it finds a binned exit's cell).
#[derive(Debug, Clone)]
pub struct SplatGrid {
    grid: Grid,
    /// The cell of an exit direction.
    pub(crate) cells: filum_core::frame::CellLocator,
    cos_phi: Vec<f64>,
    sin_phi: Vec<f64>,
    cos_a: Vec<f64>,
    cos_b: Vec<f64>,
    /// Solid angle of a cell per row.
    pub(crate) omega: Vec<f64>,
    /// Cells per super-cell and axis.
    coarse: usize,
}

/// Super-cells per half-circle in theta: the tails get about `2 SUPER_ROWS^2` evaluations.
const SUPER_ROWS: usize = 10;

/// Most super-cells around the axis (`2 SUPER_ROWS`, one more for a remainder).
const MAX_BANDS: usize = 2 * SUPER_ROWS + 1;

impl SplatGrid {
    /// The tables of `grid`.
    pub fn new(grid: Grid) -> Self {
        let (cos_phi, sin_phi) = (0..grid.n_phi)
            .map(|j| {
                let (s, c) = (j as f64 * grid.dphi()).sin_cos();
                (c, s)
            })
            .unzip();
        let (cos_a, cos_b) = (0..grid.n_theta)
            .map(|i| {
                let (a, b) = grid.theta_bounds(i);
                (a.cos(), b.cos())
            })
            .unzip();
        SplatGrid {
            grid,
            cells: filum_core::frame::CellLocator::new(grid),
            cos_phi,
            sin_phi,
            cos_a,
            cos_b,
            omega: (0..grid.n_theta)
                .map(|i| grid.cell_solid_angle(i))
                .collect(),
            coarse: grid.n_theta.div_ceil(SUPER_ROWS),
        }
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }
}

/// The core of one splat: rows `first..first + rows.len()`, each with its first column and
/// its number of columns (wrapping around in azimuth).
#[derive(Debug, Clone, Default)]
pub struct Region {
    first: usize,
    rows: Vec<(usize, usize)>,
}

impl Region {
    /// Whether cell (`t`, `p`) is in the region.
    #[inline]
    pub fn contains(&self, grid: Grid, t: usize, p: usize) -> bool {
        if t < self.first || t >= self.first + self.rows.len() {
            return false;
        }
        let (c0, n) = self.rows[t - self.first];
        (p + grid.n_phi - c0) % grid.n_phi < n
    }

    /// Cells in the region.
    pub fn cells(&self) -> usize {
        self.rows.iter().map(|r| r.1).sum()
    }
}

/// The angular width of a vertex's lobe: the largest angle between the exit of the macro
/// normal and those of facets tilted to `tan = alpha` (0 when the macro normal gives no exit
/// on the chosen side, as at total internal reflection).
pub fn lobe_width(v: &crate::microsurface::Vertex) -> f64 {
    let Some(c) = v.direction(DVec3::Z) else {
        return 0.0;
    };
    let a = v.alpha();
    [(a, 0.0), (-a, 0.0), (0.0, a), (0.0, -a)]
        .iter()
        .filter_map(|&(x, y)| v.direction(DVec3::new(x, y, 1.0).normalize()))
        .map(|d| angle(c, d))
        .fold(0.0, f64::max)
}

/// Whether a lobe of this width is worth splatting on `grid`: below half a cell its mass
/// falls in a cell or two, binning its one sampled exit is as good and far cheaper, and a
/// splat's stratified points would rarely meet it.
pub fn worth_splatting(grid: Grid, width: f64) -> bool {
    width >= 0.5 * grid.dtheta()
}

/// The angle between two unit vectors, accurate for small angles.
fn angle(a: DVec3, b: DVec3) -> f64 {
    2.0 * ((a - b).length() * 0.5).min(1.0).asin()
}

/// Sets `region` to the core of `lobe`'s splat; returns the points per cell and axis.
fn core(sg: &SplatGrid, lobe: &Lobe, region: &mut Region) -> usize {
    let grid = sg.grid;
    region.rows.clear();
    region.first = 0;
    let v = &lobe.vertex;
    // The lobe's outline: the exits of the macro normal and of 8 facets tilted to K alpha.
    let mut dirs = [DVec3::ZERO; 9];
    let mut n = 0;
    let t = REGION_K * v.alpha();
    for k in 0..9 {
        let m = if k == 0 {
            DVec3::Z
        } else {
            let (s, c) = (k as f64 * PI / 4.0).sin_cos();
            DVec3::new(t * c, t * s, 1.0).normalize()
        };
        if let Some(d) = v.direction(m) {
            dirs[n] = lobe.to_world(d);
            n += 1;
        }
    }
    if n == 0 {
        return 1;
    }
    let sum: DVec3 = dirs[..n].iter().copied().sum();
    let centre = if sum.length() > 1e-6 {
        sum.normalize()
    } else {
        dirs[0]
    };
    let spread = dirs[..n]
        .iter()
        .map(|d| angle(centre, *d))
        .fold(0.0f64, f64::max);
    let dt = grid.dtheta();
    let r = (spread + std::f64::consts::FRAC_1_SQRT_2 * dt).min(PI);
    // Points per cell and axis: sub-cells no wider than half the lobe's width per alpha.
    let width = (spread / REGION_K).max(1e-9);
    let sub = ((2.0 * dt / width).ceil() as usize).clamp(1, MAX_SUB);

    let c = Dir::from_vec(centre);
    let (tc, pc) = (c.theta, c.phi);
    let (st_c, ct_c) = tc.sin_cos();
    let cr = r.cos();
    let (i0, i1) = (
        grid.theta_index((tc - r).max(0.0)),
        grid.theta_index((tc + r).min(PI)),
    );
    region.first = i0;
    let dp = grid.dphi();
    for i in i0..=i1 {
        let (a, b) = grid.theta_bounds(i);
        let (lo, hi) = (a.max(tc - r), b.min(tc + r));
        // A row reaching the part of the cap around a pole holds every azimuth.
        let full = lo <= r - tc || hi >= 2.0 * PI - tc - r || st_c < 1e-9;
        let hw = if full {
            PI
        } else {
            let at = |th: f64| {
                let s = th.sin() * st_c;
                if s < 1e-12 {
                    PI
                } else {
                    ((cr - th.cos() * ct_c) / s).clamp(-1.0, 1.0).acos()
                }
            };
            let mut hw = at(lo).max(at(hi));
            // The widest azimuth of a cap is where a meridian touches it.
            let x = ct_c / cr;
            if cr > 0.0 && x.abs() <= 1.0 {
                let ts = x.acos();
                if ts > lo && ts < hi {
                    hw = hw.max(at(ts));
                }
            }
            hw
        };
        let c0 = ((pc - hw) / dp).floor() as i64;
        let c1 = ((pc + hw) / dp).floor() as i64;
        let cols = (c1 - c0 + 1) as usize;
        region.rows.push(if cols >= grid.n_phi {
            (0, grid.n_phi)
        } else {
            (c0.rem_euclid(grid.n_phi as i64) as usize, cols)
        });
    }
    sub
}

/// Splats `lobe`: calls `deposit(flat_cell, x)` with `x` an unbiased estimate of the integral
/// of the lobe's exit density over the cell (the core's cells at stratified points, the rest
/// through super-cells; see the module's doc), for every cell where it is not zero. `region`
/// is scratch space (the core).
pub fn splat(
    sg: &SplatGrid,
    lobe: &Lobe,
    region: &mut Region,
    mut deposit: impl FnMut(usize, f64),
) {
    let grid = sg.grid;
    let sub = core(sg, lobe, region);
    let v = &lobe.vertex;
    let dp = grid.dphi();
    // The world axes in the lobe's local frame: wo_local = st (cp ax + sp ay) + ct az.
    let (ax, ay, az) = (
        lobe.to_local(DVec3::X),
        lobe.to_local(DVec3::Y),
        lobe.to_local(DVec3::Z),
    );
    let [u0, u1] = lobe.jitter;
    let inv_sub = 1.0 / sub as f64;
    let mut co = [0.0f64; MAX_SUB];
    let mut so = [0.0f64; MAX_SUB];
    for s in 0..sub {
        (so[s], co[s]) = ((s as f64 + u1) * inv_sub * dp).sin_cos();
    }
    // Per sub-row: st ax, st ay and ct az.
    let mut rx = [DVec3::ZERO; MAX_SUB];
    let mut ry = [DVec3::ZERO; MAX_SUB];
    let mut rz = [DVec3::ZERO; MAX_SUB];
    for (k, &(c0, cols)) in region.rows.iter().enumerate() {
        let i = region.first + k;
        let (ca, cb) = (sg.cos_a[i], sg.cos_b[i]);
        for s in 0..sub {
            let ct = ca + (cb - ca) * (s as f64 + u0) * inv_sub;
            let st = (1.0 - ct * ct).max(0.0).sqrt();
            (rx[s], ry[s], rz[s]) = (st * ax, st * ay, ct * az);
        }
        let scale = sg.omega[i] * inv_sub * inv_sub;
        for q in 0..cols {
            let j = (c0 + q) % grid.n_phi;
            let (cj, sj) = (sg.cos_phi[j], sg.sin_phi[j]);
            let mut acc = 0.0;
            for sc in 0..sub {
                let cp = cj * co[sc] - sj * so[sc];
                let sp = sj * co[sc] + cj * so[sc];
                for sr in 0..sub {
                    acc += v.density(cp * rx[sr] + sp * ry[sr] + rz[sr]);
                }
            }
            if acc > 0.0 {
                deposit(i * grid.n_phi + j, acc * scale);
            }
        }
    }
    // The tails: one point per super-cell, its integral to the cell holding the point. The
    // points' azimuths are the same in every band of super-rows.
    let s = sg.coarse;
    let dt = grid.dtheta();
    let bands = grid.n_phi.div_ceil(s);
    let mut col = [(0usize, 0.0f64, 0.0f64, 0.0f64); MAX_BANDS];
    for (b, c) in col.iter_mut().take(bands).enumerate() {
        let c0 = b * s;
        let cols = (c0 + s).min(grid.n_phi) - c0;
        let f = u1 * cols as f64;
        let (sp, cp) = ((c0 as f64 + f) * dp).sin_cos();
        *c = (c0 + (f as usize).min(cols - 1), cp, sp, cols as f64 * dp);
    }
    for r0 in (0..grid.n_theta).step_by(s) {
        let r1 = (r0 + s).min(grid.n_theta);
        let (ca, cb) = (sg.cos_a[r0], sg.cos_b[r1 - 1]);
        let ct = ca + (cb - ca) * u0;
        let st = (1.0 - ct * ct).max(0.0).sqrt();
        let i = ((ct.clamp(-1.0, 1.0).acos() / dt) as usize).clamp(r0, r1 - 1);
        let (x, y, z) = (st * ax, st * ay, ct * az);
        for &(j, cp, sp, width) in &col[..bands] {
            if region.contains(grid, i, j) {
                continue;
            }
            let p = v.density(cp * x + sp * y + z);
            if p > 0.0 {
                deposit(i * grid.n_phi + j, p * (ca - cb) * width);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::microsurface::Vertex;
    use rand::{RngExt, SeedableRng};

    /// The integral of a vertex's density over the sphere by quadrature in its local frame.
    fn mass(v: &Vertex) -> f64 {
        let (nt, np) = (4000, 2000);
        let mut m = 0.0;
        for i in 0..nt {
            let z = -1.0 + 2.0 * (i as f64 + 0.5) / nt as f64;
            let s = (1.0 - z * z).sqrt();
            for j in 0..np {
                let p = std::f64::consts::TAU * (j as f64 + 0.5) / np as f64;
                m += v.density(DVec3::new(s * p.cos(), s * p.sin(), z));
            }
        }
        m * 4.0 * PI / (nt * np) as f64
    }

    #[test]
    fn a_splat_deposits_the_lobes_mass_in_expectation() {
        // Reflections off the air side and transmissions out of the material, near-normal and
        // grazing, on a coarse and a fine grid: the deposits' mean total is the density's
        // integral, for every lobe wide enough to be splatted there.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let n = DVec3::new(0.6, 0.8, 0.0);
        let t1 = DVec3::new(-0.8, 0.6, 0.0);
        let frame = [t1, n.cross(t1), n];
        let mut tested = 0;
        for res in [30.0, 6.0] {
            let grid = Grid::from_res_deg(res).unwrap();
            let sg = SplatGrid::new(grid);
            for (alpha, eta, same, cz) in [
                (0.2, 1.55, true, 0.7f64),
                (0.2, 1.55, true, 0.03),
                (0.05, 1.0 / 1.55, false, 0.9),
                (0.2, 1.0 / 1.55, false, 0.3),
                (0.1, 1.0 / 1.55, false, 0.8),
            ] {
                let o = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
                let v = Vertex::new(o, alpha, eta, -0.3, same, false);
                if !worth_splatting(grid, lobe_width(&v)) {
                    continue;
                }
                tested += 1;
                let lobe = Lobe {
                    vertex: v,
                    frame,
                    weight: [1.0; 3],
                    length: 0.0,
                    jitter: [0.0; 2],
                };
                let mut region = Region::default();
                let k = 4000;
                let mut cells = vec![0.0f64; grid.cells()];
                for _ in 0..k {
                    let l = Lobe {
                        jitter: [rng.random(), rng.random()],
                        ..lobe
                    };
                    splat(&sg, &l, &mut region, |c, x| cells[c] += x / k as f64);
                }
                let total: f64 = cells.iter().sum();
                let exact = mass(&v);
                assert!(
                    (total - exact).abs() < 5e-3 * exact,
                    "res {res} alpha {alpha} eta {eta} cos {cz}: splat {total} vs {exact}"
                );
            }
        }
        assert!(tested >= 5, "only {tested} lobes wide enough to splat");
    }
}
