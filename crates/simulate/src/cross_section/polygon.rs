//! Plane-polygon predicates the cross-section's checks and hulls rest on: cross products,
//! signed areas, segment crossings, self-intersection (a sweep over edges sorted by x, not every
//! pair), the outline checks of the module docs, convex hulls and convexity.

use super::{Outline, P2};
use filum_core::{Error, Result};

pub(super) fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

pub(super) fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

pub(super) fn signed_area(p: &[P2]) -> f64 {
    let n = p.len();
    0.5 * (0..n).map(|i| cross(p[i], p[(i + 1) % n])).sum::<f64>()
}

/// Whether segments ab and cd intersect (sharing an endpoint does not count).
pub(super) fn segments_cross(a: P2, b: P2, c: P2, d: P2) -> bool {
    let d1 = cross(sub(b, a), sub(c, a));
    let d2 = cross(sub(b, a), sub(d, a));
    let d3 = cross(sub(d, c), sub(a, c));
    let d4 = cross(sub(d, c), sub(b, c));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Whether closed segments `ab` and `cd` share a point (crossing, touching or overlapping).
pub(super) fn segments_touch(a: P2, b: P2, c: P2, d: P2) -> bool {
    let d1 = cross(sub(b, a), sub(c, a));
    let d2 = cross(sub(b, a), sub(d, a));
    let d3 = cross(sub(d, c), sub(a, c));
    let d4 = cross(sub(d, c), sub(b, c));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    // An endpoint on the other segment (collinear within rounding).
    let on = |p: P2, q: P2, r: P2, d: f64| {
        let scale = (sub(q, p)[0].abs() + sub(q, p)[1].abs()).max(1e-300);
        d.abs() <= 1e-12 * scale * scale
            && r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4)
}

/// Whether two non-adjacent edges of the outline share a point (it crosses or touches
/// itself). Edges are swept in order of their smallest x, so only pairs whose x ranges overlap
/// are tested: about n log n for a fiber's outline, not the n^2 / 2 of every pair (a 100,000
/// point polygon took 17 s that way).
pub(super) fn self_intersects(o: &Outline) -> bool {
    let e: Vec<(P2, P2)> = o.edges().collect();
    let n = e.len();
    let mut order: Vec<usize> = (0..n).collect();
    let x_lo = |i: usize| e[i].0[0].min(e[i].1[0]);
    let x_hi = |i: usize| e[i].0[0].max(e[i].1[0]);
    order.sort_by(|a, b| x_lo(*a).total_cmp(&x_lo(*b)));
    for (k, &i) in order.iter().enumerate() {
        let (y0, y1) = (e[i].0[1].min(e[i].1[1]), e[i].0[1].max(e[i].1[1]));
        for &j in &order[k + 1..] {
            if x_lo(j) > x_hi(i) {
                break;
            }
            let adjacent = i.abs_diff(j) == 1 || i.abs_diff(j) == n - 1;
            if adjacent || e[j].0[1].min(e[j].1[1]) > y1 || e[j].0[1].max(e[j].1[1]) < y0 {
                continue;
            }
            if segments_touch(e[i].0, e[i].1, e[j].0, e[j].1) {
                return true;
            }
        }
    }
    false
}

pub(super) fn check_outline(o: &Outline, name: &str) -> Result<()> {
    if o.points.len() < 3 {
        return Err(Error::input(format!(
            "{name}: an outline needs at least 3 points, got {}",
            o.points.len()
        )));
    }
    if let Some(p) = o
        .points
        .iter()
        .find(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(Error::input(format!("{name}: point {p:?} is not finite")));
    }
    if let Some(i) =
        (0..o.points.len()).find(|&i| o.points[i] == o.points[(i + 1) % o.points.len()])
    {
        return Err(Error::input(format!(
            "{name}: point {i} {:?} repeats the next one (an edge of no length)",
            o.points[i]
        )));
    }
    if self_intersects(o) {
        return Err(Error::input(format!(
            "{name}: the outline crosses or touches itself"
        )));
    }
    if o.area().abs() < 1e-12 {
        return Err(Error::input(format!(
            "{name}: the outline encloses no area"
        )));
    }
    if let Some(normals) = &o.normals {
        check_normals(&o.points, normals, name)?;
    }
    Ok(())
}

/// A smooth outline's vertex normals: one per point, finite, non-zero, and outward (on the
/// outer side of both edges' mean direction at their vertex; points counter-clockwise).
fn check_normals(points: &[P2], normals: &[P2], name: &str) -> Result<()> {
    let n = points.len();
    if normals.len() != n {
        return Err(Error::input(format!(
            "{name}: {} normals for {n} points",
            normals.len()
        )));
    }
    for (i, v) in normals.iter().enumerate() {
        let chord = sub(points[(i + 1) % n], points[(i + n - 1) % n]);
        let outward = v[0] * chord[1] - v[1] * chord[0];
        if !(v[0].is_finite() && v[1].is_finite() && v[0].hypot(v[1]) > 0.0 && outward > 0.0) {
            return Err(Error::input(format!(
                "{name}: normal {i} {v:?} is not a finite direction out of the outline"
            )));
        }
    }
    Ok(())
}

/// Andrew's monotone chain: the convex hull, counter-clockwise, without collinear points.
pub(super) fn convex_hull(points: &[P2]) -> Vec<P2> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let turn = |o: P2, a: P2, b: P2| cross(sub(a, o), sub(b, o));
    let mut h: Vec<P2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &P2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while h.len() >= start + 2 && turn(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

pub(super) fn is_convex(o: &Outline) -> bool {
    let n = o.points.len();
    // The area once, not per vertex (that made a 65,536-point outline take 14 s).
    let tol = -1e-12 * (1.0 + o.area().abs());
    (0..n).all(|i| {
        let (a, b, c) = (o.points[i], o.points[(i + 1) % n], o.points[(i + 2) % n]);
        cross(sub(b, a), sub(c, b)) >= tol
    })
}
