//! A bounding-volume hierarchy over fiber segments, written here because no pure-Rust BVH
//! crate has a curve or capsule primitive and the one measured with a hand-written capsule
//! test behind its generic interface (`obvhs` 0.4) traced about 0.65 Mrays/s on this scene
//! size, short of the renderer's target. This one is specialised: the leaves' capsules are
//! stored in leaf order (no indirection) as 32-byte records, the build is binned SAH into a
//! binary tree, and traversal runs on that tree collapsed to four children a node (each node
//! holds its children's boxes as structure of arrays: one SSE test of four boxes, as Embree's
//! BVH4 does).
//!
//! Build: top-down, 16 bins along the longest axis of the centroid bounds, surface-area
//! heuristic with a leaf cost of one intersection per primitive; leaves hold at most
//! [`MAX_LEAF`] segments. The two halves of large nodes build in parallel (rayon), and the
//! result does not depend on the thread count (each node's split is a pure function of its
//! primitives). Traversal: closest hit, a fixed stack, the nearer child first.

use crate::geometry::{Capsule, Segment};
use glam::{Vec3, Vec4};

/// Most segments in a leaf.
pub const MAX_LEAF: usize = 8;
const BINS: usize = 16;
/// Below this many primitives a subtree builds on the current thread.
const PARALLEL_MIN: usize = 4096;

/// A node of the traversed tree: the boxes of up to four children, structure of arrays so
/// that one SSE operation handles the four (empty slots have an inverted box that no ray
/// enters).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Wide {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    /// Per child: a node index (count 0) or the first capsule of a leaf.
    child: [u32; 4],
    /// Per child: 0 for an inner node, else the leaf's capsule count.
    count: [u32; 4],
}

/// A node of the build (binary, boxes of its own).
#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f32; 3],
    /// Leaf: index of the first segment; inner: index of the second child (the first child
    /// follows the node).
    offset: u32,
    hi: [f32; 3],
    /// Leaf: number of segments (> 0); inner: 0.
    count: u32,
}

/// A closest hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f32,
    /// Position along the segment's axis, [0, 1].
    pub v: f32,
    /// Index of the segment in [`Bvh::segments`].
    pub segment: u32,
}

/// The hierarchy and its segments.
pub struct Bvh {
    nodes: Vec<Wide>,
    capsules: Vec<Capsule>,
    segments: Vec<Segment>,
    bounds: Option<(Vec3, Vec3)>,
    /// Leaf-order index of the segment with each key (`u32::MAX` in the gaps).
    by_key: Vec<u32>,
}

#[derive(Clone, Copy)]
struct Aabb {
    lo: Vec3,
    hi: Vec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: Vec3::splat(f32::INFINITY),
        hi: Vec3::splat(f32::NEG_INFINITY),
    };
    fn grow(&mut self, o: &Aabb) {
        self.lo = self.lo.min(o.lo);
        self.hi = self.hi.max(o.hi);
    }
    fn grow_point(&mut self, p: Vec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }
    fn area(&self) -> f32 {
        let e = (self.hi - self.lo).max(Vec3::ZERO);
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
}

struct Prim {
    bounds: Aabb,
    centre: Vec3,
    seg: Segment,
}

impl Bvh {
    /// Builds the hierarchy (the segments are reordered).
    pub fn build(segments: Vec<Segment>) -> Bvh {
        let mut prims: Vec<Prim> = segments
            .into_iter()
            .map(|seg| {
                let (lo, hi) = seg.bounds();
                Prim {
                    bounds: Aabb { lo, hi },
                    centre: 0.5 * (lo + hi),
                    seg,
                }
            })
            .collect();
        if prims.is_empty() {
            return Bvh {
                nodes: Vec::new(),
                capsules: Vec::new(),
                segments: Vec::new(),
                bounds: None,
                by_key: Vec::new(),
            };
        }
        let tree = build_rec(&mut prims, 0);
        let segments: Vec<Segment> = prims.into_iter().map(|p| p.seg).collect();
        let max_key = segments.iter().map(|s| s.key).max().unwrap_or(0) as usize;
        let mut by_key = vec![u32::MAX; max_key + 1];
        for (i, s) in segments.iter().enumerate() {
            by_key[s.key as usize] = i as u32;
        }
        Bvh {
            by_key,
            nodes: widen(&tree),
            capsules: segments.iter().map(Segment::capsule).collect(),
            segments,
            bounds: Some((Vec3::from(tree[0].lo), Vec3::from(tree[0].hi))),
        }
    }

    /// The segments, in leaf order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The segment with a given key, if any.
    pub fn by_key(&self, key: u32) -> Option<&Segment> {
        match self.by_key.get(key as usize) {
            Some(&i) if i != u32::MAX => Some(&self.segments[i as usize]),
            _ => None,
        }
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Bytes held by nodes, capsules and segments.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.nodes.as_slice())
            + std::mem::size_of_val(self.capsules.as_slice())
            + std::mem::size_of_val(self.segments.as_slice())
            + std::mem::size_of_val(self.by_key.as_slice())
    }

    /// Bounds of the whole scene, or `None` when empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        self.bounds
    }

    /// The closest segment that the unit ray `o + t d` enters with `t` in `(t_min, t_max)`,
    /// skipping those whose key `skip` rejects (a ray leaving a fiber ignores that fiber near
    /// its origin).
    #[inline]
    pub fn intersect(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
        mut t_max: f32,
        skip: impl Fn(u32) -> bool,
    ) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let inv = Vec3::ONE / d;
        let ray = Ray4 {
            o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            neg: [inv.x < 0.0, inv.y < 0.0, inv.z < 0.0],
        };
        // (child, count) pairs still to visit, with the distance at which the ray enters
        // their box: a subtree entered beyond the closest hit found since is dropped.
        let mut stack = [(0u32, 0u32, 0.0f32); 96];
        let mut sp = 0usize;
        let mut cur = (0u32, 0u32);
        let mut best: Option<Hit> = None;
        loop {
            if cur.1 > 0 {
                let first = cur.0 as usize;
                for (k, c) in self.capsules[first..first + cur.1 as usize]
                    .iter()
                    .enumerate()
                {
                    if skip(c.key) {
                        continue;
                    }
                    if let Some((t, v)) = c.intersect(o, d, t_min, t_max) {
                        t_max = t;
                        best = Some(Hit {
                            t,
                            v,
                            segment: (first + k) as u32,
                        });
                    }
                }
            } else {
                let n = &self.nodes[cur.0 as usize];
                let (tn, mut mask) = slab4(n, &ray, t_min, t_max);
                let tn = tn.to_array();
                // Push the hit children farthest first, so the nearest is visited next.
                let mut order = [(0usize, 0.0f32); 4];
                let mut m = 0;
                while mask != 0 {
                    let c = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    // Insertion into `order`, descending distance.
                    let mut j = m;
                    while j > 0 && order[j - 1].1 < tn[c] {
                        order[j] = order[j - 1];
                        j -= 1;
                    }
                    order[j] = (c, tn[c]);
                    m += 1;
                }
                if m == 0 {
                    // Nothing here: fall through to the stack.
                } else {
                    for &(c, t) in &order[..m - 1] {
                        if sp < stack.len() {
                            stack[sp] = (n.child[c], n.count[c], t);
                            sp += 1;
                        }
                    }
                    let c = order[m - 1].0;
                    cur = (n.child[c], n.count[c]);
                    continue;
                }
            }
            // Pop the next subtree whose box the (shortened) ray may still reach.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let (c, n, t) = stack[sp];
                if t <= t_max {
                    cur = (c, n);
                    break;
                }
            }
        }
    }

    /// Every segment that the unit ray enters within `(t_min, t_max)`, in no particular
    /// order, passed to `visit(hit)` until it returns false (a shadow ray stops at the first
    /// opaque fiber). Cheaper than repeated closest-hit queries: nothing is sorted and the
    /// traversal never restarts.
    pub fn any_hits(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
        t_max: f32,
        mut visit: impl FnMut(Hit) -> bool,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = Vec3::ONE / d;
        let ray = Ray4 {
            o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            neg: [inv.x < 0.0, inv.y < 0.0, inv.z < 0.0],
        };
        let mut stack = [(0u32, 0u32); 96];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (c, n) = stack[sp];
            if n > 0 {
                let first = c as usize;
                for (k, cap) in self.capsules[first..first + n as usize].iter().enumerate() {
                    if let Some((t, v)) = cap.intersect(o, d, t_min, t_max) {
                        let go_on = visit(Hit {
                            t,
                            v,
                            segment: (first + k) as u32,
                        });
                        if !go_on {
                            return;
                        }
                    }
                }
                continue;
            }
            let node = &self.nodes[c as usize];
            let (_, mut mask) = slab4(node, &ray, t_min, t_max);
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if sp < stack.len() {
                    stack[sp] = (node.child[k], node.count[k]);
                    sp += 1;
                }
            }
        }
    }
}

/// A ray prepared for four-box tests.
struct Ray4 {
    o: [Vec4; 3],
    inv: [Vec4; 3],
    /// Per axis: whether the ray runs towards -axis (then it meets `hi` first).
    neg: [bool; 3],
}

/// Entry distances of the ray into the four child boxes of `n`, and the bit mask of those it
/// reaches within `(t_min, t_max)`. Per axis one subtraction and one product per plane, the
/// near plane chosen by the direction's sign (no min/max between planes).
#[inline(always)]
fn slab4(n: &Wide, r: &Ray4, t_min: f32, t_max: f32) -> (Vec4, u32) {
    let mut tn = Vec4::splat(t_min);
    let mut tf = Vec4::splat(t_max);
    for ax in 0..3 {
        let (near, far) = if r.neg[ax] {
            (n.hi[ax], n.lo[ax])
        } else {
            (n.lo[ax], n.hi[ax])
        };
        tn = tn.max((near - r.o[ax]) * r.inv[ax]);
        tf = tf.min((far - r.o[ax]) * r.inv[ax]);
    }
    (tn, tn.cmple(tf).bitmask())
}

/// The traversal layout of a built binary tree: each node takes its children, then opens
/// the inner child with the largest box (surface area) until it has four or only leaves,
/// the collapse of Wald et al. 2008; a tree that is a single leaf becomes a root with that
/// leaf as its one child.
fn widen(tree: &[Node]) -> Vec<Wide> {
    let mut out: Vec<Wide> = Vec::with_capacity(tree.len() / 3 + 1);
    fn empty() -> Wide {
        Wide {
            lo: [Vec4::splat(f32::INFINITY); 3],
            hi: [Vec4::splat(f32::NEG_INFINITY); 3],
            child: [0; 4],
            count: [0; 4],
        }
    }
    fn area(n: &Node) -> f32 {
        let e = [n.hi[0] - n.lo[0], n.hi[1] - n.lo[1], n.hi[2] - n.lo[2]];
        e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    }
    fn emit(tree: &[Node], i: usize, out: &mut Vec<Wide>) -> u32 {
        // The node's children, opened up to four.
        let mut kids: Vec<usize> = if tree[i].count > 0 {
            vec![i]
        } else {
            vec![i + 1, tree[i].offset as usize]
        };
        while kids.len() < 4 {
            let open = kids
                .iter()
                .enumerate()
                .filter(|(_, &k)| tree[k].count == 0)
                .max_by(|a, b| area(&tree[*a.1]).total_cmp(&area(&tree[*b.1])))
                .map(|(j, _)| j);
            let Some(j) = open else { break };
            let k = kids.remove(j);
            kids.push(k + 1);
            kids.push(tree[k].offset as usize);
        }
        let me = out.len();
        out.push(empty());
        for (c, &k) in kids.iter().enumerate() {
            let n = &tree[k];
            for ax in 0..3 {
                let mut lo = out[me].lo[ax].to_array();
                let mut hi = out[me].hi[ax].to_array();
                lo[c] = n.lo[ax];
                hi[c] = n.hi[ax];
                out[me].lo[ax] = Vec4::from_array(lo);
                out[me].hi[ax] = Vec4::from_array(hi);
            }
            if n.count > 0 {
                out[me].child[c] = n.offset;
                out[me].count[c] = n.count;
            } else {
                let idx = emit(tree, k, out);
                out[me].child[c] = idx;
            }
        }
        me as u32
    }
    emit(tree, 0, &mut out);
    out
}

/// Builds the subtree of `prims` with its nodes numbered from `base`.
fn build_rec(prims: &mut [Prim], first: usize) -> Vec<Node> {
    let mut bounds = Aabb::EMPTY;
    let mut cb = Aabb::EMPTY;
    for p in prims.iter() {
        bounds.grow(&p.bounds);
        cb.grow_point(p.centre);
    }
    let n = prims.len();
    let leaf = |bounds: Aabb| Node {
        lo: bounds.lo.into(),
        offset: first as u32,
        hi: bounds.hi.into(),
        count: n as u32,
    };
    if n <= MAX_LEAF {
        return vec![leaf(bounds)];
    }
    let ext = cb.hi - cb.lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = if ext[axis] <= 0.0 {
        // All centres coincide: split in the middle of the list.
        n / 2
    } else {
        match sah_split(prims, axis, cb.lo[axis], ext[axis], bounds.area()) {
            Some(m) => m,
            None if n <= 4 * MAX_LEAF => return vec![leaf(bounds)],
            None => {
                prims.sort_unstable_by(|a, b| a.centre[axis].total_cmp(&b.centre[axis]));
                n / 2
            }
        }
    };
    let (l, r) = prims.split_at_mut(mid);
    let (left, right) = if n >= PARALLEL_MIN {
        rayon::join(|| build_rec(l, first), || build_rec(r, first + mid))
    } else {
        (build_rec(l, first), build_rec(r, first + mid))
    };
    let mut nodes = Vec::with_capacity(1 + left.len() + right.len());
    nodes.push(Node {
        lo: bounds.lo.into(),
        offset: 0,
        hi: bounds.hi.into(),
        count: 0,
    });
    let shift = |mut nd: Node, by: usize| {
        if nd.count == 0 {
            nd.offset += by as u32;
        }
        nd
    };
    nodes.extend(left.iter().map(|&nd| shift(nd, 1)));
    nodes[0].offset = nodes.len() as u32;
    let right_base = nodes.len();
    nodes.extend(right.iter().map(|&nd| shift(nd, right_base)));
    nodes
}

/// Partitions `prims` at the best binned SAH plane along `axis`; `None` when a leaf is
/// cheaper than any split.
fn sah_split(prims: &mut [Prim], axis: usize, lo: f32, ext: f32, area: f32) -> Option<usize> {
    let scale = BINS as f32 / ext;
    let bin_of = |c: f32| (((c - lo) * scale) as usize).min(BINS - 1);
    let mut bins = [(Aabb::EMPTY, 0usize); BINS];
    for p in prims.iter() {
        let b = &mut bins[bin_of(p.centre[axis])];
        b.0.grow(&p.bounds);
        b.1 += 1;
    }
    // Sweep from the right for suffix areas and counts, then from the left.
    let mut right_area = [0.0f32; BINS];
    let mut right_count = [0usize; BINS];
    let (mut acc, mut cnt) = (Aabb::EMPTY, 0usize);
    for i in (1..BINS).rev() {
        acc.grow(&bins[i].0);
        cnt += bins[i].1;
        right_area[i] = acc.area();
        right_count[i] = cnt;
    }
    let (mut acc, mut cnt) = (Aabb::EMPTY, 0usize);
    let mut best = (f32::INFINITY, 0usize);
    for i in 0..BINS - 1 {
        acc.grow(&bins[i].0);
        cnt += bins[i].1;
        if cnt == 0 || right_count[i + 1] == 0 {
            continue;
        }
        let cost = acc.area() * cnt as f32 + right_area[i + 1] * right_count[i + 1] as f32;
        if cost < best.0 {
            best = (cost, i + 1);
        }
    }
    // Traversal costs about one intersection per node visited.
    let leaf_cost = area * prims.len() as f32;
    if !best.0.is_finite() || (best.0 + area >= leaf_cost && prims.len() <= 4 * MAX_LEAF) {
        return None;
    }
    let split = best.1;
    let mut i = 0;
    let mut j = prims.len();
    while i < j {
        if bin_of(prims[i].centre[axis]) < split {
            i += 1;
        } else {
            j -= 1;
            prims.swap(i, j);
        }
    }
    (i > 0 && i < prims.len()).then_some(i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random_segments(n: usize, seed: u64) -> Vec<Segment> {
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        (0..n)
            .map(|k| {
                let a = Vec3::new(r.random(), r.random(), r.random()) * 100.0;
                let d = Vec3::new(r.random(), r.random(), r.random()) - 0.5;
                Segment {
                    a,
                    b: a + d * 10.0,
                    xa: Vec3::X,
                    xb: Vec3::X,
                    radius: 0.5 + r.random::<f32>(),
                    fiber: k as u32,
                    index: 0,
                    material: 0,
                    key: 10 * k as u32,
                }
            })
            .collect()
    }

    #[test]
    fn finds_the_same_hits_as_brute_force() {
        let segs = random_segments(3000, 1);
        let bvh = Bvh::build(segs.clone());
        assert_eq!(bvh.segments().len(), segs.len());
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        let mut hits = 0;
        for _ in 0..5000 {
            let o = Vec3::new(r.random(), r.random(), r.random()) * 140.0 - 20.0;
            let d = (Vec3::new(r.random(), r.random(), r.random()) - 0.5).normalize();
            let brute = segs
                .iter()
                .filter_map(|s| {
                    s.intersect(o, d, 0.0, f32::INFINITY)
                        .map(|h| (h.0, s.fiber))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let got = bvh
                .intersect(o, d, 0.0, f32::INFINITY, |_| false)
                .map(|h| (h.t, bvh.segments()[h.segment as usize].fiber));
            match (brute, got) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert!((a.0 - b.0).abs() <= 1e-4 * a.0.max(1.0), "{a:?} {b:?}");
                    // Ties between two segments at the same distance may pick either.
                    if a.1 != b.1 {
                        assert!((a.0 - b.0).abs() < 1e-5);
                    }
                }
                other => panic!("brute force and BVH disagree: {other:?}"),
            }
        }
        assert!(hits > 500, "only {hits} rays hit: the test says little");
    }

    #[test]
    fn build_is_thread_count_independent() {
        let segs = random_segments(20000, 5);
        let a = Bvh::build(segs.clone());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = pool.install(|| Bvh::build(segs));
        assert_eq!(a.segments(), b.segments());
        assert_eq!(a.node_count(), b.node_count());
    }
}
