//! The recolouring stage's whole jobs, files in and files out, each with its typed report:
//! a recolourable record simulated ([`RecordJob`], `filum simulate --recolourable`), and the
//! `filum dos` subcommands: a sweep ([`SweepJob`]), an interpolation between anchor files
//! ([`interpolate_files`]), the Figure 3 study of a sweep folder ([`StudyJob`]), a record
//! recoloured ([`recolour_file`]) and a family fitted ([`FamilyJob`]).
//!
//! Errors name the parameter they are about (`output = ...`, `samples = ...`), as everywhere
//! in filum's libraries; a front end retells them with its own names.

use crate::dos::{dos_values, Spacing};
use crate::family::DosFamily;
use crate::interpolate::{interpolate_models, interpolate_tables, Space};
use crate::recolourable::{self, Recolourable, Settings};
use crate::{study, sweep};
use filum_compress::fit::FitOptions;
use filum_core::{check, file, output, Error, Grid, Result};
use filum_simulate::cross_section::CrossSection;

use filum_simulate::goniometer::{Record, SimulationReport};
use filum_simulate::job::{run_bytes, Cells, Hooks, TraceSpec, Traced, Tracing};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// A simulation of a recolourable record of the clear fiber (or of a shard of one).
#[derive(Debug, Clone)]
pub struct RecordJob {
    /// The fiber (its absorption is set to 0 in the record), grid, paths and cells, and how
    /// they are traced, as for a table.
    pub trace: TraceSpec,
    /// Length bins of the record.
    pub length_bins: usize,
    /// The file written.
    pub output: PathBuf,
}

/// What a simulation of a recolourable record (or a shard of one) did.
#[derive(Debug, Serialize, Deserialize)]
pub struct RecordRun {
    /// The file written.
    pub output: PathBuf,
    /// `recolourable` or `recolourable shard`.
    pub kind: String,
    /// The fiber's name.
    pub fiber: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell.
    pub samples: u64,
    /// The seed, the cells and how they were traced.
    #[serde(flatten)]
    pub traced: Traced,
    /// Length bins.
    pub length_bins: usize,
    /// Interior bin edges, um.
    pub length_edges_um: Vec<f64>,
    /// Floats stored per cell pair.
    pub floats_per_cell: usize,
    /// Threads.
    pub threads: usize,
    /// The simulation's figures (of the clear fiber).
    #[serde(flatten)]
    pub simulation: SimulationReport,
    /// Bytes written.
    pub bytes: u64,
}

impl RecordJob {
    /// Every check that needs no tracing; returns the grid and the cells.
    pub fn check(&self) -> Result<(Grid, Range<usize>)> {
        output::check_file("output", &self.output)?;
        let (grid, cells) = self.trace.check()?;
        if self.length_bins == 0 || self.length_bins > 64 {
            return Err(Error::input(format!(
                "length_bins = {}: need 1 to 64 bins",
                self.length_bins
            )));
        }
        Ok((grid, cells))
    }

    /// The settings of the run over `cells` (the estimator and reciprocity resolved as for a
    /// table, [`exits`]), with the clear fiber's cross-section and optics.
    fn settings(
        &self,
        grid: Grid,
        cells: &Range<usize>,
    ) -> Result<(Settings, CrossSection, filum_simulate::transport::Optics)> {
        let (cs, optics) = self.trace.fiber.build(0.0)?;
        let (estimator, reciprocal) = self.trace.exits(&cs, &optics, grid, cells);
        let s = Settings {
            tracing: Tracing {
                grid,
                samples: self.trace.samples,
                seed: self.trace.seed,
                symmetry: self.trace.symmetry,
                estimator,
                reciprocal,
                sampler: self.trace.sampler,
            },
            bins: self.length_bins,
        };
        Ok((s, cs, optics))
    }

    /// Memory the run holds ([`run_bytes`] with the record's channels).
    pub fn memory_bytes(&self) -> Result<u128> {
        let (grid, cells) = self.trace.check()?;
        let (s, cs, optics) = self.settings(grid, &cells)?;
        let edges = recolourable::default_edges(cs.reference_diameter(), s.bins);
        Ok(run_bytes(
            &s.tracing.setup(&cs, &optics, Record::LengthBins(&edges)),
            &cells,
        ))
    }

    /// Traces and writes the record (or its shard); returns the figures.
    pub fn run(&self, hooks: Hooks) -> Result<RecordRun> {
        let (grid, cells) = self.check()?;
        let (s, cs, optics) = self.settings(grid, &cells)?;
        let edges = recolourable::default_edges(cs.reference_diameter(), s.bins);
        let probe = s.tracing.setup(&cs, &optics, Record::LengthBins(&edges));
        output::check_memory(
            run_bytes(&probe, &cells),
            &format!(
                "a {} degree recolourable record of {} incoming cells",
                self.trace.res_deg,
                cells.len()
            ),
            "use a coarser `res`, fewer `length_bins`, or split the work into shards (`shard`)",
        )?;
        let traced = probe.traced_cells(cells.clone());
        (hooks.start)(&self.trace.fiber.name, traced as u64 * self.trace.samples);
        let samples = self.trace.samples;
        let part = recolourable::simulate_part(
            &self.trace.fiber,
            &s,
            cells.clone(),
            &|n| (hooks.paths)(n as u64 * samples),
            hooks.cancel,
        )?;
        let (edges, floats) = (part.length_edges_um().to_vec(), part.floats_per_cell());
        let whole = part.is_whole();
        let report = if whole {
            let (rec, report) = part.into_record()?;
            rec.write(&self.output)?;
            report
        } else {
            part.write_shard(&self.output)?;
            part.report()
        };
        Ok(RecordRun {
            output: self.output.clone(),
            kind: if whole {
                "recolourable"
            } else {
                "recolourable shard"
            }
            .into(),
            fiber: self.trace.fiber.name.clone(),
            res_deg: grid.res_deg(),
            samples: self.trace.samples,
            traced: Traced::of(&probe, cells.clone()),
            length_bins: self.length_bins,
            length_edges_um: edges,
            floats_per_cell: floats,
            threads: rayon::current_num_threads(),
            simulation: report,
            bytes: output::file_bytes(&self.output)?,
        })
    }
}

/// A sweep: brute-force tables of one fiber over a range of DoS, into a folder.
#[derive(Debug, Clone)]
pub struct SweepJob {
    /// The fiber (it must have a dye), grid, paths and seed (the same for every DoS: a
    /// correlated sweep) and how each table is traced; a sweep traces whole tables, so its
    /// `cells` must be [`Cells::All`].
    pub trace: TraceSpec,
    /// DoS range, both ends included, % owf.
    pub dos_range: (f64, f64),
    /// Number of DoS values.
    pub count: usize,
    /// Their spacing.
    pub spacing: Spacing,
    /// The folder written.
    pub output: PathBuf,
}

/// The report of a sweep: the folder's manifest, where it is, and the simulations' time and
/// noise.
#[derive(Debug, Serialize, Deserialize)]
pub struct SweepReport {
    /// The sweep's folder.
    pub output: PathBuf,
    /// Seconds of all simulations.
    pub seconds: f64,
    /// Each table's split-half noise.
    pub split_half_nrmse: Vec<f64>,
    /// What the folder's `manifest.json` holds.
    #[serde(flatten)]
    pub manifest: sweep::Manifest,
}

impl SweepJob {
    /// Every check that needs no tracing; returns the DoS values and the settings.
    pub fn check(&self) -> Result<(Vec<f64>, sweep::Settings)> {
        let t = &self.trace;
        if t.fiber.dye.is_none() {
            return Err(Error::input(format!(
                "fiber = {}: has no [dye] section; a DoS sweep doses the fiber's dye",
                t.fiber.name
            )));
        }
        if t.cells != Cells::All {
            return Err(Error::input(
                "cells: a DoS sweep traces whole tables; give every incoming cell",
            ));
        }
        let (a, b) = self.dos_range;
        let dos = dos_values(a, b, self.count, self.spacing)?;
        let (g, cells) = t.check()?;
        output::check_new_folder("output", &self.output, sweep::MANIFEST, "a sweep")?;
        let (cs, optics) = t.fiber.build(dos[0])?;
        let (estimator, reciprocal) = t.exits(&cs, &optics, g, &cells);
        let settings = sweep::Settings {
            grid: g,
            samples: t.samples,
            seed: t.seed,
            symmetry: t.symmetry,
            estimator,
            reciprocal,
            sampler: t.sampler,
        };
        Ok((dos, settings))
    }

    /// Memory one table's simulation holds (the tables are simulated one after the other).
    pub fn memory_bytes(&self) -> Result<u128> {
        let (dos, s) = self.check()?;
        self.table_bytes(&dos, &s)
    }

    /// [`Self::memory_bytes`] for checked DoS values and settings.
    fn table_bytes(&self, dos: &[f64], s: &sweep::Settings) -> Result<u128> {
        let (cs, optics) = self.trace.fiber.build(dos[0])?;
        Ok(run_bytes(
            &sweep::setup(s, &cs, &optics),
            &(0..s.grid.cells()),
        ))
    }

    /// Paths the whole sweep traces (for a progress bar).
    pub fn paths(&self) -> Result<u64> {
        let (dos, settings) = self.check()?;
        sweep::paths(&self.trace.fiber, dos.len(), &settings)
    }

    /// Simulates and writes every table, then the manifest.
    pub fn run(
        &self,
        progress: &(dyn Fn(u64) + Sync),
        cancel: Option<&AtomicBool>,
    ) -> Result<SweepReport> {
        let (dos, settings) = self.check()?;
        output::check_memory(
            self.table_bytes(&dos, &settings)?,
            &format!("a {} degree simulation", self.trace.res_deg),
            "use a coarser `res`",
        )?;
        let m = sweep::run(
            &self.trace.fiber,
            &dos,
            self.spacing,
            &settings,
            &self.output,
            progress,
            cancel,
        )?;
        Ok(SweepReport {
            output: self.output.clone(),
            seconds: m.reports.iter().map(|r| r.seconds).sum(),
            split_half_nrmse: m.reports.iter().map(|r| r.split_half_nrmse).collect(),
            manifest: m,
        })
    }
}

/// The report of an interpolation between anchor files.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterpolateReport {
    /// `table` or `model`.
    pub kind: String,
    /// Components of a model (none for a table).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<usize>,
    /// The file written.
    pub output: PathBuf,
    /// Its DoS.
    pub dos: f64,
    /// The interpolation space.
    pub space: Space,
    /// The anchors.
    pub anchors: Vec<String>,
    /// Bytes written.
    pub bytes: u64,
}

/// Interpolates anchor tables (or anchor models, all of one kind) of one fiber to `dos` in
/// `space` and writes the result to `output`.
pub fn interpolate_files(
    anchors: &[PathBuf],
    dos: f64,
    space: Space,
    extrapolate: bool,
    output: &Path,
) -> Result<InterpolateReport> {
    let inputs: Vec<&Path> = anchors.iter().map(|p| p.as_path()).collect();
    output::refuse_clobber(&inputs, &[("output", output)])?;
    output::check_file("output", output)?;
    let names: Vec<String> = anchors.iter().map(|p| p.display().to_string()).collect();
    let kinds = anchors
        .iter()
        .map(|p| file::detect(p))
        .collect::<Result<Vec<_>>>()?;
    let (kind, components) = if kinds.iter().all(|k| *k == file::FileKind::GmmModel) {
        let models = anchors
            .iter()
            .map(|p| filum_compress::file::read_model(p))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = models.iter().collect();
        let m = interpolate_models(&names, &refs, dos, space, extrapolate)?;
        filum_compress::file::write_model(output, &m)?;
        ("model", Some(m.meta().components))
    } else if kinds.iter().all(|k| *k == file::FileKind::Table) {
        let tables = anchors
            .iter()
            .map(|p| file::open_table_checked(p))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = tables.iter().collect();
        let t = interpolate_tables(&names, &refs, dos, space, extrapolate)?;
        file::write_table(output, &t)?;
        ("table", None)
    } else {
        let (i, k) = kinds
            .iter()
            .enumerate()
            .find(|(_, k)| **k != file::FileKind::Table && **k != file::FileKind::GmmModel)
            .map_or((0, kinds[0]), |(i, k)| (i, *k));
        return Err(Error::input(format!(
            "{}: {}; the anchors must be all tables or all models",
            names[i],
            match k {
                file::FileKind::Table | file::FileKind::GmmModel => "tables and models mixed",
                file::FileKind::Recolourable =>
                    "a recolourable record: use `filum dos recolour` for it",
                _ => "neither a filum table nor a filum model",
            }
        )));
    };
    Ok(InterpolateReport {
        kind: kind.into(),
        components,
        output: output.to_path_buf(),
        dos,
        space,
        anchors: names,
        bytes: output::file_bytes(output)?,
    })
}

/// The Figure 3 study of a sweep's folder, optionally against an independent sweep, with a
/// recolourable record and a family of mixtures measured beside the interpolation.
#[derive(Debug, Clone, Default)]
pub struct StudyJob {
    /// The sweep's folder.
    pub dir: PathBuf,
    /// A recolourable record of the same fiber and grid.
    pub recolourable: Option<PathBuf>,
    /// An independent sweep (same fiber and DoS, another seed) to measure against.
    pub reference: Option<PathBuf>,
    /// A family of mixtures to measure at every DoS.
    pub family: Option<PathBuf>,
    /// With a family: also fit each brute-force table afresh with the family's options.
    pub fresh_fits: bool,
}

/// The report of a study: the study in the `dos` space at the top level (the paper's figure),
/// every space under `spaces`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyReport {
    /// The sweep's folder.
    pub dir: PathBuf,
    /// The fiber's name.
    pub fiber: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell of the sweep.
    pub samples: u64,
    /// DoS of the sweep.
    pub dos: Vec<f64>,
    /// Middle anchor -> nrmse at every DoS (space `dos`).
    pub nrmse: BTreeMap<String, Vec<f64>>,
    /// (middle anchor, mean nrmse over the non-anchor DoS) (space `dos`).
    pub mean_nrmse_by_middle_anchor: Vec<(f64, f64)>,
    /// The best middle anchor (space `dos`).
    pub best_middle_anchor: f64,
    /// Its mean nrmse.
    pub best_mean_nrmse: f64,
    /// The brute-force tables' own noise.
    pub noise_nrmse: Vec<f64>,
    /// Whether errors are against an independent sweep.
    pub independent_reference: bool,
    /// That sweep.
    pub reference: Option<PathBuf>,
    /// Floats per cell three RGB anchors store.
    pub anchor_floats_per_cell: usize,
    /// Bytes of three anchors' values.
    pub anchor_bytes: usize,
    /// The study in each space, by name.
    pub spaces: BTreeMap<String, study::SpaceStudy>,
    /// The recolourable record's figures.
    pub recolourable: Option<study::RecolourStudy>,
    /// Its file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recolourable_file: Option<PathBuf>,
    /// Its bytes on disk.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recolourable_bytes: Option<u64>,
    /// The family's figures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<study::FamilyStudy>,
    /// The plots written (by the caller: plotting is the report stage's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plots: Option<Vec<PathBuf>>,
}

/// Opens `path` as a recolourable record, refusing any other kind of file.
fn open_record(path: &Path) -> Result<Recolourable> {
    match file::detect(path)? {
        file::FileKind::Recolourable => Recolourable::open(path),
        file::FileKind::Table => Err(Error::bad_file(
            path,
            "a table, not a recolourable record: make one with `filum simulate \
             --recolourable`, or interpolate tables with `filum dos interpolate`",
        )),
        _ => Err(Error::bad_file(
            path,
            "not a recolourable record (`filum simulate --recolourable` writes one)",
        )),
    }
}

impl StudyJob {
    /// Opens the sweeps, the record and the family and measures them. Returns the report and
    /// the study itself (for plots).
    pub fn run(&self) -> Result<(StudyReport, study::Study)> {
        let (m, tables) = sweep::open(&self.dir)?;
        let rec = self.recolourable.as_deref().map(open_record).transpose()?;
        let reference = self.reference.as_deref().map(sweep::open).transpose()?;
        if let (Some((rm, _)), Some(rp)) = (&reference, &self.reference) {
            if rm.dos != m.dos || rm.res_deg != m.res_deg {
                return Err(Error::input(format!(
                    "reference = {}: its DoS values or grid differ from the sweep's",
                    rp.display()
                )));
            }
            if rm.seed == m.seed {
                return Err(Error::input(format!(
                    "reference = {}: made with the sweep's own seed {}; an independent \
                     reference needs another seed",
                    rp.display(),
                    m.seed
                )));
            }
        }
        let split: Vec<f64> = reference
            .as_ref()
            .map_or(&m, |(rm, _)| rm)
            .reports
            .iter()
            .map(|r| r.split_half_nrmse)
            .collect();
        let s = study::study(
            &m.dos,
            &tables,
            reference.as_ref().map(|(_, t)| t.as_slice()),
            &split,
            &Space::ALL,
            rec.as_ref(),
        )?;
        let family = match &self.family {
            Some(fdir) => {
                let fam = DosFamily::open(fdir)?;
                let opts = FitOptions::with_components(fam.models()[0].meta().components);
                let against = reference.as_ref().map_or(&tables, |(_, t)| t);
                let fresh = self.fresh_fits.then_some(&opts);
                Some(study::family_study(&m.dos, against, &fam, fresh)?)
            }
            None => None,
        };
        let first = &s.spaces[0];
        let report = StudyReport {
            dir: self.dir.clone(),
            fiber: m.fiber.name.clone(),
            res_deg: m.res_deg,
            samples: m.samples,
            dos: s.dos.clone(),
            nrmse: first.nrmse.clone(),
            mean_nrmse_by_middle_anchor: first.mean_nrmse_by_middle_anchor.clone(),
            best_middle_anchor: first.best_middle_anchor,
            best_mean_nrmse: first.best_mean_nrmse,
            noise_nrmse: s.noise_nrmse.clone(),
            independent_reference: s.independent_reference,
            reference: self.reference.clone(),
            anchor_floats_per_cell: s.anchor_floats_per_cell,
            anchor_bytes: tables.iter().map(|t| t.value_bytes()).next().unwrap_or(0) * 3,
            spaces: s
                .spaces
                .iter()
                .map(|sp| (sp.space.name().to_string(), sp.clone()))
                .collect(),
            recolourable: s.recolourable.clone(),
            recolourable_file: self.recolourable.clone(),
            recolourable_bytes: self
                .recolourable
                .as_deref()
                .map(output::file_bytes)
                .transpose()?,
            family,
            plots: None,
        };
        Ok((report, s))
    }
}

/// The report of a record recoloured into a table.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecolourReport {
    /// The table written.
    pub output: PathBuf,
    /// The recolourable record.
    pub record: PathBuf,
    /// The fiber's name.
    pub fiber: String,
    /// The DoS, % owf.
    pub dos: f64,
    /// The other dye's absorptivity, if given.
    pub epsilon: Option<[f64; 3]>,
    /// The absorption applied, 1/um.
    pub sigma_a: [f64; 3],
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Seconds to read, recolour and write.
    pub seconds: f64,
    /// Albedo statistics.
    pub albedo: check::Stats,
    /// Bytes written.
    pub bytes: u64,
    /// The record's bytes.
    pub record_bytes: u64,
}

/// Writes the table of the record at `dos` (with the fiber's dye, or another dye's
/// absorptivity `epsilon`) to `output`.
pub fn recolour_file(
    record: &Path,
    dos: f64,
    epsilon: Option<[f64; 3]>,
    output: &Path,
) -> Result<RecolourReport> {
    output::refuse_clobber(&[record], &[("output", output)])?;
    output::check_file("output", output)?;
    let start = std::time::Instant::now();
    let r = open_record(record)?;
    let t = r.at_dos(dos, epsilon)?;
    file::write_table(output, &t)?;
    let albedo = check::Stats::of(check::albedo_mean_per_cell(&t));
    let sigma_a = crate::dos::absorption(&r.meta().fiber, dos, epsilon)?;
    Ok(RecolourReport {
        output: output.to_path_buf(),
        record: record.to_path_buf(),
        fiber: r.meta().fiber.name.clone(),
        dos,
        epsilon,
        sigma_a,
        res_deg: r.grid().res_deg(),
        seconds: start.elapsed().as_secs_f64(),
        albedo,
        bytes: output::file_bytes(output)?,
        record_bytes: output::file_bytes(record)?,
    })
}

/// Mixtures fitted at a few DoS of a recolourable record, into a folder.
#[derive(Debug, Clone)]
pub struct FamilyJob {
    /// The recolourable record.
    pub record: PathBuf,
    /// Anchor DoS, % owf.
    pub anchors: Vec<f64>,
    /// Another dye's absorptivity, instead of the fiber's own.
    pub epsilon: Option<[f64; 3]>,
    /// Gaussian components per incoming node of each mixture.
    pub components: usize,
    /// The folder written.
    pub output: PathBuf,
}

/// The report of a family fitted.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilyReport {
    /// The family's folder.
    pub output: PathBuf,
    /// The recolourable record.
    pub record: PathBuf,
    /// The fiber's name.
    pub fiber: String,
    /// Anchor DoS.
    pub anchors: Vec<f64>,
    /// The models' file names.
    pub models: Vec<String>,
    /// Components per node.
    pub components: usize,
    /// Seconds of each fit.
    pub fit_seconds: Vec<f64>,
    /// Bytes on disk.
    pub bytes: u64,
    /// Bytes in memory.
    pub memory_bytes: usize,
}

impl FamilyJob {
    /// Fits and writes the family; `progress(i)` is called after anchor `i`.
    pub fn run(&self, progress: &(dyn Fn(usize) + Sync)) -> Result<FamilyReport> {
        output::check_new_folder("output", &self.output, crate::family::MANIFEST, "a family")?;
        if self.components == 0 || self.components > 64 {
            return Err(Error::input(format!(
                "components = {}: need 1 to 64",
                self.components
            )));
        }
        let r = open_record(&self.record)?;
        let opts = FitOptions::with_components(self.components);
        let (fam, secs) = DosFamily::fit(&r, &self.anchors, self.epsilon, &opts, progress)?;
        let m = fam.write(&self.output, &r.meta().fiber.name, &secs)?;
        let bytes: u64 = m
            .models
            .iter()
            .map(|n| output::file_bytes(&self.output.join(n)))
            .sum::<Result<u64>>()?;
        Ok(FamilyReport {
            output: self.output.clone(),
            record: self.record.clone(),
            fiber: m.fiber,
            anchors: m.dos,
            models: m.models,
            components: m.components,
            fit_seconds: m.fit_seconds,
            bytes,
            memory_bytes: fam.memory_bytes(),
        })
    }
}

/// What [`merge_files`] did: `filum merge --json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct MergeReport {
    /// The file written.
    pub output: PathBuf,
    /// `table` or `recolourable`.
    pub kind: String,
    /// Shards joined.
    pub shards: usize,
    /// The fiber's name.
    pub fiber: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// The whole run's figures.
    #[serde(flatten)]
    pub simulation: SimulationReport,
    /// Albedo statistics over the incoming cells (a table's only).
    pub albedo: Option<check::Stats>,
    /// Bytes written.
    pub bytes: u64,
}

/// Joins the shards of one simulation (`filum simulate --cells/--shard`, in any order) into
/// its table, or into its recolourable record for shards of one, written to `output`.
pub fn merge_files(shards: &[PathBuf], output: &Path) -> Result<MergeReport> {
    let inputs: Vec<&Path> = shards.iter().map(|f| f.as_path()).collect();
    output::refuse_clobber(&inputs, &[("output", output)])?;
    output::check_file("output", output)?;
    let merged = filum_simulate::shard::merge(shards)?;
    let meta = merged.table.meta();
    let (fiber, res_deg) = (meta.source.model.clone(), meta.res_deg);
    let simulation = merged.report.clone();
    // A record's channels are length bins, not colours: it has no albedo of its own.
    let (kind, albedo) = if merged.extra.is_some() {
        Recolourable::from_merged(merged, &shards[0])?.write(output)?;
        ("recolourable", None)
    } else {
        file::write_table(output, &merged.table)?;
        let albedo = check::Stats::of(check::albedo_mean_per_cell(&merged.table));
        ("table", Some(albedo))
    };
    Ok(MergeReport {
        output: output.to_path_buf(),
        kind: kind.into(),
        shards: shards.len(),
        fiber,
        res_deg,
        simulation,
        albedo,
        bytes: output::file_bytes(output)?,
    })
}
