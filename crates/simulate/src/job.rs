//! `filum simulate` as one library call: a fiber, a grid and the paths asked for in; a table
//! (or a shard of one, for `filum merge`) on disk and its figures out, as [`TableRun`].
//!
//! The checks come first and name the parameter they are about (`samples = 1: ...`), so that
//! hours of tracing never end in an unwritable output or a machine out of memory.

use crate::cross_section::CrossSection;
use crate::goniometer::SimulationReport;
use crate::goniometer::{assemble, simulate_cells, Estimator, Part, Record, Setup};
use crate::rounds::{self, Round};
use crate::sampler::Sampler;
use crate::symmetry::FiberSymmetry;
use crate::transport::Optics;
use crate::{fiber::Fiber, shard};
use filum_core::{check, file, output, Error, Grid, Result, Source};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Which incoming cells a run traces: all of them (a table) or a part (a shard).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cells {
    /// Every incoming cell: the run writes a table.
    All,
    /// Flat incoming cells `start..end` (`t_i * n_phi + p_i`).
    Range(Range<usize>),
    /// Shard `index` of `count` equal ranges.
    Shard {
        /// 0-based.
        index: usize,
        /// How many shards the grid is split into.
        count: usize,
    },
}

impl Cells {
    /// The flat range on `grid`, or an error naming the parameter (`cells`, `shard`).
    pub fn on(&self, grid: Grid) -> Result<Range<usize>> {
        let n = grid.cells();
        match self {
            Cells::All => Ok(0..n),
            Cells::Range(r) if r.start >= r.end => Err(Error::input(format!(
                "cells = {}..{}: the range is empty",
                r.start, r.end
            ))),
            Cells::Range(r) if r.end > n => Err(Error::input(format!(
                "cells = {}..{}: the {} degree grid has incoming cells 0..{n}",
                r.start,
                r.end,
                grid.res_deg()
            ))),
            Cells::Range(r) => Ok(r.clone()),
            Cells::Shard { index, count } if *count == 0 || index >= count => Err(Error::input(
                format!("shard = {index}/{count}: need 0 <= I < N for shard I of N"),
            )),
            Cells::Shard { index, count } if *count > n => Err(Error::input(format!(
                "shard = {index}/{count}: more shards than the {n} incoming cells"
            ))),
            Cells::Shard { index, count } => Ok(shard_range(*index, *count, n)),
        }
    }
}

/// The incoming cells of shard `i` of `n` over `cells` cells: contiguous, sizes differ by <= 1.
pub fn shard_range(i: usize, n: usize, cells: usize) -> Range<usize> {
    (i * cells / n)..((i + 1) * cells / n)
}

/// Memory a simulation of `run_cells` incoming cells on `grid` holds: its part of the table in
/// f32 and the accumulators of the two halves of the noise estimate in f64, per channel.
pub fn simulation_bytes(run_cells: usize, grid: Grid) -> u128 {
    run_cells as u128 * grid.cells() as u128 * 3 * (4 + 2 * 8)
}

/// The estimator and the reciprocity a run of `cells` uses, from the caller's choices
/// (`None`: filum's): the estimator measured faster for the fiber and grid
/// ([`Estimator::preferred`]), and reciprocal estimates wherever they apply, a whole table
/// with binned or split exits. A choice that cannot apply is refused later, by the
/// goniometer's checks.
pub fn exits(
    estimator: Option<Estimator>,
    reciprocity: Option<bool>,
    cs: &CrossSection,
    optics: &Optics,
    grid: Grid,
    cells: &Range<usize>,
) -> (Estimator, bool) {
    let estimator = estimator.unwrap_or_else(|| Estimator::preferred(cs, optics, grid));
    let reciprocal =
        reciprocity.unwrap_or(cells.len() == grid.cells() && estimator != Estimator::Splat);
    (estimator, reciprocal)
}

/// How a whole table is traced, every choice resolved: the grid, the paths per incoming cell,
/// the seed, whether the fiber's symmetries are used, the estimator and the reciprocity. What
/// the recolouring stage's sweeps and records share with `filum simulate`.
#[derive(Debug, Clone, Copy)]
pub struct Tracing {
    /// The grid.
    pub grid: Grid,
    /// Paths per incoming cell.
    pub samples: u64,
    /// Seed of every random choice.
    pub seed: u64,
    /// Exploit the fiber's exact symmetries.
    pub symmetry: bool,
    /// How exits reach the table.
    pub estimator: Estimator,
    /// Whether each entry also takes the estimate of the paths from its swapped cell
    /// ([`crate::reciprocity`]).
    pub reciprocal: bool,
    /// How each path's uniforms are drawn.
    pub sampler: Sampler,
}

impl Tracing {
    /// filum's own choices for `fiber` on `grid` ([`exits`] for a whole table).
    pub fn preferred(
        fiber: &Fiber,
        grid: Grid,
        samples: u64,
        seed: u64,
        symmetry: bool,
    ) -> Result<Tracing> {
        let (cs, optics) = fiber.build(0.0)?;
        let (estimator, reciprocal) = exits(None, None, &cs, &optics, grid, &(0..grid.cells()));
        Ok(Tracing {
            grid,
            samples,
            seed,
            symmetry,
            estimator,
            reciprocal,
            sampler: Sampler::default(),
        })
    }

    /// The goniometer's setup for the fiber's `cs` and `optics` (its symmetries detected on
    /// them when asked for) with what each path deposits.
    pub fn setup<'a>(
        &self,
        cs: &'a CrossSection,
        optics: &'a Optics,
        record: Record<'a>,
    ) -> Setup<'a> {
        Setup {
            cs,
            optics,
            grid: self.grid,
            samples: self.samples,
            seed: self.seed,
            symmetry: if self.symmetry {
                FiberSymmetry::detect(cs, optics)
            } else {
                FiberSymmetry::none()
            },
            record,
            estimator: self.estimator,
            reciprocal: self.reciprocal,
            sampler: self.sampler,
        }
    }
}

/// Refuses `reciprocity = on` for a part of the table: its reciprocal estimates would come
/// from the other parts.
pub fn check_reciprocity(
    reciprocity: Option<bool>,
    grid: Grid,
    cells: &Range<usize>,
) -> Result<()> {
    if reciprocity == Some(true) && cells.len() != grid.cells() {
        return Err(Error::input(format!(
            "reciprocity = on: a shard (incoming cells {}..{}) cannot make reciprocal \
             estimates, which come from every other cell; trace the whole table in one run \
             or leave reciprocity off",
            cells.start, cells.end
        )));
    }
    Ok(())
}

/// Memory a run of `setup` over `cells` holds: its part of the table (f32), the traced
/// slices kept until they are copied (with symmetries or reciprocity) and the reciprocal
/// columns, and each thread's accumulators (f64 halves, and with reciprocity the reciprocal
/// halves and four dense working slices).
pub fn run_bytes(setup: &Setup, cells: &Range<usize>) -> u128 {
    let grid = setup.grid;
    let slice = grid.cells() as u128 * setup.record.channels() as u128 * 4;
    let traced = setup.traced_cells(cells.clone()) as u128;
    let rec = u128::from(setup.reciprocal);
    let kept = u128::from(setup.symmetry.any() || setup.reciprocal) + rec;
    let part = cells.len() as u128 * slice;
    let threads = rayon::current_num_threads() as u128 * slice * 2 * (2 + 6 * rec);
    part + traced * slice * kept + threads
}

/// Refuses fewer than 2 paths per incoming cell (the split-half noise needs two halves).
pub fn check_samples(samples: u64) -> Result<()> {
    if samples < 2 {
        return Err(Error::input(format!(
            "samples = {samples}: need at least 2 paths per incoming cell"
        )));
    }
    Ok(())
}

/// The grid of a cell size in degrees, or an error naming `res`.
pub fn grid(res_deg: f64) -> Result<Grid> {
    Grid::from_res_deg(res_deg).map_err(|e| Error::input(format!("res = {res_deg}: {e}")))
}

/// What every simulation of a fiber on a grid asks for, a table's ([`Job`]) or a recolourable
/// record's: the fiber, the grid, the paths, the cells and how they are traced, each choice
/// left to filum where it is `None`.
#[derive(Debug, Clone)]
pub struct TraceSpec {
    /// The fiber.
    pub fiber: Fiber,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell (the first round's with a target noise).
    pub samples: u64,
    /// Seed of every random choice.
    pub seed: u64,
    /// The incoming cells traced.
    pub cells: Cells,
    /// Exploit the fiber's exact symmetries.
    pub symmetry: bool,
    /// How exits reach the table; `None`: the one measured faster for this fiber and grid
    /// ([`Estimator::preferred`]).
    pub estimator: Option<Estimator>,
    /// Combine each entry's forward estimate with the reciprocal one made by the paths of the
    /// swapped cell ([`crate::reciprocity`]); `None`: wherever that applies, a whole table
    /// with binned or split exits (a shard cannot: its reciprocal estimates come from other
    /// shards).
    pub reciprocity: Option<bool>,
    /// How each path's uniforms are drawn ([`crate::sampler`]).
    pub sampler: Sampler,
}

impl TraceSpec {
    /// The checks that need neither the fiber's build nor any tracing: the grid, the paths,
    /// the cells and the reciprocity. Returns the grid and the cells.
    pub fn check(&self) -> Result<(Grid, Range<usize>)> {
        let grid = grid(self.res_deg)?;
        check_samples(self.samples)?;
        let cells = self.cells.on(grid)?;
        check_reciprocity(self.reciprocity, grid, &cells)?;
        Ok((grid, cells))
    }

    /// The estimator and whether the run over `cells` is reciprocal ([`exits`]).
    pub fn exits(
        &self,
        cs: &CrossSection,
        optics: &Optics,
        grid: Grid,
        cells: &Range<usize>,
    ) -> (Estimator, bool) {
        exits(self.estimator, self.reciprocity, cs, optics, grid, cells)
    }
}

/// A simulation of a table (or of a shard of one).
#[derive(Debug, Clone)]
pub struct Job {
    /// The fiber, grid, paths and cells, and how they are traced.
    pub trace: TraceSpec,
    /// Depth of shade, % owf.
    pub dos: f64,
    /// Trace in rounds until the split-half noise is at or below this (whole tables only).
    pub target_noise: Option<f64>,
    /// With a target: stop before a round that would end later than this.
    pub max_seconds: Option<f64>,
    /// The file written.
    pub output: PathBuf,
}

/// How a run traced its cells, as the reports of a table's and a record's simulation both
/// tell it (flattened into their JSON).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Traced {
    /// The seed.
    pub seed: u64,
    /// Incoming cells `[start, end)` simulated.
    pub cells: [usize; 2],
    /// The symmetries used.
    pub symmetry: FiberSymmetry,
    /// How exits reached the table or record.
    pub estimator: Estimator,
    /// Whether each entry is the mean of its forward and reciprocal estimates.
    pub reciprocal: bool,
    /// How each path's uniforms were drawn.
    pub sampler: Sampler,
    /// Incoming cells traced (the others are symmetric copies).
    pub traced_cells: usize,
}

impl Traced {
    /// What `setup` traces of `cells`.
    pub fn of(setup: &Setup, cells: Range<usize>) -> Self {
        Traced {
            seed: setup.seed,
            cells: [cells.start, cells.end],
            symmetry: setup.symmetry,
            estimator: setup.estimator,
            reciprocal: setup.reciprocal,
            sampler: setup.sampler,
            traced_cells: setup.traced_cells(cells),
        }
    }
}

/// What a simulation of a table (or a shard of one) did: `filum simulate --json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct TableRun {
    /// The file written.
    pub output: PathBuf,
    /// `table` or `shard`.
    pub kind: String,
    /// The fiber's name.
    pub fiber: String,
    /// Depth of shade, % owf.
    pub dos: f64,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// Paths per incoming cell (all rounds).
    pub samples: Option<u64>,
    /// The seed, the cells and how they were traced.
    #[serde(flatten)]
    pub traced: Traced,
    /// Threads.
    pub threads: usize,
    /// The simulation's figures.
    #[serde(flatten)]
    pub simulation: SimulationReport,
    /// Paths per second per thread.
    pub paths_per_s_per_thread: f64,
    /// Albedo statistics over the simulated incoming cells.
    pub albedo: check::Stats,
    /// The asked noise.
    pub target_noise: Option<f64>,
    /// Whether it was reached (with a target).
    pub reached: Option<bool>,
    /// The rounds (with a target).
    pub rounds: Option<Vec<Round>>,
    /// Bytes written.
    pub bytes: u64,
}

/// What a long run tells its caller: `start(message, paths)` when a pass over the cells begins
/// (once, or once per round), `paths(n)` as cells finish; `cancel` stops it between cells.
pub struct Hooks<'a> {
    /// A pass begins: its label and the paths it will trace.
    pub start: &'a mut dyn FnMut(&str, u64),
    /// Paths finished.
    pub paths: &'a (dyn Fn(u64) + Sync),
    /// Set to stop (the run then fails with an interrupt and writes nothing).
    pub cancel: Option<&'a AtomicBool>,
}

impl Job {
    /// Every check that needs no tracing: the grid, the paths, the cells, the target, the
    /// fiber at this DoS, the output. Returns the grid and the cells.
    pub fn check(&self) -> Result<(Grid, Range<usize>)> {
        output::check_file("output", &self.output)?;
        self.trace.fiber.build(self.dos)?;
        let (grid, cells) = self.trace.check()?;
        if let Some(t) = self.target_noise {
            if cells.len() != grid.cells() {
                return Err(Error::input(format!(
                    "target_noise = {t}: a shard takes a fixed number of samples"
                )));
            }
            rounds::check_target(t)?;
            rounds::check_max_seconds(self.max_seconds)?;
        }
        Ok((grid, cells))
    }

    /// Memory the run holds ([`run_bytes`]), with twice its part of the table with rounds
    /// (the mean of the earlier ones and the new one).
    pub fn memory_bytes(&self) -> Result<u128> {
        let (grid, cells) = self.trace.check()?;
        let (cs, optics) = self.trace.fiber.build(self.dos)?;
        let (_, symmetry, reciprocal) = self.choices(&cs, &optics, grid, &cells);
        let setup = self.setup(&cs, &optics, grid, symmetry, Estimator::Bin, reciprocal);
        let extra_part = if self.target_noise.is_some() {
            cells.len() as u128 * grid.cells() as u128 * 3 * 4
        } else {
            0
        };
        Ok(run_bytes(&setup, &cells) + extra_part)
    }

    /// The estimator, the symmetries and whether the run is reciprocal.
    fn choices(
        &self,
        cs: &CrossSection,
        optics: &Optics,
        grid: Grid,
        cells: &Range<usize>,
    ) -> (Estimator, FiberSymmetry, bool) {
        let (estimator, reciprocal) = self.trace.exits(cs, optics, grid, cells);
        let symmetry = if self.trace.symmetry {
            FiberSymmetry::detect(cs, optics)
        } else {
            FiberSymmetry::none()
        };
        (estimator, symmetry, reciprocal)
    }

    fn setup<'a>(
        &self,
        cs: &'a CrossSection,
        optics: &'a Optics,
        grid: Grid,
        symmetry: FiberSymmetry,
        estimator: Estimator,
        reciprocal: bool,
    ) -> Setup<'a> {
        Setup {
            symmetry,
            estimator,
            reciprocal,
            sampler: self.trace.sampler,
            ..Setup::plain(cs, optics, grid, self.trace.samples, self.trace.seed)
        }
    }

    /// Traces and writes the table (or the shard); returns the figures.
    pub fn run(&self, hooks: Hooks) -> Result<TableRun> {
        let (grid, cells) = self.check()?;
        output::check_memory(
            self.memory_bytes()?,
            &format!(
                "a {} degree simulation of {} incoming cells",
                self.trace.res_deg,
                cells.len()
            ),
            "use a coarser `res`, or split the work into shards (`shard`)",
        )?;
        let (cs, optics) = self.trace.fiber.build(self.dos)?;
        let (estimator, symmetry, reciprocal) = self.choices(&cs, &optics, grid, &cells);
        let setup = self.setup(&cs, &optics, grid, symmetry, estimator, reciprocal);
        let source = Source {
            kind: "simulated".into(),
            model: self.trace.fiber.name.clone(),
            params: serde_json::json!({
                "fiber": self.trace.fiber, "dos": self.dos, "symmetry": symmetry,
                "estimator": estimator, "reciprocal": reciprocal, "sampler": self.trace.sampler,
                "roulette": optics.roulette,
            }),
        };
        let mut meta = setup.table_meta(source);
        meta.depth_of_shade = Some(self.dos);
        let traced = setup.traced_cells(cells.clone());
        let (part, rounds) = self.trace(&setup, cells.clone(), traced, hooks)?;
        if let Some(o) = &rounds {
            meta.samples_per_cell = o.rounds.last().map(|r| r.total_samples);
        }
        let total_samples = meta.samples_per_cell;
        let albedo = part_albedo(grid, &part);
        let report = part.sums.report(cells.len());
        let partial = cells.len() != grid.cells();
        if partial {
            shard::write_shard(&self.output, &meta, &part, None)?;
        } else {
            let (table, _) = assemble(meta, vec![part])?;
            file::write_table(&self.output, &table)?;
        }
        let threads = rayon::current_num_threads();
        Ok(TableRun {
            output: self.output.clone(),
            kind: if partial { "shard" } else { "table" }.into(),
            fiber: self.trace.fiber.name.clone(),
            dos: self.dos,
            res_deg: grid.res_deg(),
            samples: total_samples,
            traced: Traced::of(&setup, cells.clone()),
            threads,
            paths_per_s_per_thread: report.paths_per_s / threads as f64,
            simulation: report,
            albedo,
            target_noise: self.target_noise,
            reached: rounds.as_ref().map(|r| r.reached),
            rounds: rounds.map(|r| r.rounds),
            bytes: output::file_bytes(&self.output)?,
        })
    }

    /// Traces `cells` (`traced` of them traced, the rest symmetric copies): in rounds to the
    /// target noise, or once.
    fn trace(
        &self,
        setup: &Setup,
        cells: Range<usize>,
        traced: usize,
        hooks: Hooks,
    ) -> Result<(Part, Option<rounds::Outcome>)> {
        let name = &self.trace.fiber.name;
        let Some(target) = self.target_noise else {
            (hooks.start)(name, traced as u64 * self.trace.samples);
            let samples = self.trace.samples;
            let part = simulate_cells(
                setup,
                cells,
                &|n| (hooks.paths)(n as u64 * samples),
                hooks.cancel,
            )?;
            return Ok((part, None));
        };
        // Paths per cell of the round under way, for the per-cell progress calls.
        let step = AtomicU64::new(self.trace.samples);
        let start = hooks.start;
        let (part, outcome) = rounds::simulate_to_noise(
            setup,
            target,
            self.max_seconds,
            &mut |r, n, noise| {
                step.store(n, Ordering::Relaxed);
                let so_far = noise.map_or(String::new(), |e| format!(", noise {e:.4} so far"));
                start(
                    &format!(
                        "{name} round {} ({n} paths per cell{so_far}, target {target})",
                        r + 1
                    ),
                    traced as u64 * n,
                );
            },
            &|k| (hooks.paths)(k as u64 * step.load(Ordering::Relaxed)),
            hooks.cancel,
        )?;
        Ok((part, Some(outcome)))
    }
}

/// Albedo statistics (mean of channels) of the slices of a part.
fn part_albedo(grid: Grid, part: &Part) -> check::Stats {
    let n = grid.cells() * 3;
    let omega: Vec<f64> = (0..grid.n_theta)
        .map(|t| grid.cell_solid_angle(t))
        .collect();
    check::Stats::of(part.values.chunks(n).map(|s| {
        s.iter()
            .enumerate()
            .map(|(o, v)| *v as f64 * omega[o / 3 / grid.n_phi])
            .sum::<f64>()
            / 3.0
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_grid_once() {
        let g = Grid::from_res_deg(30.0).unwrap();
        for count in [1, 2, 5, g.cells()] {
            let mut next = 0;
            for index in 0..count {
                let r = Cells::Shard { index, count }.on(g).unwrap();
                assert_eq!(r.start, next);
                assert!(r.len() + 1 >= g.cells() / count && r.len() <= g.cells() / count + 1);
                next = r.end;
            }
            assert_eq!(next, g.cells());
        }
    }

    #[test]
    fn cells_outside_the_grid_are_refused_by_name() {
        let g = Grid::from_res_deg(30.0).unwrap();
        let n = g.cells();
        let e = Cells::Range(0..n + 1).on(g).unwrap_err().to_string();
        assert!(
            e.starts_with("cells = ") && e.contains(&format!("0..{n}")),
            "{e}"
        );
        let e = Cells::Shard {
            index: 0,
            count: n + 1,
        }
        .on(g)
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("shard = ") && e.contains("more shards"),
            "{e}"
        );
        assert!(Cells::Shard { index: 2, count: 2 }.on(g).is_err());
        assert!(Cells::Range(3..3).on(g).is_err());
    }
}
