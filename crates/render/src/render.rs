//! Progressive rendering: passes of samples per pixel until the spp or the time budget is
//! spent, or the caller asks to stop, and the report of what it cost.
//!
//! Every sample's random numbers come from its own generator, seeded by (seed, pixel,
//! sample index), and each pixel sums its samples in index order, so an image depends on the
//! seed and the spp only, never on the thread count. A pass that a stop request interrupts is
//! dropped whole: the image written is that of the completed passes.

use crate::film::Film;
use crate::integrator::{self, Counters, Settings, Strategy};
use crate::scene::Scene;
use filum_core::{Error, Result};
use glam::DVec3;
use rand::SeedableRng;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// What to render.
#[derive(Debug, Clone, Copy)]
pub struct RenderOptions {
    /// The estimator.
    pub settings: Settings,
    /// Samples per pixel to reach (`None`: until `seconds`).
    pub spp: Option<u32>,
    /// Time budget in seconds (`None`: until `spp`).
    pub seconds: Option<f64>,
    /// Seed of every random choice.
    pub seed: u64,
}

/// Figures of a render (the `--json` report of `filum render`).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RenderReport {
    /// Seconds spent tracing (geometry and BVH build excluded).
    pub seconds: f64,
    /// Samples per pixel in the image.
    pub spp: u32,
    /// Rays traced: camera, bounce, shadow, pass-through.
    pub rays: u64,
    /// Scattering events shaded (each a light sample and a BCSDF sample or uniform
    /// direction, with their evaluations).
    pub bounces: u64,
    /// Wall-clock nanoseconds per scattering event, all threads together: a path's time
    /// (its rays included) over its bounces.
    pub ns_per_bounce: f64,
    /// Millions of rays per second, all threads.
    pub mrays_per_s: f64,
    /// Wall-clock nanoseconds per ray (all threads together): the inverse of the throughput.
    pub ns_per_ray: f64,
    /// Threads used.
    pub threads: usize,
    /// Whether a stop request ended the render early.
    pub interrupted: bool,
    /// Mean radiance over the image, per channel.
    pub mean_radiance: [f64; 3],
    /// Direction sampling: `uniform` or `bcsdf`.
    pub strategy: Strategy,
    /// Whether light sampling was combined by MIS.
    pub mis: bool,
    /// The seed.
    pub seed: u64,
}

/// Renders `scene`, calling `progress(spp_done, spp_target)` after each pass (a target of 0
/// means a time budget) and stopping at the next pass when `stop` becomes true.
pub fn render(
    scene: &Scene,
    opts: &RenderOptions,
    stop: &AtomicBool,
    progress: &(dyn Fn(u32, u32) + Sync),
) -> Result<(Film, RenderReport)> {
    render_until(scene, opts, stop, &mut |film| {
        progress(film.spp, opts.spp.unwrap_or(0));
        Some(u32::MAX)
    })
}

/// Like [`render`], with `after_pass(film)` called after every completed pass: `None` ends
/// the render there (a target error reached, say), `Some(n)` goes on with at most `n` samples
/// per pixel in the next pass (so that a caller near its target can stop within a sample of
/// it). The time it takes is not counted in the report's `seconds`.
pub fn render_until(
    scene: &Scene,
    opts: &RenderOptions,
    stop: &AtomicBool,
    after_pass: &mut dyn FnMut(&Film) -> Option<u32>,
) -> Result<(Film, RenderReport)> {
    let mut r = Progressive::new(scene, *opts)?;
    while r.pass(stop) {
        match after_pass(r.film()) {
            Some(c) => r.cap_next_pass(c),
            None => break,
        }
    }
    Ok(r.finish())
}

/// A render advanced one pass at a time by its caller, so that several renders can take
/// turns on the machine (`render compare` interleaves its strategies this way: a change of
/// the machine's load during the comparison then falls on all of them alike). Its time is
/// the sum of its own passes.
pub struct Progressive<'a> {
    scene: &'a Scene,
    opts: RenderOptions,
    film: Film,
    sum: Vec<DVec3>,
    sum2: Vec<DVec3>,
    rays: u64,
    bounces: u64,
    elapsed: Duration,
    per_pass: u32,
    cap: u32,
    interrupted: bool,
}

impl<'a> Progressive<'a> {
    /// A render of `scene` with no sample yet; refuses options without an end, and importance
    /// sampling of a representation that cannot be sampled.
    pub fn new(scene: &'a Scene, opts: RenderOptions) -> Result<Self> {
        if opts.spp.is_none() && opts.seconds.is_none() {
            return Err(Error::input(
                "give a number of samples per pixel or a time budget",
            ));
        }
        if opts.settings.strategy == Strategy::Bcsdf {
            for m in &scene.materials {
                if !m.bcsdf.bcsdf().flags().sampling {
                    return Err(Error::input(format!(
                        "{}: this representation cannot be sampled; render it with uniform sampling",
                        m.origin
                    )));
                }
            }
        }
        let (w, h) = (scene.camera.width, scene.camera.height);
        Ok(Progressive {
            scene,
            opts,
            film: Film::new(w, h),
            sum: vec![DVec3::ZERO; w * h],
            sum2: vec![DVec3::ZERO; w * h],
            rays: 0,
            bounces: 0,
            elapsed: Duration::ZERO,
            // Passes of one sample per pixel at first, doubling up to 16 so that progress and
            // the time budget stay responsive while per-pass overhead stays small.
            per_pass: 1,
            cap: u32::MAX,
            interrupted: false,
        })
    }

    /// The image of the completed passes.
    pub fn film(&self) -> &Film {
        &self.film
    }

    /// Seconds spent in this render's passes.
    pub fn seconds(&self) -> f64 {
        self.elapsed.as_secs_f64()
    }

    /// The next pass takes at most `n` samples per pixel (at least one).
    pub fn cap_next_pass(&mut self, n: u32) {
        self.cap = n.max(1);
    }

    /// Whether the spp target or the time budget is reached, or a stop ended the render.
    pub fn done(&self) -> bool {
        self.interrupted
            || self.film.spp >= self.opts.spp.unwrap_or(u32::MAX)
            || self.opts.seconds.is_some_and(|s| self.seconds() >= s)
    }

    /// Renders one more pass unless the render is [`done`](Self::done); false when no pass was
    /// added (done, or `stop` set, which drops the pass whole).
    pub fn pass(&mut self, stop: &AtomicBool) -> bool {
        if stop.load(Ordering::Relaxed) {
            self.interrupted = true;
        }
        if self.done() {
            return false;
        }
        let target = self.opts.spp.unwrap_or(u32::MAX);
        let n = self.per_pass.min(target - self.film.spp).min(self.cap);
        let first = self.film.spp;
        let (scene, opts) = (self.scene, &self.opts);
        let cam = scene.camera;
        let w = cam.width;
        let rays = AtomicU64::new(0);
        let bounces = AtomicU64::new(0);
        let aborted = AtomicBool::new(false);
        let t0 = Instant::now();
        self.sum
            .par_chunks_mut(w)
            .zip(self.sum2.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (row, row2))| {
                if stop.load(Ordering::Relaxed) {
                    aborted.store(true, Ordering::Relaxed);
                    return;
                }
                let mut c = Counters::default();
                for x in 0..w {
                    let pixel = (y * w + x) as u64;
                    let (mut s, mut s2) = (DVec3::ZERO, DVec3::ZERO);
                    for k in first..first + n {
                        let mut rng =
                            rand_pcg::Pcg32::seed_from_u64(sample_seed(opts.seed, pixel, k));
                        let (jx, jy): (f64, f64) = (
                            rand::RngExt::random(&mut rng),
                            rand::RngExt::random(&mut rng),
                        );
                        let (o, d) = cam.ray(x as f64 + jx, y as f64 + jy);
                        let v = integrator::radiance(scene, o, d, &opts.settings, &mut rng, &mut c);
                        // A non-finite sample is a defect upstream; count it as black rather
                        // than poison the pixel.
                        let v = if v.is_finite() { v } else { DVec3::ZERO };
                        s += v;
                        s2 += v * v;
                    }
                    row[x] = s;
                    row2[x] = s2;
                }
                rays.fetch_add(c.rays, Ordering::Relaxed);
                bounces.fetch_add(c.bounces, Ordering::Relaxed);
            });
        self.elapsed += t0.elapsed();
        if aborted.load(Ordering::Relaxed) {
            self.interrupted = true;
            return false;
        }
        self.film.add_pass(&self.sum, &self.sum2, n);
        self.rays += rays.load(Ordering::Relaxed);
        self.bounces += bounces.load(Ordering::Relaxed);
        self.per_pass = (self.per_pass * 2).min(16);
        self.cap = u32::MAX;
        true
    }

    /// The image and the report of what it cost.
    pub fn finish(self) -> (Film, RenderReport) {
        let seconds = self.seconds();
        let (rays, bounces) = (self.rays, self.bounces);
        let mean = self.film.mean();
        let mut m = [0.0f64; 3];
        for p in &mean {
            for c in 0..3 {
                m[c] += p[c] / mean.len() as f64;
            }
        }
        let report = RenderReport {
            seconds,
            spp: self.film.spp,
            rays,
            bounces,
            ns_per_bounce: seconds * 1e9 / (bounces.max(1) as f64),
            mrays_per_s: rays as f64 / seconds.max(1e-9) / 1e6,
            ns_per_ray: seconds * 1e9 / (rays.max(1) as f64),
            threads: rayon::current_num_threads(),
            interrupted: self.interrupted,
            mean_radiance: m,
            strategy: self.opts.settings.strategy,
            mis: self.opts.settings.mis,
            seed: self.opts.seed,
        };
        (self.film, report)
    }
}

/// A well-mixed seed for one sample (SplitMix64 of the three indices).
fn sample_seed(seed: u64, pixel: u64, k: u32) -> u64 {
    let mut z = seed
        .wrapping_add(pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add((k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The process's peak resident memory in bytes (Linux `VmHWM`), if the system says.
pub fn peak_memory_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
