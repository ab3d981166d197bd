//! The edge grid: a uniform grid over a cross-section's polygon edges, walked by a 2D DDA so
//! that a ray tests only the edges near its path, and the ray-edge crossing itself.

use super::polygon::{cross, sub};
use super::{Hit, Outline, P2};

/// A uniform grid over the edges (about two cells per edge along each axis's square root),
/// walked by a 2D DDA so that a ray tests only the edges near its path. Written here because
/// it is short; no 2D BVH crate handles segments with per-edge boundary ids.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct EdgeGrid {
    pub(super) lo: P2,
    pub(super) cell: f64,
    pub(super) nx: usize,
    pub(super) ny: usize,
    /// Cell c's edges are `blocks[starts[c]..starts[c + 1]]`, four to a block (flat, one
    /// allocation).
    pub(super) starts: Vec<u32>,
    pub(super) blocks: Vec<Block>,
    pub(super) edges: Vec<Edge>,
}

/// Up to four edges of one grid cell, what the crossing test reads of them as structure of
/// arrays: the four tests are computed side by side and only the edges the ray's line crosses
/// branch (a cotton ray tests 19 edges in 8 cells, of which 2-4 cross its line). A padding
/// lane has `e = 0`, which never crosses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Block {
    pub(super) px: [f64; 4],
    pub(super) py: [f64; 4],
    pub(super) ex: [f64; 4],
    pub(super) ey: [f64; 4],
    /// Index into `edges`.
    pub(super) edge: [u32; 4],
}

impl Block {
    /// The lanes whose edge the line through `o` along `dir` crosses (bit `k` for lane `k`),
    /// and for each lane `cross(dir, e)` and `cross(p - o, dir)`: the crossing is at `s =
    /// ns / den` along the edge, tested as `0 <= s <= 1` without dividing.
    #[inline]
    pub(super) fn crossed(&self, o: P2, dir: P2) -> (u32, [f64; 4], [f64; 4]) {
        let (mut mask, mut den, mut ns) = (0u32, [0.0; 4], [0.0; 4]);
        for k in 0..4 {
            den[k] = cross(dir, self.e(k));
            ns[k] = cross(sub(self.p(k), o), dir);
            let on = (ns[k] >= den[k].min(0.0)) & (ns[k] <= den[k].max(0.0));
            mask |= ((on & (den[k].abs() >= 1e-300)) as u32) << k;
        }
        (mask, den, ns)
    }

    /// Updates `best` with this block's crossings of the ray `o + t dir` that are nearer and
    /// beyond `t_min`: only the lanes whose edge crosses the ray's line divide. The one
    /// crossing test of both the grid walk and the edges' views, so that the two find the
    /// same hit with the same bits.
    #[inline]
    pub(super) fn nearest(&self, o: P2, dir: P2, t_min: f64, best: &mut Nearest) {
        let (mut mask, den, ns) = self.crossed(o, dir);
        while mask != 0 {
            let k = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let inv = 1.0 / den[k];
            let t = cross(sub(self.p(k), o), self.e(k)) * inv;
            if t > t_min && t < best.t {
                *best = Nearest {
                    t,
                    s: (ns[k] * inv).clamp(0.0, 1.0),
                    edge: self.edge[k] as usize,
                };
            }
        }
    }

    /// Lane `k`'s edge start.
    #[inline]
    pub(super) fn p(&self, k: usize) -> P2 {
        [self.px[k], self.py[k]]
    }

    /// Lane `k`'s edge vector.
    #[inline]
    pub(super) fn e(&self, k: usize) -> P2 {
        [self.ex[k], self.ey[k]]
    }
}

/// The nearest crossing of a ray found so far: at distance `t`, at `s` in [0, 1] along edge
/// `edge` (an index into the grid's edges; `usize::MAX` for none yet).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Nearest {
    pub(super) t: f64,
    pub(super) s: f64,
    pub(super) edge: usize,
}

impl Nearest {
    /// No crossing yet.
    pub(super) const NONE: Nearest = Nearest {
        t: f64::INFINITY,
        s: 0.0,
        edge: usize::MAX,
    };
}

/// One polygon edge, prepared for the intersection test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Edge {
    pub(super) p: P2,
    /// q - p.
    pub(super) e: P2,
    /// Unit normal of the flat edge, out of the material.
    pub(super) normal: P2,
    /// A smooth outline's normals out of the material at the edge's two vertices, between
    /// which a hit's normal is interpolated; `None` for a facet.
    pub(super) smooth: Option<(P2, P2)>,
    pub(super) boundary: usize,
    /// On the convex hull of the outer outline.
    pub(super) on_hull: bool,
}

/// An edge as read from its outline: its ends, its boundary and its vertex normals out of
/// the material (smooth outlines).
type RawEdge = (P2, P2, usize, Option<(P2, P2)>);

impl EdgeGrid {
    /// `hull`: the outer outline's convex hull, counter-clockwise.
    pub(super) fn new(boundaries: &[&Outline], hull: &[P2]) -> EdgeGrid {
        let key = |p: P2| (p[0].to_bits(), p[1].to_bits());
        let hull_edges: std::collections::HashSet<_> = (0..hull.len())
            .map(|k| (key(hull[k]), key(hull[(k + 1) % hull.len()])))
            .collect();
        let edges: Vec<RawEdge> = boundaries
            .iter()
            .enumerate()
            .flat_map(|(b, o)| {
                // Out of the material: a hole's normals point into the hole (`edge_normal`).
                let flip = if b == 0 { 1.0 } else { -1.0 };
                let normals: Option<Vec<P2>> = o.normals.as_ref().map(|v| {
                    v.iter()
                        .map(|v| {
                            let l = flip * v[0].hypot(v[1]);
                            [v[0] / l, v[1] / l]
                        })
                        .collect()
                });
                let n = o.points.len();
                o.edges().enumerate().map(move |(i, (p, q))| {
                    let smooth = normals.as_ref().map(|v| (v[i], v[(i + 1) % n]));
                    (p, q, b, smooth)
                })
            })
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (p, q, _, _) in &edges {
            for v in [p, q] {
                for a in 0..2 {
                    lo[a] = lo[a].min(v[a]);
                    hi[a] = hi[a].max(v[a]);
                }
            }
        }
        let size = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
        let pad = 1e-6 * size;
        let lo = [lo[0] - pad, lo[1] - pad];
        let n = (((edges.len() as f64).sqrt()).ceil() as usize).clamp(1, 256);
        let cell = (size + 2.0 * pad) / n as f64;
        let (nx, ny) = (n, n);
        let mut cells = vec![Vec::new(); nx * ny];
        for (i, (p, q, _, _)) in edges.iter().enumerate() {
            let ix = |v: f64| (((v - lo[0]) / cell) as usize).min(nx - 1);
            let iy = |v: f64| (((v - lo[1]) / cell) as usize).min(ny - 1);
            for y in iy(p[1].min(q[1]))..=iy(p[1].max(q[1])) {
                for x in ix(p[0].min(q[0]))..=ix(p[0].max(q[0])) {
                    cells[y * nx + x].push(i as u32);
                }
            }
        }
        let edges: Vec<Edge> = edges
            .into_iter()
            .map(|(p, q, b, smooth)| {
                let e = sub(q, p);
                Edge {
                    p,
                    e,
                    normal: edge_normal(e, b),
                    smooth,
                    on_hull: b == 0 && hull_edges.contains(&(key(p), key(q))),
                    boundary: b,
                }
            })
            .collect();
        let mut starts = Vec::with_capacity(cells.len() + 1);
        let mut blocks = Vec::new();
        for c in &cells {
            starts.push(blocks.len() as u32);
            blocks.extend(c.chunks(4).map(|four| {
                let mut b = Block {
                    px: [0.0; 4],
                    py: [0.0; 4],
                    ex: [0.0; 4],
                    ey: [0.0; 4],
                    edge: [0; 4],
                };
                for (k, &i) in four.iter().enumerate() {
                    let ed = &edges[i as usize];
                    (b.px[k], b.py[k], b.ex[k], b.ey[k]) = (ed.p[0], ed.p[1], ed.e[0], ed.e[1]);
                    b.edge[k] = i;
                }
                b
            }));
        }
        starts.push(blocks.len() as u32);
        EdgeGrid {
            lo,
            cell,
            nx,
            ny,
            starts,
            blocks,
            edges,
        }
    }
}

/// The unit normal out of the material of edge vector `e` on boundary `b`: a
/// counter-clockwise outline's outward normal is the edge turned right; a hole's material lies
/// outside it, so its out-of-material normal points into the hole.
pub(super) fn edge_normal(e: P2, b: usize) -> P2 {
    let len = (e[0] * e[0] + e[1] * e[1]).sqrt();
    let right = [e[1] / len, -e[0] / len];
    if b == 0 {
        right
    } else {
        [-right[0], -right[1]]
    }
}

impl Edge {
    /// The hit at distance `t` along a ray, at `s` in [0, 1] along the edge: the normal is the
    /// facet's, or the vertex normals' linear blend, renormalised. `index`: this edge's index
    /// in the grid's edges.
    #[inline]
    pub(super) fn hit(&self, t: f64, s: f64, index: usize) -> Hit {
        let normal = match self.smooth {
            None => self.normal,
            Some((a, b)) => {
                let v = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
                // A blend of unit vectors: no overflow or underflow to guard against, so the
                // plain root (libm's `hypot` cost 2.6% of a cotton trace).
                let len = (v[0] * v[0] + v[1] * v[1]).sqrt();
                // Opposite vertex normals (a spike given smooth normals) blend to nothing
                // halfway: the facet's is then the only normal there is.
                if len > 1e-9 {
                    [v[0] / len, v[1] / len]
                } else {
                    self.normal
                }
            }
        };
        Hit {
            t,
            normal,
            facet: self.normal,
            boundary: self.boundary,
            final_exit: self.on_hull,
            edge: index as u32,
        }
    }
}

/// The crossing of ray `o + t dir` (`t > t_min`) with an edge, for the brute-force reference
/// that tests every edge (`final_exit` false: it does not know the hull).
#[inline]
pub(super) fn edge_hit(o: P2, dir: P2, t_min: f64, edge: &Edge, index: usize) -> Option<Hit> {
    let den = cross(dir, edge.e);
    if den.abs() < 1e-300 {
        return None;
    }
    let w = sub(edge.p, o);
    let t = cross(w, edge.e) / den;
    let s = cross(w, dir) / den;
    ((t > t_min) && (0.0..=1.0).contains(&s)).then(|| Hit {
        final_exit: false,
        ..edge.hit(t, s, index)
    })
}
