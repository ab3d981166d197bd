//! Physical checks of any table: energy (albedo and the viewer-side white furnace), reciprocity,
//! the z-mirror symmetry, and invalid values. These are what `filum check` reports.
//!
//! Equations (see docs/foundation.md for the derivations):
//! - albedo of incoming cell I: `a(I) = sum_O f(I, O) Omega(O)`.
//! - viewer-side furnace of outgoing cell O, the radiance a fiber shows in a uniform white
//!   environment: `L(O) = sum_I f(I, O) Omega(I) * (sin t_I D_proj(p_I)) / (sin t_O D_proj(p_O))`.
//!   Power from `dw_i` intercepted per unit length is `E D_proj(p_i) sin t_i`, and the viewer
//!   sees a projected width `D_proj(p_o) sin t_o` per unit length. It is 1 for a lossless,
//!   reciprocal fiber.
//! - reciprocity (Helmholtz, for the scattering cross-section `A_proj(wi) f(wi, wo)`):
//!   `f(wi, wo) D_proj(p_i) sin t_i = f(wo, wi) D_proj(p_o) sin t_o`.
//! - z-mirror: `f(t_i, p_i, t_o, p_o) = f(pi - t_i, p_i, pi - t_o, p_o)`.
//!
//! Error norms follow docs/conventions.md's `nrmse` with weights `Omega(I) Omega(O)`. Sums are done
//! per incoming row and added in row order, so results do not depend on the thread count.

use crate::Table;
use rayon::prelude::*;
use serde::Serialize;

/// Minimum, maximum and mean of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Stats {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean value.
    pub mean: f64,
}

impl Stats {
    /// Statistics of a non-empty set of values.
    pub fn of(v: impl IntoIterator<Item = f64>) -> Stats {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for x in v {
            min = min.min(x);
            max = max.max(x);
            sum += x;
            n += 1;
        }
        Stats {
            min,
            max,
            mean: if n > 0 { sum / n as f64 } else { f64::NAN },
        }
    }
}

/// The checks of one table file: `filum check --json`.
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct FileCheck {
    /// The table.
    pub file: std::path::PathBuf,
    /// Its checks.
    #[serde(flatten)]
    pub check: CheckReport,
}

/// Opens the table file at `path` (its structure checked; bad values are counted, not
/// refused) and checks it.
pub fn check_file(path: &std::path::Path) -> crate::Result<FileCheck> {
    let t = crate::file::open_table(path)?;
    Ok(FileCheck {
        file: path.to_path_buf(),
        check: check(&t),
    })
}

/// The report of `filum check`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct CheckReport {
    /// Albedo over incoming cells (mean of channels).
    pub albedo: Stats,
    /// Centre of each theta row, degrees.
    pub theta_deg: Vec<f64>,
    /// Per theta_i row: albedo averaged over phi_i and channels.
    pub albedo_by_theta_i: Vec<f64>,
    /// Per theta_o row: viewer-side furnace averaged over phi_o and channels.
    pub furnace_by_theta_o: Vec<f64>,
    /// nrmse between the two sides of the reciprocity relation.
    pub reciprocity_nrmse: f64,
    /// The table's metadata says it was simulated with reciprocal estimates (each entry the
    /// mean of a forward estimate and one from the swapped cell's paths): its
    /// `reciprocity_nrmse` is then lowered by construction and is no independent check of the
    /// physics (simulate with reciprocity off for one).
    #[serde(default)]
    pub reciprocal_estimates: bool,
    /// nrmse between the table and its z-mirror image.
    pub mirror_nrmse: f64,
    /// nrmse between the table and its rotation about the axis (0 for circular fibers).
    pub circular_nrmse: f64,
    /// Values below zero.
    pub negative_cells: usize,
    /// Values that are NaN or infinite.
    pub nan_cells: usize,
}

/// Per-cell albedo, mean of channels, flat over incoming cells.
pub fn albedo_mean_per_cell(t: &Table) -> Vec<f64> {
    let c = t.channels();
    t.albedo_per_cell()
        .chunks(c)
        .map(|a| a.iter().sum::<f64>() / c as f64)
        .collect()
}

/// Row means (over phi) of a flat per-cell quantity.
pub fn row_means(t: &Table, per_cell: &[f64]) -> Vec<f64> {
    let np = t.grid().n_phi;
    per_cell
        .chunks(np)
        .map(|r| r.iter().sum::<f64>() / np as f64)
        .collect()
}

/// `sin t * D_proj(p)` for every cell (the projected size of a unit fiber length).
fn projected_area(t: &Table) -> Vec<f64> {
    let g = t.grid();
    (0..g.cells())
        .map(|k| g.row_mean_sin(k / g.n_phi) * t.projected_width(k % g.n_phi))
        .collect()
}

/// The viewer-side furnace `L(O)` per outgoing cell, mean of channels.
pub fn furnace_per_cell(t: &Table) -> Vec<f64> {
    let g = t.grid();
    let c = t.channels();
    let area = projected_area(t);
    let per_row: Vec<Vec<f64>> = (0..g.n_theta)
        .into_par_iter()
        .map(|ti| {
            let mut acc = vec![0.0f64; g.cells()];
            for pi in 0..g.n_phi {
                let ki = ti * g.n_phi + pi;
                let wi = g.cell_solid_angle(ti) * area[ki] / c as f64;
                let s = t.slice_flat(ki);
                for (ko, a) in acc.iter_mut().enumerate() {
                    let v: f32 = s[ko * c..ko * c + c].iter().sum();
                    *a += v as f64 * wi;
                }
            }
            acc
        })
        .collect();
    let mut total = vec![0.0f64; g.cells()];
    for r in &per_row {
        for (t, v) in total.iter_mut().zip(r) {
            *t += v;
        }
    }
    total.iter_mut().zip(&area).for_each(|(v, a)| *v /= a);
    total
}

/// nrmse between `f(I, O) * w(I)` and `g(I, O)`, where `pair(ki, ko, c)` returns the two values;
/// weights `Omega(I) Omega(O)`.
fn pair_nrmse(t: &Table, pair: impl Fn(usize, usize, usize) -> (f64, f64) + Sync) -> f64 {
    let g = t.grid();
    let c = t.channels();
    let omega = g.row_solid_angles();
    let sums: Vec<(f64, f64)> = (0..g.cells())
        .into_par_iter()
        .map(|ki| {
            let oi = omega[ki / g.n_phi];
            let (mut num, mut den) = (0.0, 0.0);
            for ko in 0..g.cells() {
                let w = oi * omega[ko / g.n_phi];
                for ch in 0..c {
                    let (f, h) = pair(ki, ko, ch);
                    num += (h - f) * (h - f) * w;
                    den += f * f * w;
                }
            }
            (num, den)
        })
        .collect();
    let (num, den) = sums.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    if den > 0.0 {
        (num / den).sqrt()
    } else {
        0.0
    }
}

/// nrmse of the reciprocity relation (docs/conventions.md with the projected area, see module docs).
pub fn reciprocity_nrmse(t: &Table) -> f64 {
    let area = projected_area(t);
    let c = t.channels();
    let v = t.values();
    let n = t.slice_len();
    pair_nrmse(t, |ki, ko, ch| {
        (
            v[ki * n + ko * c + ch] as f64 * area[ki],
            v[ko * n + ki * c + ch] as f64 * area[ko],
        )
    })
}

/// nrmse between the table and its z-mirror image.
pub fn mirror_nrmse(t: &Table) -> f64 {
    let g = t.grid();
    let c = t.channels();
    let v = t.values();
    let n = t.slice_len();
    let m = |k: usize| g.mirror_row(k / g.n_phi) * g.n_phi + k % g.n_phi;
    pair_nrmse(t, |ki, ko, ch| {
        (
            v[ki * n + ko * c + ch] as f64,
            v[m(ki) * n + m(ko) * c + ch] as f64,
        )
    })
}

/// nrmse between the table and the table rotated about the fiber axis: `f(t_i, p_i, t_o, p_o)`
/// against `f(t_i, 0, t_o, p_o - p_i)` (0 for a circular fiber, whose f depends on
/// `p_o - p_i` only).
pub fn circular_nrmse(t: &Table) -> f64 {
    let g = t.grid();
    let c = t.channels();
    let v = t.values();
    let n = t.slice_len();
    let np = g.n_phi;
    pair_nrmse(t, |ki, ko, ch| {
        let (ti, pi) = (ki / np, ki % np);
        let (to, po) = (ko / np, ko % np);
        let rot = (po + np - pi) % np;
        (
            v[ki * n + ko * c + ch] as f64,
            v[(ti * np) * n + (to * np + rot) * c + ch] as f64,
        )
    })
}

/// Runs every check.
pub fn check(t: &Table) -> CheckReport {
    let g = t.grid();
    let scan = t.scan_values();
    let albedo = albedo_mean_per_cell(t);
    let furnace = furnace_per_cell(t);
    CheckReport {
        albedo: Stats::of(albedo.iter().copied()),
        theta_deg: (0..g.n_theta)
            .map(|i| (i as f64 + 0.5) * g.res_deg())
            .collect(),
        albedo_by_theta_i: row_means(t, &albedo),
        furnace_by_theta_o: row_means(t, &furnace),
        reciprocity_nrmse: reciprocity_nrmse(t),
        reciprocal_estimates: t.meta().source.params["reciprocal"] == serde_json::Value::Bool(true),
        mirror_nrmse: mirror_nrmse(t),
        circular_nrmse: circular_nrmse(t),
        negative_cells: scan.negative_cells,
        nan_cells: scan.nan_cells,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Grid, Source, TableMeta};

    /// A table built from a symmetric kernel S: `f(I, O) = S(I, O) / (sin t_I D_proj(p_I))`,
    /// reciprocal by construction, on a fiber with a non-circular projected width.
    fn reciprocal_table(break_it: bool) -> Table {
        let g = Grid::from_res_deg(15.0).unwrap();
        let mut meta = TableMeta::rgb(
            g,
            Source {
                kind: "test".into(),
                model: "kernel".into(),
                params: serde_json::Value::Null,
            },
        );
        let width: Vec<f64> = (0..g.n_phi)
            .map(|j| 1.0 + 0.4 * (2.0 * g.cell_center(0, j).phi).cos())
            .collect();
        meta.projected_width = Some(width.clone());
        let kernel = |a: crate::Dir, b: crate::Dir| {
            let d = a.to_vec().dot(b.to_vec());
            (1.5 * d).exp() + 0.3 * (a.to_vec().z + b.to_vec().z + 1.0).powi(2)
        };
        Table::from_fn(
            meta,
            |ti, pi, out| {
                let wi = g.cell_center(ti, pi);
                let area = g.row_mean_sin(ti) * width[pi];
                for ko in 0..g.cells() {
                    let wo = g.cell_center(ko / g.n_phi, ko % g.n_phi);
                    let skew = if break_it {
                        1.0 + 0.5 * wo.to_vec().x
                    } else {
                        1.0
                    };
                    for c in 0..3 {
                        out[3 * ko + c] =
                            (kernel(wi, wo) * skew / area * (1.0 + c as f64 * 0.1)) as f32;
                    }
                }
            },
            &|_| {},
        )
        .unwrap()
    }

    #[test]
    fn reciprocity_check_accepts_reciprocal_and_rejects_others() {
        let good = reciprocity_nrmse(&reciprocal_table(false));
        let bad = reciprocity_nrmse(&reciprocal_table(true));
        assert!(good < 1e-6, "{good}");
        assert!(bad > 0.1, "{bad}");
    }

    #[test]
    fn the_report_says_where_reciprocity_was_built_in() {
        // Only a simulation whose metadata says so: other tables, and a `reciprocal` that is
        // not `true`, leave the figure an independent check.
        let t = reciprocal_table(false);
        assert!(!check(&t).reciprocal_estimates);
        for (params, built_in) in [
            (serde_json::json!({ "reciprocal": true }), true),
            (serde_json::json!({ "reciprocal": false }), false),
            (serde_json::json!({ "reciprocal": "yes" }), false),
        ] {
            let mut meta = t.meta().clone();
            meta.source.params = params;
            let u = Table::new(meta, t.values().to_vec()).unwrap();
            assert_eq!(check(&u).reciprocal_estimates, built_in);
        }
    }

    #[test]
    fn furnace_of_a_lossless_reciprocal_table_is_its_albedo() {
        // For a reciprocal table the viewer-side furnace of cell O equals the albedo of O.
        let t = reciprocal_table(false);
        let a = albedo_mean_per_cell(&t);
        let f = furnace_per_cell(&t);
        for k in 0..a.len() {
            assert!(
                (a[k] - f[k]).abs() < 1e-4 * a[k],
                "cell {k}: albedo {} furnace {}",
                a[k],
                f[k]
            );
        }
    }

    #[test]
    fn mirror_check_sees_asymmetry() {
        let t = reciprocal_table(false);
        assert!(mirror_nrmse(&t) > 0.05);
        let r = check(&t);
        assert_eq!(r.nan_cells + r.negative_cells, 0);
        assert_eq!(r.albedo_by_theta_i.len(), t.grid().n_theta);
    }
}
