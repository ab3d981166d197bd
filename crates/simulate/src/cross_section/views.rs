//! What each edge sees: for a ray that starts on a polygon edge (every ray of a path after its
//! first crossing starts where the last one met the outline), the edges it can meet, listed by
//! the ray's direction, so that the crossing tests a short list instead of walking the edge
//! grid's cells.
//!
//! A ray from a point `s` of edge `E` along `d` meets edge `F` at `f` only if `f - s` is a
//! positive multiple of `d`, so `d` lies in the cone of directions of the Minkowski difference
//! `F - E` (the parallelogram of the four differences of their end points; convex, so its cone
//! is spanned by the two of them that are angularly extreme). Directions are binned by their
//! pseudo-angle ([`super::pseudo_angle`], the position on the unit diamond, monotone in the
//! angle and free of arctangents), and `F` is listed in every bin its cone touches, widened by
//! a margin for rounding. The lists are conservative (an edge behind another is listed too)
//! and a ray tests every edge of its list, so the nearest crossing is the one the grid finds:
//! the same edge, the same `t` and `s` computed by the same operations (tested), except for
//! `E` itself, which a ray from it meets only at a rounding error's distance and which is not
//! listed.
//!
//! Written here because it is a few dozen lines on top of the grid's own crossing test; no
//! crate offers visibility lists for 2D segments.

use super::edge_grid::{Block, Edge, Nearest};
use super::polygon::{cross, sub};
use super::{pseudo_angle, P2};

/// Direction bins over the pseudo-angle's range `[0, 4)`. Cotton's kidney and lumen (320
/// edges): 5.1 edges a list over every edge and bin (a hull edge's outward bins are empty),
/// 1.6 KB a chunk, 0.5 MB in all.
const BINS: usize = 128;

/// Polygons with more edges keep the grid alone (their lists would grow as the square).
const MAX_EDGES: usize = 2048;

/// Half-width, in bins, by which every cone is widened: the ray's direction is a normalised
/// float and its origin sits on `E` only to rounding, so its pseudo-angle may stray from the
/// exact cone by about `1e-15 / t` radians for a crossing at distance `t` (at the
/// transport's `t_min` of a billionth of the diameter, about `1e-6` bins).
const MARGIN_BINS: f64 = 1e-3;

/// The lists, one chunk of `data` per edge, `data[base[e]..base[e + 1]]`: the `BINS + 1`
/// offsets of its lists, then the lists, each the edges a ray from `e` with its direction in
/// that bin may meet, padded to a multiple of four with the index of a zero-length edge (which
/// the crossing test never accepts). A ray from an edge reads one chunk (1.6 KB on cotton),
/// its list next to the list's offsets: with the offsets of every edge and bin in an array of
/// their own, the two dependent loads from cold memory cost most of what the lists save.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct EdgeViews {
    base: Vec<u32>,
    data: Vec<u16>,
    /// Every edge's start and vector `(px, py, ex, ey)`, then the zero edge of the padding:
    /// what the crossing test reads, 32 bytes an edge (cotton's fit in 10 KB).
    lanes: Vec<[f64; 4]>,
}

impl EdgeViews {
    /// The lists of `edges` (the grid's, in its order); `None` for polygons of more than
    /// [`MAX_EDGES`] edges.
    pub(super) fn new(edges: &[Edge]) -> Option<EdgeViews> {
        let n = edges.len();
        if n > MAX_EDGES {
            return None;
        }
        let mut lists: Vec<Vec<u16>> = vec![Vec::new(); n * BINS];
        for (i, e) in edges.iter().enumerate() {
            for (j, f) in edges.iter().enumerate() {
                if i == j {
                    continue;
                }
                let Some((lo, hi)) = cone(e, f) else {
                    continue;
                };
                for b in bins_between(lo, hi) {
                    lists[i * BINS + b].push(j as u16);
                }
            }
        }
        let pad = n as u16;
        let mut base = Vec::with_capacity(n + 1);
        let mut data = Vec::new();
        for chunk in lists.chunks(BINS) {
            base.push(data.len() as u32);
            let mut offsets = vec![0u16];
            let mut entries: Vec<u16> = Vec::new();
            for l in chunk {
                entries.extend_from_slice(l);
                entries.resize(entries.len().div_ceil(4) * 4, pad);
                offsets.push(u16::try_from(entries.len()).ok()?);
            }
            data.extend(offsets);
            data.extend(entries);
        }
        base.push(data.len() as u32);
        let lanes = edges
            .iter()
            .map(|e| [e.p[0], e.p[1], e.e[0], e.e[1]])
            .chain(std::iter::once([0.0; 4]))
            .collect();
        Some(EdgeViews { base, data, lanes })
    }

    /// The nearest crossing with `t > t_min` of the ray `o + t dir` that starts on edge
    /// `from`, among the edges its list names, by the grid walk's own test
    /// ([`Block::nearest`]).
    #[inline]
    pub(super) fn nearest(&self, from: usize, o: P2, dir: P2, t_min: f64) -> Nearest {
        let b = ((pseudo_angle(dir) * (BINS as f64 * 0.25)) as usize).min(BINS - 1);
        let chunk = &self.data[self.base[from] as usize..self.base[from + 1] as usize];
        let (offsets, entries) = chunk.split_at(BINS + 1);
        let list = &entries[offsets[b] as usize..offsets[b + 1] as usize];
        let mut best = Nearest::NONE;
        for four in list.chunks_exact(4) {
            let mut block = Block {
                px: [0.0; 4],
                py: [0.0; 4],
                ex: [0.0; 4],
                ey: [0.0; 4],
                edge: [0; 4],
            };
            for (lane, &i) in four.iter().enumerate() {
                let l = &self.lanes[i as usize];
                (
                    block.px[lane],
                    block.py[lane],
                    block.ex[lane],
                    block.ey[lane],
                ) = (l[0], l[1], l[2], l[3]);
                block.edge[lane] = i as u32;
            }
            block.nearest(o, dir, t_min, &mut best);
        }
        best
    }

    /// Mean list length over every edge and bin, padding included (for the docs' figures).
    pub(super) fn mean_list(&self) -> f64 {
        let edges = self.base.len() - 1;
        (self.data.len() - edges * (BINS + 1)) as f64 / (edges * BINS) as f64
    }
}

/// The pseudo-angles `(lo, hi)` of the cone of directions from points of `e` to points of
/// `f`, counter-clockwise from `lo` to `hi` (a range that may wrap past 4); `None` where every
/// difference is zero (two points at one place), which no ray meets at a positive distance.
fn cone(e: &Edge, f: &Edge) -> Option<(f64, f64)> {
    let (ea, eb) = (e.p, [e.p[0] + e.e[0], e.p[1] + e.e[1]]);
    let (fa, fb) = (f.p, [f.p[0] + f.e[0], f.p[1] + f.e[1]]);
    let q: Vec<P2> = [sub(fa, ea), sub(fa, eb), sub(fb, ea), sub(fb, eb)]
        .into_iter()
        .filter(|q| q[0] != 0.0 || q[1] != 0.0)
        .collect();
    let r = *q.first()?;
    // Signed angles from r (the parallelogram is convex and does not hold the origin
    // strictly inside, so they span at most a half turn).
    let (mut lo, mut hi) = ((0.0f64, r), (0.0f64, r));
    for &v in &q[1..] {
        let a = cross(r, v).atan2(r[0] * v[0] + r[1] * v[1]);
        if a < lo.0 {
            lo = (a, v);
        }
        if a > hi.0 {
            hi = (a, v);
        }
    }
    Some((pseudo_angle(lo.1), pseudo_angle(hi.1)))
}

/// The bins that the pseudo-angle range from `lo` counter-clockwise to `hi` touches, widened
/// by [`MARGIN_BINS`] either side.
fn bins_between(lo: f64, hi: f64) -> impl Iterator<Item = usize> {
    let scale = BINS as f64 * 0.25;
    let span = if hi >= lo { hi - lo } else { hi + 4.0 - lo };
    let first = (lo * scale - MARGIN_BINS).floor() as i64;
    let last = ((lo + span) * scale + MARGIN_BINS).floor() as i64;
    let count = (last - first + 1).min(BINS as i64);
    (first..first + count).map(|b| b.rem_euclid(BINS as i64) as usize)
}
