//! Measured speed of the transport, side by side in one run (the machines are shared and
//! noisy): paths per second of every preset on one thread and on all (the same work), the
//! cost of rough interfaces (smooth, single scattering, the microsurface walk), the time to a
//! target noise by splatting and by binning for every preset, and the noise-against-time curve
//! of one fiber with the samples and seconds a target noise needs, extrapolated by
//! noise ~ 1/sqrt(paths). `filum bench simulate` prints [`SimBench`].

use crate::cross_section::CrossSection;
use crate::fiber::{self, Fiber};
use crate::goniometer::{simulate_cells, Estimator, PartSums, Setup};
use crate::sampler::Sampler;
use crate::symmetry::FiberSymmetry;
use crate::transport::Optics;
use filum_core::{Error, Grid, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

/// What to measure.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Grid of the per-preset speed runs.
    pub speed_grid: Grid,
    /// Paths per incoming cell of the speed runs.
    pub speed_samples: u64,
    /// Fiber of the noise curve.
    pub fiber: Fiber,
    /// Grid of the noise curve and of the time-to-noise runs.
    pub grid: Grid,
    /// Paths per incoming cell of the curve's points (at least one count, each >= 2).
    pub samples: Vec<u64>,
    /// Exploit the fiber's symmetries in the noise curve.
    pub symmetry: bool,
    /// Target noise (split-half nrmse) of the extrapolations.
    pub target: f64,
    /// Paths per incoming cell of the time-to-noise runs.
    pub noise_samples: u64,
}

impl Settings {
    /// Refuses, before any work, what cannot run (the parameter named).
    pub fn check(&self) -> Result<()> {
        let counts = [
            ("speed_samples", self.speed_samples),
            ("noise_samples", self.noise_samples),
        ];
        for (name, n) in counts
            .into_iter()
            .chain(self.samples.iter().map(|&n| ("samples", n)))
        {
            if n < 2 {
                return Err(Error::input(format!(
                    "{name} = {n}: need at least 2 paths per incoming cell"
                )));
            }
        }
        if self.samples.is_empty() {
            return Err(Error::input("samples = []: give at least one sample count"));
        }
        // A split-half figure is below 1 by construction (`rounds::paths_factor_to_noise`).
        if !(self.target > 0.0 && self.target < 1.0) {
            return Err(Error::input(format!(
                "target = {}: need a split_half_nrmse in (0, 1) (0.05 is a converged table)",
                self.target
            )));
        }
        Ok(())
    }
}

/// What the caller sees while the benchmark runs.
pub struct Hooks<'a> {
    /// One line per measurement.
    pub log: &'a dyn Fn(&str),
    /// A run of the noise curve starts, of this many paths.
    pub begin: &'a dyn Fn(u64),
    /// Paths done in that run.
    pub advance: &'a (dyn Fn(u64) + Sync),
    /// Set to stop the work.
    pub cancel: Option<&'a AtomicBool>,
}

/// Runs every measurement.
pub fn run(s: &Settings, hooks: &Hooks) -> Result<SimBench> {
    s.check()?;
    Ok(SimBench {
        threads: rayon::current_num_threads(),
        speed_res_deg: s.speed_grid.res_deg(),
        speed_samples: s.speed_samples,
        presets: preset_speeds(s, hooks)?,
        interfaces: interface_costs(s, hooks)?,
        time_to_noise: time_to_noise(s.grid, s.noise_samples, s.target, hooks)?,
        noise_curve: noise_curve(s, hooks)?,
    })
}

fn run_sim(f: &Fiber, grid: Grid, samples: u64, threads: usize) -> Result<(f64, f64)> {
    let (cs, optics) = f.build(0.0)?;
    run_optics(&cs, &optics, grid, samples, threads)
}

/// The benchmarks' setup: seed 1, no symmetry, an RGB table.
fn bench_setup<'a>(
    cs: &'a CrossSection,
    optics: &'a Optics,
    grid: Grid,
    samples: u64,
    estimator: Estimator,
    sampler: Sampler,
) -> Setup<'a> {
    Setup {
        estimator,
        sampler,
        ..Setup::plain(cs, optics, grid, samples, 1)
    }
}

fn run_optics(
    cs: &CrossSection,
    optics: &Optics,
    grid: Grid,
    samples: u64,
    threads: usize,
) -> Result<(f64, f64)> {
    let setup = bench_setup(
        cs,
        optics,
        grid,
        samples,
        Estimator::Bin,
        Sampler::default(),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Internal(format!("cannot start a pool of {threads} threads: {e}")))?;
    let part = pool.install(|| simulate_cells(&setup, 0..grid.cells(), &|_| {}, None))?;
    let r = part.sums.report(grid.cells());
    Ok((r.paths_per_s, r.split_half_nrmse))
}

/// Seconds and split-half noise of `setup`'s paths in each incoming cell of `cells` (one cell
/// at a time, all threads).
fn cells_noise(cancel: Option<&AtomicBool>, setup: &Setup, cells: &[usize]) -> Result<(f64, f64)> {
    let mut sums: Option<PartSums> = None;
    for &k in cells {
        let p = simulate_cells(setup, k..k + 1, &|_| {}, cancel)?;
        sums = Some(match sums {
            None => p.sums,
            Some(s) => s.add(&p.sums),
        });
    }
    let r = sums.expect("cells to trace").report(cells.len());
    Ok((r.seconds, r.split_half_nrmse))
}

/// The `--json` report of `filum bench simulate`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimBench {
    /// Threads of the multi-threaded runs.
    pub threads: usize,
    /// Resolution of the speed runs, degrees.
    pub speed_res_deg: f64,
    /// Paths per cell of the speed runs.
    pub speed_samples: u64,
    /// Paths per second of every preset.
    pub presets: Vec<PresetSpeed>,
    /// The cost of rough interfaces.
    pub interfaces: Vec<InterfaceCost>,
    /// Time to a target noise by splatting, binning and splitting, per preset.
    pub time_to_noise: Vec<TimeToNoise>,
    /// Noise against time of one fiber.
    pub noise_curve: NoiseCurve,
}

/// A preset's speed on one thread and on all.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetSpeed {
    /// The preset.
    pub fiber: String,
    /// Paths per second on one thread.
    pub paths_per_s_1_thread: f64,
    /// Paths per second on all threads.
    pub paths_per_s_all_threads: f64,
    /// The latter per thread.
    pub paths_per_s_per_thread: f64,
}

/// Paths per second on one thread by interface model.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterfaceCost {
    /// The preset.
    pub fiber: String,
    /// Its GGX alpha.
    pub alpha: f64,
    /// With smooth interfaces.
    pub smooth: f64,
    /// With single-scattering microfacets.
    pub single_scattering: f64,
    /// With the microsurface's random walk.
    pub multiple_scattering: f64,
}

/// One estimator's cost on the sample cells.
#[derive(Debug, Serialize, Deserialize)]
pub struct EstimatorCost {
    /// Seconds on the sample cells.
    pub seconds: f64,
    /// Their split-half noise.
    pub split_half_nrmse: f64,
    /// `time_to_noise_{target}_s`: the whole table's extrapolated seconds to the target.
    #[serde(flatten)]
    pub time_to_noise: BTreeMap<String, f64>,
}

/// A preset's time to a target noise by splatting and by binning.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeToNoise {
    /// The preset.
    pub fiber: String,
    /// The incoming cells traced.
    pub cells: Vec<usize>,
    /// Paths per cell.
    pub samples: u64,
    /// Next-event splatting.
    pub splat: EstimatorCost,
    /// Binning.
    pub bin: EstimatorCost,
    /// Exit splitting.
    pub split: EstimatorCost,
    /// Binning with independent random numbers instead of the Sobol sampler (the others'
    /// sampler, [`crate::sampler`]).
    pub bin_random: EstimatorCost,
    /// Splatting's time over binning's.
    pub splat_over_bin_time: f64,
    /// Splitting's time over binning's.
    pub split_over_bin_time: f64,
    /// Binning's time with the Sobol sampler over its time with random numbers.
    pub sobol_over_random_time: f64,
}

/// One point of the noise curve.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurvePoint {
    /// Paths per incoming cell.
    pub samples: u64,
    /// Paths traced.
    pub paths: u64,
    /// Seconds.
    pub seconds: f64,
    /// The table's split-half noise.
    pub split_half_nrmse: f64,
    /// Paths per second.
    pub paths_per_s: f64,
}

/// Noise against time of one fiber, and what a target needs.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseCurve {
    /// The fiber.
    pub fiber: String,
    /// Resolution, degrees.
    pub res_deg: f64,
    /// The runs.
    pub points: Vec<CurvePoint>,
    /// The symmetries used.
    pub symmetry: FiberSymmetry,
    /// How exits reached the tables: the estimator `filum simulate` prefers for the fiber and
    /// grid ([`Estimator::preferred`]).
    pub estimator: Estimator,
    /// Whether each entry was the mean of its forward and reciprocal estimates (as in `filum
    /// simulate`'s whole tables).
    pub reciprocal: bool,
    /// The target noise.
    pub target_nrmse: f64,
    /// Paths per cell it needs (extrapolated).
    pub samples_for_target: f64,
    /// Seconds it needs (extrapolated).
    pub seconds_for_target: f64,
}

/// Time to a table noise of `target` for every preset at `grid`, by splatting, by binning
/// and by splitting, extrapolated from six incoming cells at the Monte Carlo rate: the whole
/// table without symmetry takes `cells / 6` times their seconds, times
/// [`crate::rounds::paths_factor_to_noise`].
fn time_to_noise(grid: Grid, samples: u64, target: f64, hooks: &Hooks) -> Result<Vec<TimeToNoise>> {
    use Estimator;
    let cells: Vec<usize> = (0..6)
        .map(|k| {
            let row = ((k as f64 + 0.5) / 12.0 * grid.n_theta as f64) as usize;
            row * grid.n_phi + (7 * k) % grid.n_phi
        })
        .collect();
    let scale = grid.cells() as f64 / cells.len() as f64;
    let mut out = Vec::new();
    for f in fiber::presets() {
        let (cs, optics) = f.build(if f.name == "cotton" { 1.0 } else { 0.0 })?;
        let cost = |e, sampler| -> Result<(EstimatorCost, f64)> {
            let setup = bench_setup(&cs, &optics, grid, samples, e, sampler);
            let (seconds, noise) = cells_noise(hooks.cancel, &setup, &cells)?;
            let t = seconds * scale * crate::rounds::paths_factor_to_noise(noise, target);
            let time_to_noise = BTreeMap::from([(format!("time_to_noise_{target}_s"), t)]);
            let c = EstimatorCost {
                seconds,
                split_half_nrmse: noise,
                time_to_noise,
            };
            Ok((c, t))
        };
        let (splat, ts) = cost(Estimator::Splat, Sampler::Sobol)?;
        let (bin, tb) = cost(Estimator::Bin, Sampler::Sobol)?;
        let (split, tp) = cost(Estimator::Split, Sampler::Sobol)?;
        let (bin_random, tr) = cost(Estimator::Bin, Sampler::Random)?;
        (hooks.log)(&format!(
            "{:22} to noise {target} at {} deg: splat {ts:8.0} s, bin {tb:8.0} s, split {tp:8.0} s (splat/bin {:.2}, split/bin {:.2}); bin sobol/random {:.2}",
            f.name,
            grid.res_deg(),
            ts / tb,
            tp / tb,
            tb / tr
        ));
        out.push(TimeToNoise {
            fiber: f.name.clone(),
            cells: cells.clone(),
            samples,
            splat,
            bin,
            split,
            bin_random,
            splat_over_bin_time: ts / tb,
            split_over_bin_time: tp / tb,
            sobol_over_random_time: tb / tr,
        });
    }
    Ok(out)
}

/// Every preset on one thread, then on all, the same work.
fn preset_speeds(s: &Settings, hooks: &Hooks) -> Result<Vec<PresetSpeed>> {
    let speed_grid = s.speed_grid;
    let threads = rayon::current_num_threads();
    let mut presets = Vec::new();
    for f in fiber::presets() {
        let (one, _) = run_sim(&f, speed_grid, s.speed_samples, 1)?;
        let (all, _) = run_sim(&f, speed_grid, s.speed_samples, threads)?;
        (hooks.log)(&format!(
            "{:22} {:6.3} M paths/s on 1 thread, {:6.3} M/s on {threads} ({:.2} per thread)",
            f.name,
            one / 1e6,
            all / 1e6,
            all / 1e6 / threads as f64
        ));
        presets.push(PresetSpeed {
            fiber: f.name.clone(),
            paths_per_s_1_thread: one,
            paths_per_s_all_threads: all,
            paths_per_s_per_thread: all / threads as f64,
        });
    }
    Ok(presets)
}

/// The cost of rough interfaces, one thread, side by side: smooth, single scattering, the
/// random walk on the microsurface.
fn interface_costs(s: &Settings, hooks: &Hooks) -> Result<Vec<InterfaceCost>> {
    use crate::transport::Optics;
    let mut out = Vec::new();
    for name in ["polyester", "cotton"] {
        let (cs, o) = fiber::preset(name)?.build(0.0)?;
        let speed = |optics: Optics| -> Result<f64> {
            Ok(run_optics(&cs, &optics, s.speed_grid, s.speed_samples, 1)?.0)
        };
        let row = InterfaceCost {
            fiber: name.into(),
            alpha: o.alpha,
            smooth: speed(Optics { alpha: 0.0, ..o })?,
            single_scattering: speed(Optics {
                multiple_scattering: false,
                ..o
            })?,
            multiple_scattering: speed(Optics {
                multiple_scattering: true,
                ..o
            })?,
        };
        (hooks.log)(&format!(
            "{name}: paths/s on 1 thread: smooth {:.0}, single scattering {:.0}, multiple \
             scattering {:.0}",
            row.smooth, row.single_scattering, row.multiple_scattering
        ));
        out.push(row);
    }
    Ok(out)
}

/// Noise against time of the settings' fiber at its grid for growing sample counts, traced
/// as `filum simulate` traces a whole table by default (its preferred estimator, reciprocal
/// estimates), extrapolated to the target from the largest run at the Monte Carlo rate
/// ([`crate::rounds::paths_factor_to_noise`]).
fn noise_curve(s: &Settings, hooks: &Hooks) -> Result<NoiseCurve> {
    let (f, grid) = (&s.fiber, s.grid);
    let (cs, optics) = f.build(0.0)?;
    let symmetry = if s.symmetry {
        FiberSymmetry::detect(&cs, &optics)
    } else {
        FiberSymmetry::none()
    };
    let estimator = Estimator::preferred(&cs, &optics, grid);
    let mut points = Vec::new();
    for &n in &s.samples {
        let setup = Setup {
            symmetry,
            estimator,
            reciprocal: true,
            ..Setup::plain(&cs, &optics, grid, n, 1)
        };
        let traced = setup.traced_cells(0..grid.cells());
        (hooks.begin)(n * traced as u64);
        let advance = |k: usize| (hooks.advance)(k as u64 * n);
        let part = simulate_cells(&setup, 0..grid.cells(), &advance, hooks.cancel)?;
        let r = part.sums.report(grid.cells());
        (hooks.log)(&format!(
            "{} at {} deg, {n} paths/cell: {:.1} s, split_half_nrmse {:.4}",
            f.name,
            grid.res_deg(),
            r.seconds,
            r.split_half_nrmse
        ));
        points.push(CurvePoint {
            samples: n,
            paths: r.paths,
            seconds: r.seconds,
            split_half_nrmse: r.split_half_nrmse,
            paths_per_s: r.paths_per_s,
        });
    }
    let last = points.last().expect("checked: at least one sample count");
    let need =
        last.samples as f64 * crate::rounds::paths_factor_to_noise(last.split_half_nrmse, s.target);
    Ok(NoiseCurve {
        fiber: f.name.clone(),
        res_deg: grid.res_deg(),
        symmetry,
        estimator,
        reciprocal: true,
        target_nrmse: s.target,
        samples_for_target: need.ceil(),
        seconds_for_target: last.seconds * need / last.samples as f64,
        points,
    })
}
