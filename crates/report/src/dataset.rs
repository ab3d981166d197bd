//! The study of a set of reference tables (`filum dataset study`): per fiber and DoS, the SH
//! levels its table needs, and mixtures of growing size measured against the table they were
//! fitted to and against an independent table of the same fiber (another seed).
//!
//! The second figure is the honest one. A mixture fitted to a noisy table approaches the noise
//! as well as the fiber; against an independent table its error cannot fall below that table's
//! own noise. Two independent tables differ by `tables_nrmse`, about the split-half noise
//! (`sqrt(2)` times one table's own noise `e`, docs/conventions.md), so `e^2 ~ tables_nrmse^2 /
//! 2`; the model's error against the noiseless table is then estimated, since its misfit and the
//! independent table's noise are uncorrelated, as `sqrt(nrmse_independent^2 - e^2)`. Where the
//! own and independent curves part, more components fit noise, not the fiber.

use crate::figures;
use filum_analyse::analyse_table;
use filum_compress::{fit_table, FitOptions};
use filum_core::{compare, file, Interp, Result, SamplerKind, TabulatedBcsdf};
use filum_simulate::dataset::{open_manifest, verify, DatasetEntry, DatasetManifest};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One mixture size on one table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitFigures {
    /// Components per node.
    pub components: usize,
    /// Bytes of the model file.
    pub bytes: usize,
    /// nrmse against the table it was fitted to.
    pub nrmse_own: f64,
    /// nrmse against the independent table (another seed), if the dataset has one.
    pub nrmse_independent: Option<f64>,
    /// The error against the noiseless table this implies (module doc), if there is one.
    pub nrmse_noiseless_estimate: Option<f64>,
    /// Seconds of the fit.
    pub seconds: f64,
}

/// One fiber at one DoS.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiberStudy {
    /// The fiber's name.
    pub fiber: String,
    /// Depth of shade, % owf.
    pub dos: f64,
    /// The table studied (the lowest seed's).
    pub table: String,
    /// Its split-half noise.
    pub split_half_nrmse: f64,
    /// The independent table (the next seed's), if any.
    pub independent: Option<String>,
    /// nrmse between the two tables: the floor of any error measured against the second.
    pub tables_nrmse: Option<f64>,
    /// Highest SH level analysed (limited by the grid).
    pub max_level: usize,
    /// Fewest SH levels reaching nrmse 0.1 (`None`: not within `max_level`).
    pub sh_levels_for_0_1: Option<usize>,
    /// Fewest SH levels reaching nrmse 0.05.
    pub sh_levels_for_0_05: Option<usize>,
    /// nrmse of the SH truncation at each level 1..=max_level.
    pub sh_nrmse: Vec<f64>,
    /// The mixtures.
    pub fits: Vec<FitFigures>,
}

/// What `filum dataset study` measures.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOptions {
    /// Mixture sizes, components per node.
    pub components: Vec<usize>,
    /// SH levels of each spectrum (`None`: `min(180 / res, 30)`; at most the grid's
    /// `180 / res`).
    pub max_level: Option<usize>,
    /// Spacing of the mixtures' incoming nodes, degrees (`None`: the tables' own cells). A
    /// mixture is fitted at every node and blended between nodes, so a coarser spacing fits
    /// fewer slices (a 2-degree table of a fiber without circular symmetry has 16,200 incoming
    /// cells) and its errors include the blending's.
    pub incoming_res: Option<f64>,
    /// Study only these fibers (empty: every fiber of the dataset).
    pub fibers: Vec<String>,
    /// Study only these DoS (empty: every DoS of the dataset).
    pub dos: Vec<f64>,
    /// Keep each fitted mixture in this folder (`STEM_kK.gmm`, its fit's seconds in
    /// `STEM_kK.json`), and read one already there that was fitted to the same table with the
    /// same options instead of fitting it again, so that an interrupted study resumes where it
    /// stopped (a 2-degree fiber's fits take most of an hour).
    pub models: Option<PathBuf>,
}

/// The report of `filum dataset study`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetStudy {
    /// The dataset's folder (the first, when several were studied as one).
    pub dir: PathBuf,
    /// The other folders studied with it (made apart, on a cluster's nodes).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub more_dirs: Vec<PathBuf>,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Spacing of the mixtures' incoming nodes, degrees (absent: the tables' cells).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incoming_res_deg: Option<f64>,
    /// The target noise of its tables.
    pub target_noise: f64,
    /// Per fiber and DoS.
    pub fibers: Vec<FiberStudy>,
    /// The plots written: SH error against levels, mixture error against bytes.
    pub plots: Vec<PathBuf>,
}

/// Studies the dataset in `dirs` ([`StudyOptions`]: the mixtures' sizes and node spacing, the
/// SH levels), writing the two plots into `plots` (a folder) if given; `log` is told of each
/// step. Several folders are studied as one dataset (tables made apart, on a cluster's nodes:
/// the two seeds of a fiber may lie in different folders) when their settings agree and no
/// table is in two of them. `opts.fibers` and `opts.dos` pick the groups to study (a fiber's
/// study takes most of an hour at 2 degrees), and only their tables are read. The files
/// studied are checked against their manifests' sha256 first, and the options against the
/// first table before any work.
pub fn study(
    dirs: &[PathBuf],
    opts: &StudyOptions,
    plots: Option<&Path>,
    log: &dyn Fn(&str),
) -> Result<DatasetStudy> {
    let sets = open_datasets(dirs, opts)?;
    let (first_dir, m) = &sets[0];
    // (fiber, dos) groups in manifest order, seeds ascending.
    let mut groups: Vec<Vec<(&Path, &DatasetEntry)>> = Vec::new();
    for (dir, e) in sets
        .iter()
        .flat_map(|(d, m)| m.tables.iter().map(move |e| (d.as_path(), e)))
    {
        match groups
            .iter_mut()
            .find(|g| g[0].1.fiber == e.fiber && g[0].1.dos == e.dos)
        {
            Some(g) => g.push((dir, e)),
            None => groups.push(vec![(dir, e)]),
        }
    }
    if groups.is_empty() && !(opts.fibers.is_empty() && opts.dos.is_empty()) {
        return Err(filum_core::Error::input(format!(
            "`fibers` and `dos`: no table of the dataset is of fiber {} at DoS {}",
            opts.fibers.join(" or "),
            opts.dos
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(" or ")
        )));
    }
    if let Some(&(dir, e)) = groups.first().map(|g| &g[0]) {
        let table = file::open_table_checked(&dir.join(&e.file))?;
        for &k in &opts.components {
            fit_options(opts, k).check(&table)?;
        }
        if let Some(l) = opts.max_level {
            filum_analyse::ShProjector::check_levels(table.grid(), l)?;
        }
    }
    let mut fibers = Vec::new();
    for g in &mut groups {
        g.sort_by_key(|(_, e)| e.seed);
        fibers.push(study_fiber(g, opts, log)?);
    }
    let mut written = Vec::new();
    if let Some(p) = plots {
        written = plot(p, &fibers)?;
    }
    Ok(DatasetStudy {
        dir: first_dir.clone(),
        more_dirs: sets[1..].iter().map(|(d, _)| d.clone()).collect(),
        res_deg: m.res_deg,
        incoming_res_deg: opts.incoming_res,
        target_noise: m.target_noise,
        fibers,
        plots: written,
    })
}

/// The manifests of `dirs`, each checked against the first's settings and for tables that
/// another folder also holds, then narrowed to the tables `opts` picks, whose files are
/// checked (size and sha256).
fn open_datasets(dirs: &[PathBuf], opts: &StudyOptions) -> Result<Vec<(PathBuf, DatasetManifest)>> {
    if dirs.is_empty() {
        return Err(filum_core::Error::input(
            "dirs: name at least one dataset folder",
        ));
    }
    let mut sets: Vec<(PathBuf, DatasetManifest)> = Vec::new();
    // Every (fiber, DoS) of the manifests, to name them when a pick matches none.
    let mut all: Vec<(String, f64)> = Vec::new();
    for dir in dirs {
        let mut m = open_manifest(dir)?;
        let path = dir.join(filum_simulate::dataset::MANIFEST);
        if let Some((first, f)) = sets.first() {
            if !f.agrees_with(&m) {
                return Err(filum_core::Error::bad_file(
                    &path,
                    format!(
                        "made with other settings (res, target noise, symmetry or fibers) than \
                         {}: only tables made alike are studied together",
                        first.display()
                    ),
                ));
            }
        }
        for e in &m.tables {
            if let Some((other, _)) = sets.iter().find(|(_, o)| {
                o.tables
                    .iter()
                    .any(|x| x.fiber == e.fiber && x.dos == e.dos && x.seed == e.seed)
            }) {
                return Err(filum_core::Error::bad_file(
                    &path,
                    format!(
                        "{} is also in {}: name each table's folder once",
                        e.file,
                        other.display()
                    ),
                ));
            }
        }
        all.extend(m.tables.iter().map(|e| (e.fiber.clone(), e.dos)));
        m.tables.retain(|e| picked(opts, e));
        let bad = verify(dir, &m)?;
        if let Some(b) = bad.first() {
            return Err(filum_core::Error::bad_file(
                &path,
                format!(
                    "{b} ({} of {} files studied); make them again with `filum dataset make`",
                    bad.len(),
                    m.tables.len()
                ),
            ));
        }
        sets.push((dir.clone(), m));
    }
    check_picks(opts, &all)?;
    Ok(sets)
}

/// Whether `e` is among the groups `opts` picks.
fn picked(opts: &StudyOptions, e: &DatasetEntry) -> bool {
    (opts.fibers.is_empty() || opts.fibers.contains(&e.fiber))
        && (opts.dos.is_empty() || opts.dos.contains(&e.dos))
}

/// Refuses a picked fiber or DoS that none of the manifests' tables has, naming those it has.
fn check_picks(opts: &StudyOptions, all: &[(String, f64)]) -> Result<()> {
    let mut fibers: Vec<&str> = Vec::new();
    let mut dos: Vec<String> = Vec::new();
    for (f, d) in all {
        if !fibers.contains(&f.as_str()) {
            fibers.push(f);
        }
        if !dos.contains(&d.to_string()) {
            dos.push(d.to_string());
        }
    }
    if let Some(f) = opts.fibers.iter().find(|f| !fibers.contains(&f.as_str())) {
        return Err(filum_core::Error::input(format!(
            "fibers = {f}: no table of the dataset is of this fiber (it has {})",
            fibers.join(", ")
        )));
    }
    if let Some(d) = opts.dos.iter().find(|d| !dos.contains(&d.to_string())) {
        return Err(filum_core::Error::input(format!(
            "dos = {d}: no table of the dataset is at this DoS (it has {})",
            dos.join(", ")
        )));
    }
    Ok(())
}

/// The fit of `k` components per node with the study's node spacing.
fn fit_options(opts: &StudyOptions, k: usize) -> FitOptions {
    FitOptions {
        incoming_res: opts.incoming_res,
        ..FitOptions::with_components(k)
    }
}

fn study_fiber(
    g: &[(&Path, &DatasetEntry)],
    opts: &StudyOptions,
    log: &dyn Fn(&str),
) -> Result<FiberStudy> {
    let ((dir, e), other) = (g[0], g.get(1).copied());
    let table = file::open_table_checked(&dir.join(&e.file))?;
    let independent = other
        .map(|(d, o)| file::open_table_checked(&d.join(&o.file)))
        .transpose()?;
    let max_level = opts
        .max_level
        .unwrap_or_else(|| filum_analyse::default_levels(table.grid()));
    log(&format!("{}: SH spectrum to level {max_level}", e.file));
    let sh = analyse_table(&table, max_level, &|_| {})?;
    // The second table as a BCSDF read at cell centres (nearest: its own cell values); the
    // file is memory-mapped, so opening it twice costs no copy.
    let tables_nrmse = match other {
        Some((d, o)) => {
            let t = file::open_table(&d.join(&o.file))?;
            let b = TabulatedBcsdf::new(t, SamplerKind::Cdf, Interp::Nearest)?;
            Some(compare::compare(&table, &b, 10.0).nrmse)
        }
        None => None,
    };
    let mut fits = Vec::new();
    for &k in &opts.components {
        let fo = fit_options(opts, k);
        let (model, seconds) = match kept_fit(opts.models.as_deref(), &e.file, &table, &fo) {
            Some(kept) => {
                log(&format!(
                    "{}: mixture of {k} components per node, kept",
                    e.file
                ));
                kept
            }
            None => {
                log(&format!("{}: mixture of {k} components per node", e.file));
                let (model, r) = fit_table(&table, &fo, &|_| {})?;
                if let Some(dir) = &opts.models {
                    keep_fit(dir, &e.file, k, &model, r.seconds)?;
                }
                (model, r.seconds)
            }
        };
        let nrmse_independent = independent
            .as_ref()
            .map(|t| compare::compare(t, &model, 10.0).nrmse);
        fits.push(FitFigures {
            components: k,
            bytes: filum_compress::file::to_bytes(&model).len(),
            nrmse_own: compare::compare(&table, &model, 10.0).nrmse,
            nrmse_independent,
            nrmse_noiseless_estimate: nrmse_independent
                .zip(tables_nrmse)
                .map(|(m, t)| (m * m - t * t / 2.0).max(0.0).sqrt()),
            seconds,
        });
    }
    let level = |k: &str| sh.levels_for_nrmse.get(k).copied().flatten();
    Ok(FiberStudy {
        fiber: e.fiber.clone(),
        dos: e.dos,
        table: e.file.clone(),
        split_half_nrmse: e.split_half_nrmse,
        independent: other.map(|(_, o)| o.file.clone()),
        tables_nrmse,
        max_level,
        sh_levels_for_0_1: level("0.1"),
        sh_levels_for_0_05: level("0.05"),
        sh_nrmse: sh.nrmse.clone(),
        fits,
    })
}

/// Where a study keeps the mixture of `k` components fitted to `table_file`: `STEM_kK.gmm`,
/// with its fit's seconds beside it in `STEM_kK.json` (a model file leaves them out, so that a
/// fit is reproducible byte for byte).
fn kept_paths(dir: &Path, table_file: &str, k: usize) -> (PathBuf, PathBuf) {
    let stem = Path::new(table_file)
        .file_stem()
        .map_or(table_file.into(), |s| s.to_string_lossy());
    (
        dir.join(format!("{stem}_k{k}.gmm")),
        dir.join(format!("{stem}_k{k}.json")),
    )
}

/// A mixture kept in `dir` by an earlier study, with its fit's seconds, if it was fitted to a
/// table with `table`'s metadata and with the options `fo` (fits are deterministic, so it is
/// the mixture this study would fit); `None` (fit it) for anything else, a damaged file
/// included.
fn kept_fit(
    dir: Option<&Path>,
    table_file: &str,
    table: &filum_core::Table,
    fo: &FitOptions,
) -> Option<(filum_compress::GmmModel, f64)> {
    let (model, report) = kept_paths(dir?, table_file, fo.components);
    let m = filum_compress::file::read_model(&model).ok()?;
    let same = m.meta().source == serde_json::to_value(table.meta()).ok()?
        && m.meta().fit.get("options")? == &serde_json::to_value(fo).ok()?
        && m.meta().filum_version == env!("CARGO_PKG_VERSION");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(report).ok()?).ok()?;
    same.then_some((m, r.get("seconds")?.as_f64()?))
}

fn keep_fit(
    dir: &Path,
    table_file: &str,
    k: usize,
    model: &filum_compress::GmmModel,
    seconds: f64,
) -> Result<()> {
    let (m, r) = kept_paths(dir, table_file, k);
    filum_compress::file::write_model(&m, model)?;
    let json = serde_json::json!({ "model": m.file_name().map(|s| s.to_string_lossy()), "seconds": seconds });
    file::atomic_write(&r, |w| {
        use std::io::Write;
        w.write_all(json.to_string().as_bytes())
    })
}

/// The SH curves of every fiber and DoS, and each one's mixture error against bytes (against
/// its own table and against the independent one).
fn plot(dir: &Path, fibers: &[FiberStudy]) -> Result<Vec<PathBuf>> {
    let name = |f: &FiberStudy| format!("{} DoS {}", f.fiber, f.dos);
    let series: Vec<crate::plot::Series> = fibers
        .iter()
        .map(|f| crate::plot::Series {
            name: name(f),
            points: f
                .sh_nrmse
                .iter()
                .enumerate()
                .map(|(l, &e)| ((l + 1) as f64, e))
                .collect(),
        })
        .collect();
    let sh = dir.join("dataset_sh_levels.png");
    crate::plot::log_curves(
        &sh,
        "SH truncation error of the reference tables",
        "SH levels L (L^2 coefficients)",
        "nrmse",
        &series,
        &[0.1, 0.05],
        false,
    )?;
    let mut curves = Vec::new();
    for f in fibers {
        let pts = |own: bool| -> Vec<(f64, f64)> {
            f.fits
                .iter()
                .filter_map(|x| {
                    let e = if own {
                        Some(x.nrmse_own)
                    } else {
                        x.nrmse_independent
                    };
                    e.map(|e| (x.bytes as f64, e))
                })
                .collect()
        };
        curves.push(figures::Curve {
            name: format!("{}: own table", name(f)),
            points: pts(true),
        });
        if f.independent.is_some() {
            curves.push(figures::Curve {
                name: format!("{}: independent table", name(f)),
                points: pts(false),
            });
        }
    }
    let fits = dir.join("dataset_mixtures.png");
    figures::rate_distortion(&fits, &curves)?;
    Ok(vec![sh, fits])
}
