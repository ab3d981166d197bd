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

/// No point yet (a fresh half or block).
const NONE: u64 = u64::MAX;

/// The sequence's points for the paths of one incoming cell, in order: per half, the Sobol
/// integers of its current point and the Owen scrambles of its block.
///
/// Point `j` of a half is the sequence's point `gray(j) = j ^ (j >> 1)` (Gray-code order, as
/// Antonov and Saleev's generator takes them), so that the next point differs from the last by
/// one direction vector per dimension: an XOR per set of four dimensions, where computing a
/// point from its index (`sobol_burley::sample_4d`) loops over the index's bits, four times a
/// path, and was 6% of a cotton trace. The first `2^k` points in this order are the first
/// `2^k` of the sequence, so each half keeps its stratification; the scramble (a hash-based
/// Owen scramble per dimension, Burley's, seeded per half and block) makes every point uniform
/// and the two halves independent, as before. Unlike `sample_4d`, the index is not shuffled:
/// a half of `N` paths takes the first `N` points in this order rather than a random `N` of
/// the 2^16, which changes which stratified set a half draws, not its expectation.
pub(crate) struct CellPoints {
    sampler: Sampler,
    seed: u64,
    cell: usize,
    /// `vectors[set][b]`: the direction vectors (bit-reversed) of index bit `b`.
    vectors: [[Int4; 16]; SETS],
    halves: [HalfPoints; 2],
}

/// One half's current point.
#[derive(Clone, Copy)]
pub(crate) struct HalfPoints {
    /// Index in the half (over all blocks) of the point `sobol` holds, or [`NONE`].
    j: u64,
    /// The block `scramble` belongs to.
    block: u64,
    /// The point's Sobol integers (bit-reversed), per set of four dimensions.
    sobol: [Int4; SETS],
    /// The Owen scramble of each set.
    scramble: [Int4; SETS],
    /// The block's seed (its 32 low bits).
    seed: u32,
    /// Uniforms of a path taken from the sequence (0 for [`Sampler::Random`]).
    dims: u32,
}

impl CellPoints {
    /// The points of incoming cell `cell` in a run (or round) seeded `seed`.
    pub(crate) fn new(sampler: Sampler, seed: u64, cell: usize) -> Self {
        let zero = Int4::from([0; 4]);
        let mut vectors = [[zero; 16]; SETS];
        for (set, v) in vectors.iter_mut().enumerate() {
            for (b, x) in v.iter_mut().enumerate() {
                *x = parts::sobol_int4_rev((1u32 << b).reverse_bits(), set as u32);
            }
        }
        let half = HalfPoints {
            j: NONE,
            block: NONE,
            sobol: [zero; SETS],
            scramble: [zero; SETS],
            seed: 0,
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

    /// The point of path `s` (paths alternate between the halves: path `s` is point `s / 2`
    /// of its half). Paths in order cost one XOR per set of dimensions; any other order is
    /// computed from the index.
    pub(crate) fn point(&mut self, s: u64) -> &HalfPoints {
        let (half, j) = ((s & 1) as usize, s >> 1);
        let h = &mut self.halves[half];
        if self.sampler == Sampler::Random {
            return h;
        }
        let (block, jj) = (j / SEQUENCE, j % SEQUENCE);
        if h.block != block {
            let seed = scramble_seed(self.seed, self.cell, half as u64 + 2 * block) as u32;
            // Burley's per-dimension scramble seeds (as `sobol_burley::sample_4d` forms them).
            let base = seed.wrapping_mul(0x9c8f_2d3b);
            for (set, sc) in h.scramble.iter_mut().enumerate() {
                let x = Int4::from([base ^ set as u32; 4])
                    ^ Int4::from([0x912f_69ba, 0x174f_18ab, 0x691e_72ca, 0xb40c_c1b8]);
                *sc = parts::hash_int4(x);
            }
            (h.block, h.seed, h.j) = (block, seed, NONE);
        }
        if h.j != NONE && h.j + 1 == j && jj != 0 {
            // gray(jj) = gray(jj - 1) ^ (1 << trailing_zeros(jj)).
            let b = jj.trailing_zeros() as usize;
            for (x, v) in h.sobol.iter_mut().zip(&self.vectors) {
                *x ^= v[b];
            }
        } else if h.j != j {
            let g = (jj ^ (jj >> 1)) as u32;
            for (set, x) in h.sobol.iter_mut().enumerate() {
                *x = parts::sobol_int4_rev(g.reverse_bits(), set as u32);
            }
        }
        h.j = j;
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
            let set = (d / 4) as usize;
            let p = self.point;
            self.block = parts::owen_scramble_int4_rev(p.sobol[set], p.scramble[set])
                .reverse_bits()
                .to_f32_norm();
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
    fn paths_in_order_take_the_points_their_indices_give() {
        // In order, each point is the last one's with one direction vector XORed in; out of
        // order (a fresh cell for every path) it is computed from its index. The two agree,
        // across a block's end too.
        let dims = SOBOL_DIMS as usize;
        let in_order = draws(Sampler::Sobol, 9, 4, 300, dims);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        for (s, want) in in_order.iter().enumerate() {
            let mut points = CellPoints::new(Sampler::Sobol, 9, 4);
            let mut u = PathUniforms::new(&mut rng, points.point(s as u64));
            let got: Vec<f64> = (0..dims).map(|_| u.next()).collect();
            // The low random bits differ (another stream position): compare the points' bits.
            for (g, w) in got.iter().zip(want) {
                assert!(
                    (g - w).abs() < 1.0 / 8_388_608.0,
                    "path {s}: {got:?} against {want:?}"
                );
            }
        }
        // The first half's last point of block 0, then on in order into block 1.
        let last = 2 * (SEQUENCE - 1);
        let mut points = CellPoints::new(Sampler::Sobol, 9, 4);
        for i in 0..4 {
            assert_eq!(points.point(last + 2 * i).j, SEQUENCE - 1 + i);
        }
        let mut fresh = CellPoints::new(Sampler::Sobol, 9, 4);
        let a = points.point(last + 6).sobol.map(|x| x.to_f32_norm());
        let b = fresh.point(last + 6).sobol.map(|x| x.to_f32_norm());
        assert_eq!(a, b);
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
