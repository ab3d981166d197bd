//! Fitting a table: one weighted EM per stored incoming node, in parallel.

use crate::em::{self, EmScratch, EmSettings, Point};
use crate::gaussian::Param;
use crate::model::{GmmModel, ModelMeta, StoredComponent, MODEL_FORMAT_VERSION};
use filum_core::{check, Error, Result, Table};
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// The most components a node may have.
pub const MAX_COMPONENTS: usize = 64;

/// Which symmetries of the table to exploit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Symmetry {
    /// Detect each symmetry from the table (`mirror_nrmse`, `circular_nrmse` below 1e-3).
    #[default]
    Auto,
    /// Store every node.
    None,
    /// Only the z-mirror symmetry.
    Mirror,
    /// Only the circular (azimuthal) symmetry.
    Circular,
    /// Both.
    Both,
}

/// Options of [`fit_table`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitOptions {
    /// Components per node.
    pub components: usize,
    /// Spacing of the incoming nodes in degrees (None: the table's resolution).
    pub incoming_res: Option<f64>,
    /// Parameter domain.
    pub param: Param,
    /// Symmetries to exploit.
    pub symmetry: Symmetry,
    /// Seed of the initialisation (each node's seed is derived from it and the node).
    pub seed: u64,
    /// EM iteration limit.
    pub max_iter: usize,
    /// EM stopping tolerance on the weighted mean log-likelihood.
    pub tol: f64,
    /// Cells lighter than this fraction of the heaviest cell of their slice are left out of
    /// EM (they still count in the per-channel weights, so the albedo is kept).
    pub skip: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            components: 8,
            incoming_res: None,
            param: Param::ThetaPhiWrapped,
            symmetry: Symmetry::Auto,
            seed: 1,
            max_iter: 200,
            tol: 1e-6,
            skip: 1e-5,
        }
    }
}

impl FitOptions {
    /// The defaults with `components` Gaussians per node.
    pub fn with_components(components: usize) -> Self {
        FitOptions {
            components,
            ..Default::default()
        }
    }
}

/// What a fit did.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct FitReport {
    /// Whether the z-mirror symmetry was used, and the table's `mirror_nrmse`.
    pub mirror: bool,
    /// The table's `mirror_nrmse`.
    pub mirror_nrmse: f64,
    /// Whether the circular symmetry was used.
    pub circular: bool,
    /// The table's `circular_nrmse`.
    pub circular_nrmse: f64,
    /// Nodes fitted.
    pub nodes: usize,
    /// Mean EM iterations per node.
    pub iterations_mean: f64,
    /// Fraction of nodes whose EM met the stopping test.
    pub converged_fraction: f64,
    /// Largest fraction of a slice's mass left out of EM by `skip`.
    pub skipped_mass_max: f64,
    /// Seconds spent fitting.
    pub seconds: f64,
}

/// Node positions: for each wanted node angle (evenly spaced over `span`), the table cell
/// whose centre is nearest, ties (to within rounding) going to the lower cell so that the
/// spacing stays regular.
fn node_positions(n_nodes: usize, span: f64, cells: usize) -> Vec<(usize, f64)> {
    let d = span / cells as f64;
    (0..n_nodes)
        .map(|i| {
            let want = (i as f64 + 0.5) * span / n_nodes as f64;
            let cell = ((want / d - 0.5 - 1e-9).round().max(0.0) as usize).min(cells - 1);
            (cell, (cell as f64 + 0.5) * d)
        })
        .collect()
}

/// Fits a Gaussian-mixture model to an RGB table.
pub fn fit_table(
    table: &Table,
    opts: &FitOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(GmmModel, FitReport)> {
    let start = std::time::Instant::now();
    let (res_in, n_theta_nodes) = check_inputs(table, opts)?;
    let layout = NodeLayout::new(table, opts.symmetry, n_theta_nodes);
    let g = table.grid();
    let cell_geom = cell_geometry(g, opts.param);
    // Rows in parallel; within a row the phi nodes in order, each warm-started from its
    // neighbour's mixture turned by the azimuth step (same results for any thread count).
    let fits: Vec<NodeFit> = (0..layout.stored_rows)
        .into_par_iter()
        .map_init(
            || {
                (
                    EmScratch::default(),
                    Vec::<Point>::with_capacity(g.cells()),
                    Vec::<Point>::with_capacity(g.cells()),
                )
            },
            |(scratch, points, all), r| {
                let mut out = Vec::with_capacity(layout.cols.len());
                let mut prev: Option<em::Mixture> = None;
                for c in 0..layout.cols.len() {
                    let init = prev
                        .as_ref()
                        .map(|m| turned(m, layout.cols[c].1 - layout.cols[c - 1].1));
                    let node = NodeInput {
                        index: r * layout.cols.len() + c,
                        slice: table.slice_flat(layout.rows[r].0 * g.n_phi + layout.cols[c].0),
                        cell_geom: &cell_geom,
                        cell: [g.dtheta(), g.dphi()],
                    };
                    let (fit, mix) = fit_node(&node, opts, init.as_ref(), scratch, points, all);
                    progress(1);
                    out.push(fit);
                    prev = Some(mix);
                }
                out
            },
        )
        .flatten()
        .collect();
    let report = FitReport {
        mirror: layout.mirror,
        mirror_nrmse: layout.mirror_nrmse,
        circular: layout.circular,
        circular_nrmse: layout.circular_nrmse,
        nodes: fits.len(),
        iterations_mean: fits.iter().map(|f| f.iterations as f64).sum::<f64>()
            / fits.len().max(1) as f64,
        converged_fraction: fits.iter().filter(|f| f.converged).count() as f64
            / fits.len().max(1) as f64,
        skipped_mass_max: fits.iter().map(|f| f.skipped).fold(0.0, f64::max),
        seconds: start.elapsed().as_secs_f64(),
    };
    let meta = ModelMeta {
        format_version: MODEL_FORMAT_VERSION,
        filum_version: env!("CARGO_PKG_VERSION").to_string(),
        components: opts.components,
        param: opts.param,
        incoming_res_deg: res_in,
        node_theta: layout.node_theta,
        node_phi: layout.cols.iter().map(|c| c.1).collect(),
        mirror: layout.mirror,
        circular: layout.circular,
        colour: "shared lobes, per-channel component weights".into(),
        source: serde_json::to_value(table.meta()).expect("table metadata serialises"),
        fit: serde_json::json!({ "options": opts, "report": stored_report(&report) }),
    };
    let comps: Vec<StoredComponent> = fits.into_iter().flat_map(|f| f.comps).collect();
    let model = GmmModel::new(meta, comps)
        .map_err(|e| Error::input(format!("fit produced an invalid model: {e}")))?;
    Ok((model, report))
}

/// The fit report as a model file stores it: without the wall-clock `seconds`, which move
/// from run to run, so that the same table and options give the same file byte for byte.
fn stored_report(report: &FitReport) -> serde_json::Value {
    let mut v = serde_json::to_value(report).expect("fit report serialises");
    if let Some(o) = v.as_object_mut() {
        o.remove("seconds");
    }
    v
}

impl FitOptions {
    /// Checks these options against `table` without fitting (what [`fit_table`] refuses
    /// first), so that a long job that fits later can refuse them before its other work.
    pub fn check(&self, table: &Table) -> Result<()> {
        check_inputs(table, self).map(|_| ())
    }
}

/// The incoming resolution of the nodes and their number of theta rows, after checking the
/// table and the options.
fn check_inputs(table: &Table, opts: &FitOptions) -> Result<(f64, usize)> {
    if table.channels() != 3 {
        return Err(Error::input(format!(
            "fitting needs an RGB table; this one has {} channels",
            table.channels()
        )));
    }
    if opts.components == 0 || opts.components > MAX_COMPONENTS {
        return Err(Error::input(format!(
            "components = {}: must be in 1..={MAX_COMPONENTS}",
            opts.components
        )));
    }
    if opts.max_iter == 0 {
        return Err(Error::input(
            "max_iter = 0: at least one EM iteration (none would keep the initial guess)",
        ));
    }
    let g = table.grid();
    let res_in = opts.incoming_res.unwrap_or(g.res_deg());
    let n_theta_nodes = filum_core::Grid::from_res_deg(res_in)
        .map_err(|e| Error::input(format!("incoming_res = {res_in}: {e}")))?
        .n_theta;
    if n_theta_nodes > g.n_theta {
        return Err(Error::input(format!(
            "incoming_res = {res_in}: finer than the table's {} degrees",
            g.res_deg()
        )));
    }
    Ok((res_in, n_theta_nodes))
}

/// Where the incoming nodes sit and which of them are fitted, given the symmetries used.
struct NodeLayout {
    mirror: bool,
    mirror_nrmse: f64,
    circular: bool,
    circular_nrmse: f64,
    /// Table row and theta of each node row.
    rows: Vec<(usize, f64)>,
    /// Table column and phi of each node column (one column for a circular fiber).
    cols: Vec<(usize, f64)>,
    /// Theta of every logical node row (mirrored rows included).
    node_theta: Vec<f64>,
    /// Node rows fitted (the first half under the mirror symmetry).
    stored_rows: usize,
}

impl NodeLayout {
    fn new(table: &Table, symmetry: Symmetry, n_theta_nodes: usize) -> Self {
        let g = table.grid();
        let mirror_nrmse = check::mirror_nrmse(table);
        let circular_nrmse = check::circular_nrmse(table);
        let (mirror, circular) = match symmetry {
            Symmetry::Auto => (mirror_nrmse < 1e-3, circular_nrmse < 1e-3),
            Symmetry::None => (false, false),
            Symmetry::Mirror => (true, false),
            Symmetry::Circular => (false, true),
            Symmetry::Both => (true, true),
        };
        let rows = node_positions(n_theta_nodes, PI, g.n_theta);
        let cols = if circular {
            vec![(0, g.dphi() * 0.5)]
        } else {
            node_positions(2 * n_theta_nodes, 2.0 * PI, g.n_phi)
        };
        let mut node_theta: Vec<f64> = rows.iter().map(|r| r.1).collect();
        if mirror {
            // Logical rows past the middle are mirror images of stored ones.
            let n = node_theta.len();
            for i in n.div_ceil(2)..n {
                node_theta[i] = PI - node_theta[n - 1 - i];
            }
        }
        let stored_rows = if mirror {
            n_theta_nodes.div_ceil(2)
        } else {
            n_theta_nodes
        };
        NodeLayout {
            mirror,
            mirror_nrmse,
            circular,
            circular_nrmse,
            rows,
            cols,
            node_theta,
            stored_rows,
        }
    }
}

/// Domain coordinates, spreads (the variance of a uniform cell) and solid angles of the
/// outgoing cells.
fn cell_geometry(g: filum_core::Grid, param: Param) -> Vec<([f64; 2], [f64; 2], f64)> {
    (0..g.cells())
        .map(|ko| {
            let (i, j) = (ko / g.n_phi, ko % g.n_phi);
            let (ta, tb) = g.theta_bounds(i);
            let phi = (j as f64 + 0.5) * g.dphi();
            let sp = g.dphi() * g.dphi() / 12.0;
            match param {
                Param::CosTheta => (
                    [0.5 * (ta.cos() + tb.cos()), phi],
                    [(ta.cos() - tb.cos()).powi(2) / 12.0, sp],
                    g.cell_solid_angle(i),
                ),
                Param::ThetaPhi | Param::ThetaPhiWrapped => (
                    [0.5 * (ta + tb), phi],
                    [g.dtheta() * g.dtheta() / 12.0, sp],
                    g.cell_solid_angle(i),
                ),
            }
        })
        .collect()
}

/// A neighbour's mixture turned by `step` in azimuth: the warm start of the next node.
fn turned(m: &em::Mixture, step: f64) -> em::Mixture {
    let mut m = m.clone();
    for gs in &mut m.gauss {
        gs.mean[1] = (gs.mean[1] + step).rem_euclid(2.0 * PI);
    }
    m
}

/// What one node's fit needs from the table.
struct NodeInput<'a> {
    /// The node's index (seeds its EM).
    index: usize,
    /// The outgoing slice of the node's incoming cell.
    slice: &'a [f32],
    cell_geom: &'a [([f64; 2], [f64; 2], f64)],
    cell: [f64; 2],
}

/// One node's fitted components and how its EM went.
struct NodeFit {
    comps: Vec<StoredComponent>,
    iterations: usize,
    converged: bool,
    skipped: f64,
}

/// Fits one node: the EM on the cells above the skip threshold, weighted by their mean mass,
/// then per-channel weights from every cell's mass by responsibility.
fn fit_node(
    node: &NodeInput<'_>,
    opts: &FitOptions,
    init: Option<&em::Mixture>,
    scratch: &mut EmScratch,
    points: &mut Vec<Point>,
    all: &mut Vec<Point>,
) -> (NodeFit, em::Mixture) {
    let (s, geom) = (node.slice, node.cell_geom);
    let mass = |ko: usize, ch: usize| s[ko * 3 + ch] as f64 * geom[ko].2;
    let mean_mass = |ko: usize| (mass(ko, 0) + mass(ko, 1) + mass(ko, 2)) / 3.0;
    let max_w = (0..geom.len()).map(mean_mass).fold(0.0, f64::max);
    points.clear();
    all.clear();
    let (mut total, mut skipped) = (0.0, 0.0);
    for (ko, cg) in geom.iter().enumerate() {
        let w = mean_mass(ko);
        total += w;
        let p = Point {
            x: cg.0,
            w,
            spread: cg.1,
        };
        all.push(p);
        if w > opts.skip * max_w && w > 0.0 {
            points.push(p);
        } else {
            skipped += w;
        }
    }
    let k = opts.components;
    let settings = EmSettings {
        components: k,
        max_iter: opts.max_iter,
        tol: opts.tol,
        seed: opts.seed ^ ((node.index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)),
        cell: node.cell,
        param: opts.param,
    };
    let mix = em::fit_from(points, &settings, init, scratch);
    let mut a = vec![[0.0f64; 3]; k];
    em::responsibilities(all, &mix, opts.param, |ko, rr| {
        for (j, rj) in rr.iter().enumerate() {
            for ch in 0..3 {
                a[j][ch] += mass(ko, ch) * rj;
            }
        }
    });
    let comps = (0..k)
        .map(|j| {
            let gs = &mix.gauss[j];
            StoredComponent {
                a: [a[j][0] as f32, a[j][1] as f32, a[j][2] as f32],
                mean: [gs.mean[0] as f32, gs.mean[1] as f32],
                cov: [gs.cov[0] as f32, gs.cov[1] as f32, gs.cov[2] as f32],
            }
        })
        .collect();
    let fit = NodeFit {
        comps,
        iterations: mix.iterations,
        converged: mix.converged,
        skipped: if total > 0.0 { skipped / total } else { 0.0 },
    };
    (fit, mix)
}
