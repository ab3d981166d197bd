//! Shards: a simulation split into ranges of incoming cells, so that it can run as an array job
//! of a batch scheduler (Slurm, Kubernetes Indexed Jobs), and joined by `filum merge`.
//!
//! A shard file has the table file's layout (an `.npy` array, shape `[cells, n_t, n_p, C]`,
//! then a JSON trailer and a footer) with the footer magic `FILUMPRT`, so that no tool takes it
//! for a whole table. Its trailer holds the metadata of the table the whole run produces, its
//! cell range and the additive sums of the report ([`PartSums`]). Because every incoming cell's
//! random stream depends only on (seed, cell), merged shards are bit-identical to the whole run.
//!
//! A shard may also carry an `extra` JSON value that the merged file needs beyond the table's
//! metadata (a recolourable record's length bins and fiber, which `filum-recolour` writes and
//! reads); shards of one run carry the same one, and [`merge`] hands it back.

use crate::goniometer::{assemble, Part, PartSums, SimulationReport};
use filum_core::file::{open_trailed, write_trailed, SHARD_MAGIC};
use filum_core::{Error, Result, Table, TableMeta};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a shard file's trailer holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShardMeta {
    /// The metadata of the whole table (identical in every shard of one run).
    pub table: TableMeta,
    /// Incoming cells `[start, end)` in this shard.
    pub cells: [usize; 2],
    /// The report's sums over those cells.
    pub sums: PartSums,
    /// What the merged file needs beyond `table` (absent for a table's shards).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra: Option<serde_json::Value>,
}

/// Shards joined: the whole run's array (as a table of the shards' channels), its report, and
/// the shards' common `extra` value.
#[derive(Debug)]
pub struct Merged {
    /// The joined array with the whole run's metadata.
    pub table: Table,
    /// The whole run's report.
    pub report: SimulationReport,
    /// The shards' `extra` value, if they carry one.
    pub extra: Option<serde_json::Value>,
}

/// Writes a shard (atomically), with the `extra` value its merged file needs, if any.
pub fn write_shard(
    path: &Path,
    table: &TableMeta,
    part: &Part,
    extra: Option<&serde_json::Value>,
) -> Result<()> {
    let meta = ShardMeta {
        table: table.clone(),
        cells: [part.cells.start, part.cells.end],
        sums: part.sums.clone(),
        extra: extra.cloned(),
    };
    let json = serde_json::to_vec(&meta).expect("shard metadata serialises");
    let shape = [part.cells.len(), table.n_theta, table.n_phi, table.channels];
    write_trailed(path, &shape, &part.values, &json, SHARD_MAGIC)
}

/// Reads a shard, checking its structure against its metadata.
pub fn read_shard(path: &Path) -> Result<(ShardMeta, Part)> {
    let t = open_trailed(path, SHARD_MAGIC, "filum shard")?;
    let bad = |m: String| Error::bad_file(path, m);
    let meta: ShardMeta =
        serde_json::from_slice(t.json()).map_err(|e| bad(format!("shard metadata: {e}")))?;
    let grid = meta
        .table
        .validate()
        .map_err(|e| bad(format!("shard metadata: {e}")))?;
    let [a, b] = meta.cells;
    if a >= b || b > grid.cells() {
        return Err(bad(format!(
            "shard metadata: cells {a}..{b} outside the grid's 0..{}",
            grid.cells()
        )));
    }
    let shape = vec![
        b - a,
        meta.table.n_theta,
        meta.table.n_phi,
        meta.table.channels,
    ];
    if t.header.shape != shape {
        return Err(bad(format!(
            "shape mismatch: the array has shape {:?}, the metadata says {shape:?}",
            t.header.shape
        )));
    }
    let values = t.values().to_vec();
    if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(bad(format!("holds an invalid value {v}")));
    }
    let sums = meta.sums.clone();
    Ok((
        meta,
        Part {
            cells: a..b,
            values,
            sums,
        },
    ))
}

/// What a shard's merged file is: a table, or the kind its `extra` names (its first key).
fn kind_of(m: &ShardMeta) -> String {
    match &m.extra {
        None => "table".into(),
        Some(serde_json::Value::Object(o)) => o
            .keys()
            .next()
            .map_or("record".into(), |k| format!("{k} record")),
        Some(_) => "record".into(),
    }
}

/// The first top-level field in which two JSON objects differ.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, prefix: &str) -> String {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            for (k, v) in x {
                let w = y.get(k).unwrap_or(&serde_json::Value::Null);
                if v != w {
                    return first_difference(v, w, &format!("{prefix}{k}."));
                }
            }
            for k in y.keys() {
                if !x.contains_key(k) {
                    return format!("{prefix}{k}");
                }
            }
            prefix.trim_end_matches('.').to_string()
        }
        _ => prefix.trim_end_matches('.').to_string(),
    }
}

/// Joins shard files into one array, after checking they come from one run (same fiber, depth
/// of shade, resolution, samples, seed, filum version and `extra`) and cover every incoming
/// cell once.
pub fn merge(paths: &[PathBuf]) -> Result<Merged> {
    if paths.is_empty() {
        return Err(Error::input("merge: no shard files given"));
    }
    let mut first: Option<(ShardMeta, serde_json::Value)> = None;
    let mut parts = Vec::with_capacity(paths.len());
    let mut owner: Vec<(usize, usize, &Path)> = Vec::new();
    for p in paths {
        let (meta, part) = read_shard(p)?;
        // The run's identity: everything but this shard's own range and sums.
        let v = serde_json::json!({ "table": meta.table, "extra": meta.extra });
        match &first {
            None => first = Some((meta, v)),
            Some((m0, _)) if m0.extra.is_some() != meta.extra.is_some() => {
                return Err(Error::bad_file(
                    p,
                    format!(
                        "does not belong with {}: one is a shard of a {}, the other of a {}",
                        paths[0].display(),
                        kind_of(&meta),
                        kind_of(m0)
                    ),
                ))
            }
            Some((_, v0)) if *v0 != v => {
                return Err(Error::bad_file(
                    p,
                    format!(
                        "does not belong with {}: they differ in {}",
                        paths[0].display(),
                        first_difference(v0, &v, "").trim_start_matches("table.")
                    ),
                ))
            }
            Some(_) => {}
        }
        for (a, b, q) in &owner {
            if part.cells.start < *b && *a < part.cells.end {
                return Err(Error::bad_file(
                    p,
                    format!(
                        "cells {}..{} overlap {} (cells {a}..{b})",
                        part.cells.start,
                        part.cells.end,
                        q.display()
                    ),
                ));
            }
        }
        owner.push((part.cells.start, part.cells.end, p));
        parts.push(part);
    }
    let (meta, _) = first.expect("at least one shard");
    let (table, report) = assemble(meta.table, parts)
        .map_err(|e| Error::input(format!("merge: {e}: give every shard")))?;
    Ok(Merged {
        table,
        report,
        extra: meta.extra,
    })
}

/// What a shard file holds (`filum info`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardInfo {
    /// The file.
    pub file: PathBuf,
    /// `shard`.
    pub kind: String,
    /// What its merge makes: `table` or `recolourable`.
    pub of: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Incoming cells `[start, end)` it holds.
    pub cells: [usize; 2],
    /// Incoming cells of the whole run.
    pub total_cells: usize,
    /// Bytes on disk.
    pub bytes: u64,
    /// Its cells' figures.
    pub report: SimulationReport,
    /// The whole run's table metadata.
    pub metadata: TableMeta,
}

/// Reads the shard at `path` and describes it: its cells, its run, its report sums.
pub fn shard_info(path: &Path) -> Result<ShardInfo> {
    let (shard, part) = read_shard(path)?;
    let g = shard.table.validate().map_err(Error::input)?;
    Ok(ShardInfo {
        file: path.to_path_buf(),
        kind: "shard".into(),
        of: if shard.extra.is_some() {
            "recolourable"
        } else {
            "table"
        }
        .into(),
        res_deg: g.res_deg(),
        cells: [part.cells.start, part.cells.end],
        total_cells: g.cells(),
        bytes: filum_core::output::file_bytes(path)?,
        report: part.sums.report(part.cells.len()),
        metadata: shard.table,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cross_section::{shapes, CrossSection};
    use crate::goniometer::{simulate_cells, Setup};

    use crate::transport::Optics;
    use filum_core::{Grid, Source};

    #[test]
    fn shard_files_merge_into_the_whole_run_and_refuse_strangers() {
        let dir = tempfile::tempdir().unwrap();
        let grid = Grid::from_res_deg(30.0).unwrap();
        let cs = CrossSection::new(shapes::trilobal(16.0, 0.25, 128), vec![]).unwrap();
        let optics = Optics {
            alpha: 0.05,
            ..Optics::smooth(1.54, [0.0, 0.01, 0.02])
        };
        let setup = Setup {
            symmetry: crate::symmetry::FiberSymmetry::none(),
            record: crate::goniometer::Record::Rgb,
            estimator: crate::goniometer::Estimator::Bin,
            ..Setup::plain(&cs, &optics, grid, 300, 7)
        };
        let source = Source {
            kind: "simulated".into(),
            model: "nylon".into(),
            params: serde_json::json!({"dos": 1.0}),
        };
        let meta = setup.table_meta(source);
        let whole = simulate_cells(&setup, 0..grid.cells(), &|_| {}, None).unwrap();
        let (tw, rw) = assemble(meta.clone(), vec![whole]).unwrap();
        let mut files = Vec::new();
        for (i, r) in [0..30, 30..31, 31..grid.cells()].into_iter().enumerate() {
            let part = simulate_cells(&setup, r, &|_| {}, None).unwrap();
            let p = dir.path().join(format!("part{i}"));
            write_shard(&p, &meta, &part, None).unwrap();
            files.push(p);
        }
        // Any order.
        files.reverse();
        let Merged {
            table: tm,
            report: rm,
            extra,
        } = merge(&files).unwrap();
        assert!(extra.is_none());
        assert_eq!(tw.values(), tm.values());
        assert_eq!(tw.meta(), tm.meta());
        assert!((rw.split_half_nrmse - rm.split_half_nrmse).abs() < 1e-12);
        // A missing shard, a repeated one, a shard of another run: refused with the reason.
        let e = merge(&files[1..]).unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
        let twice = [files.clone(), vec![files[0].clone()]].concat();
        let e = merge(&twice).unwrap_err().to_string();
        assert!(e.contains("overlap"), "{e}");
        let other = Setup { seed: 8, ..setup };
        let mut m2 = meta.clone();
        m2.seed = Some(8);
        let p = dir.path().join("stranger");
        let part = simulate_cells(&other, 0..30, &|_| {}, None).unwrap();
        write_shard(&p, &m2, &part, None).unwrap();
        let e = merge(&[files[0].clone(), p.clone()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stranger") && e.contains("differ in seed"),
            "{e}"
        );
        // Shards carrying an `extra` hand it back; another `extra`, or none, is refused.
        let extra = serde_json::json!({"bins": {"edges": [1.0, 2.0]}});
        let mut with = Vec::new();
        for (i, r) in [0..40, 40..grid.cells()].into_iter().enumerate() {
            let part = simulate_cells(&setup, r, &|_| {}, None).unwrap();
            let p = dir.path().join(format!("extra{i}"));
            write_shard(&p, &meta, &part, Some(&extra)).unwrap();
            with.push(p);
        }
        let m = merge(&with).unwrap();
        assert_eq!(m.extra.as_ref(), Some(&extra));
        assert_eq!(m.table.values(), tw.values());
        let e = merge(&[with[0].clone(), files[0].clone()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a shard of a table, the other of a bins record"),
            "{e}"
        );
        let other = serde_json::json!({"bins": {"edges": [1.0, 3.0]}});
        let part = simulate_cells(&setup, 40..grid.cells(), &|_| {}, None).unwrap();
        write_shard(&with[1], &meta, &part, Some(&other)).unwrap();
        let e = merge(&with).unwrap_err().to_string();
        assert!(e.contains("differ in extra.bins.edges"), "{e}");
        // A shard is not a table.
        let e = filum_core::file::open_table(&files[0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("filum merge"), "{e}");
    }
}
