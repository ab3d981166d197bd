//! Tabulating an analytic fiber into a filum table: cell averages of `f` over both the incoming
//! and the outgoing cell (docs/conventions.md), computed by quadrature.
//!
//! The Chiang model is circular, so `f` depends on the azimuths only through
//! `dphi = p_o - p_i`. Averaging over `p_i` and `p_o` uniform in their cells makes `dphi`
//! triangular on `[(k - 1) dp, (k + 1) dp]` for cells `k = j_o - j_i` apart, so the 4D table is
//! filled from a 3D array `g[t_i row][t_o row][k]`. In theta, points are midpoints of equal
//! steps in `cos t` (equal solid angle, so the plain mean is the solid-angle average). Over the
//! offset h the midpoint rule is used, with enough points to resolve the azimuthal lobes.
//! The work is arranged so that the costly terms are evaluated once per the variables they
//! depend on: `A_p` and the azimuthal lobes per `(t_o, h)`, `M_p` per `(t_i, t_o)`.
//!
//! The longitudinal lobes `M_p` are ridges along the specular cone `theta_i = -theta_o`, of
//! width `sqrt(v_p)`: at `beta_m = 0.02` TT's is 0.4 degrees. A fixed number of points per cell
//! cannot integrate a ridge narrower than their spacing; worse, the points of mirrored cells
//! are mirrored, so they sit on the ridge's crest and the cell average comes out too large by
//! the ratio of the spacing to the width (a 10-degree table of `beta_m = 0.02` had albedo
//! 1.95). So `M_p` is averaged on finer points where a lobe is narrow ([`theta_points_for`]:
//! a spacing of at most `sqrt(v_TT) / 2.5`), on every outgoing point for the cell pairs within
//! `8 sqrt(v_p)` of order p's crest, and on the `theta_points` elsewhere, where `M_p` is below
//! `e^-32` of its peak. The azimuthal sums, smooth in `t_o`, stay at the `theta_points`
//! outgoing points (the knots), and each finer outgoing point shares its weight between the
//! two knots around it (linear interpolation of the sums, an error of the midpoint rule's
//! order). With wide lobes the finer points are the knots. The polar rows weight their
//! incoming points by `sin t` (`ThetaPoints`). Measured against a dense rule in
//! docs/foundation.md (*Tabulation*).

use crate::chiang::{ChiangFiber, ChiangParams, P_MAX};
use filum_core::{check, file, output, Error, Grid, Result, Source, Table, TableMeta};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::path::PathBuf;

/// Quadrature density for [`tabulate_chiang`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Quadrature {
    /// Points per theta cell (incoming and outgoing).
    pub theta_points: usize,
    /// Points per phi-difference cell (triangle-weighted).
    pub phi_points: usize,
    /// Points across the width, h in [-1, 1]; 0 picks enough to resolve the azimuthal lobes.
    pub h_points: usize,
}

impl Default for Quadrature {
    fn default() -> Self {
        Quadrature {
            theta_points: 4,
            phi_points: 4,
            h_points: 0,
        }
    }
}

impl Quadrature {
    /// The points per theta cell used for `M_p` near its crest on `grid` ([`theta_points_for`]).
    pub fn theta_points_for(&self, fiber: &ChiangFiber, grid: Grid) -> usize {
        theta_points_for(fiber, grid, self.theta_points)
    }

    /// The number of h points actually used for `fiber`.
    pub fn h_points_for(&self, fiber: &ChiangFiber) -> usize {
        if self.h_points > 0 {
            self.h_points
        } else {
            // The offsets are midpoints in asin h (`chiang::width_offsets`), where the R lobe's
            // centre moves by 2 pi / n per point everywhere: about s at 6 / s points. At the
            // default parameters (64 points) a 4-degree table is 0.0003 nrmse from one with
            // 1024; with midpoints in h, as first written, it was 0.0097. (An upper clamp at
            // 2048 points left beta_n < 0.006 under-resolved: at beta_n = 0.001 its table was
            // 0.17 nrmse from one with the 36,000 points this asks for.)
            ((6.0 / fiber.azimuthal_scale()).ceil() as usize).max(64)
        }
    }

    /// Refuses a quadrature that has no points, or that needs more points across the width
    /// than [`MAX_H_POINTS`] to resolve `fiber`'s azimuthal lobes.
    pub fn check(&self, fiber: &ChiangFiber) -> Result<()> {
        if self.theta_points == 0 || self.phi_points == 0 {
            return Err(Error::input("quadrature needs at least one point per cell"));
        }
        let n_h = self.h_points_for(fiber);
        if n_h > MAX_H_POINTS {
            return Err(Error::input(format!(
                "beta_n = {:?}: its azimuthal lobes need {n_h} points across the width, more \
                 than the {MAX_H_POINTS} a tabulation takes (beta_n >= 2e-5 fits; the analytic \
                 fiber itself, rendered or evaluated without a table, resolves beta_n down to \
                 1.2e-5)",
                fiber.params.beta_n
            )));
        }
        Ok(())
    }
}

/// The most points across the width [`tabulate_chiang`] takes: `beta_n` down to 2e-5. The work
/// grows with the points and with `1 / res^2`: `beta_n = 0.001` (36,000 points) takes 1.2 s at
/// 10 degrees on 2 cores and 23 s at 2 (18 s at 10 before each lobe visited only the cells its
/// trim reaches, `azimuthal_sums`).
pub const MAX_H_POINTS: usize = 1 << 20;

/// Points per theta cell near a longitudinal crest: at least `theta_points`, and a spacing of
/// at most `sqrt(v_TT) / 2.5`, the narrowest lobe's width (TT's variance is a quarter of R's).
pub fn theta_points_for(fiber: &ChiangFiber, grid: Grid, theta_points: usize) -> usize {
    let width = fiber.narrowest_longitudinal_width();
    let needed = (2.5 * grid.dtheta() / width).ceil();
    // MIN_BETA_M bounds it: about 2400 at 2 degrees, 12,000 at 10.
    (needed as usize).max(theta_points)
}

fn cos_midpoints(grid: Grid, row: usize, n: usize) -> Vec<f64> {
    let (a, b) = grid.theta_bounds(row);
    let (ca, cb) = (a.cos(), b.cos());
    (0..n)
        .map(|k| {
            (ca + (cb - ca) * (k as f64 + 0.5) / n as f64)
                .clamp(-1.0, 1.0)
                .acos()
        })
        .collect()
}

/// `filum tabulate`: the analytic fiber of `params` tabulated on the grid of `res_deg` with
/// `quadrature`, written to `output`.
#[derive(Debug, Clone)]
pub struct TabulateJob {
    /// The fiber.
    pub params: ChiangParams,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Quadrature density.
    pub quadrature: Quadrature,
    /// The table file written.
    pub output: PathBuf,
}

/// What a [`TabulateJob`] did: `filum tabulate --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TabulateReport {
    /// The table written.
    pub output: PathBuf,
    /// The analytic model (`chiang`).
    pub model: String,
    /// Its parameters.
    pub params: ChiangParams,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Quadrature points across the width used.
    pub h_points: usize,
    /// Theta points per cell used for the longitudinal lobes near their crests (the
    /// `theta_points` asked for, or more where the lobes are narrower than a cell).
    pub theta_points_near_crests: usize,
    /// Bytes written.
    pub bytes: u64,
    /// Seconds to tabulate and write.
    pub seconds: f64,
    /// Albedo statistics over the incoming cells.
    pub albedo: check::Stats,
}

impl TabulateJob {
    /// Every check that needs no tabulation: the fiber, the grid, the output, the memory.
    /// Returns the fiber and the grid.
    pub fn check(&self) -> Result<(ChiangFiber, Grid)> {
        let fiber = ChiangFiber::new(self.params)?;
        self.quadrature.check(&fiber)?;
        let grid = crate::job::grid(self.res_deg)?;
        output::check_file("output", &self.output)?;
        output::check_memory(
            (grid.cells() as u128).pow(2) * 3 * 4,
            &format!("a {} degree table", self.res_deg),
            "use a coarser `res`",
        )?;
        Ok((fiber, grid))
    }

    /// Tabulates and writes the table; `progress` as in [`tabulate_chiang`] (one call per
    /// outgoing theta row, `180 / res_deg` in all).
    pub fn run(&self, progress: &(dyn Fn(usize) + Sync)) -> Result<TabulateReport> {
        let (fiber, grid) = self.check()?;
        let start = std::time::Instant::now();
        let table = tabulate_chiang(&fiber, grid, self.quadrature, progress)?;
        file::write_table(&self.output, &table)?;
        Ok(TabulateReport {
            output: self.output.clone(),
            model: "chiang".into(),
            params: self.params,
            res_deg: grid.res_deg(),
            h_points: self.quadrature.h_points_for(&fiber),
            theta_points_near_crests: self.quadrature.theta_points_for(&fiber, grid),
            bytes: output::file_bytes(&self.output)?,
            seconds: start.elapsed().as_secs_f64(),
            albedo: check::Stats::of(check::albedo_mean_per_cell(&table)),
        })
    }
}

impl ChiangFiber {
    /// The fiber's table on the grid of `res_deg` degree cells, with the default quadrature and
    /// no progress: what a library caller most often wants of [`tabulate_chiang`].
    pub fn table(&self, res_deg: f64) -> Result<Table> {
        tabulate_chiang(
            self,
            Grid::from_res_deg(res_deg)?,
            Quadrature::default(),
            &|_| {},
        )
    }
}

/// Tabulates the Chiang fiber at the resolution of `grid`. `progress` is called once per
/// finished outgoing theta row. Deterministic: no random numbers, sums in a fixed order.
pub fn tabulate_chiang(
    fiber: &ChiangFiber,
    grid: Grid,
    q: Quadrature,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Table> {
    q.check(fiber)?;
    let (nt, np) = (grid.n_theta, grid.n_phi);
    let n_h = q.h_points_for(fiber);
    let offsets = crate::chiang::width_offsets(n_h);
    let xs = triangle_weights(q.phi_points);
    let points = ThetaPoints::new(fiber, grid, q);
    // g[to][ti][k][c]: one Vec per outgoing row.
    let g: Vec<Vec<f64>> = (0..nt)
        .into_par_iter()
        .map(|to| {
            let row = outgoing_row(fiber, grid, &points, &offsets, &xs, to);
            progress(1);
            row
        })
        .collect();
    if filum_core::interrupt::requested() {
        return Err(Error::Interrupted(
            "the tabulation was stopped before it finished".into(),
        ));
    }
    let meta = chiang_meta(fiber, grid, q, n_h);
    Table::from_fn(
        meta,
        |ti, pi, out| {
            for to in 0..nt {
                let src = &g[to][ti * np * 3..(ti + 1) * np * 3];
                for po in 0..np {
                    let k = (po + np - pi) % np;
                    let o = (to * np + po) * 3;
                    for c in 0..3 {
                        out[o + c] = src[k * 3 + c] as f32;
                    }
                }
            }
        },
        &|_| {},
    )
}

/// Triangle weights on (-1, 1) for the phi difference within a pair of cells, normalised.
fn triangle_weights(phi_points: usize) -> Vec<(f64, f64)> {
    let raw: Vec<(f64, f64)> = (0..phi_points)
        .map(|l| {
            let x = -1.0 + (2.0 * l as f64 + 1.0) / phi_points as f64;
            (x, 1.0 - x.abs())
        })
        .collect();
    let s: f64 = raw.iter().map(|r| r.1).sum();
    raw.into_iter().map(|(x, w)| (x, w / s)).collect()
}

/// The incoming theta points of the quadrature: `coarse` per cell everywhere, `fine` per cell
/// near the longitudinal crests (the same when the lobes are wide).
///
/// Points are midpoints of equal steps in `cos t` with equal weights (the solid-angle mean),
/// except in the two rows at the poles: there the table's `f` carries `1 / sin t_i` (the
/// conversion from pbrt's kernel, docs/conventions.md), a singularity of the integrand in
/// `cos t` that the midpoint rule converged to as the square root of its spacing (the polar
/// cells' albedo at 10 degrees: 2.23 with 4 points, 2.41 with 16, 2.50 with 64, 2.54 with
/// 256), and tilted scales move the crest onto the pole. So in those rows the points are
/// midpoints of equal steps in `t`, weighted by `sin t`, which cancels it.
struct ThetaPoints {
    grid: Grid,
    coarse: Vec<Vec<(f64, f64)>>,
    fine: usize,
    /// Per row, the sum of the fine points' unnormalised weights.
    fine_norm: Vec<f64>,
}

impl ThetaPoints {
    fn new(fiber: &ChiangFiber, grid: Grid, q: Quadrature) -> ThetaPoints {
        let fine = q.theta_points_for(fiber, grid);
        let norm = |row, n| {
            (0..n)
                .map(|k| incoming_point(grid, row, n, k).1)
                .sum::<f64>()
        };
        let coarse = (0..grid.n_theta)
            .map(|r| {
                let (n, total) = (q.theta_points, norm(r, q.theta_points));
                (0..n)
                    .map(|k| {
                        let (t, w) = incoming_point(grid, r, n, k);
                        (t, w / total)
                    })
                    .collect()
            })
            .collect();
        ThetaPoints {
            grid,
            coarse,
            fine,
            fine_norm: (0..grid.n_theta).map(|r| norm(r, fine)).collect(),
        }
    }

    fn refined(&self) -> bool {
        self.fine > self.coarse[0].len()
    }

    /// Fine point `k` of row `row` and its weight.
    fn fine_point(&self, row: usize, k: usize) -> (f64, f64) {
        let (t, w) = incoming_point(self.grid, row, self.fine, k);
        (t, w / self.fine_norm[row])
    }

    /// The fine points of row `row` between `lo` and `hi` (radians, with one point's margin).
    fn fine_range(&self, row: usize, lo: f64, hi: f64) -> std::ops::Range<usize> {
        let (a, b) = self.grid.theta_bounds(row);
        let n = self.fine as f64;
        let index = |t: f64| {
            let t = t.clamp(a, b);
            let x = if polar(self.grid, row) {
                (t - a) / (b - a)
            } else {
                (a.cos() - t.cos()) / (a.cos() - b.cos())
            };
            x * n - 0.5
        };
        let first = (index(lo).floor() - 1.0).max(0.0) as usize;
        let last = ((index(hi).ceil() + 1.0).max(0.0) as usize).min(self.fine - 1);
        first..last + 1
    }
}

/// The first and last theta rows, which touch the poles.
fn polar(grid: Grid, row: usize) -> bool {
    row == 0 || row + 1 == grid.n_theta
}

/// Incoming point `k` of `n` in theta row `row` and its weight before normalisation
/// (`ThetaPoints`: equal steps in `t` weighted by `sin t` at the poles, in `cos t` elsewhere).
fn incoming_point(grid: Grid, row: usize, n: usize, k: usize) -> (f64, f64) {
    let (a, b) = grid.theta_bounds(row);
    let x = (k as f64 + 0.5) / n as f64;
    if polar(grid, row) {
        let t = a + (b - a) * x;
        (t, t.sin())
    } else {
        let (ca, cb) = (a.cos(), b.cos());
        ((ca + (cb - ca) * x).clamp(-1.0, 1.0).acos(), 1.0)
    }
}

/// `m[ti][p]`: the mean of `M_p(t_i, t_o) sin t_o / sin t_i` over incoming cell `ti`, on the
/// coarse points, and on the fine ones for the cells within `8 sqrt(v_p)` of order p's crest.
fn longitudinal_means(fiber: &ChiangFiber, points: &ThetaPoints, t_o: f64, m: &mut [f64]) {
    let ratio = |t_i: f64| t_o.sin() / t_i.sin().max(1e-12);
    m.iter_mut().for_each(|v| *v = 0.0);
    for (ti, pts) in points.coarse.iter().enumerate() {
        for &(t_i, w) in pts {
            let r = ratio(t_i) * w;
            for (p, mp) in fiber.longitudinal(t_i, t_o).iter().enumerate() {
                m[ti * (P_MAX + 1) + p] += mp * r;
            }
        }
    }
    if !points.refined() {
        return;
    }
    for p in 0..=P_MAX {
        let (crest, width) = fiber.longitudinal_peak(p, t_o);
        let (lo, hi) = (crest - 8.0 * width, crest + 8.0 * width);
        for ti in 0..points.grid.n_theta {
            let (a, b) = points.grid.theta_bounds(ti);
            if b < lo || a > hi {
                continue;
            }
            // The points of the range outside the window are evaluated too, at no cost to the
            // figure: their M_p is below e^-32 of the crest's.
            m[ti * (P_MAX + 1) + p] = points
                .fine_range(ti, lo, hi)
                .map(|k| {
                    let (t_i, w) = points.fine_point(ti, k);
                    fiber.longitudinal_order(p, t_i, t_o) * ratio(t_i) * w
                })
                .sum();
        }
    }
}

/// The cell averages of outgoing theta row `to`, as `[ti][k][c]` with `k` the azimuth
/// difference in cells: the h average (over `offsets`, [`crate::chiang::width_offsets`]) of
/// each lobe's attenuation times its triangle-averaged azimuthal term, weighted by the
/// longitudinal term averaged over the cell pair.
fn outgoing_row(
    fiber: &ChiangFiber,
    grid: Grid,
    points: &ThetaPoints,
    offsets: &[(f64, f64)],
    xs: &[(f64, f64)],
    to: usize,
) -> Vec<f64> {
    let (nt, np) = (grid.n_theta, grid.n_phi);
    let knots = &cos_midpoints(grid, to, points.coarse[0].len());
    let outgoing = cos_midpoints(grid, to, points.fine);
    // w[knot][ti][p]: the longitudinal weight of each knot's azimuthal sums.
    let mut w = vec![0.0f64; knots.len() * nt * (P_MAX + 1)];
    let mut m = vec![0.0f64; nt * (P_MAX + 1)];
    for &t_o in &outgoing {
        // A stop asked for (SIGINT, SIGTERM) ends the quadrature early; the caller throws the
        // partial rows away.
        if filum_core::interrupt::requested() {
            break;
        }
        longitudinal_means(fiber, points, t_o, &mut m);
        for (knot, share) in knot_shares(knots, t_o) {
            let wk = &mut w[knot * nt * (P_MAX + 1)..(knot + 1) * nt * (P_MAX + 1)];
            for (wv, mv) in wk.iter_mut().zip(&m) {
                *wv += share * mv / outgoing.len() as f64;
            }
        }
    }
    let mut acc = vec![0.0f64; nt * np * 3];
    // b[p][k][c]: the h average of A_p(c) * (triangle-averaged N_p at k); p = P_MAX is the
    // isotropic remainder A_p / 2 pi.
    let mut b = vec![0.0f64; (P_MAX + 1) * np * 3];
    for (knot, &t_o) in knots.iter().enumerate() {
        azimuthal_sums(fiber, t_o, offsets, grid, xs, &mut b);
        for ti in 0..nt {
            let row = &mut acc[ti * np * 3..(ti + 1) * np * 3];
            let wt = &w[(knot * nt + ti) * (P_MAX + 1)..(knot * nt + ti + 1) * (P_MAX + 1)];
            for (p, &wp) in wt.iter().enumerate() {
                for (r, bv) in row.iter_mut().zip(&b[p * np * 3..(p + 1) * np * 3]) {
                    *r += wp * bv;
                }
            }
        }
    }
    acc
}

/// How an outgoing point's weight is shared between the knots (linear interpolation in theta;
/// the end knots take all of the points beyond them). A knot itself takes its whole weight.
fn knot_shares(knots: &[f64], t_o: f64) -> [(usize, f64); 2] {
    let last = knots.len() - 1;
    match knots.iter().position(|&k| k >= t_o) {
        None => [(last, 1.0), (last, 0.0)],
        Some(0) => [(0, 1.0), (0, 0.0)],
        Some(j) => {
            let f = (t_o - knots[j - 1]) / (knots[j] - knots[j - 1]);
            [(j - 1, 1.0 - f), (j, f)]
        }
    }
}

/// `b[p][k][c]` at outgoing theta `t_o`: the weighted mean over `offsets` of each lobe's
/// attenuation times its azimuthal term averaged over the triangle `xs` of azimuth differences.
///
/// A lobe is zero farther than [`ChiangFiber::azimuthal_trim`] from its centre, so each offset's
/// lobe visits only the cells `k` whose triangle `(k + x) dp`, `|x| < 1`, can meet it: the
/// same sums without their zero terms, bit for bit (test `glossy_tables_skip_only_zero_terms`),
/// a few cells of a glossy fiber's row instead of all of them.
fn azimuthal_sums(
    fiber: &ChiangFiber,
    t_o: f64,
    offsets: &[(f64, f64)],
    grid: Grid,
    xs: &[(f64, f64)],
    b: &mut [f64],
) {
    let (np, dp) = (grid.n_phi, grid.dphi());
    b.iter_mut().for_each(|v| *v = 0.0);
    let seen = fiber.seen_from(t_o);
    // Cells either side of the one nearest a lobe's centre that its trim can reach: the centre
    // is within half a cell of it and the triangle one cell wide.
    let span = (fiber.azimuthal_trim() / dp + 1.5).ceil() as usize;
    let windowed = 2 * span + 1 < np;
    for &(h, wh) in offsets {
        let terms = fiber.terms_at(&seen, h);
        for p in 0..P_MAX {
            // pbrt's azimuth argument is phi_i - phi_o = -(k + x) dp, so the lobe is centred
            // at k = -Phi / dp.
            let (first, count) = if windowed {
                (
                    (-terms.phi[p] / dp).round() as i64 - span as i64,
                    2 * span + 1,
                )
            } else {
                (0, np)
            };
            for j in 0..count {
                let k = (first + j as i64).rem_euclid(np as i64) as usize;
                let mut n = 0.0;
                for &(x, w) in xs {
                    n += w * fiber.azimuthal(-(k as f64 + x) * dp, terms.phi[p]);
                }
                for c in 0..3 {
                    b[(p * np + k) * 3 + c] += wh * terms.ap[p][c] * n;
                }
            }
        }
        for k in 0..np {
            for c in 0..3 {
                b[(P_MAX * np + k) * 3 + c] += wh * terms.ap[P_MAX][c] / TAU;
            }
        }
    }
}

/// The table's metadata: the model, its parameters and conventions, the quadrature.
fn chiang_meta(fiber: &ChiangFiber, grid: Grid, q: Quadrature, n_h: usize) -> TableMeta {
    let params = serde_json::json!({
        "eta": fiber.params.eta,
        "beta_m": fiber.params.beta_m,
        "beta_n": fiber.params.beta_n,
        "alpha_deg": fiber.params.alpha_deg,
        "sigma_a": fiber.params.sigma_a,
        "sigma_a_units": "per unit fiber radius (pbrt convention)",
        "p_max": P_MAX,
        "f_convention": "f = <fsum>_h * sin(t_o) / sin(t_i), fsum = pbrt-v4 HairBxDF f * |cos theta_i|",
        "quadrature": {
            "theta_points": q.theta_points,
            "theta_points_near_crests": q.theta_points_for(fiber, grid),
            "phi_points": q.phi_points,
            "h_points": n_h,
        },
    });
    let mut meta = TableMeta::rgb(
        grid,
        Source {
            kind: "analytic".into(),
            model: "chiang".into(),
            params,
        },
    );
    meta.samples_per_cell = Some((q.theta_points * q.theta_points * q.phi_points * n_h) as u64);
    meta
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lobes_too_narrow_for_the_width_quadrature_are_refused_by_name() {
        let fiber = |beta_n| {
            ChiangFiber::new(ChiangParams {
                beta_n,
                ..Default::default()
            })
            .unwrap()
        };
        let q = Quadrature::default();
        assert!(q.check(&fiber(1e-3)).is_ok());
        assert!(q.h_points_for(&fiber(1e-3)) > 30_000);
        let e = q.check(&fiber(1e-6)).unwrap_err().to_string();
        assert!(
            e.contains("beta_n") && e.contains("points across the width"),
            "{e}"
        );
        let none = Quadrature {
            theta_points: 0,
            ..q
        };
        assert!(none.check(&fiber(0.3)).is_err());
    }

    #[test]
    fn glossy_tables_skip_only_zero_terms() {
        // The windowed sums against every cell's, written out here, bit for bit: a glossy
        // fiber (lobes of a few cells) and the default one, on a 2-degree row, across theta.
        for beta_n in [0.01, 0.3] {
            let fiber = ChiangFiber::new(ChiangParams {
                beta_n,
                alpha_deg: 2.0,
                sigma_a: [0.1, 0.2, 0.4],
                ..Default::default()
            })
            .unwrap();
            let grid = Grid::from_res_deg(2.0).unwrap();
            let q = Quadrature::default();
            let offsets = crate::chiang::width_offsets(q.h_points_for(&fiber));
            let xs = triangle_weights(q.phi_points);
            let (np, dp) = (grid.n_phi, grid.dphi());
            let mut b = vec![0.0; (P_MAX + 1) * np * 3];
            let mut nonzero = 0;
            for t_o in [0.1, 0.9, 1.6, 2.5] {
                azimuthal_sums(&fiber, t_o, &offsets, grid, &xs, &mut b);
                let mut every = vec![0.0; b.len()];
                for &(h, wh) in &offsets {
                    let terms = fiber.outgoing_terms(t_o, h);
                    for k in 0..np {
                        for p in 0..P_MAX {
                            let mut n = 0.0;
                            for &(x, w) in &xs {
                                n += w * fiber.azimuthal(-(k as f64 + x) * dp, terms.phi[p]);
                            }
                            for c in 0..3 {
                                every[(p * np + k) * 3 + c] += wh * terms.ap[p][c] * n;
                            }
                        }
                        for c in 0..3 {
                            every[(P_MAX * np + k) * 3 + c] += wh * terms.ap[P_MAX][c] / TAU;
                        }
                    }
                }
                for (i, (a, e)) in b.iter().zip(&every).enumerate() {
                    assert_eq!(
                        a.to_bits(),
                        e.to_bits(),
                        "beta_n {beta_n}, t_o {t_o}, entry {i}"
                    );
                }
                nonzero += b[..P_MAX * np * 3].iter().filter(|&&v| v > 0.0).count();
            }
            assert!(nonzero > 100, "beta_n {beta_n}: {nonzero} nonzero entries");
        }
    }

    #[test]
    fn an_outgoing_point_shares_its_weight_between_the_knots_around_it() {
        let knots = [1.0, 2.0, 4.0];
        assert_eq!(knot_shares(&knots, 0.5), [(0, 1.0), (0, 0.0)]);
        assert_eq!(knot_shares(&knots, 2.0), [(0, 0.0), (1, 1.0)]);
        assert_eq!(knot_shares(&knots, 3.0), [(1, 0.5), (2, 0.5)]);
        assert_eq!(knot_shares(&knots, 5.0), [(2, 1.0), (2, 0.0)]);
    }
}
