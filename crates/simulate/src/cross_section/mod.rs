//! Fiber cross-sections: closed outlines in the xy-plane (the fiber axis is +z), with optional
//! inner boundaries (cotton's lumen), as polygons. The virtual goniometer traces 2D rays
//! against them (a straight extruded fiber's 3D path projects to a 2D ray), and tables record
//! the projected width `D_proj(p)` they produce.
//!
//! Shapes are generated from parameters (circle, ellipse, kidney, rounded triangle, trilobal,
//! serrated) or given as points, in micrometres. A polygon that samples a smooth curve (every
//! generated one) carries the curve's normals at its vertices, and a hit's normal is
//! interpolated between them, so the polygon's facets do not show in smooth reflections
//! ([`Outline::normals`]). A description is checked before any work:
//! at least three points, finite, a non-zero area, no self-intersection, inner boundaries
//! inside the outer one and apart from each other.
//!
//! Submodules: [`shapes`] (the parametric outlines), `polygon` (the plane predicates the checks
//! and hulls rest on), `edge_grid` (the uniform grid a ray walks to meet only nearby edges)
//! and `views` (for a ray that starts on an edge, the few edges it can meet, by direction).

mod edge_grid;
mod polygon;
pub mod shapes;
mod views;

use edge_grid::{edge_hit, EdgeGrid, Nearest};
use filum_core::{Error, Result};
use polygon::{check_outline, convex_hull, is_convex, segments_cross, signed_area, sub};
use std::f64::consts::{PI, TAU};
use views::EdgeViews;

/// A 2D point or vector in micrometres.
pub type P2 = [f64; 2];

/// One closed boundary, counter-clockwise, as a polygon (the last point joins the first).
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    /// Vertices, counter-clockwise.
    pub points: Vec<P2>,
    /// The outward unit normals of the smooth curve the points sample, at each vertex (every
    /// generated shape has its curve's exact ones): paths scatter about normals interpolated
    /// along each edge between its two vertices' normals, not about the flat facet's. A facet
    /// turns a parallel beam into one direction, an error of up to half the angle between
    /// neighbouring edges (0.7 degrees on a 256-gon circle) in every smooth reflection;
    /// interpolated normals leave an error of the order of that angle squared. `None` for a
    /// polygon whose corners are real.
    pub normals: Option<Vec<P2>>,
}

/// A cross-section: an outer boundary and inner boundaries (holes).
#[derive(Debug, Clone, PartialEq)]
pub struct CrossSection {
    /// The outer boundary.
    pub outer: Outline,
    /// Holes (for example cotton's lumen), each inside `outer`.
    pub inner: Vec<Outline>,
    grid: EdgeGrid,
    /// What each edge sees, for rays that start on one ([`CrossSection::intersect_from`]);
    /// `None` for an exact circle or a polygon of very many edges.
    views: Option<EdgeViews>,
    /// An exact circle of this radius about the origin (from [`CrossSection::circle`]):
    /// intersections and normals are then analytic, and `outer` is only its polygon for widths.
    circle: Option<f64>,
    /// The outer outline is convex and there are no holes: a path that leaves the material
    /// outwards never meets the fiber again, so no further intersection is needed.
    convex: bool,
    /// Cached [`CrossSection::reference_diameter`] (every path needs it).
    d_ref: f64,
    /// The outer outline's convex hull, counter-clockwise, for the support function.
    hull: Vec<P2>,
    /// Outward normal angle of hull edge k (from vertex k to k + 1) as a [`pseudo_angle`],
    /// ascending from the smallest, with `hull_first` the index of the edge that comes first.
    hull_angles: Vec<f64>,
    hull_first: usize,
    /// `hull_buckets[b]`: the first index of `hull_angles` at or above `b * 4 / B` (B buckets
    /// over the pseudo-angle's range `[0, 4)`), so that the support function starts its
    /// search there and steps over at most a bucket's few angles.
    hull_buckets: Vec<u32>,
}

/// Where a 2D ray meets a boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray direction.
    pub t: f64,
    /// Unit normal of the boundary where it is hit, pointing out of the fiber material: the
    /// interpolated normal of a smooth outline ([`Outline::normals`]), else the facet's.
    pub normal: P2,
    /// Unit normal of the flat edge hit, out of the material: which side of the polygon a
    /// direction lies on (equal to `normal` for a facet or an exact circle).
    pub facet: P2,
    /// Which boundary: 0 the outer one, i + 1 the inner one i.
    pub boundary: usize,
    /// The edge lies on the outline's convex hull: a path leaving the material outwards here
    /// is gone for good (no need to look for another crossing). Always false from
    /// [`CrossSection::intersect_brute`].
    pub final_exit: bool,
    /// The polygon edge hit, for the next ray's [`CrossSection::intersect_from`]
    /// ([`NO_EDGE`] on an exact circle).
    pub edge: u32,
}

/// [`Hit::edge`] where no polygon edge was hit, and the `from` of
/// [`CrossSection::intersect_from`] for a ray that does not start on an edge.
pub const NO_EDGE: u32 = u32::MAX;

impl Outline {
    /// A polygon from points; made counter-clockwise.
    pub fn new(mut points: Vec<P2>) -> Self {
        if signed_area(&points) < 0.0 {
            points.reverse();
        }
        Outline {
            points,
            normals: None,
        }
    }

    /// A polygon sampling a smooth curve, with the curve's outward unit normals at its
    /// points (the two made counter-clockwise together).
    pub fn with_normals(mut points: Vec<P2>, mut normals: Vec<P2>) -> Self {
        if signed_area(&points) < 0.0 {
            points.reverse();
            normals.reverse();
        }
        Outline {
            points,
            normals: Some(normals),
        }
    }

    /// The same outline, as sampling a smooth curve whose normals are estimated from the
    /// points ([`Outline::vertex_normals`]): for given points of a smooth outline.
    pub fn smoothed(self) -> Self {
        let normals = Some(self.vertex_normals());
        Outline { normals, ..self }
    }

    /// Whether paths scatter about interpolated normals (see [`Outline::normals`]).
    pub fn is_smooth(&self) -> bool {
        self.normals.is_some()
    }

    /// The outward unit normal of the smooth curve through the vertices, at each vertex: the
    /// tangent of the parabola through the vertex and its two neighbours, `T = (h1 / h0) (p -
    /// a) + (h0 / h1) (b - p)` with `h0 = |p - a|`, `h1 = |b - p|` (exact for a parabola,
    /// second order in the spacing for any smooth curve, however unevenly sampled), turned to
    /// the right as a counter-clockwise edge's outward normal is.
    pub fn vertex_normals(&self) -> Vec<P2> {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let (a, p, b) = (
                    self.points[(i + n - 1) % n],
                    self.points[i],
                    self.points[(i + 1) % n],
                );
                let (e0, e1) = (sub(p, a), sub(b, p));
                let (h0, h1) = (e0[0].hypot(e0[1]), e1[0].hypot(e1[1]));
                let t = [
                    h1 / h0 * e0[0] + h0 / h1 * e1[0],
                    h1 / h0 * e0[1] + h0 / h1 * e1[1],
                ];
                let len = t[0].hypot(t[1]);
                [t[1] / len, -t[0] / len]
            })
            .collect()
    }

    /// Signed area (positive: counter-clockwise), um^2.
    pub fn area(&self) -> f64 {
        signed_area(&self.points)
    }

    /// Edges as (start, end) pairs.
    pub fn edges(&self) -> impl Iterator<Item = (P2, P2)> + '_ {
        let n = self.points.len();
        (0..n).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// Whether `p` lies inside (crossing-number test).
    pub fn contains(&self, p: P2) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if x > p[0] {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Width of the outline projected along azimuth `phi`: the extent of the points across the
    /// direction `(cos phi, sin phi)` (a 3D direction with that azimuth sees this width).
    pub fn projected_width(&self, phi: f64) -> f64 {
        let n = [-phi.sin(), phi.cos()];
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &self.points {
            let s = p[0] * n[0] + p[1] * n[1];
            lo = lo.min(s);
            hi = hi.max(s);
        }
        hi - lo
    }
}

/// [`filum_core::frame::pseudo_angle`] of a 2D vector.
fn pseudo_angle(v: P2) -> f64 {
    filum_core::frame::pseudo_angle(v[0], v[1])
}

impl CrossSection {
    /// A cross-section, checked (see the module docs); holes are made clockwise-agnostic.
    pub fn new(outer: Outline, inner: Vec<Outline>) -> Result<Self> {
        Self::build(outer, inner, true)
    }

    /// [`CrossSection::new`], with or without the edges' views.
    fn build(outer: Outline, inner: Vec<Outline>, with_views: bool) -> Result<Self> {
        check_outline(&outer, "cross_section.outline")?;
        for (i, h) in inner.iter().enumerate() {
            let name = format!("cross_section.inner[{i}]");
            check_outline(h, &name)?;
            if h.points.iter().any(|p| !outer.contains(*p)) {
                return Err(Error::input(format!(
                    "{name}: the inner boundary is not inside the outline"
                )));
            }
            for (a, b) in h.edges() {
                if outer.edges().any(|(c, d)| segments_cross(a, b, c, d)) {
                    return Err(Error::input(format!(
                        "{name}: the inner boundary crosses the outline"
                    )));
                }
            }
            for (j, other) in inner.iter().enumerate().take(i) {
                if h.points.iter().any(|p| other.contains(*p))
                    || other.points.iter().any(|p| h.contains(*p))
                {
                    return Err(Error::input(format!(
                        "{name}: overlaps cross_section.inner[{j}]"
                    )));
                }
            }
        }
        let convex = inner.is_empty() && is_convex(&outer);
        let d_ref = 2.0 * (outer.area().abs() / PI).sqrt();
        let hull = convex_hull(&outer.points);
        let grid = EdgeGrid::new(
            &std::iter::once(&outer).chain(&inner).collect::<Vec<_>>(),
            &hull,
        );
        let m = hull.len();
        // Outward normal of a counter-clockwise edge e = q - p: (e.y, -e.x).
        let raw: Vec<f64> = (0..m)
            .map(|k| {
                let (p, q) = (hull[k], hull[(k + 1) % m]);
                pseudo_angle([q[1] - p[1], -(q[0] - p[0])])
            })
            .collect();
        let hull_first = (0..m)
            .min_by(|a, b| raw[*a].total_cmp(&raw[*b]))
            .unwrap_or(0);
        let hull_angles: Vec<f64> = (0..m).map(|i| raw[(hull_first + i) % m]).collect();
        let buckets = (2 * m).next_power_of_two();
        let hull_buckets = (0..=buckets)
            .map(|b| {
                let a = 4.0 * b as f64 / buckets as f64;
                hull_angles.partition_point(|x| *x < a) as u32
            })
            .collect();
        let views = if with_views {
            EdgeViews::new(&grid.edges)
        } else {
            None
        };
        Ok(CrossSection {
            outer,
            inner,
            grid,
            views,
            circle: None,
            convex,
            d_ref,
            hull,
            hull_angles,
            hull_first,
            hull_buckets,
        })
    }

    /// An exact circle of diameter `d` about the origin. Paths meet the true circle (not a
    /// polygon): exact normals, and about three times fewer operations per intersection than
    /// walking the edge grid.
    pub fn circle(d: f64) -> Result<Self> {
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::input(format!(
                "cross_section.diameter: {d} must be a positive number of micrometres"
            )));
        }
        let mut cs = CrossSection::build(shapes::circle(d, 1024), vec![], false)?;
        cs.circle = Some(0.5 * d);
        cs.d_ref = d;
        Ok(cs)
    }

    /// Whether this is an exact circle (from [`CrossSection::circle`]) without holes.
    pub fn is_exact_circle(&self) -> bool {
        self.circle.is_some() && self.inner.is_empty()
    }

    /// Whether a path leaving the outer boundary outwards is gone for good.
    pub fn is_convex(&self) -> bool {
        self.convex
    }

    /// The share of the outer boundary's length on its convex hull (1 for a convex outline):
    /// where a path leaving outwards is gone for good.
    pub fn hull_fraction(&self) -> f64 {
        if self.circle.is_some() {
            return 1.0;
        }
        let (mut on, mut all) = (0.0, 0.0);
        for e in self.grid.edges.iter().filter(|e| e.boundary == 0) {
            let len = e.e[0].hypot(e.e[1]);
            all += len;
            if e.on_hull {
                on += len;
            }
        }
        if all > 0.0 {
            on / all
        } else {
            0.0
        }
    }

    /// The outline's extent `[lo, hi]` across the unit 2D direction `dir`, measured along
    /// `(-dir.y, dir.x)`: the offsets a beam along `dir` can hit.
    pub fn extent(&self, dir: P2) -> (f64, f64) {
        if let Some(r) = self.circle {
            return (-r, r);
        }
        let perp = [-dir[1], dir[0]];
        (-self.support([-perp[0], -perp[1]]), self.support(perp))
    }

    /// The support function `max_p p . u` of the outline for a unit `u`: the hull vertex whose
    /// two edges' outward normals bracket `u`, found from a bucket index over the normals'
    /// angles (a step or two, not a loop over every vertex for every path).
    pub fn support(&self, u: P2) -> f64 {
        let a = pseudo_angle(u);
        let m = self.hull.len();
        // First edge (in angle order) whose normal angle is >= a; its start vertex is extreme.
        // partition_point(|x| x < a), started from a's bucket: the angles below the
        // bucket's start are below a, and few lie between it and a.
        let buckets = self.hull_buckets.len() - 1;
        let b = ((a * buckets as f64 * 0.25) as usize).min(buckets - 1);
        let mut i = self.hull_buckets[b] as usize;
        while i < m && self.hull_angles[i] < a {
            i += 1;
        }
        let i = i % m;
        let p = self.hull[(self.hull_first + i) % m];
        p[0] * u[0] + p[1] * u[1]
    }

    /// Area of fiber material (outer minus holes), um^2.
    pub fn area(&self) -> f64 {
        self.outer.area().abs() - self.inner.iter().map(|h| h.area().abs()).sum::<f64>()
    }

    /// The reference diameter: the diameter of the circle of equal outer area.
    pub fn reference_diameter(&self) -> f64 {
        self.d_ref
    }

    /// `D_proj(p) / D` averaged over each of `n_phi` equal azimuth cells (the table metadata
    /// field `projected_width`), by 16 points per cell.
    pub fn projected_width_cells(&self, n_phi: usize) -> Vec<f64> {
        let d = self.reference_diameter();
        (0..n_phi)
            .map(|j| {
                let s: f64 = (0..16)
                    .map(|k| {
                        self.outer.projected_width(
                            (j as f64 + (k as f64 + 0.5) / 16.0) * TAU / n_phi as f64,
                        )
                    })
                    .sum();
                s / 16.0 / d
            })
            .collect()
    }

    /// The nearest boundary crossing of the ray `o + t dir` with `t > t_min` (dir a unit
    /// vector), walking the edge grid.
    pub fn intersect(&self, o: P2, dir: P2, t_min: f64) -> Option<Hit> {
        if let Some(r) = self.circle {
            return circle_hit(o, dir, t_min, r);
        }
        let g = &self.grid;
        let hi = [
            g.lo[0] + g.cell * g.nx as f64,
            g.lo[1] + g.cell * g.ny as f64,
        ];
        // Clip the ray to the grid's box.
        let (mut t0, mut t1) = (t_min, f64::INFINITY);
        for a in 0..2 {
            if dir[a].abs() < 1e-300 {
                if o[a] < g.lo[a] || o[a] > hi[a] {
                    return None;
                }
            } else {
                let (ta, tb) = ((g.lo[a] - o[a]) / dir[a], (hi[a] - o[a]) / dir[a]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        if t0 > t1 {
            return None;
        }
        let start = [o[0] + t0 * dir[0], o[1] + t0 * dir[1]];
        let mut ix = (((start[0] - g.lo[0]) / g.cell) as i64).clamp(0, g.nx as i64 - 1);
        let mut iy = (((start[1] - g.lo[1]) / g.cell) as i64).clamp(0, g.ny as i64 - 1);
        let step = [
            if dir[0] > 0.0 { 1 } else { -1 },
            if dir[1] > 0.0 { 1 } else { -1 },
        ];
        let next = |i: i64, a: usize| {
            let edge = g.lo[a] + g.cell * (i + if step[a] > 0 { 1 } else { 0 }) as f64;
            if dir[a].abs() < 1e-300 {
                f64::INFINITY
            } else {
                (edge - o[a]) / dir[a]
            }
        };
        let (mut tx, mut ty) = (next(ix, 0), next(iy, 1));
        let delta = [
            g.cell / dir[0].abs().max(1e-300),
            g.cell / dir[1].abs().max(1e-300),
        ];
        let mut best = Nearest::NONE;
        loop {
            let c = iy as usize * g.nx + ix as usize;
            for block in &g.blocks[g.starts[c] as usize..g.starts[c + 1] as usize] {
                block.nearest(o, dir, t_min, &mut best);
            }
            let t_exit = tx.min(ty);
            if best.t <= t_exit || t_exit > t1 {
                return self.hit_of(best);
            }
            if tx < ty {
                ix += step[0];
                tx += delta[0];
            } else {
                iy += step[1];
                ty += delta[1];
            }
            if ix < 0 || iy < 0 || ix >= g.nx as i64 || iy >= g.ny as i64 {
                return self.hit_of(best);
            }
        }
    }

    /// The hit of a nearest crossing, if any.
    #[inline]
    fn hit_of(&self, best: Nearest) -> Option<Hit> {
        (best.edge != usize::MAX).then(|| self.grid.edges[best.edge].hit(best.t, best.s, best.edge))
    }

    /// [`Self::intersect`] for a ray that starts on edge `from` (the last hit's
    /// [`Hit::edge`]): the same hit, from the short list of edges `from` sees in the ray's
    /// direction instead of a walk over the grid (see `views`), except that the ray never
    /// meets `from` itself again (which only rounding could make it do). `from` = [`NO_EDGE`]
    /// walks the grid.
    #[inline]
    pub fn intersect_from(&self, from: u32, o: P2, dir: P2, t_min: f64) -> Option<Hit> {
        match &self.views {
            Some(v) if from != NO_EDGE => self.hit_of(v.nearest(from as usize, o, dir, t_min)),
            _ => self.intersect(o, dir, t_min),
        }
    }

    /// The mean number of edges a ray from an edge tests in [`Self::intersect_from`] (over
    /// every edge and direction bin, padding included); `None` without views.
    pub fn mean_view_edges(&self) -> Option<f64> {
        self.views.as_ref().map(|v| v.mean_list())
    }

    /// [`Self::intersect`] by testing every edge (the reference the grid is tested against).
    pub fn intersect_brute(&self, o: P2, dir: P2, t_min: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (i, edge) in self.grid.edges.iter().enumerate() {
            if let Some(h) = edge_hit(o, dir, t_min, edge, i) {
                if best.is_none_or(|x| h.t < x.t) {
                    best = Some(h);
                }
            }
        }
        best
    }
}

/// The nearest crossing of the ray `o + t dir` (`t > t_min`, unit `dir`) with the circle of
/// radius `r` about the origin: `t^2 + 2 b t + c = 0` with `b = o.dir`, `c = |o|^2 - r^2`,
/// solved in the cancellation-free form (roots `q` and `c / q`).
#[inline]
fn circle_hit(o: P2, dir: P2, t_min: f64, r: f64) -> Option<Hit> {
    let b = o[0] * dir[0] + o[1] * dir[1];
    let c = o[0] * o[0] + o[1] * o[1] - r * r;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let q = -b - disc.sqrt().copysign(b);
    let (mut t0, mut t1) = (q, if q != 0.0 { c / q } else { 0.0 });
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    let t = if t0 > t_min {
        t0
    } else if t1 > t_min {
        t1
    } else {
        return None;
    };
    let p = [o[0] + t * dir[0], o[1] + t * dir[1]];
    let len = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let normal = [p[0] / len, p[1] / len];
    Some(Hit {
        t,
        normal,
        facet: normal,
        boundary: 0,
        final_exit: true,
        edge: NO_EDGE,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_area_width_and_ray_hits() {
        let c = CrossSection::new(shapes::circle(20.0, 720), vec![]).unwrap();
        assert!((c.area() - PI * 100.0).abs() < 1e-3 * PI * 100.0);
        assert!((c.reference_diameter() - 20.0).abs() < 1e-3);
        for w in c.projected_width_cells(36) {
            assert!((w - 1.0).abs() < 1e-3, "{w}");
        }
        // A ray through the centre meets the far side at distance 20 from x = -10.
        let h = c.intersect([-10.0 - 5.0, 0.0], [1.0, 0.0], 0.0).unwrap();
        assert!((h.t - 5.0).abs() < 1e-3 && (h.normal[0] + 1.0).abs() < 1e-3);
        let h2 = c.intersect([-10.0 + 1e-9, 0.0], [1.0, 0.0], 1e-6).unwrap();
        assert!((h2.t - 20.0).abs() < 1e-3 && (h2.normal[0] - 1.0).abs() < 1e-3);
        assert!(c.intersect([0.0, 15.0], [1.0, 0.0], 0.0).is_none());
    }

    #[test]
    fn exact_circle_agrees_with_a_fine_polygon() {
        use rand::{RngExt, SeedableRng};
        let exact = CrossSection::circle(20.0).unwrap();
        let poly = CrossSection::new(shapes::circle(20.0, 4096), vec![]).unwrap();
        assert!(exact.is_convex() && poly.is_convex());
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        for _ in 0..20000 {
            let o = [
                r.random::<f64>() * 40.0 - 20.0,
                r.random::<f64>() * 40.0 - 20.0,
            ];
            let a = r.random::<f64>() * TAU;
            let d = [a.cos(), a.sin()];
            match (exact.intersect(o, d, 1e-9), poly.intersect(o, d, 1e-9)) {
                (Some(x), Some(y)) => assert!(
                    (x.t - y.t).abs() < 2e-2 && (x.normal[0] - y.normal[0]).abs() < 2e-3,
                    "{x:?} {y:?}"
                ),
                (None, None) => {}
                // Rays within a polygon sagitta of tangency may disagree.
                (Some(x), None) | (None, Some(x)) => {
                    let p = [o[0] + x.t * d[0], o[1] + x.t * d[1]];
                    let grazing = (p[0] * d[0] + p[1] * d[1]).abs() / 10.0;
                    assert!(grazing < 0.01, "{x:?} grazing {grazing}")
                }
            }
        }
        assert_eq!(exact.extent([1.0, 0.0]), (-10.0, 10.0));
        // Edges on the hull: all of a convex outline's, part of a kidney's, none of a hole's.
        let on_hull = |cs: &CrossSection| {
            let e = &cs.grid.edges;
            (
                e.iter().filter(|x| x.on_hull).count(),
                e.iter().filter(|x| x.boundary == 0).count(),
            )
        };
        let (h, n) = on_hull(&poly);
        assert_eq!(h, n);
        let kidney = CrossSection::new(
            shapes::kidney(24.0, 14.0, 0.3, 256),
            vec![shapes::ellipse(6.0, 1.2, 32)],
        )
        .unwrap();
        let (h, n) = on_hull(&kidney);
        assert!(h > n / 2 && h < n, "{h} of {n} kidney edges on the hull");
        // The support function through the bucket index equals the loop over every vertex.
        for o in [
            shapes::kidney(24.0, 14.0, 0.3, 300),
            shapes::trilobal(16.0, 0.25, 256),
            shapes::serrated(14.0, 0.06, 24, 512),
        ] {
            let cs = CrossSection::new(o.clone(), vec![]).unwrap();
            // Every angle, and the seams of the pseudo-angle (the axes, both signs of zero).
            let seams = [
                [1.0, 0.0],
                [1.0, -0.0],
                [1.0, -1e-300],
                [0.0, 1.0],
                [-1.0, 0.0],
            ]
            .into_iter()
            .chain([[-1.0, -0.0], [0.0, -1.0], [-0.0, -1.0]]);
            for u in (0..5000)
                .map(|k| {
                    let a = TAU * k as f64 / 5000.0 + 1e-4;
                    [a.cos(), a.sin()]
                })
                .chain(seams)
            {
                let a = u[1].atan2(u[0]);
                let brute = o
                    .points
                    .iter()
                    .map(|p| p[0] * u[0] + p[1] * u[1])
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!((cs.support(u) - brute).abs() < 1e-12, "angle {a}");
            }
        }
        assert!(
            !CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![])
                .unwrap()
                .is_convex()
        );
    }

    #[test]
    fn smooth_normals_follow_the_curve() {
        // Vertex normals of an unevenly sampled ellipse against the analytic ones: second
        // order in the spacing (four times smaller for twice the vertices).
        let err = |n: usize| {
            let (a, b) = (15.0, 6.0);
            let pts: Vec<P2> = (0..n)
                .map(|k| {
                    // Uneven: the parameter's steps vary by a factor of about 3.
                    let u = TAU * k as f64 / n as f64;
                    let t = u + 0.5 * u.sin();
                    [a * t.cos(), b * t.sin()]
                })
                .collect();
            let o = Outline::new(pts.clone()).smoothed();
            o.vertex_normals()
                .iter()
                .zip(&pts)
                .map(|(v, p)| {
                    let exact = [p[0] / (a * a), p[1] / (b * b)];
                    let l = exact[0].hypot(exact[1]);
                    (v[0] * exact[1] / l - v[1] * exact[0] / l).abs()
                })
                .fold(0.0, f64::max)
        };
        let (e1, e2) = (err(128), err(256));
        assert!(e1 < 1e-2 && e2 < 0.3 * e1, "{e1} {e2}");
        // Hits on a smooth 64-gon circle get the circle's normal at the hit point to within
        // 1e-3 radians, where the facet is off by up to half its 5.6 degree turn.
        let smooth = CrossSection::new(shapes::circle(20.0, 64), vec![]).unwrap();
        let (mut worst_smooth, mut worst_facet) = (0.0f64, 0.0f64);
        for k in 0..1000 {
            let y = -9.9 + 19.8 * k as f64 / 999.0;
            let h = smooth.intersect([-20.0, y], [1.0, 0.0], 0.0).unwrap();
            let p = [-20.0 + h.t, y];
            let r = p[0].hypot(p[1]);
            let off = |n: P2| (n[0] * p[1] / r - n[1] * p[0] / r).abs();
            worst_smooth = worst_smooth.max(off(h.normal));
            worst_facet = worst_facet.max(off(h.facet));
        }
        assert!(
            worst_smooth < 1e-3 && worst_facet > 0.04,
            "{worst_smooth} {worst_facet}"
        );
        let facet = CrossSection::new(
            Outline {
                normals: None,
                ..shapes::circle(20.0, 64)
            },
            vec![],
        )
        .unwrap();
        let h = facet.intersect([-20.0, 1.0], [1.0, 0.0], 0.0).unwrap();
        assert_eq!(h.normal, h.facet);
    }

    #[test]
    fn ellipse_projected_width_and_lumen() {
        let e = shapes::ellipse(30.0, 10.0, 720);
        assert!((e.projected_width(0.0) - 10.0).abs() < 1e-3); // seen along x: the y extent
        assert!((e.projected_width(PI / 2.0) - 30.0).abs() < 1e-3);
        let lumen = shapes::ellipse(10.0, 3.0, 64);
        let c = CrossSection::new(e.clone(), vec![lumen]).unwrap();
        assert!((c.area() - PI * (15.0 * 5.0 - 5.0 * 1.5)).abs() < 0.05);
        // From inside the material, a ray towards the centre meets the lumen, whose outward
        // (out-of-material) normal points into the lumen.
        let h = c.intersect([-12.0, 0.0], [1.0, 0.0], 0.0).unwrap();
        assert_eq!(h.boundary, 1);
        // (The polygon's facet normal: within a facet's turn of the smooth one.)
        assert!((h.t - 7.0).abs() < 1e-2 && h.normal[0] > 0.98, "{h:?}");
    }

    #[test]
    fn bad_outlines_are_refused_with_the_field_named() {
        let bow = Outline {
            points: vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
            normals: None,
        };
        let e = CrossSection::new(bow, vec![]).unwrap_err().to_string();
        assert!(
            e.contains("cross_section.outline") && e.contains("crosses or touches itself"),
            "{e}"
        );
        let line = Outline {
            points: vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]],
            normals: None,
        };
        assert!(CrossSection::new(line, vec![])
            .unwrap_err()
            .to_string()
            .contains("no area"));
        let two = Outline {
            points: vec![[0.0, 0.0], [1.0, 0.0]],
            normals: None,
        };
        assert!(CrossSection::new(two, vec![])
            .unwrap_err()
            .to_string()
            .contains("at least 3"));
        // Smooth normals: one per point, finite and outward.
        let square = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let diagonals = vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
        assert!(CrossSection::new(
            Outline::with_normals(square.clone(), diagonals.clone()),
            vec![]
        )
        .is_ok());
        let short = Outline::with_normals(square.clone(), diagonals[..3].to_vec());
        let e = CrossSection::new(short, vec![]).unwrap_err().to_string();
        assert!(e.contains("3 normals for 4 points"), "{e}");
        let mut inward = diagonals.clone();
        inward[2] = [-1.0, -1.0];
        let e = CrossSection::new(Outline::with_normals(square.clone(), inward), vec![])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("normal 2 [-1.0, -1.0]") && e.contains("out of the outline"),
            "{e}"
        );
        // Vertex normals that cancel halfway along an edge (both outward, opposite): the hit
        // there takes the facet's normal, not a NaN.
        let cancel = vec![[-1.0, -1.0], [0.6, -0.8], [-0.6, 0.8], [-1.0, 1.0]];
        let cs = CrossSection::new(Outline::with_normals(square.clone(), cancel), vec![]).unwrap();
        let h = cs.intersect([3.0, 0.5], [-1.0, 0.0], 0.0).unwrap();
        assert_eq!((h.normal, h.facet), ([1.0, 0.0], [1.0, 0.0]));
        let mut nan = diagonals;
        nan[0] = [f64::NAN, 1.0];
        assert!(CrossSection::new(Outline::with_normals(square, nan), vec![]).is_err());
        let outside = shapes::circle(2.0, 16);
        let moved = Outline::new(outside.points.iter().map(|p| [p[0] + 30.0, p[1]]).collect());
        let e = CrossSection::new(shapes::circle(20.0, 64), vec![moved])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cross_section.inner[0]") && e.contains("not inside"),
            "{e}"
        );
    }

    #[test]
    fn edge_grid_agrees_with_brute_force() {
        use rand::{RngExt, SeedableRng};
        let cs = CrossSection::new(
            shapes::kidney(24.0, 14.0, 0.3, 300),
            vec![shapes::ellipse(6.0, 2.0, 40)],
        )
        .unwrap();
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        for _ in 0..20000 {
            let o = [
                r.random::<f64>() * 60.0 - 30.0,
                r.random::<f64>() * 60.0 - 30.0,
            ];
            let a = r.random::<f64>() * TAU;
            let d = [a.cos(), a.sin()];
            let (g, b) = (cs.intersect(o, d, 1e-9), cs.intersect_brute(o, d, 1e-9));
            match (g, b) {
                (Some(x), Some(y)) => assert!(
                    (x.t - y.t).abs() < 1e-9 && x.boundary == y.boundary,
                    "{x:?} {y:?}"
                ),
                (None, None) => {}
                other => panic!("grid and brute force disagree: {other:?} for {o:?} {d:?}"),
            }
        }
    }

    /// Chains of rays, each from the last one's hit in a random direction of the whole
    /// circle (into the material, into the lumen, out through a concave edge), on every
    /// polygon preset and a star of facets with a hole: the views give the grid walk's hit,
    /// the same edge and the same bits, wherever the grid does not meet the starting edge
    /// again (which it never does here).
    #[test]
    fn rays_from_an_edge_meet_what_the_grid_walk_meets() {
        use rand::{RngExt, SeedableRng};
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        // A star of facets (real corners, deep concave notches) with a square hole.
        let star: Vec<P2> = (0..40)
            .map(|k| {
                let a = k as f64 * TAU / 40.0;
                let r = if k % 2 == 0 { 10.0 } else { 5.5 };
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let hole = Outline::new(vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]);
        let star = CrossSection::new(Outline::new(star), vec![hole]).unwrap();
        let mut shapes_tested = 0;
        for preset in ["cotton", "silk", "nylon", "viscose", "wool", "star"] {
            let cs = match preset {
                "star" => star.clone(),
                _ => crate::fiber::load(preset).unwrap().build(0.0).unwrap().0,
            };
            let Some(mean) = cs.mean_view_edges() else {
                continue;
            };
            shapes_tested += 1;
            let d_ref = cs.reference_diameter();
            let eps = 1e-9 * d_ref;
            let (mut rays, mut hits) = (0, 0);
            for _ in 0..12_000 {
                let a = r.random::<f64>() * TAU;
                let d = [a.cos(), a.sin()];
                let (lo, hi) = cs.extent(d);
                let h = lo + (hi - lo) * r.random::<f64>();
                let o = [
                    -2.0 * d_ref * d[0] - h * d[1],
                    -2.0 * d_ref * d[1] + h * d[0],
                ];
                let Some(mut hit) = cs.intersect(o, d, 0.0) else {
                    continue;
                };
                let mut p = [o[0] + hit.t * d[0], o[1] + hit.t * d[1]];
                for _ in 0..8 {
                    let a = r.random::<f64>() * TAU;
                    let d = [a.cos(), a.sin()];
                    let g = cs.intersect(p, d, eps);
                    let v = cs.intersect_from(hit.edge, p, d, eps);
                    rays += 1;
                    assert_eq!(
                        g, v,
                        "{preset}: from edge {} at {p:?} along {d:?}",
                        hit.edge
                    );
                    let Some(next) = v else {
                        break;
                    };
                    hits += 1;
                    p = [p[0] + next.t * d[0], p[1] + next.t * d[1]];
                    hit = next;
                }
            }
            assert!(
                hits > 10_000 && rays > hits,
                "{preset}: {rays} rays, {hits} hits"
            );
            assert!(mean < 40.0, "{preset}: {mean} edges a list");
        }
        assert_eq!(shapes_tested, 6);
    }

    #[test]
    fn generated_shapes_are_valid() {
        for (name, o) in [
            ("kidney", shapes::kidney(20.0, 12.0, 0.35, 256)),
            ("rounded triangle", shapes::rounded_triangle(8.0, 0.12, 256)),
            ("trilobal", shapes::trilobal(10.0, 0.3, 256)),
            ("serrated", shapes::serrated(15.0, 0.06, 24, 512)),
        ] {
            let c = CrossSection::new(o, vec![]).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(c.area() > 0.0);
            let w = c.projected_width_cells(36);
            assert!(w.iter().all(|v| *v > 0.3 && *v < 3.0), "{name}: {w:?}");
        }
    }
}
