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
//! Owen Scrambling", JCGT 9(4): the `sobol_burley` crate's points, `CellPoints`), and every
//! later uniform from the cell's PCG stream, as [`Sampler::Random`] draws all of them
//! ("padding", as Burley's section 4).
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
use sobol_burley::parts::{self, Int4};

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

/// Sets of four dimensions taken from the sequence.
const SETS: usize = (SOBOL_DIMS / 4) as usize;

/// The sequence's points for the paths of one incoming cell: per half, the scrambles of its
/// current block, and the Sobol integers of the last point asked for.
///
/// The points are `sobol_burley::sample_4d`'s, bit for bit (tested), computed once a path for
/// all [`SOBOL_DIMS`] dimensions instead of once per set of four: a point's index is shuffled
/// (Burley's Owen scramble of its reversed bits) once, its set bits are walked once, each
/// XORing one direction vector into all four sets, and each half's hashed scrambles are kept
/// for its block. Four `sample_4d` calls a path, each shuffling the index, walking its bits
/// and hashing its scramble again, were 6.0% of a cotton trace (perf, DoS 1 at 4 degrees).
pub(crate) struct CellPoints {
    sampler: Sampler,
    seed: u64,
    cell: usize,
    /// `vectors[p]`: the direction vectors of every set for the index bit `p` places below
    /// the top of the bit-reversed index (the index's bit `p`).
    vectors: [[Int4; SETS]; 16],
    halves: [HalfPoints; 2],
}

/// One half's scrambles and its current point.
#[derive(Clone, Copy)]
pub(crate) struct HalfPoints {
    /// The block the scrambles belong to (`u64::MAX`: none yet).
    block: u64,
    /// The hash that shuffles the block's indices.
    shuffle: u32,
    /// The Owen scramble of each set of dimensions.
    scramble: [Int4; SETS],
    /// The current point's Sobol integers (bit-reversed), per set of four dimensions.
    sobol: [Int4; SETS],
    /// Uniforms of a path taken from the sequence (0 for [`Sampler::Random`]).
    dims: u32,
}

impl HalfPoints {
    /// The current point's uniforms in set of dimensions `set` (`4 set .. 4 set + 4`).
    fn uniforms(&self, set: usize) -> [f32; 4] {
        parts::owen_scramble_int4_rev(self.sobol[set], self.scramble[set])
            .reverse_bits()
            .to_f32_norm()
    }
}

impl CellPoints {
    /// The points of incoming cell `cell` in a run (or round) seeded `seed`.
    pub(crate) fn new(sampler: Sampler, seed: u64, cell: usize) -> Self {
        let zero = Int4::from([0; 4]);
        let mut vectors = [[zero; SETS]; 16];
        for (p, v) in vectors.iter_mut().enumerate() {
            for (set, x) in v.iter_mut().enumerate() {
                *x = parts::sobol_int4_rev(0x8000_0000 >> p, set as u32);
            }
        }
        let half = HalfPoints {
            block: u64::MAX,
            shuffle: 0,
            scramble: [zero; SETS],
            sobol: [zero; SETS],
            dims: match sampler {
                Sampler::Sobol => SOBOL_DIMS,
                Sampler::Random => 0,
            },
        };
        CellPoints {
            sampler,
            seed,
            cell,
            vectors,
            halves: [half; 2],
        }
    }

    /// The point of path `s`: paths alternate between the halves, so path `s` is point `s / 2`
    /// of its half.
    pub(crate) fn point(&mut self, s: u64) -> &HalfPoints {
        let (half, j) = ((s & 1) as usize, s >> 1);
        let h = &mut self.halves[half];
        if self.sampler == Sampler::Random {
            return h;
        }
        let block = j / SEQUENCE;
        if h.block != block {
            // A half's block takes its own scramble; `sample_4d` derives the index shuffle and
            // each set's scramble from it so.
            let seed = scramble_seed(self.seed, self.cell, half as u64 + 2 * block) as u32;
            h.shuffle = parts::hash(seed ^ 0x79c6_8e4a);
            let base = seed.wrapping_mul(0x9c8f_2d3b);
            for (set, sc) in h.scramble.iter_mut().enumerate() {
                let x = Int4::from([base ^ set as u32; 4])
                    ^ Int4::from([0x912f_69ba, 0x174f_18ab, 0x691e_72ca, 0xb40c_c1b8]);
                *sc = parts::hash_int4(x);
            }
            h.block = block;
        }
        let index = ((j % SEQUENCE) as u32).reverse_bits();
        // `sobol_int4_rev` reads the top 16 bits of the shuffled, reversed index.
        let mut bits = parts::owen_scramble_rev(index, h.shuffle) & 0xffff_0000;
        let mut sobol = [Int4::from([0; 4]); SETS];
        while bits != 0 {
            let p = bits.leading_zeros() as usize;
            bits &= !(0x8000_0000 >> p);
            for (x, v) in sobol.iter_mut().zip(&self.vectors[p]) {
                *x ^= *v;
            }
        }
        h.sobol = sobol;
        h
    }
}

/// The uniforms of one path: its point of the sequence, then the cell's stream.
pub(crate) struct PathUniforms<'a> {
    rng: &'a mut rand_pcg::Pcg64Mcg,
    point: &'a HalfPoints,
    /// Uniforms drawn so far.
    drawn: u32,
    /// The current set of four dimensions.
    block: [f32; 4],
    /// Random low bits for the set, 16 per dimension.
    low: u64,
}

impl<'a> PathUniforms<'a> {
    /// The uniforms of the path at `point` ([`CellPoints::point`]), drawing on `rng` after.
    pub(crate) fn new(rng: &'a mut rand_pcg::Pcg64Mcg, point: &'a HalfPoints) -> Self {
        PathUniforms {
            rng,
            point,
            drawn: 0,
            block: [0.0; 4],
            low: 0,
        }
    }

    /// The next uniform on [0, 1).
    #[inline]
    pub(crate) fn next(&mut self) -> f64 {
        if self.drawn >= self.point.dims {
            return self.rng.random();
        }
        self.next_sobol()
    }

    /// [`Self::next`] from the sequence: kept out of line, so that the pseudo-random draws
    /// (most of a path's) inline into the transport.
    #[inline(never)]
    fn next_sobol(&mut self) -> f64 {
        let d = self.drawn;
        if d.is_multiple_of(4) {
            self.block = self.point.uniforms((d / 4) as usize);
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
        let mut points = CellPoints::new(sampler, seed, cell);
        (0..paths)
            .map(|s| {
                let mut u = PathUniforms::new(&mut rng, points.point(s));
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
    fn the_points_are_sobol_burleys_bit_for_bit() {
        // Each set of four dimensions as `sample_4d` gives it, for the halves, several cells
        // and seeds, the paths in order and out of it, and a half's second block.
        for (seed, cell) in [(1u64, 0usize), (9, 4), (101, 4049)] {
            let mut points = CellPoints::new(Sampler::Sobol, seed, cell);
            let paths = (0..600u64).chain([2 * SEQUENCE + 1, 77, 2 * SEQUENCE + 8, 3]);
            for s in paths {
                let (half, j) = (s & 1, s >> 1);
                let scramble = scramble_seed(seed, cell, half + 2 * (j / SEQUENCE)) as u32;
                let p = *points.point(s);
                for set in 0..SETS {
                    let ours = p.uniforms(set);
                    let theirs =
                        sobol_burley::sample_4d((j % SEQUENCE) as u32, set as u32, scramble);
                    assert_eq!(
                        ours.map(f32::to_bits),
                        theirs.map(f32::to_bits),
                        "path {s} set {set}"
                    );
                }
            }
        }
    }

    #[test]
    fn halves_cells_seeds_and_blocks_take_independent_scrambles() {
        // Different scrambles of one sequence: the same index gives different points.
        let first = |seed, cell, s| {
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
            let mut points = CellPoints::new(Sampler::Sobol, seed, cell);
            PathUniforms::new(&mut rng, points.point(s)).next()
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
