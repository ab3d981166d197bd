//! The SH spectrum of a whole table: error against the number of levels, per slice and over
//! the table, the levels needed for given errors, ringing, and storage.

use crate::project::ShProjector;
use filum_core::{Result, Table};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Error thresholds reported in `levels_for_nrmse`.
pub const THRESHOLDS: [(&str, f64); 3] = [("0.1", 0.1), ("0.05", 0.05), ("0.01", 0.01)];

/// The levels a spectrum goes to unless asked otherwise: 30 (past what the paper's fibers
/// need but silk's), or all a coarser grid resolves (`180 / res`).
pub fn default_levels(grid: filum_core::Grid) -> usize {
    grid.n_theta.min(30)
}

/// The result of [`analyse_table`]. Every figure is for the least-squares fit of each slice's
/// cell averages with `L` levels (degrees `0..L`, `L^2` coefficients per slice and channel).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ShAnalysis {
    /// Level counts `1..=max_level`.
    pub levels: Vec<usize>,
    /// docs/conventions.md `nrmse` over all cells and channels, per level count.
    pub nrmse: Vec<f64>,
    /// `nrmse` per incoming cell, averaged over incoming cells, per level count.
    pub nrmse_slice_mean: Vec<f64>,
    /// Smallest level count reaching each threshold, or null.
    pub levels_for_nrmse: BTreeMap<String, Option<usize>>,
    /// Fraction of the table's energy `sum Omega_I Omega_O f^2` captured by each degree l.
    pub energy_by_degree: Vec<f64>,
    /// Most negative cell of the fit with `max_level` levels (ringing), 1/sr.
    pub min_value: f64,
    /// Largest value of the table, 1/sr (to judge `min_value` against).
    pub max_value: f64,
    /// Bytes of an SH representation per level count (f32, every incoming cell and channel).
    pub bytes_at: Vec<u64>,
    /// Largest `|G - I|` of the plain cell-averaged SH basis on this grid at `max_level`.
    pub cell_basis_orthonormality_residual: f64,
    /// The same for the factored basis the fit uses.
    pub fitted_basis_orthonormality_residual: f64,
    /// How the projection is done.
    pub quadrature: String,
    /// Wall-clock seconds of the projection.
    pub seconds: f64,
}

/// Analyses every outgoing slice of `table` up to `max_level` levels, in parallel; `progress`
/// is called once per finished incoming theta row. Deterministic for any thread count.
pub fn analyse_table(
    table: &Table,
    max_level: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ShAnalysis> {
    let start = std::time::Instant::now();
    let g = table.grid();
    let proj = ShProjector::new(g, max_level)?;
    let c = table.channels();
    let lv = max_level;
    // Per slice: [energy, err^2 for L = 1..=lv, min fitted cell].
    let stride = lv + 2;
    let mut rows = vec![0.0f64; g.cells() * stride];
    let mut degree_energy = vec![0.0f64; g.cells() * lv];
    rows.par_chunks_mut(stride * g.n_phi)
        .zip(degree_energy.par_chunks_mut(lv * g.n_phi))
        .enumerate()
        .for_each_init(
            || proj.workspace(),
            |ws, (ti, (out_row, deg_row))| {
                for pi in 0..g.n_phi {
                    let k = ti * g.n_phi + pi;
                    let s = table.slice_flat(k);
                    let out = &mut out_row[pi * stride..(pi + 1) * stride];
                    let deg = &mut deg_row[pi * lv..(pi + 1) * lv];
                    out.iter_mut().for_each(|v| *v = 0.0);
                    deg.iter_mut().for_each(|v| *v = 0.0);
                    let mut min_fit = f64::INFINITY;
                    for ch in 0..c {
                        let total = proj.project(ws, |i, j| s[(i * g.n_phi + j) * c + ch] as f64);
                        out[0] += total;
                        let mut captured = 0.0;
                        for l in 0..lv {
                            captured += ws.energy_by_degree[l];
                            deg[l] += ws.energy_by_degree[l];
                            out[1 + l] += (total - captured).max(0.0);
                        }
                        let (lo, _) = proj.reconstruct(ws, lv);
                        min_fit = min_fit.min(lo);
                    }
                    out[lv + 1] = min_fit;
                }
                progress(1);
            },
        );
    let omega_in = |k: usize| g.cell_solid_angle(k / g.n_phi);
    let total: f64 = (0..g.cells()).map(|k| omega_in(k) * rows[k * stride]).sum();
    let mut nrmse = Vec::with_capacity(lv);
    let mut slice_mean = Vec::with_capacity(lv);
    for l in 0..lv {
        let err: f64 = (0..g.cells())
            .map(|k| omega_in(k) * rows[k * stride + 1 + l])
            .sum();
        nrmse.push(if total > 0.0 {
            (err / total).sqrt()
        } else {
            0.0
        });
        let (mut s, mut n) = (0.0, 0usize);
        for k in 0..g.cells() {
            let t = rows[k * stride];
            if t > 0.0 {
                s += (rows[k * stride + 1 + l] / t).sqrt();
                n += 1;
            }
        }
        slice_mean.push(if n > 0 { s / n as f64 } else { 0.0 });
    }
    let energy_by_degree = (0..lv)
        .map(|l| {
            let e: f64 = (0..g.cells())
                .map(|k| omega_in(k) * degree_energy[k * lv + l])
                .sum();
            if total > 0.0 {
                e / total
            } else {
                0.0
            }
        })
        .collect();
    let levels_for_nrmse = THRESHOLDS
        .iter()
        .map(|&(name, t)| {
            (
                name.to_string(),
                nrmse.iter().position(|&e| e <= t).map(|i| i + 1),
            )
        })
        .collect();
    let min_value = (0..g.cells())
        .map(|k| rows[k * stride + lv + 1])
        .fold(f64::INFINITY, f64::min);
    let max_value = table
        .values()
        .par_iter()
        .map(|&v| v as f64)
        .reduce(|| 0.0, f64::max);
    let (plain, fact) = proj.cell_basis_residual(lv);
    Ok(ShAnalysis {
        levels: (1..=lv).collect(),
        nrmse,
        nrmse_slice_mean: slice_mean,
        levels_for_nrmse,
        energy_by_degree,
        min_value,
        max_value,
        bytes_at: (1..=lv).map(|l| (g.cells() * c * l * l * 4) as u64).collect(),
        cell_basis_orthonormality_residual: plain,
        fitted_basis_orthonormality_residual: fact,
        quadrature: "least-squares fit to the cell averages: real FFT per theta ring, then a QR-factored Legendre transform per m".into(),
        seconds: start.elapsed().as_secs_f64(),
    })
}
