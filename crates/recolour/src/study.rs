//! The paper's Figure 3 on a sweep: how well three anchors reproduce every DoS.
//!
//! With the lightest and darkest tables of a sweep as end anchors, each inner DoS in turn is
//! the middle anchor; every table of the sweep is then interpolated from those three and
//! compared with its brute-force table (`nrmse`, docs/conventions.md). The figure per middle
//! anchor is the error at every DoS (the anchors' own are 0 by construction) and its mean over
//! the DoS values that are not anchors (the anchors would only pull every mean down by the same
//! share). The same is done in each interpolation space of [`crate::interpolate`], and for a
//! recolourable record, whose error at every DoS of the sweep (not only between anchors) is
//! the one to set against interpolation's.
//!
//! The brute-force tables are noisy: each one's own noise (`split_half_nrmse / sqrt 2`, the
//! noise of the whole table) is quoted as `noise_nrmse`. A sweep's tables share their seed, so
//! an interpolation from them is correlated with the table it is compared with and its figure
//! is mostly its bias; a recolourable record is independent of the sweep, so its figure holds
//! both tables' noise. For a comparison on equal terms, give an independent sweep as the
//! reference (same DoS, another seed): then every method is compared with tables whose noise
//! none of them shares, and `noise_nrmse` is that reference's noise, which every figure holds
//! in quadrature (`corrected = sqrt(max(0, nrmse^2 - noise^2))` estimates the error against
//! the noiseless table).

use crate::interpolate::{blend_tables, interpolated_meta, AnchorSet, Space};
use crate::recolourable::Recolourable;
use filum_core::compare::table_nrmse;
use filum_core::{Error, Result, Table, TableMeta};
use serde::Serialize;
use std::collections::BTreeMap;

/// The study in one interpolation space.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SpaceStudy {
    /// The space.
    pub space: Space,
    /// Middle anchor's DoS (as text) -> nrmse at every DoS of the sweep.
    pub nrmse: BTreeMap<String, Vec<f64>>,
    /// `(middle anchor DoS, mean nrmse over the non-anchor DoS)`, in DoS order.
    pub mean_nrmse_by_middle_anchor: Vec<(f64, f64)>,
    /// The middle anchor with the lowest mean.
    pub best_middle_anchor: f64,
    /// That lowest mean.
    pub best_mean_nrmse: f64,
}

/// A recolourable record's error at every DoS of the sweep.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RecolourStudy {
    /// nrmse against the brute-force table at each DoS.
    pub nrmse: Vec<f64>,
    /// Mean over every DoS of the sweep.
    pub mean_nrmse: f64,
    /// Mean over the DoS that are not anchors of the best three-anchor choice (the same set
    /// as interpolation's mean).
    pub mean_nrmse_non_anchor: f64,
    /// Floats stored per cell pair (three RGB anchors: 9).
    pub floats_per_cell: usize,
    /// Paths per incoming cell of the record.
    pub samples: Option<u64>,
    /// The record's clear-table noise.
    pub split_half_nrmse: Option<f64>,
}

/// The whole study.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Study {
    /// DoS of the sweep, ascending.
    pub dos: Vec<f64>,
    /// Each brute-force table's own noise, `split_half_nrmse / sqrt(2)`.
    pub noise_nrmse: Vec<f64>,
    /// One study per interpolation space (`dos` first).
    pub spaces: Vec<SpaceStudy>,
    /// Floats per cell pair three RGB anchors store.
    pub anchor_floats_per_cell: usize,
    /// The recolourable record's figures, if one was given.
    pub recolourable: Option<RecolourStudy>,
    /// Whether the errors are against an independent reference sweep.
    pub independent_reference: bool,
}

/// Runs the study on the sweep's `tables` (ascending DoS `dos`, at least 3), in `spaces`, and
/// optionally for a recolourable record. Errors are measured against `reference` (an
/// independent sweep at the same DoS) when given, else against the sweep itself;
/// `split_half` is the `split_half_nrmse` of the tables measured against.
pub fn study(
    dos: &[f64],
    tables: &[Table],
    reference: Option<&[Table]>,
    split_half: &[f64],
    spaces: &[Space],
    recolourable: Option<&Recolourable>,
) -> Result<Study> {
    let independent = reference.is_some();
    let reference = reference.unwrap_or(tables);
    check_study_inputs(dos, tables, reference, split_half)?;
    let n = tables.len();
    let names: Vec<String> = dos.iter().map(|d| format!("DoS {d}")).collect();
    let metas: Vec<&TableMeta> = tables.iter().map(|t| t.meta()).collect();
    // Checks that the tables share fiber, dye and grid.
    AnchorSet::new(&names, &metas)?;
    let sweep = Sweep {
        dos,
        tables,
        reference,
        names: &names,
        metas: &metas,
        independent,
    };
    let out = spaces
        .iter()
        .map(|&space| space_study(&sweep, space))
        .collect::<Result<Vec<_>>>()?;
    // The first space's best anchors: the set the recolourable record's non-anchor mean uses.
    let best_set = match out.first() {
        Some(first) => {
            let m = dos
                .iter()
                .position(|d| *d == first.best_middle_anchor)
                .expect("a sweep DoS");
            vec![0, m, n - 1]
        }
        None => Vec::new(),
    };
    let recolourable = recolourable
        .map(|r| recolour_study(&sweep, r, &best_set))
        .transpose()?;
    Ok(Study {
        dos: dos.to_vec(),
        noise_nrmse: split_half
            .iter()
            .map(|s| s / std::f64::consts::SQRT_2)
            .collect(),
        spaces: out,
        anchor_floats_per_cell: 3 * tables[0].channels(),
        recolourable,
        independent_reference: independent,
    })
}

/// The sweep a study works on.
struct Sweep<'a> {
    dos: &'a [f64],
    tables: &'a [Table],
    reference: &'a [Table],
    names: &'a [String],
    metas: &'a [&'a TableMeta],
    independent: bool,
}

fn check_study_inputs(
    dos: &[f64],
    tables: &[Table],
    reference: &[Table],
    split_half: &[f64],
) -> Result<()> {
    let n = tables.len();
    if reference.len() != n {
        return Err(Error::input(format!(
            "the reference sweep has {} tables, the sweep {n}",
            reference.len()
        )));
    }
    for (j, (r, t)) in reference.iter().zip(tables).enumerate() {
        if r.meta().shape() != t.meta().shape()
            || r.meta().depth_of_shade != t.meta().depth_of_shade
            || crate::dos::fiber_of(r.meta()) != crate::dos::fiber_of(t.meta())
        {
            return Err(Error::input(format!(
                "reference table {j}: another grid, DoS or fiber than the sweep's (DoS {:?} vs {:?})",
                r.meta().depth_of_shade,
                t.meta().depth_of_shade
            )));
        }
    }
    // Three anchors and at least one DoS between them that is not an anchor: the figure is a
    // mean over the non-anchor DoS, which three tables leave empty.
    if n < 4 || dos.len() != n || split_half.len() != n {
        return Err(Error::input(format!(
            "a study needs at least 4 tables with their DoS and noise, three anchors and one to \
             measure ({n} tables, {} DoS)",
            dos.len()
        )));
    }
    Ok(())
}

/// Every choice of the middle anchor in one interpolation space: the error at every DoS of
/// the sweep, the mean over the non-anchor ones, and the best choice.
fn space_study(sweep: &Sweep<'_>, space: Space) -> Result<SpaceStudy> {
    let Sweep {
        dos,
        tables,
        reference,
        names,
        metas,
        independent,
    } = *sweep;
    let n = tables.len();
    let mut nrmse = BTreeMap::new();
    let mut means = Vec::new();
    for m in 1..n - 1 {
        let idx = [0, m, n - 1];
        let a_names: Vec<String> = idx.iter().map(|&i| names[i].clone()).collect();
        let a_metas: Vec<&TableMeta> = idx.iter().map(|&i| metas[i]).collect();
        let set = AnchorSet::new(&a_names, &a_metas)?;
        let mut errs = Vec::with_capacity(n);
        for (j, &x) in dos.iter().enumerate() {
            let w = set.weights(x, space, false)?;
            let meta = interpolated_meta(metas[idx[w.lo]], x, space, &[]);
            let t = blend_tables(&tables[idx[w.lo]], &tables[idx[w.hi]], &w, space, meta)?;
            errs.push(if idx.contains(&j) && !independent {
                0.0
            } else {
                table_nrmse(&reference[j], &t)?
            });
        }
        let inner: Vec<f64> = (0..n)
            .filter(|j| !idx.contains(j))
            .map(|j| errs[j])
            .collect();
        let mean = inner.iter().sum::<f64>() / inner.len().max(1) as f64;
        means.push((dos[m], mean));
        nrmse.insert(format!("{}", dos[m]), errs);
    }
    let &(best, best_mean) = means
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one middle anchor");
    Ok(SpaceStudy {
        space,
        nrmse,
        mean_nrmse_by_middle_anchor: means,
        best_middle_anchor: best,
        best_mean_nrmse: best_mean,
    })
}

/// The recolourable record's error at every DoS of the sweep (`best_set` are the anchors
/// whose DoS the non-anchor mean leaves out).
fn recolour_study(
    sweep: &Sweep<'_>,
    r: &Recolourable,
    best_set: &[usize],
) -> Result<RecolourStudy> {
    let Sweep {
        dos,
        tables,
        reference,
        metas,
        ..
    } = *sweep;
    let n = tables.len();
    if r.grid() != tables[0].grid() {
        return Err(Error::input(format!(
            "the recolourable record is on a {} degree grid, the sweep on {}",
            r.grid().res_deg(),
            tables[0].grid().res_deg()
        )));
    }
    let fiber = crate::dos::fiber_of(metas[0]);
    if fiber.as_ref() != Some(&r.meta().fiber) {
        return Err(Error::input(
            "the recolourable record was simulated for another fiber than the sweep's",
        ));
    }
    let eps = crate::dos::epsilon_of(metas[0]);
    let mut errs = Vec::with_capacity(n);
    for (j, &x) in dos.iter().enumerate() {
        errs.push(table_nrmse(&reference[j], &r.at_dos(x, eps)?)?);
    }
    let non: Vec<f64> = (0..n)
        .filter(|j| !best_set.contains(j))
        .map(|j| errs[j])
        .collect();
    Ok(RecolourStudy {
        mean_nrmse: errs.iter().sum::<f64>() / n as f64,
        mean_nrmse_non_anchor: non.iter().sum::<f64>() / non.len().max(1) as f64,
        nrmse: errs,
        floats_per_cell: r.floats_per_cell(),
        samples: r.meta().record.samples_per_cell,
        split_half_nrmse: r.meta().simulation["split_half_nrmse"].as_f64(),
    })
}

/// How a family of anchor mixtures ([`crate::family::DosFamily`]) does at every DoS of a
/// sweep, against fresh fits of the brute-force tables.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct FamilyStudy {
    /// The family's anchor DoS.
    pub anchors: Vec<f64>,
    /// Components per node of each anchor model.
    pub components: usize,
    /// nrmse of the family's BCSDF at each DoS against the brute-force table.
    pub nrmse: Vec<f64>,
    /// nrmse of a fresh fit (same options) of each brute-force table against that table, if
    /// asked for.
    pub fresh_fit_nrmse: Option<Vec<f64>>,
    /// Seconds of the fresh fits, summed.
    pub fresh_fit_seconds: Option<f64>,
    /// Bytes the family's models hold in memory.
    pub memory_bytes: usize,
}

/// The family's error at each DoS of `tables` (ascending `dos`), and with `fresh` the error of
/// a fresh fit of each table with those options (nrmse of a model is measured at cell centres,
/// `filum_core::compare`).
pub fn family_study(
    dos: &[f64],
    tables: &[Table],
    family: &crate::family::DosFamily,
    fresh: Option<&filum_compress::fit::FitOptions>,
) -> Result<FamilyStudy> {
    let (lo, hi) = family.range();
    let mut nrmse = Vec::with_capacity(dos.len());
    for (t, &x) in tables.iter().zip(dos) {
        if x < lo || x > hi {
            return Err(Error::input(format!(
                "DoS {x} of the sweep is outside the family's anchors {lo}..{hi}"
            )));
        }
        nrmse.push(filum_core::compare::compare(t, &family.at(x)?, 10.0).nrmse);
    }
    let (fresh_fit_nrmse, fresh_fit_seconds) = match fresh {
        None => (None, None),
        Some(opts) => {
            let mut e = Vec::with_capacity(tables.len());
            let mut secs = 0.0;
            for t in tables {
                let (m, r) = filum_compress::fit::fit_table(t, opts, &|_| {})?;
                secs += r.seconds;
                e.push(filum_core::compare::compare(t, &m, 10.0).nrmse);
            }
            (Some(e), Some(secs))
        }
    };
    Ok(FamilyStudy {
        anchors: family.anchors().to_vec(),
        components: family.models()[0].meta().components,
        nrmse,
        fresh_fit_nrmse,
        fresh_fit_seconds,
        memory_bytes: family.memory_bytes(),
    })
}
