//! filum-testing: statistical checks that any [`Bcsdf`] must pass, shared by the tests of every representation
//! (pbrt-v4's hair and BSDF tests, in filum's terms):
//!
//! - [`chi_square`]: a histogram of sampled directions on a theta-phi grid against the pdf
//!   integrated over each bin; bins with an expected count below 5 are pooled; the p-value of
//!   Pearson's statistic is compared with a significance level (pbrt: 80 x 160 bins, 10^6
//!   samples, 0.01).
//! - [`sample_weights`]: each sample's weight equals `eval / pdf` and its pdf equals `pdf()`.
//! - [`pdf_integral`]: the pdf integrates to 1 over the sphere.
//! - [`consistency`]: an importance-sampled and a uniformly sampled estimate of
//!   `integral f(wi, wo) g(wo) dwo` agree.
//!
//! Random numbers come from PCG streams keyed by (seed, chunk), so results do not depend on
//! the thread count. This crate is a dev-dependency only: no library ships test code.

use filum_core::{Bcsdf, Dir};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

const CHUNK: usize = 1 << 14;

fn rng(seed: u64, chunk: usize) -> rand_pcg::Pcg64Mcg {
    rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ (chunk as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Result of a chi-square test.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ChiSquare {
    /// Pearson's statistic.
    pub statistic: f64,
    /// Degrees of freedom (bins after pooling, minus one).
    pub dof: usize,
    /// Probability of a statistic at least this large if the sampler matches the pdf.
    pub p_value: f64,
    /// Samples drawn.
    pub samples: usize,
    /// Samples for which `sample` failed.
    pub failed_samples: usize,
}

/// Bin probabilities of `pdf` on an `nt x np` grid in (theta, phi), each integrated by a
/// `sub x sub` midpoint rule in (cos theta, phi) (equal solid angle per sub-cell).
pub fn bin_probabilities(b: &dyn Bcsdf, wi: Dir, nt: usize, np: usize, sub: usize) -> Vec<f64> {
    (0..nt * np)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k / np, k % np);
            let (ta, tb) = (i as f64 * PI / nt as f64, (i + 1) as f64 * PI / nt as f64);
            let (ca, cb) = (ta.cos(), tb.cos());
            let (pa, dp) = (j as f64 * TAU / np as f64, TAU / np as f64);
            let mut s = 0.0;
            for a in 0..sub {
                let ct = ca + (cb - ca) * (a as f64 + 0.5) / sub as f64;
                for c in 0..sub {
                    let p = pa + dp * (c as f64 + 0.5) / sub as f64;
                    s += b.pdf(wi, Dir::new(ct.clamp(-1.0, 1.0).acos(), p));
                }
            }
            s / (sub * sub) as f64 * dp * (ca - cb)
        })
        .collect()
}

/// pbrt-v4's chi-square test of `b.sample` against `b.pdf` for incoming direction `wi`.
pub fn chi_square(
    b: &dyn Bcsdf,
    wi: Dir,
    nt: usize,
    np: usize,
    samples: usize,
    seed: u64,
) -> ChiSquare {
    let expected: Vec<f64> = bin_probabilities(b, wi, nt, np, 12)
        .iter()
        .map(|p| p * samples as f64)
        .collect();
    let chunks = samples.div_ceil(CHUNK);
    let (observed, failed) = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut r = rng(seed, c);
            let mut h = vec![0u32; nt * np];
            let mut failed = 0usize;
            for _ in c * CHUNK..((c + 1) * CHUNK).min(samples) {
                match b.sample(wi, [r.random(), r.random(), r.random()]) {
                    Ok(s) => {
                        let i = ((s.wo.theta / PI * nt as f64) as usize).min(nt - 1);
                        let j = ((s.wo.phi / TAU * np as f64) as usize).min(np - 1);
                        h[i * np + j] += 1;
                    }
                    Err(_) => failed += 1,
                }
            }
            (h, failed)
        })
        .reduce(
            || (vec![0u32; nt * np], 0),
            |mut a, b| {
                a.0.iter_mut().zip(&b.0).for_each(|(x, y)| *x += y);
                (a.0, a.1 + b.1)
            },
        );
    chi_square_statistic(&observed, &expected, samples, failed)
}

/// Pearson's statistic with pbrt's pooling of bins whose expected count is below 5.
pub fn chi_square_statistic(
    observed: &[u32],
    expected: &[f64],
    samples: usize,
    failed: usize,
) -> ChiSquare {
    let mut order: Vec<usize> = (0..expected.len()).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut pooled_obs, mut pooled_exp) = (0.0, 0.0);
    let (mut stat, mut dof) = (0.0, 0usize);
    for &k in &order {
        let (o, e) = (observed[k] as f64, expected[k]);
        if e <= 0.0 {
            if o > 0.0 {
                // A sample where the pdf is zero: the sampler is certainly wrong.
                return ChiSquare {
                    statistic: f64::INFINITY,
                    dof: 1,
                    p_value: 0.0,
                    samples,
                    failed_samples: failed,
                };
            }
        } else if e < 5.0 {
            pooled_obs += o;
            pooled_exp += e;
        } else {
            stat += (o - e) * (o - e) / e;
            dof += 1;
        }
    }
    if pooled_exp > 0.0 {
        stat += (pooled_obs - pooled_exp) * (pooled_obs - pooled_exp) / pooled_exp;
        dof += 1;
    }
    let dof = dof.saturating_sub(1).max(1);
    let p_value = {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        1.0 - ChiSquared::new(dof as f64).expect("positive dof").cdf(stat)
    };
    ChiSquare {
        statistic: stat,
        dof,
        p_value,
        samples,
        failed_samples: failed,
    }
}

/// Šidák-corrected significance for one of `tests` tests at overall level `alpha`.
pub fn sidak(alpha: f64, tests: usize) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / tests as f64)
}

/// `n` directions uniform on the sphere and `n` triples of uniforms in [0, 1), from `seed`:
/// the queries of the BCSDF call benchmarks and of direction-pair comparisons.
pub fn random_queries(n: usize, seed: u64) -> (Vec<Dir>, Vec<[f64; 3]>) {
    let mut r = rng(seed, 0);
    let dirs = (0..n)
        .map(|_| {
            Dir::new(
                (1.0 - 2.0 * r.random::<f64>()).acos(),
                TAU * r.random::<f64>(),
            )
        })
        .collect();
    let us = (0..n)
        .map(|_| [r.random(), r.random(), r.random()])
        .collect();
    (dirs, us)
}

/// Worst relative errors over `n` samples: `(weight vs eval/pdf, sample pdf vs pdf())`.
pub fn sample_weights(b: &dyn Bcsdf, wi: Dir, n: usize, seed: u64) -> (f64, f64) {
    let mut r = rng(seed, 0);
    let (mut we, mut pe) = (0.0f64, 0.0f64);
    for _ in 0..n {
        if let Ok(s) = b.sample(wi, [r.random(), r.random(), r.random()]) {
            let f = b.eval(wi, s.wo);
            for c in 0..3 {
                let want = f.0[c] as f64 / s.pdf;
                let got = s.weight.0[c] as f64;
                we = we.max((got - want).abs() / want.abs().max(1e-6));
            }
            let p = b.pdf(wi, s.wo);
            pe = pe.max((p - s.pdf).abs() / s.pdf.max(1e-12));
        }
    }
    (we, pe)
}

/// `integral pdf(wi, wo) dwo` by a midpoint rule on an `nt x np` grid in (cos theta, phi).
pub fn pdf_integral(b: &dyn Bcsdf, wi: Dir, nt: usize, np: usize) -> f64 {
    bin_probabilities(b, wi, nt, np, 4).iter().sum()
}

/// Importance-sampled and uniform estimates of `integral f(wi, wo) g(wo) dwo` (mean of
/// channels), each from `n` samples.
pub fn consistency(
    b: &dyn Bcsdf,
    wi: Dir,
    n: usize,
    seed: u64,
    g: &(dyn Fn(Dir) -> f64 + Sync),
) -> (f64, f64) {
    let chunks = n.div_ceil(CHUNK);
    let (is, un) = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut r = rng(seed, c);
            let (mut is, mut un) = (0.0, 0.0);
            for _ in c * CHUNK..((c + 1) * CHUNK).min(n) {
                if let Ok(s) = b.sample(wi, [r.random(), r.random(), r.random()]) {
                    is += s.weight.mean() as f64 * g(s.wo);
                }
                let z: f64 = 1.0 - 2.0 * r.random::<f64>();
                let wo = Dir::new(z.acos(), TAU * r.random::<f64>());
                un += b.eval(wi, wo).mean() as f64 * g(wo) * 4.0 * PI;
            }
            (is, un)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    (is / n as f64, un / n as f64)
}

/// Runs `f` on a fresh rayon pool of `threads` threads: determinism tests compare what one
/// thread and several compute.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// Runs `run` on one thread and on two, asserts that the two tables are the same bit for bit
/// (filum's hot loops are deterministic for a seed whatever the thread count), and returns
/// both results, the one-thread one first.
pub fn on_one_and_two_threads<R: Send>(
    run: impl Fn() -> (filum_core::Table, R) + Sync,
) -> [(filum_core::Table, R); 2] {
    let one = on_threads(1, &run);
    let two = on_threads(2, &run);
    assert_eq!(
        one.0.values(),
        two.0.values(),
        "tables differ between 1 and 2 threads"
    );
    [one, two]
}
