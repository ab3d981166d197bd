//! The compression stage's whole jobs, with their typed reports: one mixture fitted to a table
//! file and measured against it ([`fit_file`], `filum fit`), and the rate-distortion sweep over
//! components, node spacings and joint mixtures ([`Sweep`], `filum fit --sweep`).

use crate::fit::{fit_table, FitOptions, FitReport};
use crate::gaussian::Param;
use crate::joint::JointMixture;
use filum_core::{compare, output, Error, Result, Table};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The figures of one mixture fitted to a table.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitRun {
    /// The model written (none in a sweep).
    pub output: Option<PathBuf>,
    /// Components per node and channel.
    pub components: usize,
    /// Spacing of the incoming nodes, degrees.
    pub incoming_res_deg: f64,
    /// The parameterisation.
    pub param: Param,
    /// The model's bytes (on disk, or as it would be written).
    pub bytes: u64,
    /// The table's bytes on disk.
    pub table_bytes: u64,
    /// Table bytes over model bytes.
    pub compression_ratio: f64,
    /// nrmse against the table.
    pub nrmse: f64,
    /// nrmse per incoming cell, averaged.
    pub nrmse_slice_mean: f64,
    /// nrmse near the axis (null: the band has no cell or no energy).
    pub edge_nrmse: Option<f64>,
    /// The edge band's width, degrees.
    pub edge_deg: f64,
    /// Seconds of the fit.
    pub seconds: f64,
    /// Seconds of the comparison.
    pub compare_seconds: f64,
    /// Nodes stored.
    pub stored_nodes: usize,
    /// Bytes in memory.
    pub memory_bytes: usize,
    /// The fit's figures.
    pub fit: FitReport,
}

/// A joint (t_i, t_o, dphi) mixture's figures in a sweep.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointRun {
    /// Components.
    pub joint_components: usize,
    /// Bytes of its components.
    pub bytes: usize,
    /// What `bytes` counts.
    pub bytes_are: String,
    /// nrmse against the table.
    pub nrmse: f64,
    /// nrmse per incoming cell, averaged.
    pub nrmse_slice_mean: f64,
    /// nrmse near the axis (null: none).
    pub edge_nrmse: Option<f64>,
    /// Seconds of the fit.
    pub seconds: f64,
}

/// The report of a rate-distortion sweep.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepReport {
    /// The table.
    pub table: PathBuf,
    /// One fit per (incoming spacing, components).
    pub sweep: Vec<FitRun>,
    /// The joint mixtures.
    pub joint: Vec<JointRun>,
}

/// A table's fitting problems are the file's: an input error of the fit (a table with no
/// energy, a grid the nodes cannot tile) is retold as the file's, unless it is about one of
/// the options (`components = ...`, `incoming_res = ...`), which stays the caller's.
fn table_error(path: &Path, e: Error) -> Error {
    const OPTIONS: [&str; 4] = [
        "components = ",
        "incoming_res = ",
        "max_iter = ",
        "joint = ",
    ];
    match e {
        Error::Input(m) if !OPTIONS.iter().any(|o| m.starts_with(o)) => Error::bad_file(path, m),
        e => e,
    }
}

/// Fits `table` (read from `path`) with `opts`, writes the model to `output` if given (and its
/// JSON export to `export_json`), and measures it against the table with an edge band of
/// `edge_deg`. `progress(nodes)` is called as nodes finish.
pub fn fit_file(
    table: &Table,
    path: &Path,
    opts: &FitOptions,
    output: Option<&Path>,
    export_json: Option<&Path>,
    edge_deg: f64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<FitRun> {
    let (model, report) = fit_table(table, opts, progress).map_err(|e| table_error(path, e))?;
    let bytes = match output {
        Some(o) => crate::file::write_model(o, &model)?,
        None => crate::file::to_bytes(&model).len() as u64,
    };
    if let (Some(j), Some(_)) = (export_json, output) {
        crate::file::export_json(j, &model)?;
    }
    let t0 = std::time::Instant::now();
    let errors = compare::compare(table, &model, edge_deg);
    let table_bytes = output::file_bytes(path)?;
    Ok(FitRun {
        output: output.map(Path::to_path_buf),
        components: opts.components,
        incoming_res_deg: model.meta().incoming_res_deg,
        param: opts.param,
        bytes,
        table_bytes,
        compression_ratio: table_bytes as f64 / bytes as f64,
        nrmse: errors.nrmse,
        nrmse_slice_mean: errors.nrmse_slice_mean,
        edge_nrmse: errors.edge_nrmse,
        edge_deg: errors.edge_deg,
        seconds: report.seconds,
        compare_seconds: t0.elapsed().as_secs_f64(),
        stored_nodes: model.meta().stored_nodes(),
        memory_bytes: model.memory_bytes(),
        fit: report,
    })
}

/// The incoming nodes a fit of `table` with `opts` visits (the length of its progress).
pub fn nodes(table: &Table, opts: &FitOptions) -> usize {
    opts.incoming_res
        .map_or(table.grid().n_theta, |r| (180.0 / r).round() as usize)
}

/// A rate-distortion sweep: every (incoming spacing, components) pair fitted and measured, and
/// every joint mixture, none written.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The options every fit shares (components and spacing are the sweep's).
    pub base: FitOptions,
    /// Components per node.
    pub components: Vec<usize>,
    /// Incoming node spacings, degrees (`None`: the table's own).
    pub incoming_res: Vec<Option<f64>>,
    /// Components of the joint mixtures.
    pub joint: Vec<usize>,
    /// The edge band's width, degrees.
    pub edge_deg: f64,
}

/// One finished step of a sweep, as it comes (for a caller that prints as it goes).
pub enum SweepStep<'a> {
    /// A per-node fit begins, over this many incoming nodes.
    Begin(usize),
    /// A per-node mixture.
    Fit(&'a FitRun),
    /// A joint mixture.
    Joint(&'a JointRun),
}

impl Sweep {
    /// Runs the sweep on `table` (read from `path`); `step` is told of each result,
    /// `progress(nodes)` of each fit's nodes.
    pub fn run(
        &self,
        table: &Table,
        path: &Path,
        step: &mut dyn FnMut(SweepStep),
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<SweepReport> {
        let fits: Vec<FitOptions> = self
            .incoming_res
            .iter()
            .flat_map(|&res| {
                self.components.iter().map(move |&k| FitOptions {
                    components: k,
                    incoming_res: res,
                    ..self.base
                })
            })
            .collect();
        // Every fit's options checked before the first fit, which may take minutes.
        for opts in &fits {
            opts.check(table).map_err(|e| table_error(path, e))?;
        }
        for &k in &self.joint {
            JointMixture::check(table, k, self.base.max_iter).map_err(|e| table_error(path, e))?;
        }
        let mut sweep = Vec::new();
        for opts in &fits {
            step(SweepStep::Begin(nodes(table, opts)));
            let v = fit_file(table, path, opts, None, None, self.edge_deg, progress)?;
            step(SweepStep::Fit(&v));
            sweep.push(v);
        }
        let mut joint = Vec::new();
        for &k in &self.joint {
            let t0 = std::time::Instant::now();
            let j = JointMixture::fit(table, k, self.base.seed, self.base.max_iter)
                .map_err(|e| table_error(path, e))?;
            let seconds = t0.elapsed().as_secs_f64();
            let e = compare::compare(table, &j, self.edge_deg);
            let v = JointRun {
                joint_components: k,
                bytes: j.bytes(),
                bytes_are: "f32 payload (no file format yet)".into(),
                nrmse: e.nrmse,
                nrmse_slice_mean: e.nrmse_slice_mean,
                edge_nrmse: e.edge_nrmse,
                seconds,
            };
            step(SweepStep::Joint(&v));
            joint.push(v);
        }
        Ok(SweepReport {
            table: path.to_path_buf(),
            sweep,
            joint,
        })
    }

    /// The sweep's (bytes, nrmse) points per incoming spacing, named, then the joint
    /// mixtures' (for the rate-distortion plot).
    pub fn curves(&self, table: &Table, r: &SweepReport) -> Vec<(String, Vec<(f64, f64)>)> {
        let mut curves: Vec<(String, Vec<(f64, f64)>)> = self
            .incoming_res
            .iter()
            .map(|res| {
                let want = res.unwrap_or(table.grid().res_deg());
                let points = r
                    .sweep
                    .iter()
                    .filter(|v| v.incoming_res_deg == want)
                    .map(|v| (v.bytes as f64, v.nrmse))
                    .collect();
                (format!("incoming nodes every {want} deg"), points)
            })
            .collect();
        if !r.joint.is_empty() {
            curves.push((
                "joint (t_i, t_o, dphi) mixture".into(),
                r.joint.iter().map(|v| (v.bytes as f64, v.nrmse)).collect(),
            ));
        }
        curves
    }
}
