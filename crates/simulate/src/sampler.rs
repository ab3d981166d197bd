//! The uniforms a goniometer path draws: randomised quasi-Monte Carlo for its leading
//! dimensions ([`Sampler::Sobol`], the default) or independent pseudo-random numbers
//! ([`Sampler::Random`]).
//!
//! A table entry is an integral over the incoming direction within its cell (2 dimensions),
//! the offset across the fiber (1) and every choice the path makes after (microfacet normals,
//! Fresnel's choices, free paths, ...). The launch and the first interface decide much of
//! where a path goes, and on a smooth round fiber the rest is nearly deterministic, so
//! spreading those dimensions evenly over a cell's paths removes noise that independent
//! samples leave. [`Sampler::Sobol`] takes the first [`SOBOL_DIMS`] uniforms of path `j` of a
//! half from point `j` of an Owen-scrambled Sobol sequence (Burley 2020, "Practical Hash-based
//! Owen Scrambling", JCGT 9(4), through the `sobol_burley` crate), and every later uniform from
//! the cell's PCG stream, as [`Sampler::Random`] draws all of them ("padding", as Burley's
//! section 4).
//!
//! Unbiased and honest:
//! - every point of an Owen-scrambled sequence is uniform on the unit cube, so each path's
//!   expectation is that of independent sampling;
//! - the even and the odd paths (the two halves of `split_half_nrmse`) take independent
//!   scrambles (seeds hashed from the run's seed, the incoming cell and the half), so the
//!   halves stay independent estimates and their difference still measures the noise of
//!   the table, now the smaller noise of stratified points;
//! - the crate's sequence holds 2^16 points; a half of more paths takes a fresh, independent
//!   scramble for each further block of 2^16.
//!
//! `sobol_burley` returns `f32` multiples of 2^-23; each is completed with 16 random bits
//! below those from the PCG stream, so that it is uniform on the multiples of 2^-39 in
//! [0, 1) (far finer than any feature of a path) and keeps its stratum.

use rand::RngExt;
use serde::{Deserialize, Serialize};

/// Leading uniforms of a path taken from the scrambled Sobol sequence: the launch (incoming
/// direction 2, offset 1) and 13 of the path's own (a rough entry's height, normal and
/// Fresnel choice, and the next few events). Measured in docs/simulate.md: more dimensions
/// gain little, fewer lose part of the smooth fibers' gain.
pub const SOBOL_DIMS: u32 = 16;

/// The crate's longest sequence; a longer half restarts with a fresh scramble.
const SEQUENCE: u64 = 1 << 16;

/// How a path's uniforms are drawn (the same expectation; different noise).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampler {
    /// Owen-scrambled Sobol points for the first [`SOBOL_DIMS`] uniforms of each path,
    /// independent pseudo-random numbers after.
    #[default]
    Sobol,
    /// Independent pseudo-random numbers for every uniform (filum's tables before the Sobol
    /// sampler, bit for bit).
    Random,
}

impl Sampler {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Sampler::Sobol => "sobol",
            Sampler::Random => "random",
        }
    }
}

/// The uniforms of one path: path `s` of its incoming cell, drawing on the cell's stream.
pub(crate) struct PathUniforms<'a> {
    rng: &'a mut rand_pcg::Pcg64Mcg,
    /// Index in the scrambled sequence.
    index: u32,
    /// The scramble of this half and block.
    seed: u32,
    /// Uniforms drawn so far.
    drawn: u32,
    /// How many come from the sequence (0 for [`Sampler::Random`]).
    sobol: u32,
    /// The current block of four dimensions.
    block: [f32; 4],
    /// Random low bits for the block, 16 per dimension.
    low: u64,
}

impl<'a> PathUniforms<'a> {
    /// The uniforms of path `s` of incoming cell `cell` in a run seeded `seed`.
    pub(crate) fn new(
        sampler: Sampler,
        rng: &'a mut rand_pcg::Pcg64Mcg,
        seed: u64,
        cell: usize,
        s: u64,
    ) -> Self {
        // Paths alternate between the halves: path s is point s / 2 of its half's sequence.
        let (half, j) = (s & 1, s >> 1);
        let scramble = scramble_seed(seed, cell, half + 2 * (j / SEQUENCE));
        PathUniforms {
            rng,
            index: (j % SEQUENCE) as u32,
            seed: scramble as u32,
            drawn: 0,
            sobol: match sampler {
                Sampler::Sobol => SOBOL_DIMS,
                Sampler::Random => 0,
            },
            block: [0.0; 4],
            low: 0,
        }
    }

    /// The next uniform on [0, 1).
    #[inline]
    pub(crate) fn next(&mut self) -> f64 {
        if self.drawn >= self.sobol {
            return self.rng.random();
        }
        let d = self.drawn;
        if d.is_multiple_of(4) {
            self.block = sobol_burley::sample_4d(self.index, d / 4, self.seed);
            self.low = self.rng.random();
        }
        self.drawn += 1;
        // The point's 23 bits, then 16 of the block's random bits below them: a multiple of
        // 2^-39, exactly uniform on that lattice, in the point's stratum, and below 1.
        let low = (self.low >> (16 * (d % 4))) & 0xFFFF;
        self.block[(d % 4) as usize] as f64 + low as f64 * (1.0 / 549_755_813_888.0)
    }
}

/// The scramble of one half's block of points (`stream = half + 2 block`) of incoming cell
/// `cell` in a run (or round) seeded `seed`: mixed one input at a time, so that no two
/// (seed, cell, stream) give the same scramble by cancellation. (An earlier one-step form,
/// `mix(seed ^ a (cell + 1) ^ b (stream + 1))`, met the round seeds `seed ^ b r`
/// (`rounds::round_seed`) with the same constant `b`: rounds 1 and 2 took each other's
/// halves' scrambles, so their paths were correlated and a table traced in rounds was
/// noisier than its split-half figure said, by 6% on the 2-degree polyester set.)
fn scramble_seed(seed: u64, cell: usize, stream: u64) -> u64 {
    mix(mix(mix(seed) ^ (cell as u64 + 1)) ^ (stream + 1))
}

/// SplitMix64's finaliser, a bijection of `u64`: a well-mixed seed from a structured input.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn draws(sampler: Sampler, seed: u64, cell: usize, paths: u64, dims: usize) -> Vec<Vec<f64>> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        (0..paths)
            .map(|s| {
                let mut u = PathUniforms::new(sampler, &mut rng, seed, cell, s);
                (0..dims).map(|_| u.next()).collect()
            })
            .collect()
    }

    #[test]
    fn random_draws_the_cell_stream_unchanged() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let plain: Vec<f64> = (0..40).map(|_| rng.random()).collect();
        let flat: Vec<f64> = draws(Sampler::Random, 1, 0, 2, 20).concat();
        assert_eq!(flat, plain);
    }

    #[test]
    fn each_half_is_stratified_in_every_sobol_dimension_and_uniform_after() {
        // 1024 paths: each half's 512 points put exactly 32 into each of 16 strata of every
        // one of its Sobol dimensions (a (0, 1)-sequence per dimension, kept by the scramble
        // and the sub-stratum jitter). The padded dimensions are plain uniforms.
        let d = draws(Sampler::Sobol, 3, 11, 1024, SOBOL_DIMS as usize + 4);
        for half in 0..2 {
            for dim in 0..SOBOL_DIMS as usize {
                let mut counts = [0u32; 16];
                for p in d.iter().skip(half).step_by(2) {
                    assert!((0.0..1.0).contains(&p[dim]));
                    counts[(p[dim] * 16.0) as usize] += 1;
                }
                assert!(counts.iter().all(|&c| c == 32), "{half} {dim} {counts:?}");
            }
        }
        for dim in SOBOL_DIMS as usize..d[0].len() {
            let mean = d.iter().map(|p| p[dim]).sum::<f64>() / d.len() as f64;
            assert!((mean - 0.5).abs() < 0.05, "{dim} {mean}");
        }
    }

    #[test]
    fn halves_cells_seeds_and_blocks_take_independent_scrambles() {
        // Different scrambles of one sequence: the same index gives different points.
        let first = |seed, cell, s| {
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
            PathUniforms::new(Sampler::Sobol, &mut rng, seed, cell, s).next()
        };
        let a = first(1, 0, 0);
        assert_ne!(a, first(1, 0, 1), "the odd half");
        assert_ne!(a, first(1, 1, 0), "another cell");
        assert_ne!(a, first(2, 0, 0), "another seed");
        assert_ne!(a, first(1, 0, 2 * SEQUENCE), "the next block of the half");
        // Every round of a run traced to a target noise (`rounds::round_seed`), every cell,
        // half and block: all scrambles differ (the one-step hash gave round 1's halves the
        // scrambles of round 2's, swapped).
        let mut seen = std::collections::HashMap::new();
        for seed in [0, 1, 2, 101] {
            for r in 0..12 {
                let round = crate::rounds::round_seed(seed, r);
                for cell in 0..64 {
                    for stream in 0..8u64 {
                        let sc = scramble_seed(round, cell, stream) as u32;
                        if let Some(old) = seen.insert((seed, cell, sc), (r, stream)) {
                            panic!("seed {seed} cell {cell}: round {r} stream {stream} has the scramble of {old:?}");
                        }
                    }
                }
            }
        }
        // Each point is uniform over scrambles: the mean of point 0 over many cells.
        let mean = (0..4000).map(|c| first(5, c, 0)).sum::<f64>() / 4000.0;
        assert!((mean - 0.5).abs() < 0.015, "{mean}");
    }
}
