//! The virtual goniometer: Monte Carlo tabulation of a fiber into a filum table.
//!
//! For each incoming cell, `samples` paths: `wi` uniform in the cell's solid angle, the offset
//! uniform across the width the cross-section shows along `wi`'s azimuth (so each path carries
//! an equal share of the intercepted power), traced by [`crate::transport::trace`]; each exit
//! adds `weight / (samples * Omega(O))` to its outgoing cell O, which estimates the cell
//! average of f over both cells (docs/conventions.md). A path's uniforms come from
//! [`crate::sampler`] (Owen-scrambled Sobol points for the first ones by default). Each incoming
//! cell's random stream depends only on (seed, cell), so the table is identical for any thread
//! count, and a run split into ranges of incoming cells ([`simulate_cells`], `filum simulate
//! --cells/--shard`) joins into exactly the table of the whole run. Even and odd paths also fill two half tables, whose
//! difference gives `split_half_nrmse`, the table's own noise. With [`Estimator::Splat`] the
//! exits of rough outer interfaces are integrated over the cells their lobes cover
//! ([`crate::splat`]) instead of binned: the same expectation, less noise per path. With
//! [`Estimator::Split`] such interfaces are walked several times and every copy that leaves is
//! binned ([`crate::split`]); [`Estimator::preferred`] picks the faster of split and bin.
//! With [`Setup::reciprocal`], every exit of a whole table also estimates the entry with its
//! directions swapped, and each entry is the fixed-weight mean of its two estimates
//! ([`crate::reciprocity`]).

use crate::cross_section::CrossSection;
use crate::reciprocity::{self, Pairing};
use crate::sampler::{CellPoints, PathUniforms, Sampler};
use crate::splat::{self, Region, SplatGrid};
use crate::symmetry::{CellMap, FiberSymmetry};
use crate::transport::{trace_with, ExitSink, Lobe, NoSplat, Optics, PathEnd};
use filum_core::{Error, Grid, Result, Source, Table, TableMeta};
use rand::SeedableRng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

/// Figures of one simulation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SimulationReport {
    /// Paths traced.
    pub paths: u64,
    /// Seconds of simulation (summed over shards for a merged table).
    pub seconds: f64,
    /// Paths per second (all threads).
    pub paths_per_s: f64,
    /// Fraction of the intercepted energy still inside at the event limit (mean of channels).
    pub energy_lost: f64,
    /// Fraction of paths that missed the outline (numerical grazing only).
    pub missed: f64,
    /// Fraction of the intercepted energy removed by single-scattering microfacets (their
    /// shadowing-masking and wrong-side directions; 0 for smooth fibers), mean of channels.
    pub microfacet_loss: f64,
    /// nrmse between the tables of the even and the odd paths, divided by sqrt(2) (the
    /// definition of docs/conventions.md: the noise of a table with half the paths; the full table's own noise is
    /// this divided by sqrt(2) again).
    pub split_half_nrmse: f64,
}

/// Additive sums over a range of incoming cells, from which a [`SimulationReport`] follows;
/// stored in shard files so that merged shards report what the whole run would.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartSums {
    /// Paths traced.
    pub paths: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Sum over incoming cells of the squared (even - odd) difference, solid-angle weighted.
    pub diff2: f64,
    /// Sum over incoming cells of the mean of the two halves' squared values, solid-angle
    /// weighted (the nrmse's denominator, symmetric in the halves).
    pub full2: f64,
    /// Sum over incoming cells of the lost-energy fraction.
    pub lost: f64,
    /// Sum over incoming cells of the missed-path fraction.
    pub missed: f64,
    /// Sum over incoming cells of the microfacet-loss fraction.
    pub microfacet_loss: f64,
}

impl PartSums {
    /// The sums of two disjoint ranges together.
    pub fn add(&self, o: &PartSums) -> PartSums {
        PartSums {
            paths: self.paths + o.paths,
            seconds: self.seconds + o.seconds,
            diff2: self.diff2 + o.diff2,
            full2: self.full2 + o.full2,
            lost: self.lost + o.lost,
            missed: self.missed + o.missed,
            microfacet_loss: self.microfacet_loss + o.microfacet_loss,
        }
    }

    /// The report for `cells` incoming cells.
    pub fn report(&self, cells: usize) -> SimulationReport {
        let cells = cells.max(1) as f64;
        SimulationReport {
            paths: self.paths,
            seconds: self.seconds,
            paths_per_s: self.paths as f64 / self.seconds.max(1e-9),
            energy_lost: self.lost / cells,
            missed: self.missed / cells,
            microfacet_loss: self.microfacet_loss / cells,
            // nrmse(even, odd) / sqrt(2): the difference of two independent halves carries
            // twice one half's noise variance.
            split_half_nrmse: if self.full2 > 0.0 {
                (self.diff2 / self.full2 / 2.0).sqrt()
            } else {
                0.0
            },
        }
    }
}

/// The values of a range of incoming cells (`cells.len()` slices of `n_t * n_p * 3`).
#[derive(Debug, Clone)]
pub struct Part {
    /// Flat incoming cells `ti * n_phi + pi` covered.
    pub cells: Range<usize>,
    /// The slices, in cell order.
    pub values: Vec<f32>,
    /// Their sums.
    pub sums: PartSums,
}

/// What a simulation needs besides the cells to compute.
#[derive(Debug, Clone, Copy)]
pub struct Setup<'a> {
    /// The cross-section.
    pub cs: &'a CrossSection,
    /// Optics.
    pub optics: &'a Optics,
    /// The table's grid.
    pub grid: Grid,
    /// Paths per incoming cell.
    pub samples: u64,
    /// Seed of every random choice.
    pub seed: u64,
    /// Symmetries to exploit: one incoming cell of each orbit is traced, the others are its
    /// moved copies ([`crate::symmetry`]); `FiberSymmetry::none()` traces every cell.
    pub symmetry: FiberSymmetry,
    /// What an exit adds to its outgoing cell: the RGB weight, or the recolourable record.
    pub record: Record<'a>,
    /// How exits reach the table.
    pub estimator: Estimator,
    /// Also bin every exit as the reciprocal estimate of the entry with its directions
    /// swapped, and store each entry's fixed-weight mean of its two estimates
    /// ([`crate::reciprocity`]); whole tables with binned or split exits only.
    pub reciprocal: bool,
    /// How each path's uniforms are drawn ([`crate::sampler`]).
    pub sampler: Sampler,
}

impl<'a> Setup<'a> {
    /// The plainest trace of every incoming cell: RGB, binned, forward-only, no symmetries,
    /// the default sampler. Other choices are set on top of it (`Setup { estimator,
    /// ..Setup::plain(..) }`).
    pub fn plain(
        cs: &'a CrossSection,
        optics: &'a Optics,
        grid: Grid,
        samples: u64,
        seed: u64,
    ) -> Self {
        Setup {
            cs,
            optics,
            grid,
            samples,
            seed,
            symmetry: FiberSymmetry::none(),
            record: Record::Rgb,
            estimator: Estimator::Bin,
            reciprocal: false,
            sampler: Sampler::default(),
        }
    }
}

/// How the paths' exits reach the table (the same expectation; different noise and cost).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// Each exit adds its weight to the one outgoing cell of its direction.
    Bin,
    /// Rough exits through the convex hull add their lobe's expectation to every cell it
    /// covers (next-event splatting, [`crate::splat`]); other exits are binned.
    Splat,
    /// Interfaces through which leaving is final are split into several walks, each copy
    /// into the air binned (exit splitting, [`crate::split`]); other exits are binned.
    Split,
}

impl Estimator {
    /// The estimator measured faster to a given noise for this fiber on this grid
    /// (`filum bench simulate` and whole tables, docs/simulate.md): [`Estimator::Split`]
    /// where a rough lobe spans at least 0.6 cells where splitting acts
    /// ([`split_lobe_cells`]: at 2 degrees cotton's 2.1 and silk's 0.65 gain 1.2x on the whole
    /// table, polyester_delustered's 0.86 a little), else [`Estimator::Bin`] (polyester's
    /// 0.57 breaks even, nylon's 0.41 and viscose's 0.08 lose a little).
    /// Splatting is never preferred: at the presets' roughness it is 2-12x slower.
    pub fn preferred(cs: &CrossSection, optics: &Optics, grid: Grid) -> Estimator {
        if split_lobe_cells(cs, optics, grid) >= 0.6 {
            Estimator::Split
        } else {
            Estimator::Bin
        }
    }

    /// The name used on the command line and in metadata.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Bin => "bin",
            Estimator::Splat => "splat",
            Estimator::Split => "split",
        }
    }
}

/// What each path that leaves the fiber adds to its outgoing cell's channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record<'a> {
    /// Its weight per channel: an RGB table.
    Rgb,
    /// The recolourable record of a clear fiber (`sigma_a = 0`): its weight `w` binned by the
    /// length `L` it travelled inside the material, with the first moment, so that the table
    /// of any absorption follows afterwards, `f(sigma) = E[w exp(-sigma L)]` per channel
    /// (`filum-recolour`). The slice holds the channels `[W_0, W_1, M_1, ..., W_K, M_K]`:
    /// `W_0` the weight with `L = 0` (reflection off the outer surface, exactly), `W_k` and
    /// `M_k = sum w L` those with `L` in bin k, whose interior edges (um, ascending) are
    /// given; the last bin is open. Each channel is a sum over paths, so halves, symmetric
    /// copies and shards add exactly as a table's do.
    LengthBins(&'a [f64]),
}

impl Record<'_> {
    /// Channels of one outgoing cell.
    pub fn channels(&self) -> usize {
        match self {
            Record::Rgb => 3,
            Record::LengthBins(edges) => 1 + 2 * (edges.len() + 1),
        }
    }

    /// Whether channel `c` holds a weight (the noise estimate is taken on the sum of those:
    /// the RGB values, or the clear fiber's table `W_0 + sum W_k`).
    fn is_weight(&self, c: usize) -> bool {
        match self {
            Record::Rgb => true,
            Record::LengthBins(_) => c == 0 || c % 2 == 1,
        }
    }

    /// Adds an exit with `weight` and in-material `length` to the channels `buf`.
    #[inline]
    fn deposit(&self, buf: &mut [f64], weight: &[f64; 3], length: f64) {
        match self {
            Record::Rgb => {
                for c in 0..3 {
                    buf[c] += weight[c];
                }
            }
            Record::LengthBins(edges) => {
                // A clear fiber's channels carry the same weight.
                let w = weight[0];
                if length <= 0.0 {
                    buf[0] += w;
                } else {
                    let k = edges.partition_point(|e| *e < length);
                    buf[1 + 2 * k] += w;
                    buf[2 + 2 * k] += w * length;
                }
            }
        }
    }
}

impl Setup<'_> {
    /// How many incoming cells of `cells` are traced (the rest are symmetric copies).
    pub fn traced_cells(&self, cells: Range<usize>) -> usize {
        if !self.symmetry.any() {
            return cells.len();
        }
        FiberSymmetry::traced(&self.symmetry.representatives(self.grid, cells)).len()
    }

    fn check(&self) -> Result<()> {
        if self.samples < 2 {
            return Err(Error::input(format!(
                "{} paths per incoming cell: need at least 2",
                self.samples
            )));
        }
        let o = self.optics;
        if o.eta.is_nan() || o.eta <= 1.0 || o.sigma_a.iter().any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return Err(Error::input("eta must be > 1 and sigma_a finite and >= 0"));
        }
        if self.reciprocal && self.estimator == Estimator::Splat {
            return Err(Error::input(
                "reciprocity = on: reciprocal estimates need binned or split exits, not splatted \
                 lobes (a lobe's integral over a cell has no single exit direction)",
            ));
        }
        if let Record::LengthBins(edges) = self.record {
            if o.sigma_a != [0.0; 3] {
                return Err(Error::input(format!(
                    "sigma_a = {:?}: a recolourable record traces the clear fiber (sigma_a 0); \
                     the absorption is applied when it is recoloured",
                    o.sigma_a
                )));
            }
            if edges.iter().any(|e| !(e.is_finite() && *e > 0.0))
                || edges.windows(2).any(|w| w[0] >= w[1])
            {
                return Err(Error::input(format!(
                    "length bin edges {edges:?}: need finite, positive, strictly ascending \
                     lengths in um"
                )));
            }
        }
        Ok(())
    }

    /// The metadata of the table this setup produces (the same for every shard).
    pub fn table_meta(&self, source: Source) -> TableMeta {
        let mut meta = TableMeta::rgb(self.grid, source);
        if let Record::LengthBins(edges) = self.record {
            meta.channels = self.record.channels();
            meta.channel_names = std::iter::once("W0".to_string())
                .chain((1..=edges.len() + 1).flat_map(|k| [format!("W{k}"), format!("M{k}")]))
                .collect();
        }
        meta.samples_per_cell = Some(self.samples);
        meta.seed = Some(self.seed);
        meta.projected_width = Some(self.cs.projected_width_cells(self.grid.n_phi));
        meta
    }
}

/// The random stream of incoming cell `k`: a function of (seed, k) only.
fn cell_rng(seed: u64, k: usize) -> rand_pcg::Pcg64Mcg {
    rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Simulates the incoming cells `cells` (flat indices `ti * n_phi + pi`). `progress` is called
/// with 1 after each cell; when `cancel` becomes true, the remaining cells are skipped and
/// [`Error::Interrupted`] is returned.
pub fn simulate_cells(
    setup: &Setup,
    cells: Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<Part> {
    setup.check()?;
    let grid = setup.grid;
    check_cells(setup, &cells)?;
    let start = std::time::Instant::now();
    let nc = setup.record.channels();
    let n = grid.cells() * nc;
    let samples = setup.samples;
    let mut values = vec![0.0f32; cells.len() * n];
    // Per-thread accumulators, reused cell after cell; only the outgoing cells a path reached
    // are visited and reset, so a cell costs O(samples), not O(cells).
    let rec_n = if setup.reciprocal { n } else { 0 };
    let new_acc = || Acc {
        even: vec![0.0; n],
        odd: vec![0.0; n],
        rec_even: vec![0.0; rec_n],
        rec_odd: vec![0.0; rec_n],
        dense: std::array::from_fn(|_| vec![0.0; rec_n]),
        seen: vec![false; grid.cells()],
        touched: Vec::new(),
        region: Region::default(),
    };
    let sg = SplatGrid::new(grid);
    let one = |acc: &mut Acc, k: usize, slice: &mut [f32]| -> [f64; 5] {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return [0.0; 5];
        }
        let s = finish_cell(setup, k, acc, slice, &sg, cancel, None);
        progress(1);
        s
    };
    let (per, traced): (Vec<[f64; 5]>, usize) = if !setup.symmetry.any() && !setup.reciprocal {
        let per = values
            .par_chunks_mut(n)
            .enumerate()
            .map_init(new_acc, |acc, (i, slice)| one(acc, cells.start + i, slice))
            .collect();
        (per, cells.len())
    } else {
        let maps = setup.symmetry.representatives(grid, cells.clone());
        let reps = FiberSymmetry::traced(&maps);
        let group = setup.symmetry.group(grid);
        let done: Vec<(Vec<f32>, [f64; 5])> = if setup.reciprocal {
            let Some(done) = trace_reciprocal(setup, &reps, &group, &sg, new_acc, progress, cancel)
            else {
                return Err(Error::Interrupted(
                    "the simulation was stopped before it finished".into(),
                ));
            };
            done
        } else {
            reps.par_iter()
                .map_init(new_acc, |acc, &r| {
                    let stab = stabilizer(&group, grid, r);
                    if stab.len() > 1 && !cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                        let rep = trace_self_symmetric(setup, r, acc, &sg, &stab, cancel);
                        progress(1);
                        rep
                    } else {
                        let mut slice = vec![0.0f32; n];
                        let s = one(acc, r, &mut slice);
                        if stab.len() > 1 {
                            average_over(&mut slice, &stab, grid, nc);
                        }
                        (slice, s)
                    }
                })
                .collect()
        };
        let per = copy_representatives(&mut values, &maps, &reps, &done, grid, nc);
        (per, reps.len())
    };
    if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
        return Err(Error::Interrupted(
            "the simulation was stopped before it finished".into(),
        ));
    }
    let mut sums = PartSums::of_cells(&per, samples * traced as u64);
    sums.seconds = start.elapsed().as_secs_f64();
    Ok(Part {
        cells,
        values,
        sums,
    })
}

/// Refuses cells outside the grid, and a reciprocal run of less than the whole table.
fn check_cells(setup: &Setup, cells: &Range<usize>) -> Result<()> {
    let grid = setup.grid;
    if cells.start > cells.end || cells.end > grid.cells() {
        return Err(Error::input(format!(
            "incoming cells {}..{}: the grid has incoming cells 0..{}",
            cells.start,
            cells.end,
            grid.cells()
        )));
    }
    if setup.reciprocal && *cells != (0..grid.cells()) {
        return Err(Error::input(format!(
            "incoming cells {}..{} with reciprocity: a cell's reciprocal estimates come from \
             every other cell, so they need the whole table (0..{}) in one run",
            cells.start,
            cells.end,
            grid.cells()
        )));
    }
    Ok(())
}

/// Writes every cell's slice, the slice of its representative moved, `f(h r, o) = f(r, h^-1
/// o)`, into `values` (the cells of `maps`, in order); returns each cell's sums.
fn copy_representatives(
    values: &mut [f32],
    maps: &[(usize, CellMap)],
    reps: &[usize],
    done: &[(Vec<f32>, [f64; 5])],
    grid: Grid,
    nc: usize,
) -> Vec<[f64; 5]> {
    values
        .par_chunks_mut(grid.cells() * nc)
        .zip(maps.par_iter())
        .map(|(out, (r, h))| {
            let (slice, s) = &done[reps.binary_search(r).expect("a traced representative")];
            let inv = h.inverse();
            for o in 0..grid.cells() {
                let src = inv.apply(grid, o);
                out[nc * o..nc * o + nc].copy_from_slice(&slice[nc * src..nc * src + nc]);
            }
            *s
        })
        .collect()
}

/// The maps of `group` that fix cell `r` (the z-mirror on the middle row, a mirror through
/// `r`'s azimuth): `r`'s own slice is averaged over them.
fn stabilizer(group: &[CellMap], grid: Grid, r: usize) -> Vec<CellMap> {
    group
        .iter()
        .filter(|g| g.apply(grid, r) == r)
        .copied()
        .collect()
}

/// Traces the representatives `reps` of a whole table with reciprocal estimates
/// ([`crate::reciprocity`]) and returns each one's slice, every entry the fixed-weight mean of
/// its forward and reciprocal estimates, with its sums; `None` when cancelled.
fn trace_reciprocal(
    setup: &Setup,
    reps: &[usize],
    group: &[CellMap],
    sg: &SplatGrid,
    new_acc: impl Fn() -> Acc + Send + Sync,
    progress: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Option<Vec<(Vec<f32>, [f64; 5])>> {
    let grid = setup.grid;
    let nc = setup.record.channels();
    let pairing = Pairing::new(setup.cs, grid, setup.symmetry);
    let stopped = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let traced: Vec<(Vec<f32>, Vec<f32>, [f64; 5])> = reps
        .par_iter()
        .map_init(new_acc, |acc, &r| {
            if stopped() {
                return (Vec::new(), Vec::new(), [0.0; 5]);
            }
            let stab = stabilizer(group, grid, r);
            let t = trace_both(setup, r, acc, sg, &pairing, &stab, cancel);
            progress(1);
            t
        })
        .collect();
    if stopped() {
        return None;
    }
    let mut slot = vec![usize::MAX; grid.cells()];
    for (j, &r) in reps.iter().enumerate() {
        slot[r] = j;
    }
    let mut forward = Vec::with_capacity(reps.len());
    let mut recip = Vec::with_capacity(reps.len());
    let mut sums = Vec::with_capacity(reps.len());
    for (f, r, s) in traced {
        forward.push(f);
        recip.push(r);
        sums.push(s);
    }
    forward
        .par_iter_mut()
        .zip(sums.par_iter_mut())
        .zip(reps.par_iter())
        .for_each(|((f, s), &r)| {
            let mut energy = 0.0;
            for x in 0..grid.cells() {
                let l = pairing.forward_weight(r, x);
                let v = &mut f[nc * x..nc * x + nc];
                if l < 1.0 {
                    let (q, y) = pairing.partner(r, x);
                    let back = &recip[slot[q]][nc * y..nc * y + nc];
                    for (a, b) in v.iter_mut().zip(back) {
                        *a = (l * *a as f64 + (1.0 - l) * *b as f64) as f32;
                    }
                }
                let c = v.iter().map(|a| *a as f64);
                energy += cell_noise(&setup.record, sg.omega[x / grid.n_phi], c.clone(), c).1;
            }
            // The mean of the halves' squares is c^2 + d^2 / 4 (module docs).
            s[1] = energy * sg.omega[r / grid.n_phi] + s[0] / 4.0;
        });
    Some(forward.into_iter().zip(sums).collect())
}

/// Traces cell `k` of a reciprocal run: its forward slice and its column of reciprocal
/// estimates (both averaged over the maps `stab` that fix `k`), and its sums, whose `diff2`
/// is the weighted one of [`crate::reciprocity`] and whose `full2` is left to the caller.
fn trace_both(
    setup: &Setup,
    k: usize,
    acc: &mut Acc,
    sg: &SplatGrid,
    pairing: &Pairing,
    stab: &[CellMap],
    cancel: Option<&AtomicBool>,
) -> (Vec<f32>, Vec<f32>, [f64; 5]) {
    let grid = setup.grid;
    let nc = setup.record.channels();
    let s = trace_cell(setup, k, acc, sg, cancel);
    let samples = setup.samples;
    let (ne, no) = (samples.div_ceil(2) as f64, (samples / 2) as f64);
    // Forward even and odd, reciprocal even and odd, normalised like the table.
    let [fe, fo, re, ro] = &mut acc.dense;
    for &oc in &acc.touched {
        let oc = oc as usize;
        let om = sg.omega[oc / grid.n_phi];
        for o in nc * oc..nc * oc + nc {
            fe[o] = std::mem::take(&mut acc.even[o]) / (ne * om);
            fo[o] = std::mem::take(&mut acc.odd[o]) / (no * om);
            re[o] = std::mem::take(&mut acc.rec_even[o]) / (ne * om);
            ro[o] = std::mem::take(&mut acc.rec_odd[o]) / (no * om);
        }
        acc.seen[oc] = false;
    }
    acc.touched.clear();
    if stab.len() > 1 {
        for v in [&mut *fe, &mut *fo, &mut *re, &mut *ro] {
            let avg = averaged(|i| v[i], v.len(), stab, grid, nc);
            v.copy_from_slice(&avg);
        }
    }
    let mut diff2 = 0.0;
    for o in 0..grid.cells() {
        let om = sg.omega[o / grid.n_phi];
        let r = nc * o..nc * o + nc;
        let lf = pairing.forward_weight(k, o);
        let lr = 1.0 - pairing.forward_weight(o, k);
        let (e, h) = (r.clone().map(|i| lf * fe[i]), r.clone().map(|i| lf * fo[i]));
        diff2 += cell_noise(&setup.record, om, e, h).0;
        if lr > 0.0 {
            let (e, h) = (r.clone().map(|i| lr * re[i]), r.clone().map(|i| lr * ro[i]));
            diff2 += cell_noise(&setup.record, om, e, h).0;
        }
    }
    let mean = |e: &mut Vec<f64>, h: &mut Vec<f64>| -> Vec<f32> {
        let m = e
            .iter()
            .zip(h.iter())
            .map(|(a, b)| ((ne * a + no * b) / samples as f64) as f32)
            .collect();
        e.fill(0.0);
        h.fill(0.0);
        m
    };
    let (forward, recip) = (mean(fe, fo), mean(re, ro));
    let w = sg.omega[k / grid.n_phi];
    (forward, recip, [diff2 * w, 0.0, s[0], s[1], s[2]])
}

/// The average over the maps `stab` of a slice of `len` values whose entry `i` is `get(i)`.
fn averaged(
    get: impl Fn(usize) -> f64,
    len: usize,
    stab: &[CellMap],
    grid: Grid,
    nc: usize,
) -> Vec<f64> {
    let mut avg = vec![0.0f64; len];
    for g in stab {
        for o in 0..grid.cells() {
            let src = g.apply(grid, o);
            for c in 0..nc {
                avg[nc * o + c] += get(nc * src + c);
            }
        }
    }
    let m = stab.len() as f64;
    avg.iter_mut().for_each(|a| *a /= m);
    avg
}

/// Traces representative `r`, which the maps `stab` (more than the identity) leave in place,
/// and averages its slice over them: exactly symmetric and less noisy. The noise estimate is
/// taken on the averaged halves, so that it describes the stored slice.
fn trace_self_symmetric(
    setup: &Setup,
    r: usize,
    acc: &mut Acc,
    sg: &SplatGrid,
    stab: &[CellMap],
    cancel: Option<&AtomicBool>,
) -> (Vec<f32>, [f64; 5]) {
    let grid = setup.grid;
    let nc = setup.record.channels();
    let n = grid.cells() * nc;
    let mut slice = vec![0.0f32; n];
    let (mut he, mut ho) = (vec![0.0f64; n], vec![0.0f64; n]);
    let mut s = finish_cell(
        setup,
        r,
        acc,
        &mut slice,
        sg,
        cancel,
        Some((&mut he, &mut ho)),
    );
    let (mut ae, mut ao) = (vec![0.0f64; n], vec![0.0f64; n]);
    for g in stab {
        for o in 0..grid.cells() {
            let src = g.apply(grid, o);
            for c in 0..nc {
                ae[nc * o + c] += he[nc * src + c];
                ao[nc * o + c] += ho[nc * src + c];
            }
        }
    }
    let (mut d2, mut f2) = (0.0, 0.0);
    let m = stab.len() as f64;
    for o in 0..grid.cells() {
        let range = nc * o..nc * o + nc;
        let (d, f) = cell_noise(
            &setup.record,
            sg.omega[o / grid.n_phi],
            range.clone().map(|i| ae[i] / m),
            range.map(|i| ao[i] / m),
        );
        d2 += d;
        f2 += f;
    }
    let w = sg.omega[r / grid.n_phi];
    s[0] = d2 * w;
    s[1] = f2 * w;
    average_over(&mut slice, stab, grid, nc);
    (slice, s)
}

/// Replaces `slice` by its average over the maps `stab` of the outgoing cells.
fn average_over(slice: &mut [f32], stab: &[CellMap], grid: Grid, nc: usize) {
    let avg = averaged(|i| slice[i] as f64, slice.len(), stab, grid, nc);
    for (v, a) in slice.iter_mut().zip(&avg) {
        *v = *a as f32;
    }
}

impl PartSums {
    /// The sums of the cells' `[diff2, full2, lost, missed, microfacet_loss]` over `paths`
    /// traced paths (the time is set by the caller).
    fn of_cells(per: &[[f64; 5]], paths: u64) -> Self {
        let mut sums = PartSums {
            paths,
            seconds: 0.0,
            diff2: 0.0,
            full2: 0.0,
            lost: 0.0,
            missed: 0.0,
            microfacet_loss: 0.0,
        };
        for p in per {
            sums.diff2 += p[0];
            sums.full2 += p[1];
            sums.lost += p[2];
            sums.missed += p[3];
            sums.microfacet_loss += p[4];
        }
        sums
    }
}

/// Traces incoming cell `k` and writes its slice; returns its solid-angle weighted noise
/// sums and loss fractions `[diff2, full2, lost, missed, microfacet_loss]`.
fn finish_cell(
    setup: &Setup,
    k: usize,
    acc: &mut Acc,
    slice: &mut [f32],
    sg: &SplatGrid,
    cancel: Option<&AtomicBool>,
    mut halves: Option<(&mut [f64], &mut [f64])>,
) -> [f64; 5] {
    let omega = &sg.omega;
    let (grid, samples) = (setup.grid, setup.samples);
    let s = trace_cell(setup, k, acc, sg, cancel);
    let (ne, no) = (samples.div_ceil(2) as f64, (samples / 2) as f64);
    let (mut diff2, mut full2) = (0.0, 0.0);
    let nc = setup.record.channels();
    for &oc in &acc.touched {
        let oc = oc as usize;
        let om = omega[oc / grid.n_phi];
        let r = nc * oc..nc * oc + nc;
        let (even, odd) = (&acc.even, &acc.odd);
        let (d, f) = cell_noise(
            &setup.record,
            om,
            r.clone().map(|o| even[o] / (ne * om)),
            r.clone().map(|o| odd[o] / (no * om)),
        );
        diff2 += d;
        full2 += f;
        for o in r {
            slice[o] = ((acc.even[o] + acc.odd[o]) / (samples as f64 * om)) as f32;
            if let Some((he, ho)) = halves.as_mut() {
                he[o] = acc.even[o] / (ne * om);
                ho[o] = acc.odd[o] / (no * om);
            }
            acc.even[o] = 0.0;
            acc.odd[o] = 0.0;
        }
        acc.seen[oc] = false;
    }
    acc.touched.clear();
    let w = omega[k / grid.n_phi];
    [diff2 * w, full2 * w, s[0], s[1], s[2]]
}

/// The split-half sums of one outgoing cell (solid angle `om`) from its channels' even and odd
/// half-table values: the RGB table's noise is taken per channel, the recolourable record's on
/// the clear table (the sum of its weight channels).
fn cell_noise(
    record: &Record,
    om: f64,
    e: impl Iterator<Item = f64>,
    h: impl Iterator<Item = f64>,
) -> (f64, f64) {
    let (mut diff2, mut full2, mut e_sum, mut h_sum) = (0.0, 0.0, 0.0, 0.0);
    for (c, (e, h)) in e.zip(h).enumerate() {
        if *record == Record::Rgb {
            diff2 += (e - h) * (e - h) * om;
            full2 += 0.5 * (e * e + h * h) * om;
        } else if record.is_weight(c) {
            e_sum += e;
            h_sum += h;
        }
    }
    if *record != Record::Rgb {
        diff2 += (e_sum - h_sum) * (e_sum - h_sum) * om;
        full2 += 0.5 * (e_sum * e_sum + h_sum * h_sum) * om;
    }
    (diff2, full2)
}

/// Per-thread accumulators of one incoming cell's paths (weights per outgoing cell and
/// channel for the even and the odd paths, and which outgoing cells were reached).
struct Acc {
    even: Vec<f64>,
    odd: Vec<f64>,
    /// The reciprocal estimates' halves (empty unless the setup is reciprocal).
    rec_even: Vec<f64>,
    rec_odd: Vec<f64>,
    /// A reciprocal cell's four normalised halves, dense (empty unless reciprocal).
    dense: [Vec<f64>; 4],
    seen: Vec<bool>,
    touched: Vec<u32>,
    region: Region,
}

/// One path's half of an incoming cell's accumulator: weights per outgoing cell and channel,
/// and which cells were reached.
struct HalfBins<'a> {
    cells: &'a filum_core::frame::CellLocator,
    record: &'a Record<'a>,
    buf: &'a mut [f64],
    seen: &'a mut [bool],
    touched: &'a mut Vec<u32>,
    rec: Option<RecBins<'a>>,
}

/// One path's half of the reciprocal estimates ([`crate::reciprocity`]): the exit into cell
/// `I` also estimates the entry `[I, O]` of the path's incoming cell `O`, with its weight times
/// `A(w_s) / A(w_e)`. Indexed by the exit cell, like the forward half.
struct RecBins<'a> {
    buf: &'a mut [f64],
    cs: &'a CrossSection,
    /// `A(w_s)` of the path's start.
    area_start: f64,
}

impl HalfBins<'_> {
    /// Adds `weight` (in-material `length`) to outgoing cell `oc`.
    #[inline]
    fn add(&mut self, oc: usize, weight: &[f64; 3], length: f64) {
        if !self.seen[oc] {
            self.seen[oc] = true;
            self.touched.push(oc as u32);
        }
        let nc = self.record.channels();
        self.record
            .deposit(&mut self.buf[oc * nc..oc * nc + nc], weight, length);
    }

    /// Adds an exit along `wo` to its outgoing cell.
    #[inline]
    fn bin(&mut self, wo: glam::DVec3, weight: &[f64; 3], length: f64) {
        let grid = self.cells.grid();
        let (to, po) = self.cells.cell_of_vec(wo);
        let oc = to * grid.n_phi + po;
        self.add(oc, weight, length);
        // A polar exit row's reciprocal estimates have weight 0 (unbounded variance).
        if let Some(r) = self
            .rec
            .as_mut()
            .filter(|_| to != 0 && to + 1 != grid.n_theta)
        {
            let ratio = r.area_start / reciprocity::projected_area(r.cs, wo).max(1e-300);
            let nc = self.record.channels();
            self.record.deposit(
                &mut r.buf[oc * nc..oc * nc + nc],
                &weight.map(|w| w * ratio),
                length,
            );
        }
    }
}

/// The goniometer's [`ExitSink`] for splatting: one path's splats into its half.
struct CellSink<'a> {
    sg: &'a SplatGrid,
    bins: HalfBins<'a>,
    region: &'a mut Region,
}

impl ExitSink for CellSink<'_> {
    fn enabled(&self) -> bool {
        true
    }

    fn takes(&self, first: &crate::microsurface::Vertex) -> bool {
        splat::worth_splatting(self.sg.grid(), splat::lobe_width(first))
    }

    fn splat(&mut self, lobe: &Lobe) {
        let bins = &mut self.bins;
        splat::splat(self.sg, lobe, self.region, |oc, x| {
            // The accumulator holds weights (divided by samples * Omega later): the cell's
            // integral of the density is the expected weight fraction landing there.
            bins.add(oc, &lobe.weight.map(|v| v * x), lobe.length);
        })
    }
}

/// How many cells a rough lobe of this fiber spans on this grid, counted where splitting acts:
/// `alpha (180 / pi) / res_deg * hull_fraction` (the hull fraction: the share of the outer
/// outline where leaving is final). 0 for a smooth fiber, one with scales, or
/// single-scattering interfaces.
pub fn split_lobe_cells(cs: &CrossSection, optics: &Optics, grid: Grid) -> f64 {
    if optics.tilt != 0.0 || !optics.multiple_scattering {
        return 0.0;
    }
    optics.alpha.to_degrees() / grid.res_deg() * cs.hull_fraction()
}

/// Walks into which [`Estimator::Split`] splits an interface through which leaving is final:
/// one more than [`split_lobe_cells`], rounded, 2 to 8. Measured (docs/simulate.md): the
/// whole cotton table at 2 degrees (2.1 cells) reaches a given noise fastest with 3 walks
/// (1.2x binning; 2 walks 1.1x, 4 1.1x, 6 1.0x), a rough ellipse at alpha 0.3 (8.6 cells)
/// with 8 (1.7x; 4 walks 1.4x).
pub fn split_walks(cs: &CrossSection, optics: &Optics, grid: Grid) -> u32 {
    (split_lobe_cells(cs, optics, grid) + 1.0)
        .round()
        .clamp(2.0, 8.0) as u32
}

/// The goniometer's [`ExitSink`] for splitting: one path's split copies binned into its half.
struct SplitSink<'a> {
    bins: HalfBins<'a>,
    walks: u32,
}

impl ExitSink for SplitSink<'_> {
    fn enabled(&self) -> bool {
        false
    }
    fn takes(&self, _: &crate::microsurface::Vertex) -> bool {
        false
    }
    fn splat(&mut self, _: &Lobe) {}
    fn splits(&self) -> u32 {
        self.walks
    }
    fn exit(&mut self, wo: glam::DVec3, weight: &[f64; 3], length: f64) {
        self.bins.bin(wo, weight, length);
    }
}

/// Traces the paths of incoming cell `k` into the even/odd accumulators (weights per outgoing
/// cell and channel); returns the fractions lost, missed and lost to microfacets.
fn trace_cell(
    setup: &Setup,
    k: usize,
    acc: &mut Acc,
    sg: &SplatGrid,
    cancel: Option<&AtomicBool>,
) -> [f64; 3] {
    let grid = setup.grid;
    let (ti, pi) = (k / grid.n_phi, k % grid.n_phi);
    let mut rng = cell_rng(setup.seed, k);
    let (mut lost, mut missed, mut mf) = (0.0, 0u64, 0.0);
    let walks = split_walks(setup.cs, setup.optics, grid);
    let mut points = CellPoints::new(setup.sampler, setup.seed, k);
    for s in 0..setup.samples {
        // An interrupted cell is thrown away: stop it early.
        if s % 4096 == 4095 && cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            break;
        }
        let even = s % 2 == 0;
        let mut st = PathUniforms::new(&mut rng, points.point(s));
        let wi = grid.point_in_cell(ti, pi, [st.next(), st.next()]);
        let v = wi.to_vec();
        // The offset spans the outline's extent across the beam's 2D direction.
        let s2 = (v.x * v.x + v.y * v.y).sqrt().max(1e-300);
        let (lo, hi) = setup.cs.extent([-v.x / s2, -v.y / s2]);
        let h = lo + (hi - lo) * st.next();
        let mut bins = HalfBins {
            cells: &sg.cells,
            record: &setup.record,
            buf: if even { &mut acc.even } else { &mut acc.odd },
            seen: &mut acc.seen,
            touched: &mut acc.touched,
            rec: setup.reciprocal.then(|| RecBins {
                buf: if even {
                    &mut acc.rec_even
                } else {
                    &mut acc.rec_odd
                },
                cs: setup.cs,
                area_start: (hi - lo) * s2,
            }),
        };
        let path = || st.next();
        let (end, loss) = match setup.estimator {
            Estimator::Bin => trace_with(setup.cs, setup.optics, v, h, path, &mut NoSplat),
            Estimator::Splat => {
                let mut sink = CellSink {
                    sg,
                    bins,
                    region: &mut acc.region,
                };
                let r = trace_with(setup.cs, setup.optics, v, h, path, &mut sink);
                bins = sink.bins;
                r
            }
            Estimator::Split => {
                let mut sink = SplitSink { bins, walks };
                let r = trace_with(setup.cs, setup.optics, v, h, path, &mut sink);
                bins = sink.bins;
                r
            }
        };
        mf += (loss[0] + loss[1] + loss[2]) / 3.0;
        match end {
            PathEnd::Exit {
                wo, weight, length, ..
            } => bins.bin(wo, &weight, length),
            PathEnd::Lost { weight } => lost += (weight[0] + weight[1] + weight[2]) / 3.0,
            PathEnd::Missed => missed += 1,
            PathEnd::MicrofacetLost { .. } | PathEnd::Absorbed | PathEnd::Splatted => {}
        }
    }
    let n = setup.samples as f64;
    [lost / n, missed as f64 / n, mf / n]
}

/// Joins parts that cover every incoming cell once into a table.
pub fn assemble(meta: TableMeta, mut parts: Vec<Part>) -> Result<(Table, SimulationReport)> {
    let grid = meta.validate().map_err(Error::input)?;
    parts.sort_by_key(|p| p.cells.start);
    let mut next = 0;
    for p in &parts {
        if p.cells.start != next {
            return Err(Error::input(format!(
                "incoming cells {}..{} are {}",
                next.min(p.cells.start),
                next.max(p.cells.start),
                if p.cells.start > next {
                    "missing"
                } else {
                    "covered twice"
                }
            )));
        }
        next = p.cells.end;
    }
    if next != grid.cells() {
        return Err(Error::input(format!(
            "incoming cells {next}..{} are missing",
            grid.cells()
        )));
    }
    let mut sums = parts[0].sums.clone();
    for p in &parts[1..] {
        sums = sums.add(&p.sums);
    }
    let values = if parts.len() == 1 {
        parts.pop().expect("one part").values
    } else {
        let mut v = Vec::with_capacity(grid.cells() * grid.cells() * meta.channels);
        for p in parts {
            v.extend_from_slice(&p.values);
        }
        v
    };
    Ok((Table::new(meta, values)?, sums.report(grid.cells())))
}

/// Tabulates a fiber on `grid` with `samples` paths per incoming cell (all cells).
pub fn simulate(
    cs: &CrossSection,
    optics: &Optics,
    grid: Grid,
    samples: u64,
    seed: u64,
    source: Source,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(Table, SimulationReport)> {
    let setup = Setup::plain(cs, optics, grid, samples, seed);
    let part = simulate_cells(&setup, 0..grid.cells(), progress, None)?;
    assemble(setup.table_meta(source), vec![part])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cross_section::shapes;
    use crate::transport::Roulette;
    use filum_core::check;

    #[test]
    fn the_preferred_estimator_follows_the_measurements() {
        // docs/simulate.md: splitting is faster to a given noise for cotton at 2 and 4 degrees,
        // silk at 2 and a rough ellipse (alpha 0.3) at 2 and 10; binning for polyester,
        // nylon, viscose and wool at 2 degrees.
        let grid = |r| Grid::from_res_deg(r).unwrap();
        let want = [
            ("cotton", 2.0, Estimator::Split),
            ("cotton", 4.0, Estimator::Split),
            ("silk", 2.0, Estimator::Split),
            ("polyester", 2.0, Estimator::Bin),
            ("nylon", 2.0, Estimator::Bin),
            ("viscose", 2.0, Estimator::Bin),
            ("wool", 2.0, Estimator::Bin),
        ];
        for (name, res, e) in want {
            let f = crate::fiber::preset(name).unwrap();
            let (cs, optics) = f.build(0.0).unwrap();
            eprintln!("{name}: hull fraction {:.3}", cs.hull_fraction());
            assert_eq!(
                Estimator::preferred(&cs, &optics, grid(res)),
                e,
                "{name} at {res}"
            );
        }
        let cs = CrossSection::new(shapes::ellipse(14.0, 10.0, 256), vec![]).unwrap();
        assert_eq!(cs.hull_fraction(), 1.0);
        let rough = Optics {
            alpha: 0.3,
            ..Optics::smooth(1.5, [0.01, 0.02, 0.04])
        };
        for res in [2.0, 10.0] {
            assert_eq!(
                Estimator::preferred(&cs, &rough, grid(res)),
                Estimator::Split
            );
        }
        // The walks measured best: 3 for cotton at 2 degrees, 8 for the rough ellipse.
        let (cotton, cotton_optics) = crate::fiber::preset("cotton").unwrap().build(1.0).unwrap();
        assert_eq!(split_walks(&cotton, &cotton_optics, grid(2.0)), 3);
        assert_eq!(split_walks(&cs, &rough, grid(2.0)), 8);
    }

    fn source() -> Source {
        Source {
            kind: "simulated".into(),
            model: "test".into(),
            params: serde_json::Value::Null,
        }
    }

    fn optics(sigma: f64) -> Optics {
        Optics::smooth(1.55, [0.0, sigma, 2.0 * sigma])
    }

    /// Perfectly smooth outlines with few vertices: facets send each one's share of a beam
    /// into a single direction, interpolated normals spread it as the true curve does. With
    /// smooth normals the coarse polygon's table must equal a fine (or exact) one's within
    /// the noise, on a convex circle (every exit final) and on a kidney with a lumen (concave:
    /// paths leave and re-enter, and meet the hole's normals from inside); with facet normals
    /// it must not, so the test can tell the two apart.
    #[test]
    fn smooth_normals_remove_the_facet_error() {
        use crate::cross_section::Outline;
        let grid = Grid::from_res_deg(10.0).unwrap();
        let o = optics(0.01);
        let run = |cs: &CrossSection, paths, seed| {
            simulate(cs, &o, grid, paths, seed, source(), &|_| {}).unwrap()
        };
        let facets = |o: Outline| Outline { normals: None, ..o };
        let kidney = |n, lumen_n| {
            (
                shapes::kidney(24.0, 14.0, 0.3, n),
                shapes::ellipse(6.0, 1.5, lumen_n),
            )
        };
        let cases = [
            (
                "circle",
                3000,
                CrossSection::circle(20.0).unwrap(),
                CrossSection::new(shapes::circle(20.0, 40), vec![]).unwrap(),
                CrossSection::new(facets(shapes::circle(20.0, 40)), vec![]).unwrap(),
            ),
            {
                let (fine, fine_lumen) = kidney(2048, 512);
                let (coarse, lumen) = kidney(96, 48);
                (
                    "kidney with a lumen",
                    8000,
                    CrossSection::new(fine, vec![fine_lumen]).unwrap(),
                    CrossSection::new(coarse.clone(), vec![lumen.clone()]).unwrap(),
                    CrossSection::new(facets(coarse), vec![facets(lumen)]).unwrap(),
                )
            },
        ];
        for (name, paths, reference, smooth, facet) in cases {
            let (t_ref, r_ref) = run(&reference, paths, 1);
            let (t_smooth, r_smooth) = run(&smooth, paths, 2);
            let (t_facet, r_facet) = run(&facet, paths, 2);
            // A half table's noise is sqrt(2) times the whole one's, so the difference of two
            // independent tables has the mean square of their split-half figures.
            let noise = |a: f64, b: f64| ((a * a + b * b) / 2.0).sqrt();
            let (n_smooth, n_facet) = (
                noise(r_ref.split_half_nrmse, r_smooth.split_half_nrmse),
                noise(r_ref.split_half_nrmse, r_facet.split_half_nrmse),
            );
            let d_smooth = filum_core::compare::table_nrmse(&t_ref, &t_smooth).unwrap();
            let d_facet = filum_core::compare::table_nrmse(&t_ref, &t_facet).unwrap();
            eprintln!(
                "{name}: smooth normals {d_smooth:.4} (noise {n_smooth:.4}), facets \
                 {d_facet:.4} (noise {n_facet:.4})"
            );
            // Measured: circle 0.997 and 2.34 times the noise, kidney 0.995 and 1.27.
            assert!(
                d_smooth < 1.1 * n_smooth,
                "{name}: {d_smooth} vs {n_smooth}"
            );
            assert!(d_facet > 1.2 * n_facet, "{name}: {d_facet} vs {n_facet}");
            // Every path still leaves with its whole weight.
            for (t, r) in [(&t_smooth, &r_smooth), (&t_facet, &r_facet)] {
                let a = t.albedo_per_cell();
                let worst = (0..grid.cells()).map(|k| a[3 * k]).fold(1.0, f64::min);
                assert!(
                    worst > 0.97 && r.energy_lost < 1e-3,
                    "{name}: {worst} {r:?}"
                );
            }
        }
    }

    #[test]
    fn white_furnace_for_smooth_shapes() {
        let grid = Grid::from_res_deg(30.0).unwrap();
        for (name, o) in [
            ("circle", shapes::circle(20.0, 128)),
            ("kidney", shapes::kidney(24.0, 14.0, 0.3, 128)),
            ("trilobal", shapes::trilobal(12.0, 0.3, 128)),
        ] {
            let cs = CrossSection::new(o, vec![]).unwrap();
            let (t, r) = simulate(&cs, &optics(0.0), grid, 2000, 5, source(), &|_| {}).unwrap();
            let albedo = t.albedo_per_cell();
            for k in 0..grid.cells() {
                let a = albedo[3 * k];
                // Every path leaves or is counted as lost: albedo + lost = 1 up to the misses.
                assert!(
                    (1.0 - 0.02..=1.0 + 1e-6).contains(&a),
                    "{name}, cell {k}: albedo {a}"
                );
            }
            assert!(r.energy_lost < 0.01 && r.missed < 1e-3, "{name}: {r:?}");
        }
    }

    #[test]
    fn rough_furnace_accounts_for_every_joule() {
        let grid = Grid::from_res_deg(30.0).unwrap();
        let cs = CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![]).unwrap();
        for alpha in [0.05, 0.2, 0.5] {
            for multiple in [false, true] {
                // Roulette off: the bookkeeping is then exact path by path, not only on average.
                let o = Optics {
                    alpha,
                    roulette: Roulette::Off,
                    multiple_scattering: multiple,
                    ..optics(0.0)
                };
                let (t, r) = simulate(&cs, &o, grid, 2000, 3, source(), &|_| {}).unwrap();
                let a = check::albedo_mean_per_cell(&t);
                let mean = a.iter().sum::<f64>() / a.len() as f64;
                let total = mean + r.microfacet_loss + r.energy_lost + r.missed;
                // Exact up to the f32 rounding of the stored table.
                assert!(
                    (total - 1.0).abs() < 1e-6,
                    "alpha {alpha}: albedo {mean} + losses {r:?} = {total}"
                );
                if multiple {
                    // The walk on the microsurface returns the energy single scattering loses.
                    assert!(r.microfacet_loss < 1e-4, "alpha {alpha}: {r:?}");
                    let worst = a.iter().cloned().fold(f64::INFINITY, f64::min);
                    assert!(worst > 0.999, "alpha {alpha}: albedo down to {worst}");
                } else {
                    assert!(
                        r.microfacet_loss > 0.0 && r.microfacet_loss < 0.7,
                        "alpha {alpha}: {r:?}"
                    );
                }
                eprintln!(
                    "alpha {alpha} multiple {multiple}: albedo {mean:.4}, microfacet_loss {:.4}, \
                     lost {:.1e}, {:.2} M paths/s",
                    r.microfacet_loss,
                    r.energy_lost,
                    r.paths_per_s / 1e6
                );
            }
        }
    }

    #[test]
    fn symmetries_within_noise_and_thread_independence() {
        let grid = Grid::from_res_deg(20.0).unwrap();
        let cs = CrossSection::new(shapes::ellipse(24.0, 16.0, 128), vec![]).unwrap();
        let [(t1, r1), _] = filum_testing::on_one_and_two_threads(|| {
            simulate(&cs, &optics(0.02), grid, 4000, 9, source(), &|_| {}).unwrap()
        });
        let noise = r1.split_half_nrmse;
        let (m, rec) = (check::mirror_nrmse(&t1), check::reciprocity_nrmse(&t1));
        eprintln!("split_half {noise:.4}, mirror {m:.4}, reciprocity {rec:.4}");
        // split_half_nrmse is the noise of a half table, sqrt(2) times the full table's; a
        // comparison of the table with its mirror image carries sqrt(2) times the full table's
        // noise too: equal within a margin for binning.
        assert!(m < 1.5 * noise, "mirror_nrmse {m} vs noise {noise}");
        assert!(
            rec < 1.5 * noise,
            "reciprocity_nrmse {rec} vs noise {noise}"
        );
    }

    #[test]
    fn parts_join_into_the_whole_run() {
        let grid = Grid::from_res_deg(30.0).unwrap();
        let cs = CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![]).unwrap();
        let o = Optics {
            alpha: 0.1,
            ..optics(0.01)
        };
        let setup = Setup::plain(&cs, &o, grid, 500, 4);
        let meta = setup.table_meta(source());
        let whole = simulate_cells(&setup, 0..grid.cells(), &|_| {}, None).unwrap();
        let (tw, rw) = assemble(meta.clone(), vec![whole]).unwrap();
        let cuts = [0, 5, 31, 32, grid.cells()];
        let parts: Vec<Part> = cuts
            .windows(2)
            .rev()
            .map(|w| simulate_cells(&setup, w[0]..w[1], &|_| {}, None).unwrap())
            .collect();
        let (tp, rp) = assemble(meta.clone(), parts.clone()).unwrap();
        assert_eq!(tw.values(), tp.values());
        assert!((rw.split_half_nrmse - rp.split_half_nrmse).abs() < 1e-12);
        assert!((rw.microfacet_loss - rp.microfacet_loss).abs() < 1e-12);
        // Gaps and overlaps are refused.
        let e = assemble(meta.clone(), parts[1..].to_vec()).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
        let mut twice = parts.clone();
        twice.push(parts[2].clone());
        let e = assemble(meta, twice).unwrap_err();
        assert!(e.to_string().contains("covered twice"), "{e}");
        // Cancelled work is an interruption, not a table.
        let stop = AtomicBool::new(true);
        let e = simulate_cells(&setup, 0..4, &|_| {}, Some(&stop)).unwrap_err();
        assert!(matches!(e, Error::Interrupted(_)));
    }

    /// docs/conventions.md's nrmse of `g` against `f`, weighted by both cells' solid angles.
    fn table_nrmse(f: &Table, g: &Table) -> f64 {
        let grid = f.grid();
        let (mut num, mut den) = (0.0, 0.0);
        for (i, (a, b)) in f.values().iter().zip(g.values()).enumerate() {
            let [ti, _, to, _, _] = f.unflatten(i);
            let w = grid.cell_solid_angle(ti) * grid.cell_solid_angle(to);
            num += ((*b - *a) as f64).powi(2) * w;
            den += (*a as f64).powi(2) * w;
        }
        (num / den).sqrt()
    }

    #[test]
    fn split_half_noise_describes_the_stored_table_under_symmetry() {
        // The noise of two independent runs, nrmse(a, b) / sqrt 2, is what split_half_nrmse /
        // sqrt 2 claims for each: also when slices are averaged over the maps that fix them
        // (the z-mirror row, mirrors through a cell's azimuth), after which the halves'
        // estimate must be taken on the averaged halves.
        // A circle: every traced cell is fixed by the mirror through its own azimuth.
        let grid = Grid::from_res_deg(20.0).unwrap();
        let cs = CrossSection::circle(20.0).unwrap();
        let o = Optics {
            alpha: 0.1,
            ..optics(0.01)
        };
        let run = |seed| {
            let setup = Setup {
                symmetry: FiberSymmetry::detect(&cs, &o),
                ..Setup::plain(&cs, &o, grid, 2000, seed)
            };
            let part = simulate_cells(&setup, 0..grid.cells(), &|_| {}, None).unwrap();
            assemble(setup.table_meta(source()), vec![part]).unwrap()
        };
        let ((a, ra), (b, rb)) = (run(1), run(2));
        let measured = table_nrmse(&a, &b) / std::f64::consts::SQRT_2;
        let claimed = 0.5 * (ra.split_half_nrmse + rb.split_half_nrmse) / std::f64::consts::SQRT_2;
        // Measured: 0.073 claimed against 0.063 (+17 %, not yet explained); taking the
        // estimate before the averaging claimed 0.098 (+57 %).
        assert!(
            (claimed / measured - 1.0).abs() < 0.25,
            "claimed noise {claimed:.4}, measured {measured:.4}"
        );
    }

    #[test]
    fn sobol_points_lower_a_round_fibers_noise_keep_its_table_and_stay_honest() {
        // A rough dyed circle, binned: where a path goes is decided by its launch and its first
        // events, which the Sobol sampler spreads evenly over each half's paths.
        let grid = Grid::from_res_deg(10.0).unwrap();
        let cs = CrossSection::circle(20.0).unwrap();
        let o = Optics {
            alpha: 0.03,
            ..optics(0.01)
        };
        let run = |sampler, seed| {
            let setup = Setup {
                symmetry: FiberSymmetry::detect(&cs, &o),
                reciprocal: true,
                sampler,
                ..Setup::plain(&cs, &o, grid, 4000, seed)
            };
            let part = simulate_cells(&setup, 0..grid.cells(), &|_| {}, None).unwrap();
            assemble(setup.table_meta(source()), vec![part]).unwrap()
        };
        let ((s1, rs1), (s2, rs2)) = (run(Sampler::Sobol, 1), run(Sampler::Sobol, 2));
        let (r1, rr1) = run(Sampler::Random, 1);
        let own = |r: &SimulationReport| r.split_half_nrmse / std::f64::consts::SQRT_2;
        eprintln!(
            "split-half noise: sobol {:.4} {:.4}, random {:.4}",
            rs1.split_half_nrmse, rs2.split_half_nrmse, rr1.split_half_nrmse
        );
        // Less noise: measured 0.69x the random sampler's (0.057 against 0.083).
        assert!(rs1.split_half_nrmse < 0.85 * rr1.split_half_nrmse);
        // The same table: Sobol against random within their combined noise (measured 0.067
        // against 0.071).
        let d = table_nrmse(&s1, &r1);
        let both = own(&rs1).hypot(own(&rr1));
        assert!(d < 1.3 * both, "sobol vs random {d:.4}, noise {both:.4}");
        // Honest: two Sobol tables of other seeds differ as their split-half noise says
        // (measured 0.040, claimed 0.043).
        let measured = table_nrmse(&s1, &s2) / std::f64::consts::SQRT_2;
        let claimed = 0.5 * (own(&rs1) + own(&rs2));
        assert!(
            (claimed / measured - 1.0).abs() < 0.2,
            "claimed {claimed:.4}, measured {measured:.4}"
        );
    }

    #[test]
    fn a_table_traced_in_rounds_is_as_noisy_as_it_says() {
        // The smooth round fiber of the test above, traced to a target noise in rounds that
        // double (500, 500, 1000, 2000, ... paths per cell, each round its own seed; the
        // planner would take two or three long ones): independent runs differ
        // as their split-half figures claim. Rounds whose Sobol scrambles coincide (the bug of
        // `sampler::scramble_seed`'s doc) make the claim too low.
        let grid = Grid::from_res_deg(10.0).unwrap();
        let cs = CrossSection::circle(20.0).unwrap();
        let o = Optics {
            alpha: 0.03,
            ..optics(0.01)
        };
        let run = |seed| {
            let setup = Setup {
                symmetry: FiberSymmetry::detect(&cs, &o),
                reciprocal: true,
                ..Setup::plain(&cs, &o, grid, 500, seed)
            };
            let plan = crate::rounds::Plan {
                next: &|s: &crate::rounds::SoFar, _| s.total,
                target: 0.03,
                max_seconds: None,
            };
            let (part, outcome) =
                crate::rounds::trace_in_rounds(&setup, &plan, &mut |_, _, _| {}, &|_| {}, None)
                    .unwrap();
            assert!(outcome.rounds.len() >= 4, "{} rounds", outcome.rounds.len());
            assemble(setup.table_meta(source()), vec![part]).unwrap()
        };
        let (mut claimed2, mut measured2) = (0.0, 0.0);
        let pairs = 6;
        for p in 0..pairs {
            let ((a, ra), (b, rb)) = (run(11 + 2 * p), run(12 + 2 * p));
            claimed2 += 0.5 * (ra.split_half_nrmse.powi(2) + rb.split_half_nrmse.powi(2));
            measured2 += table_nrmse(&a, &b).powi(2);
        }
        let ratio = (measured2 / claimed2).sqrt();
        eprintln!("rounds: measured / claimed noise {ratio:.4}");
        // Measured 1.003 (0.999-1.015 on other seeds); 1.064 with the coinciding scrambles.
        assert!((ratio - 1.0).abs() < 0.03, "measured / claimed {ratio:.4}");
    }

    #[test]
    fn symmetric_runs_trace_fewer_cells_and_agree_with_full_runs() {
        let grid = Grid::from_res_deg(20.0).unwrap();
        for (cs, expect_traced) in [
            (
                CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![]).unwrap(),
                // z-mirror and x -> -x: 9 rows -> 5, 18 columns -> 9 or 10.
                50,
            ),
            // Circular and z-mirror: one cell per row, 5 rows.
            (CrossSection::circle(15.0).unwrap(), 5),
        ] {
            let o = Optics {
                alpha: 0.1,
                ..optics(0.01)
            };
            let base = Setup::plain(&cs, &o, grid, 3000, 5);
            let sym = Setup {
                symmetry: FiberSymmetry::detect(&cs, &o),
                ..base
            };
            assert_eq!(sym.traced_cells(0..grid.cells()), expect_traced);
            let meta = base.table_meta(source());
            let full = simulate_cells(&base, 0..grid.cells(), &|_| {}, None).unwrap();
            let (tf, rf) = assemble(meta.clone(), vec![full]).unwrap();
            let part = simulate_cells(&sym, 0..grid.cells(), &|_| {}, None).unwrap();
            assert_eq!(part.sums.paths, 3000 * expect_traced as u64);
            let (ts, _) = assemble(meta.clone(), vec![part]).unwrap();
            // Exactly symmetric, and equal to the full run within the noise.
            assert_eq!(check::mirror_nrmse(&ts), 0.0);
            let d = table_nrmse(&tf, &ts);
            assert!(
                d < 1.5 * rf.split_half_nrmse,
                "{d} vs noise {}",
                rf.split_half_nrmse
            );
            // Ranges of a symmetric run join into the whole symmetric run.
            let parts = [0..7, 7..grid.cells()]
                .into_iter()
                .map(|r| simulate_cells(&sym, r, &|_| {}, None).unwrap())
                .collect();
            let (tp, _) = assemble(meta, parts).unwrap();
            assert_eq!(tp.values(), ts.values());
        }
    }

    #[test]
    fn tilted_scales_keep_reciprocity_and_break_the_mirror() {
        let grid = Grid::from_res_deg(20.0).unwrap();
        let cs = CrossSection::new(shapes::ellipse(20.0, 18.0, 128), vec![]).unwrap();
        let o = Optics {
            tilt: 5f64.to_radians(),
            alpha: 0.05,
            ..optics(0.01)
        };
        let (t, r) = simulate(&cs, &o, grid, 4000, 2, source(), &|_| {}).unwrap();
        let noise = r.split_half_nrmse;
        let (m, rec) = (check::mirror_nrmse(&t), check::reciprocity_nrmse(&t));
        eprintln!("tilted: noise {noise:.4}, reciprocity {rec:.4}, mirror {m:.4}, {r:?}");
        assert!(rec < 1.5 * noise, "reciprocity {rec} vs noise {noise}");
        assert!(
            m > 3.0 * noise,
            "mirror {m} should show the tilt (noise {noise})"
        );
        assert!(r.microfacet_loss < 1e-3, "{r:?}");
    }

    #[test]
    fn birefringent_fibers_conserve_energy_and_keep_their_symmetries() {
        let grid = Grid::from_res_deg(20.0).unwrap();
        let cs = CrossSection::new(shapes::ellipse(18.0, 14.0, 128), vec![]).unwrap();
        let o = Optics {
            birefringence: Some((1.725, 1.537)),
            alpha: 0.05,
            ..optics(0.0)
        };
        let (t, r) = simulate(&cs, &o, grid, 4000, 8, source(), &|_| {}).unwrap();
        let a = check::albedo_mean_per_cell(&t);
        assert!(a.iter().all(|v| (v - 1.0).abs() < 1e-3), "{r:?}");
        let noise = r.split_half_nrmse;
        let (m, rec) = (check::mirror_nrmse(&t), check::reciprocity_nrmse(&t));
        eprintln!("birefringent: noise {noise:.4}, reciprocity {rec:.4}, mirror {m:.4}");
        assert!(
            m < 1.5 * noise && rec < 1.5 * noise,
            "noise {noise}, mirror {m}, rec {rec}"
        );
    }
}
