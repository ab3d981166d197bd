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
    /// The number of h points actually used for `fiber`.
    pub fn h_points_for(&self, fiber: &ChiangFiber) -> usize {
        if self.h_points > 0 {
            self.h_points
        } else {
            // The R lobe's centre moves by 2 dh / sqrt(1 - h^2) per dh: keep the step near the
            // middle of the fiber under a third of the logistic scale s.
            ((6.0 / fiber.azimuthal_scale()).ceil() as usize).clamp(64, 2048)
        }
    }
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
    if q.theta_points == 0 || q.phi_points == 0 {
        return Err(Error::input("quadrature needs at least one point per cell"));
    }
    let (nt, np) = (grid.n_theta, grid.n_phi);
    let n_h = q.h_points_for(fiber);
    let xs = triangle_weights(q.phi_points);
    let ti_points: Vec<Vec<f64>> = (0..nt)
        .map(|r| cos_midpoints(grid, r, q.theta_points))
        .collect();
    // g[to][ti][k][c]: one Vec per outgoing row.
    let g: Vec<Vec<f64>> = (0..nt)
        .into_par_iter()
        .map(|to| {
            let row = outgoing_row(fiber, grid, q, n_h, &xs, &ti_points, to);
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

/// The cell averages of outgoing theta row `to`, as `[ti][k][c]` with `k` the azimuth
/// difference in cells: the h average of each lobe's attenuation times its triangle-averaged
/// azimuthal term, weighted by the longitudinal term at every pair of theta points.
fn outgoing_row(
    fiber: &ChiangFiber,
    grid: Grid,
    q: Quadrature,
    n_h: usize,
    xs: &[(f64, f64)],
    ti_points: &[Vec<f64>],
    to: usize,
) -> Vec<f64> {
    let (nt, np) = (grid.n_theta, grid.n_phi);
    let mut acc = vec![0.0f64; nt * np * 3];
    // b[p][k][c]: sum over h of A_p(c) * (triangle-averaged N_p at k); p = P_MAX is the
    // isotropic remainder A_p / 2 pi.
    let mut b = vec![0.0f64; (P_MAX + 1) * np * 3];
    for &t_o in &cos_midpoints(grid, to, q.theta_points) {
        // A stop asked for (SIGINT, SIGTERM) ends the quadrature early; the caller throws the
        // partial rows away.
        if filum_core::interrupt::requested() {
            break;
        }
        azimuthal_sums(fiber, t_o, n_h, grid, xs, &mut b);
        for (ti, pts) in ti_points.iter().enumerate() {
            for &t_i in pts {
                let m = fiber.longitudinal(t_i, t_o);
                let ratio = t_o.sin() / t_i.sin().max(1e-12);
                let row = &mut acc[ti * np * 3..(ti + 1) * np * 3];
                for (p, &mp) in m.iter().enumerate() {
                    let w = mp * ratio;
                    for (r, bv) in row.iter_mut().zip(&b[p * np * 3..(p + 1) * np * 3]) {
                        *r += w * bv;
                    }
                }
            }
        }
    }
    let norm = 1.0 / (n_h * q.theta_points * q.theta_points) as f64;
    acc.iter_mut().for_each(|v| *v *= norm);
    acc
}

/// `b[p][k][c]` at outgoing theta `t_o`: the sum over `n_h` offsets of each lobe's attenuation
/// times its azimuthal term averaged over the triangle `xs` of azimuth differences.
fn azimuthal_sums(
    fiber: &ChiangFiber,
    t_o: f64,
    n_h: usize,
    grid: Grid,
    xs: &[(f64, f64)],
    b: &mut [f64],
) {
    let (np, dp) = (grid.n_phi, grid.dphi());
    b.iter_mut().for_each(|v| *v = 0.0);
    for kh in 0..n_h {
        let h = -1.0 + (2.0 * kh as f64 + 1.0) / n_h as f64;
        let terms = fiber.outgoing_terms(t_o, h);
        for k in 0..np {
            for p in 0..P_MAX {
                let mut n = 0.0;
                for &(x, w) in xs {
                    // pbrt's azimuth argument is phi_i - phi_o = -(k + x) dp.
                    n += w * fiber.azimuthal(-(k as f64 + x) * dp, terms.phi[p]);
                }
                for c in 0..3 {
                    b[(p * np + k) * 3 + c] += terms.ap[p][c] * n;
                }
            }
            for c in 0..3 {
                b[(P_MAX * np + k) * 3 + c] += terms.ap[P_MAX][c] / TAU;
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
        "quadrature": { "theta_points": q.theta_points, "phi_points": q.phi_points, "h_points": n_h },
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
