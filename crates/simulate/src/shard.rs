//! Shards: a simulation split into ranges of incoming cells, so that it can run as an array job
//! of a batch scheduler (Slurm, Kubernetes Indexed Jobs), and joined by `filum merge`.
//!
//! A shard file has the table file's layout (an `.npy` array, shape `[cells, n_t, n_p, C]`,
//! then a JSON trailer and a footer) with the footer magic `FILUMPRT`, so that no tool takes it
//! for a whole table. Its trailer holds the metadata of the table the whole run produces, its
//! cell range and the additive sums of the report ([`PartSums`]). Because every incoming cell's
//! random stream depends only on (seed, cell), merged shards are bit-identical to the whole run.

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
}

/// Writes a shard (atomically).
pub fn write_shard(path: &Path, table: &TableMeta, part: &Part) -> Result<()> {
    let meta = ShardMeta {
        table: table.clone(),
        cells: [part.cells.start, part.cells.end],
        sums: part.sums.clone(),
    };
    let json = serde_json::to_vec(&meta).expect("shard metadata serialises");
    let shape = [part.cells.len(), table.n_theta, table.n_phi, table.channels];
    write_trailed(path, &shape, &part.values, &json, SHARD_MAGIC)
}

/// Reads a shard, checking its structure against its metadata.
pub fn read_shard(path: &Path) -> Result<(TableMeta, Part)> {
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
    Ok((
        meta.table,
        Part {
            cells: a..b,
            values,
            sums: meta.sums,
        },
    ))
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

/// Joins shard files into one table, after checking they come from one run (same fiber, depth
/// of shade, resolution, samples, seed and filum version) and cover every incoming cell once.
pub fn merge(paths: &[PathBuf]) -> Result<(Table, SimulationReport)> {
    if paths.is_empty() {
        return Err(Error::input("merge: no shard files given"));
    }
    let mut first: Option<(TableMeta, serde_json::Value)> = None;
    let mut parts = Vec::with_capacity(paths.len());
    let mut owner: Vec<(usize, usize, &Path)> = Vec::new();
    for p in paths {
        let (meta, part) = read_shard(p)?;
        let v = serde_json::to_value(&meta).expect("metadata serialises");
        match &first {
            None => first = Some((meta, v)),
            Some((_, v0)) if *v0 != v => {
                return Err(Error::bad_file(
                    p,
                    format!(
                        "does not belong with {}: they differ in {}",
                        paths[0].display(),
                        first_difference(v0, &v, "")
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
    assemble(meta, parts).map_err(|e| Error::input(format!("merge: {e}: give every shard")))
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
            cs: &cs,
            optics: &optics,
            grid,
            samples: 300,
            seed: 7,
            symmetry: crate::symmetry::FiberSymmetry::none(),
            record: crate::goniometer::Record::Rgb,
            estimator: crate::goniometer::Estimator::Bin,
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
            write_shard(&p, &meta, &part).unwrap();
            files.push(p);
        }
        // Any order.
        files.reverse();
        let (tm, rm) = merge(&files).unwrap();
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
        write_shard(&p, &m2, &part).unwrap();
        let e = merge(&[files[0].clone(), p.clone()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stranger") && e.contains("differ in seed"),
            "{e}"
        );
        // A shard is not a table.
        let e = filum_core::file::open_table(&files[0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("filum merge"), "{e}");
    }
}
