//! Procedural yarns in the manner of Zhao, Luan and Bala 2016 ("Fitting procedural yarn models
//! for realistic cloth rendering"): a yarn is `plies` plies twisted around its centreline, each
//! ply holds `fibers_per_ply` fibers twisted around the ply's centre, placed across the ply by
//! the fiber-density distribution, migrating in and out, with optional flyaway fibers.
//!
//! At arc length `z` along the yarn, in the yarn's cross-section plane (normal `N`, binormal `B`
//! of its centreline frame), ply `i` of `N_p` has its centre at radius `R_c` and angle
//! `theta_i(z) = 2 pi i / N_p + 2 pi z / alpha_ply` (`R_c = r_ply / sin(pi / N_p)`: touching
//! plies; 0 for one ply). Fiber `j` of that ply sits at
//!
//! `c_i(z) + r_ply R_j(z) (cos theta_j(z), sin theta_j(z))`, `theta_j(z) = theta_j0 + 2 pi z / alpha_fiber`,
//!
//! with migration `R_j(z) = R_j0 (R_min + (R_max - R_min) (cos(s theta_j(z) + theta_m) + 1) / 2)`
//! (Zhao's eq. 4) and `R_j0` drawn by rejection from the density
//! `p(R) = (1 - 2 eps) ((e - e^R) / (e - 1))^beta + eps` on [0, 1] (Zhao's eq. 3). Hair-type
//! flyaways leave the ply surface and rise outwards over a given length. The fiber's
//! cross-section x axis turns with its twist: it makes the fixed angle `psi_j` with the radial
//! direction `(cos theta_j, sin theta_j)`, so a non-circular fiber shows the orientation it
//! would have if wound into the yarn.

use crate::geometry::FiberCurve;
use glam::{DVec3, Vec3};
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::f64::consts::{E, PI, TAU};

/// The parameters of one yarn (a table `[warp]` or `[weft]` of a scene file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YarnParams {
    /// Plies twisted into the yarn (1 for a single-ply yarn).
    pub plies: usize,
    /// Radius of one ply, micrometres.
    pub ply_radius_um: f64,
    /// Length of yarn per full turn of the plies, micrometres (negative: S twist).
    pub ply_twist_pitch_um: f64,
    /// Fibers in each ply.
    pub fibers_per_ply: usize,
    /// Length per full turn of a fiber around its ply's centre, micrometres (negative: S).
    pub fiber_twist_pitch_um: f64,
    /// The fiber's reference diameter D (the BCSDF's projected widths are relative to it).
    pub fiber_diameter_um: f64,
    /// Zhao's density parameter epsilon in [0, 0.5): the density's floor at the ply's edge.
    #[serde(default = "default_eps")]
    pub density_epsilon: f64,
    /// Zhao's density parameter beta > 0: larger packs fibers towards the ply's centre.
    #[serde(default = "default_beta")]
    pub density_beta: f64,
    /// Smallest relative radius a migrating fiber reaches, in (0, 1].
    #[serde(default = "default_rmin")]
    pub migration_r_min: f64,
    /// Largest relative radius a migrating fiber reaches, in [r_min, 1.5].
    #[serde(default = "default_rmax")]
    pub migration_r_max: f64,
    /// Migration cycles per turn of the fiber (Zhao's s).
    #[serde(default = "default_period")]
    pub migration_period: f64,
    /// Hair-type flyaway fibers per millimetre of yarn.
    #[serde(default)]
    pub flyaways_per_mm: f64,
    /// Length of a flyaway, micrometres.
    #[serde(default = "default_fly_len")]
    pub flyaway_length_um: f64,
    /// Length of one curve segment along the yarn, micrometres.
    #[serde(default = "default_seg")]
    pub segment_length_um: f64,
}

fn default_eps() -> f64 {
    0.1
}
fn default_beta() -> f64 {
    0.3
}
fn default_rmin() -> f64 {
    0.75
}
fn default_rmax() -> f64 {
    1.0
}
fn default_period() -> f64 {
    1.0
}
fn default_fly_len() -> f64 {
    300.0
}
fn default_seg() -> f64 {
    25.0
}

impl YarnParams {
    /// Checks every field against its physical range; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(())
            } else {
                Err(format!("{name} = {v}: must be in (0, {max}]"))
            }
        };
        if !(1..=16).contains(&self.plies) {
            return Err(format!("plies = {}: must be 1 to 16", self.plies));
        }
        if !(1..=2000).contains(&self.fibers_per_ply) {
            return Err(format!(
                "fibers_per_ply = {}: must be 1 to 2000",
                self.fibers_per_ply
            ));
        }
        pos("ply_radius_um", self.ply_radius_um, 1e4)?;
        pos("fiber_diameter_um", self.fiber_diameter_um, 1e3)?;
        pos("segment_length_um", self.segment_length_um, 1e4)?;
        for (name, v) in [
            ("ply_twist_pitch_um", self.ply_twist_pitch_um),
            ("fiber_twist_pitch_um", self.fiber_twist_pitch_um),
        ] {
            if !(v.is_finite() && v.abs() >= 1.0 && v.abs() <= 1e7) {
                return Err(format!(
                    "{name} = {v}: a pitch must be 1 to 1e7 um in magnitude (negative: S twist)"
                ));
            }
        }
        if !(0.0..0.5).contains(&self.density_epsilon) {
            return Err(format!(
                "density_epsilon = {}: must be in [0, 0.5)",
                self.density_epsilon
            ));
        }
        pos("density_beta", self.density_beta, 100.0)?;
        pos("migration_r_min", self.migration_r_min, 1.0)?;
        if !(self.migration_r_max >= self.migration_r_min && self.migration_r_max <= 1.5) {
            return Err(format!(
                "migration_r_max = {}: must be in [migration_r_min = {}, 1.5]",
                self.migration_r_max, self.migration_r_min
            ));
        }
        if !(self.migration_period.is_finite() && self.migration_period.abs() <= 100.0) {
            return Err(format!(
                "migration_period = {}: must be finite, at most 100 in magnitude",
                self.migration_period
            ));
        }
        if !(self.flyaways_per_mm.is_finite() && (0.0..=1000.0).contains(&self.flyaways_per_mm)) {
            return Err(format!(
                "flyaways_per_mm = {}: must be in [0, 1000]",
                self.flyaways_per_mm
            ));
        }
        pos("flyaway_length_um", self.flyaway_length_um, 1e5)?;
        Ok(())
    }

    /// Distance from the yarn's axis to a ply's centre (touching plies).
    pub fn ply_centre_radius(&self) -> f64 {
        if self.plies <= 1 {
            0.0
        } else {
            self.ply_radius_um / (PI / self.plies as f64).sin()
        }
    }

    /// Radius of the whole yarn (ply centres plus a ply, migration included).
    pub fn yarn_radius(&self) -> f64 {
        self.ply_centre_radius() + self.ply_radius_um * self.migration_r_max.max(1.0)
    }
}

/// A yarn's centreline: points by arc length with a rotation-minimising frame (`N`, `B`).
#[derive(Debug, Clone)]
pub struct Centreline {
    points: Vec<DVec3>,
    normals: Vec<DVec3>,
    arc: Vec<f64>,
}

/// Position and frame of a centreline at one arc length.
#[derive(Debug, Clone, Copy)]
pub struct CentreFrame {
    /// Point on the centreline.
    pub p: DVec3,
    /// Unit tangent.
    pub t: DVec3,
    /// Unit normal (the cross-section's first axis).
    pub n: DVec3,
    /// `t x n`.
    pub b: DVec3,
}

impl Centreline {
    /// From densely sampled points and the normal wanted at the first one; the normal is
    /// carried along by parallel transport (double reflection, Wang et al. 2008).
    pub fn new(points: Vec<DVec3>, n0: DVec3) -> Centreline {
        assert!(points.len() >= 2, "a centreline needs two points");
        let tangent = |k: usize| {
            let (a, b) = if k + 1 < points.len() {
                (points[k], points[k + 1])
            } else {
                (points[k - 1], points[k])
            };
            (b - a).normalize()
        };
        let mut normals = Vec::with_capacity(points.len());
        let t0 = tangent(0);
        normals.push((n0 - t0 * t0.dot(n0)).normalize());
        let mut arc = vec![0.0];
        for k in 1..points.len() {
            let v1 = points[k] - points[k - 1];
            let c1 = v1.length_squared();
            let (ti, ri) = (tangent(k - 1), normals[k - 1]);
            let rl = ri - v1 * (2.0 / c1) * v1.dot(ri);
            let tl = ti - v1 * (2.0 / c1) * v1.dot(ti);
            let tn = tangent(k);
            let v2 = tn - tl;
            let c2 = v2.length_squared();
            let r = if c2 > 1e-30 {
                rl - v2 * (2.0 / c2) * v2.dot(rl)
            } else {
                rl
            };
            normals.push((r - tn * tn.dot(r)).normalize());
            arc.push(arc[k - 1] + c1.sqrt());
        }
        Centreline {
            points,
            normals,
            arc,
        }
    }

    /// Total arc length.
    pub fn length(&self) -> f64 {
        *self.arc.last().unwrap_or(&0.0)
    }

    /// The frame at arc length `s` (clamped to the curve), linear between samples.
    pub fn at(&self, s: f64) -> CentreFrame {
        let s = s.clamp(0.0, self.length());
        let k = self
            .arc
            .partition_point(|&a| a <= s)
            .clamp(1, self.arc.len() - 1);
        let (a0, a1) = (self.arc[k - 1], self.arc[k]);
        let w = if a1 > a0 { (s - a0) / (a1 - a0) } else { 0.0 };
        let p = self.points[k - 1].lerp(self.points[k], w);
        let t = (self.points[k] - self.points[k - 1]).normalize();
        let n = self.normals[k - 1].lerp(self.normals[k], w);
        let n = (n - t * t.dot(n)).normalize();
        CentreFrame {
            p,
            t,
            n,
            b: t.cross(n),
        }
    }
}

/// Zhao's fiber-density distribution on [0, 1] (unnormalised).
pub fn fiber_density(r: f64, eps: f64, beta: f64) -> f64 {
    (1.0 - 2.0 * eps) * ((E - r.exp()) / (E - 1.0)).powf(beta) + eps
}

/// Every fiber of one yarn along `line`, seeded by `seed` (the same seed gives the same yarn).
pub fn generate(params: &YarnParams, line: &Centreline, seed: u64) -> Vec<FiberCurve> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let len = line.length();
    let steps = ((len / params.segment_length_um).ceil() as usize).max(1);
    let rc = params.ply_centre_radius();
    let rp = params.ply_radius_um;
    let mut fibers = Vec::with_capacity(params.plies * params.fibers_per_ply);
    for i in 0..params.plies {
        let ply0 = TAU * i as f64 / params.plies as f64;
        for _ in 0..params.fibers_per_ply {
            // Rejection sampling of the initial radius from the density (its maximum is 1 - eps
            // at R = 0, so a uniform proposal under 1 accepts often).
            let r0 = loop {
                let r: f64 = rng.random();
                let y: f64 = rng.random();
                if y <= fiber_density(r, params.density_epsilon, params.density_beta) {
                    break r;
                }
            };
            let theta0 = TAU * rng.random::<f64>();
            let theta_m = TAU * rng.random::<f64>();
            let psi = TAU * rng.random::<f64>();
            let mut curve = FiberCurve::default();
            for k in 0..=steps {
                let z = len * k as f64 / steps as f64;
                let f = line.at(z);
                let tp = ply0 + TAU * z / params.ply_twist_pitch_um;
                let tf = theta0 + TAU * z / params.fiber_twist_pitch_um;
                let mig = params.migration_r_min
                    + (params.migration_r_max - params.migration_r_min)
                        * 0.5
                        * ((params.migration_period * tf + theta_m).cos() + 1.0);
                let r = r0 * mig * rp;
                let (x, y) = (rc * tp.cos() + r * tf.cos(), rc * tp.sin() + r * tf.sin());
                let p = f.p + f.n * x + f.b * y;
                let xa = f.n * (tf + psi).cos() + f.b * (tf + psi).sin();
                curve.points.push(p.as_vec3());
                curve.x_axes.push(xa.as_vec3());
            }
            fibers.push(curve);
        }
    }
    let n_fly = (params.flyaways_per_mm * len / 1000.0).round() as usize;
    for _ in 0..n_fly {
        fibers.push(flyaway(params, line, &mut rng));
    }
    fibers
}

/// A hair-type flyaway: it leaves the yarn's surface at a random place and rises outwards
/// while running along the yarn, over `flyaway_length_um`.
fn flyaway(params: &YarnParams, line: &Centreline, rng: &mut impl rand::Rng) -> FiberCurve {
    let len = line.length();
    let l = params.flyaway_length_um;
    let z0 = rng.random::<f64>() * len;
    let dir = if rng.random::<f64>() < 0.5 { 1.0 } else { -1.0 };
    let angle = TAU * rng.random::<f64>();
    let rise = 0.3 + 0.5 * rng.random::<f64>(); // radial rise per unit length
    let r_surf = params.yarn_radius();
    let steps = ((l / params.segment_length_um).ceil() as usize).max(2);
    let mut curve = FiberCurve::default();
    for k in 0..=steps {
        let s = l * k as f64 / steps as f64;
        let z = z0 + dir * s * (1.0 - rise * rise).max(0.1).sqrt();
        let f = line.at(z);
        let r = r_surf + rise * s;
        let a = angle + 0.3 * s / l;
        let p = f.p + f.n * (r * a.cos()) + f.b * (r * a.sin());
        let xa: DVec3 = f.n * a.cos() + f.b * a.sin();
        curve.points.push(p.as_vec3());
        curve.x_axes.push(xa.as_vec3());
    }
    curve
}

/// The points of a straight centreline from `a` to `b`, `n` pieces.
pub fn straight(a: DVec3, b: DVec3, n: usize) -> Vec<DVec3> {
    (0..=n).map(|k| a.lerp(b, k as f64 / n as f64)).collect()
}

/// Converts a double-precision point for storage.
pub fn to_f32(p: DVec3) -> Vec3 {
    p.as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn params() -> YarnParams {
        YarnParams {
            plies: 2,
            ply_radius_um: 60.0,
            ply_twist_pitch_um: 800.0,
            fibers_per_ply: 30,
            fiber_twist_pitch_um: 400.0,
            fiber_diameter_um: 12.0,
            density_epsilon: 0.1,
            density_beta: 0.3,
            migration_r_min: 0.8,
            migration_r_max: 1.0,
            migration_period: 1.0,
            flyaways_per_mm: 0.0,
            flyaway_length_um: 300.0,
            segment_length_um: 10.0,
        }
    }

    #[test]
    fn fibers_twist_as_asked_and_stay_in_their_ply() {
        let p = params();
        p.validate().unwrap();
        let line = Centreline::new(
            straight(DVec3::ZERO, DVec3::new(800.0, 0.0, 0.0), 8),
            DVec3::Z,
        );
        let fibers = generate(&p, &line, 7);
        assert_eq!(fibers.len(), 60);
        let rc = p.ply_centre_radius();
        for (j, f) in fibers.iter().enumerate() {
            let ply = j / p.fibers_per_ply;
            for (k, (q, xa)) in f.points.iter().zip(&f.x_axes).enumerate() {
                let z = q.x as f64;
                // Ply centre at this z: yz-plane of a centreline along +x with N = +z, B = -y.
                let tp = TAU * ply as f64 / 2.0 + TAU * z / p.ply_twist_pitch_um;
                let c = DVec3::new(z, -rc * tp.sin(), rc * tp.cos());
                let d = q.as_dvec3() - c;
                assert!(d.length() <= p.ply_radius_um * p.migration_r_max + 1e-3);
                // The cross-section axis is a unit vector in the cross-section plane.
                assert!((xa.length() - 1.0).abs() < 1e-5 && xa.x.abs() < 1e-5, "{k}");
            }
            // Over one fiber pitch (400 um = 40 pieces) the x axis turns once: its angle
            // about the yarn axis advances by 2 pi, continuously.
            let ang = |k: usize| {
                let v = f.x_axes[k];
                (-v.y as f64).atan2(v.z as f64)
            };
            let mut turned = 0.0;
            for k in 1..=40 {
                let mut d = ang(k) - ang(k - 1);
                d = (d + PI).rem_euclid(TAU) - PI;
                turned += d;
            }
            assert!((turned - TAU).abs() < 1e-3, "fiber {j} turned {turned}");
        }
    }

    #[test]
    fn density_sampling_follows_zhao() {
        // The initial radii of many fibers: the histogram decreases as the density does.
        let mut p = params();
        p.fibers_per_ply = 2000;
        p.plies = 1;
        p.migration_r_min = 1.0;
        let line = Centreline::new(
            straight(DVec3::ZERO, DVec3::new(10.0, 0.0, 0.0), 1),
            DVec3::Z,
        );
        let fibers = generate(&p, &line, 3);
        let mut hist = [0usize; 4];
        for f in &fibers {
            let q = f.points[0];
            let r = ((q.y * q.y + q.z * q.z).sqrt() as f64 / p.ply_radius_um).min(0.999);
            hist[(r * 4.0) as usize] += 1;
        }
        // Expected bin masses from the density itself.
        let mass = |a: f64, b: f64| {
            (0..100)
                .map(|k| fiber_density(a + (b - a) * (k as f64 + 0.5) / 100.0, 0.1, 0.3))
                .sum::<f64>()
                * (b - a)
                / 100.0
        };
        let total: f64 = (0..4)
            .map(|i| mass(i as f64 / 4.0, (i + 1) as f64 / 4.0))
            .sum();
        for i in 0..4 {
            let want = 2000.0 * mass(i as f64 / 4.0, (i + 1) as f64 / 4.0) / total;
            let sd = want.sqrt();
            assert!(
                (hist[i] as f64 - want).abs() < 4.0 * sd,
                "bin {i}: {} fibers, expected {want:.0}",
                hist[i]
            );
        }
    }

    #[test]
    fn parallel_transport_keeps_frames_orthonormal() {
        let pts: Vec<DVec3> = (0..200)
            .map(|k| {
                let x = k as f64 * 5.0;
                DVec3::new(x, 0.0, 40.0 * (x / 100.0).sin())
            })
            .collect();
        let line = Centreline::new(pts, DVec3::Z);
        for k in 0..100 {
            let f = line.at(k as f64 * 10.0);
            assert!(f.t.dot(f.n).abs() < 1e-9 && (f.n.length() - 1.0).abs() < 1e-9);
            assert!((f.b.length() - 1.0).abs() < 1e-9 && f.b.dot(f.t).abs() < 1e-9);
            // A curve in the xz-plane keeps its normal in that plane.
            assert!(f.n.y.abs() < 1e-6, "{:?}", f.n);
        }
    }
}
