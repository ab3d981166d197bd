//! Error of any BCSDF against a reference table, with docs/conventions.md's metrics.
//!
//! The approximation is evaluated at the centre of every (incoming, outgoing) cell pair of the
//! reference grid and compared with the reference's cell average:
//! - `nrmse = sqrt(sum (g - f)^2 w / sum f^2 w)`, `w = Omega_I Omega_O`, all channels;
//! - `nrmse_slice_mean`: the same per incoming cell, averaged over incoming cells;
//! - `edge_nrmse`: the nrmse over the outgoing cells within `edge_deg` of the fiber axis
//!   (`t_o < edge_deg` or `t_o > 180 - edge_deg`), where mixtures in (theta, phi) fail;
//! - `seam_nrmse`: over the outgoing cells within `edge_deg` of `p_o = 0` (the phi seam).
//!
//! Sums run per incoming cell and are added in order: the same figures for any thread count.

use crate::{Bcsdf, Table};
use rayon::prelude::*;
use serde::Serialize;

/// Errors of an approximation against a reference table.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize)]
pub struct ErrorReport {
    /// Over all cells and channels.
    pub nrmse: f64,
    /// Per incoming cell, averaged.
    pub nrmse_slice_mean: f64,
    /// Over outgoing cells near the axis; `None` (JSON null) when the band holds no cell of
    /// the grid or no energy of the reference, so that an empty band never reads as perfect.
    pub edge_nrmse: Option<f64>,
    /// Over outgoing cells near phi = 0 (`None` as for `edge_nrmse`).
    pub seam_nrmse: Option<f64>,
    /// The edge width used, degrees.
    pub edge_deg: f64,
}

/// Refuses an edge band that is not in (0, 90] degrees from the axis.
pub fn check_edge_deg(edge_deg: f64) -> crate::Result<()> {
    if edge_deg.is_finite() && edge_deg > 0.0 && edge_deg <= 90.0 {
        Ok(())
    } else {
        Err(crate::Error::input(format!(
            "edge_deg = {edge_deg}: the edge band must be in (0, 90] degrees"
        )))
    }
}

/// Compares `approx` with the reference table (RGB, or one channel compared with the mean).
pub fn compare(reference: &Table, approx: &dyn Bcsdf, edge_deg: f64) -> ErrorReport {
    let g = reference.grid();
    let c = reference.channels();
    let edge = edge_deg.to_radians();
    let omega = g.row_solid_angles();
    let per: Vec<[f64; 6]> = (0..g.cells())
        .into_par_iter()
        .map(|ki| {
            let wi = g.cell_center(ki / g.n_phi, ki % g.n_phi);
            let oi = omega[ki / g.n_phi];
            let s = reference.slice_flat(ki);
            // [num, den, edge num, edge den, seam num, seam den]
            let mut acc = [0.0f64; 6];
            for ko in 0..g.cells() {
                let (to, po) = (ko / g.n_phi, ko % g.n_phi);
                let wo = g.cell_center(to, po);
                let w = oi * omega[to];
                let v = approx.eval(wi, wo);
                let is_edge = wo.theta < edge || wo.theta > std::f64::consts::PI - edge;
                let is_seam = wo.phi < edge || wo.phi > std::f64::consts::TAU - edge;
                for ch in 0..c {
                    let f = s[ko * c + ch] as f64;
                    let a = if c == 3 {
                        v.0[ch] as f64
                    } else {
                        v.mean() as f64
                    };
                    let (e, r) = ((a - f) * (a - f) * w, f * f * w);
                    acc[0] += e;
                    acc[1] += r;
                    if is_edge {
                        acc[2] += e;
                        acc[3] += r;
                    }
                    if is_seam {
                        acc[4] += e;
                        acc[5] += r;
                    }
                }
            }
            acc
        })
        .collect();
    let mut tot = [0.0f64; 6];
    let (mut slice_sum, mut slices) = (0.0, 0usize);
    for a in &per {
        for (t, v) in tot.iter_mut().zip(a) {
            *t += v;
        }
        if a[1] > 0.0 {
            slice_sum += (a[0] / a[1]).sqrt();
            slices += 1;
        }
    }
    let ratio = |n: f64, d: f64| if d > 0.0 { (n / d).sqrt() } else { 0.0 };
    ErrorReport {
        nrmse: ratio(tot[0], tot[1]),
        nrmse_slice_mean: if slices > 0 {
            slice_sum / slices as f64
        } else {
            0.0
        },
        edge_nrmse: (tot[3] > 0.0).then(|| ratio(tot[2], tot[3])),
        seam_nrmse: (tot[5] > 0.0).then(|| ratio(tot[4], tot[5])),
        edge_deg,
    }
}

/// docs/conventions.md's `nrmse` of table `approx` against table `reference` (same grid and
/// channels), cell by cell: `sqrt(sum (g - f)^2 w / sum f^2 w)`, `w = Omega_I Omega_O`. The
/// sums run per incoming cell and are added in order (any thread count, the same figure).
/// 0 when the reference is all zero.
pub fn table_nrmse(reference: &Table, approx: &Table) -> crate::Result<f64> {
    if reference.meta().shape() != approx.meta().shape() {
        return Err(crate::Error::input(format!(
            "tables of shapes {:?} and {:?} cannot be compared",
            reference.meta().shape(),
            approx.meta().shape()
        )));
    }
    let g = reference.grid();
    let c = reference.channels();
    let omega = g.row_solid_angles();
    let per: Vec<[f64; 2]> = (0..g.cells())
        .into_par_iter()
        .map(|ki| {
            let oi = omega[ki / g.n_phi];
            let (f, a) = (reference.slice_flat(ki), approx.slice_flat(ki));
            let mut acc = [0.0f64; 2];
            for (i, (f, a)) in f.iter().zip(a).enumerate() {
                let w = oi * omega[i / c / g.n_phi];
                let (f, a) = (*f as f64, *a as f64);
                acc[0] += (a - f) * (a - f) * w;
                acc[1] += f * f * w;
            }
            acc
        })
        .collect();
    let (num, den) = per
        .iter()
        .fold((0.0, 0.0), |(n, d), a| (n + a[0], d + a[1]));
    Ok(if den > 0.0 { (num / den).sqrt() } else { 0.0 })
}
