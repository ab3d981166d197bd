//! Beyond the paper: one *joint* mixture over incoming and outgoing directions, whose
//! conditional on `wi` is a 2D mixture over `wo` in closed form.
//!
//! For a circular fiber (f depends on the azimuths through `dphi = p_o - p_i` only) the table's
//! mass density over `(t_i, t_o, dphi)` is `m = 2 pi f sin t_i sin t_o`; filum fits it with K
//! 3D Gaussians (wrapped in dphi) by the same weighted EM as the per-node mixtures (each
//! (incoming row, outgoing cell) once, weighted by its mass, with binned-data spreads). Given
//! `t_i`, component k contributes `N1_k(t_i)` (its truncated marginal) times its conditional
//! 2D Gaussian over `(t_o, dphi)` — mean `mu_o + S_oi (t_i - mu_i) / S_ii`, covariance
//! `S_oo - S_oi S_io / S_ii` — wrapped and renormalised like the per-node components, so
//!
//! `f_c(wi, wo) = sum_k a[k][c] N1_k(t_i) Nc_k(t_o, dphi | t_i) / (2 pi sin t_i sin t_o)`
//!
//! with exact albedo `sum_k a[k][c] N1_k(t_i) / (2 pi sin t_i)` and exact sampling (pick k by
//! its conditional weight, then sample its conditional). Storage: 12 floats per component for
//! the whole BCSDF. Non-circular fibers would need the 4D form; not built.

use crate::gaussian::{norm_cdf, wrap_diff, Gauss2, Param, Prepared, MAX_WRAP_SD};
use filum_core::{Bcsdf, BcsdfSample, Dir, Error, Result, Rgb, SampleError, Table};
use rand::SeedableRng;
use std::f64::consts::{PI, TAU};

/// One 3D component over `(t_i, t_o, dphi)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint3 {
    /// Per-channel weights (masses).
    pub a: [f64; 3],
    /// Mean.
    pub mean: [f64; 3],
    /// Covariance, row-major 3x3 (symmetric).
    pub cov: [[f64; 3]; 3],
}

/// Most components of one joint mixture: it models the whole table (not one incoming node),
/// so it may take many more than a node's mixture, but each EM iteration visits every table
/// point once per component.
pub const MAX_JOINT_COMPONENTS: usize = 1024;

/// A joint mixture BCSDF for circular fibers.
pub struct JointMixture {
    comps: Vec<Joint3>,
}

fn inv3(m: &[[f64; 3]; 3]) -> Option<([[f64; 3]; 3], f64)> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if !(det > 0.0 && det.is_finite()) {
        return None;
    }
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let (a, b) = ((j + 1) % 3, (j + 2) % 3);
            let (c, d) = ((i + 1) % 3, (i + 2) % 3);
            r[i][j] = (m[a][c] * m[b][d] - m[a][d] * m[b][c]) / det;
        }
    }
    Some((r, det))
}

/// Makes a 3x3 covariance valid: variance floors, the dphi spread capped like the per-node
/// components, correlations shrunk until it is positive definite.
fn regularise(mut c: [[f64; 3]; 3], floor: [f64; 3]) -> [[f64; 3]; 3] {
    for i in 0..3 {
        c[i][i] = if c[i][i].is_finite() {
            c[i][i].max(floor[i])
        } else {
            floor[i]
        };
    }
    c[2][2] = c[2][2].min(MAX_WRAP_SD * MAX_WRAP_SD);
    for _ in 0..60 {
        if inv3(&c).is_some() && c[0][0] * c[1][1] - c[0][1] * c[0][1] > 0.0 {
            return c;
        }
        for i in 0..3 {
            for j in 0..3 {
                if i != j {
                    c[i][j] *= 0.9;
                }
            }
        }
    }
    [
        [c[0][0], 0.0, 0.0],
        [0.0, c[1][1], 0.0],
        [0.0, 0.0, c[2][2]],
    ]
}

/// Normalised responsibilities of point `x` under `comps` (with precomputed inverses and
/// determinants) into `r`; returns the log of the unnormalised total (the point's
/// log-likelihood up to a constant).
fn responsibilities(
    x: &[f64; 3],
    comps: &[Joint3],
    pre: &[([[f64; 3]; 3], f64)],
    r: &mut [f64],
) -> f64 {
    let mut mx = f64::NEG_INFINITY;
    for (q, c) in comps.iter().enumerate() {
        let d = [
            x[0] - c.mean[0],
            x[1] - c.mean[1],
            wrap_diff(x[2] - c.mean[2]),
        ];
        let (iv, det) = &pre[q];
        let mut quad = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                quad += d[a] * iv[a][b] * d[b];
            }
        }
        r[q] = c.a[0].max(1e-300).ln() - 0.5 * det.ln() - 0.5 * quad;
        mx = mx.max(r[q]);
    }
    let mut s = 0.0;
    for v in r.iter_mut() {
        *v = (*v - mx).exp();
        s += *v;
    }
    r.iter_mut().for_each(|v| *v /= s);
    mx + s.ln()
}

/// The fitted points: `(t_i, t_o, dphi)` of each (incoming row, outgoing cell) pair of the
/// phi_i = first-column slices, with its mean mass (the EM's weight) and per-channel mass.
struct JointPoints {
    x: Vec<[f64; 3]>,
    w: Vec<f64>,
    mass: Vec<[f64; 3]>,
}

impl JointPoints {
    fn of(table: &Table) -> Self {
        let g = table.grid();
        let (dt, dp) = (g.dtheta(), g.dphi());
        let mut pts = JointPoints {
            x: Vec::new(),
            w: Vec::new(),
            mass: Vec::new(),
        };
        for ti in 0..g.n_theta {
            let s = table.slice(ti, 0);
            let oi = g.cell_solid_angle(ti);
            let pi0 = 0.5 * dp;
            for ko in 0..g.cells() {
                let (to, po) = (ko / g.n_phi, ko % g.n_phi);
                let m = [0, 1, 2].map(|c| s[3 * ko + c] as f64 * oi * g.cell_solid_angle(to));
                pts.x.push([
                    (ti as f64 + 0.5) * dt,
                    (to as f64 + 0.5) * dt,
                    ((po as f64 + 0.5) * dp - pi0).rem_euclid(TAU),
                ]);
                pts.w.push((m[0] + m[1] + m[2]) / 3.0);
                pts.mass.push(m);
            }
        }
        pts
    }
}

fn inverses(comps: &[Joint3]) -> Vec<([[f64; 3]; 3], f64)> {
    comps
        .iter()
        .map(|c| inv3(&c.cov).expect("regularised"))
        .collect()
}

/// The weighted EM in 3D over the kept points (wrapped in dphi), from `comps` as they are.
fn em_3d(
    pts: &JointPoints,
    keep: &[usize],
    comps: &mut [Joint3],
    spread: [f64; 3],
    floor: [f64; 3],
    max_iter: usize,
) {
    let k = comps.len();
    let (x, w) = (&pts.x, &pts.w);
    let total: f64 = keep.iter().map(|&i| w[i]).sum();
    let mut resp = vec![0.0; keep.len() * k];
    let mut prev = f64::NEG_INFINITY;
    for _ in 0..max_iter {
        let pre = inverses(comps);
        let mut ll = 0.0;
        for (jj, &i) in keep.iter().enumerate() {
            let lp = responsibilities(&x[i], comps, &pre, &mut resp[jj * k..(jj + 1) * k]);
            ll += w[i] / total * lp;
        }
        for (q, c) in comps.iter_mut().enumerate() {
            let (mut n, mut s1, mut s2) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
            for (jj, &i) in keep.iter().enumerate() {
                let wr = w[i] * resp[jj * k + q];
                if wr == 0.0 {
                    continue;
                }
                let d = [
                    x[i][0] - c.mean[0],
                    x[i][1] - c.mean[1],
                    wrap_diff(x[i][2] - c.mean[2]),
                ];
                n += wr;
                for a in 0..3 {
                    s1[a] += wr * d[a];
                    for b in 0..3 {
                        s2[a][b] += wr * (d[a] * d[b] + if a == b { spread[a] } else { 0.0 });
                    }
                }
            }
            if n <= 1e-12 * total {
                c.a = [1e-3; 3];
                continue;
            }
            let mu = s1.map(|v| v / n);
            let mut cov = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    cov[a][b] = s2[a][b] / n - mu[a] * mu[b];
                }
            }
            c.mean = [
                (c.mean[0] + mu[0]).clamp(0.0, PI),
                (c.mean[1] + mu[1]).clamp(0.0, PI),
                (c.mean[2] + mu[2]).rem_euclid(TAU),
            ];
            c.cov = regularise(cov, floor);
            c.a = [n / total; 3];
        }
        if (ll - prev).abs() <= 1e-6 * ll.abs().max(1.0) {
            break;
        }
        prev = ll;
    }
}

/// Per-channel weights of the components: every point's mass (all points, kept or not) by
/// its responsibility, times `columns` (the phi_i columns a circular fiber repeats).
fn channel_weights(pts: &JointPoints, comps: &[Joint3], columns: f64) -> Vec<[f64; 3]> {
    let k = comps.len();
    let pre = inverses(comps);
    let mut a = vec![[0.0f64; 3]; k];
    let mut r = vec![0.0; k];
    for (x, m) in pts.x.iter().zip(&pts.mass) {
        responsibilities(x, comps, &pre, &mut r);
        for q in 0..k {
            for ch in 0..3 {
                a[q][ch] += m[ch] * r[q] * columns;
            }
        }
    }
    a
}

impl JointMixture {
    /// Refuses what [`JointMixture::fit`] cannot fit, before any work: a table that is not RGB
    /// or not of a circular fiber, no components, no EM iteration.
    pub fn check(table: &Table, k: usize, max_iter: usize) -> Result<()> {
        if table.channels() != 3 {
            return Err(Error::input(format!(
                "a joint mixture needs an RGB table; this one has {} channels",
                table.channels()
            )));
        }
        if k == 0 || k > MAX_JOINT_COMPONENTS {
            return Err(Error::input(format!(
                "joint = {k}: must be in 1..={MAX_JOINT_COMPONENTS}"
            )));
        }
        if max_iter == 0 {
            return Err(Error::input(
                "max_iter = 0: at least one EM iteration (none would keep the initial guess)",
            ));
        }
        let circ = filum_core::check::circular_nrmse(table);
        if circ > 1e-3 {
            return Err(Error::input(format!(
                "the joint mixture (`joint`) is for circular fibers; this table's \
                 circular_nrmse is {circ:.3e}"
            )));
        }
        Ok(())
    }

    /// Fits K components to a circular RGB table (checked: `circular_nrmse` must be small).
    pub fn fit(table: &Table, k: usize, seed: u64, max_iter: usize) -> Result<Self> {
        Self::check(table, k, max_iter)?;
        let g = table.grid();
        let (dt, dp) = (g.dtheta(), g.dphi());
        let pts = JointPoints::of(table);
        let max_w = pts.w.iter().cloned().fold(0.0, f64::max);
        let keep: Vec<usize> = (0..pts.x.len())
            .filter(|&i| pts.w[i] > 1e-5 * max_w)
            .collect();
        let floor = [0.25 * dt * dt, 0.25 * dt * dt, 0.25 * dp * dp];
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let centres = crate::seeding::kmeans_pp(
            keep.len(),
            |j| pts.x[keep[j]],
            |j| pts.w[keep[j]],
            k,
            |a, b| {
                let d = [a[0] - b[0], a[1] - b[1], wrap_diff(a[2] - b[2])];
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            },
            &mut rng,
        );
        let init = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.5]];
        let mut comps: Vec<Joint3> = centres
            .iter()
            .map(|&c| Joint3 {
                a: [1.0 / k as f64; 3],
                mean: c,
                cov: regularise(init, floor),
            })
            .collect();
        let spread = [dt * dt / 12.0, dt * dt / 12.0, dp * dp / 12.0];
        em_3d(&pts, &keep, &mut comps, spread, floor, max_iter);
        // Per-channel weights: every point's true mass by its responsibility (all points);
        // the mass over all phi_i columns is n_phi slices of the circular fiber.
        let a = channel_weights(&pts, &comps, g.n_phi as f64);
        for (c, ac) in comps.iter_mut().zip(a) {
            c.a = ac;
        }
        Ok(JointMixture { comps })
    }

    /// Bytes the components take as f32 (3 weights, 3 mean, 6 covariance entries each).
    pub fn bytes(&self) -> usize {
        self.comps.len() * 12 * 4
    }

    /// The components.
    pub fn components(&self) -> &[Joint3] {
        &self.comps
    }

    /// For incoming theta: each component's truncated marginal density `N1_k(t_i)` and its
    /// conditional over `(t_o, dphi)`.
    fn conditionals(&self, t_i: f64) -> Vec<(f64, Prepared)> {
        self.comps
            .iter()
            .map(|c| {
                let sii = c.cov[0][0];
                let sd = sii.sqrt();
                let z = norm_cdf((PI - c.mean[0]) / sd) - norm_cdf(-c.mean[0] / sd);
                let di = t_i - c.mean[0];
                let n1 = (-0.5 * di * di / sii).exp() / (TAU.sqrt() * sd * z.max(1e-300));
                let mean = [
                    c.mean[1] + c.cov[1][0] / sii * di,
                    c.mean[2] + c.cov[2][0] / sii * di,
                ];
                let cov = [
                    c.cov[1][1] - c.cov[1][0] * c.cov[0][1] / sii,
                    c.cov[1][2] - c.cov[1][0] * c.cov[0][2] / sii,
                    c.cov[2][2] - c.cov[2][0] * c.cov[0][2] / sii,
                ];
                let g = Gauss2 {
                    mean: [mean[0], mean[1].rem_euclid(TAU)],
                    cov: [cov[0].max(1e-12), cov[1], cov[2].max(1e-12)],
                };
                (n1, Prepared::new(&g, Param::ThetaPhiWrapped))
            })
            .collect()
    }

    fn value_and_pdf(&self, wi: Dir, wo: Dir) -> (Rgb, f64) {
        let cond = self.conditionals(wi.theta);
        let x = [wo.theta, (wo.phi - wi.phi).rem_euclid(TAU)];
        let norm = 1.0 / (TAU * wi.theta.sin().max(1e-12) * wo.theta.sin().max(1e-12));
        let (mut f, mut pdf, mut wsum) = ([0.0f64; 3], 0.0, 0.0);
        for (c, (n1, p)) in self.comps.iter().zip(&cond) {
            let d = p.density(x);
            let wm = (c.a[0] + c.a[1] + c.a[2]) / 3.0 * n1;
            for ch in 0..3 {
                f[ch] += c.a[ch] * n1 * d * norm;
            }
            pdf += wm * d;
            wsum += wm;
        }
        let pdf = if wsum > 0.0 {
            pdf / wsum / wo.theta.sin().max(1e-12)
        } else {
            0.0
        };
        (Rgb(f.map(|v| v as f32)), pdf)
    }
}

impl Bcsdf for JointMixture {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        self.value_and_pdf(wi, wo).0
    }

    fn sample(&self, wi: Dir, u: [f64; 3]) -> std::result::Result<BcsdfSample, SampleError> {
        let cond = self.conditionals(wi.theta);
        let ws: Vec<f64> = self
            .comps
            .iter()
            .zip(&cond)
            .map(|(c, (n1, _))| (c.a[0] + c.a[1] + c.a[2]) / 3.0 * n1)
            .collect();
        let total: f64 = ws.iter().sum();
        if total <= 0.0 {
            return Err(SampleError::NoEnergy);
        }
        let (chosen, _) = crate::model::pick(ws.iter().copied(), u[2] * total);
        let x = cond[chosen].1.sample([u[0], u[1]]);
        let wo = Dir::new(x[0], wi.phi + x[1]);
        let (f, pdf) = self.value_and_pdf(wi, wo);
        BcsdfSample::from_eval(wo, f, pdf)
    }

    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        self.value_and_pdf(wi, wo).1
    }

    fn eval_pdf(&self, wi: Dir, wo: Dir) -> (Rgb, f64) {
        self.value_and_pdf(wi, wo)
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        let cond = self.conditionals(wi.theta);
        let norm = 1.0 / (TAU * wi.theta.sin().max(1e-12));
        let mut a = [0.0f64; 3];
        for (c, (n1, _)) in self.comps.iter().zip(&cond) {
            for ch in 0..3 {
                a[ch] += c.a[ch] * n1 * norm;
            }
        }
        Rgb(a.map(|v| v as f32))
    }
}
