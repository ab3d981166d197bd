//! Fibers as chains of round segments, and the ray-segment intersection.
//!
//! A fiber is a polyline of points with, at each point, the direction of its cross-section's
//! x axis (which turns with the twist). Each piece between two points is a *capsule*: the
//! cylinder of the fiber's radius around the piece, closed by half-spheres, so consecutive
//! pieces join without cracks whatever the bend (as Embree's round linear curves do). The
//! hit keeps the piece and the position along it, from which the fiber frame is rebuilt:
//! tangent = the piece's direction, x axis = the two ends' axes blended and made orthogonal.

use filum_core::Frame;
use glam::{DVec3, Vec3};

/// One round piece of a fiber.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start of the axis.
    pub a: Vec3,
    /// End of the axis.
    pub b: Vec3,
    /// Cross-section x axis at `a` (unit, about orthogonal to `b - a`).
    pub xa: Vec3,
    /// Cross-section x axis at `b`.
    pub xb: Vec3,
    /// Radius of the round proxy (half the fiber's widest projected width), micrometres.
    pub radius: f32,
    /// Index of the fiber this piece belongs to.
    pub fiber: u32,
    /// Position of the piece along its fiber.
    pub index: u32,
    /// Which BCSDF shades it (an index into the scene's materials).
    pub material: u32,
    /// A number along the whole scene's fibers: consecutive within a fiber, with a gap of
    /// more than [`NEIGHBOUR_GAP`] between fibers, so that "within two pieces of the same
    /// fiber" is one comparison (`key.abs_diff(other) <= 2`).
    pub key: u32,
}

/// Gap in [`Segment::key`] between the last piece of one fiber and the first of the next.
pub const NEIGHBOUR_GAP: u32 = 8;

/// What the BVH's leaves hold for the intersection test: the axis, the radius and the key
/// (32 bytes, half a cache line; the frame's axes stay in [`Segment`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Capsule {
    /// Start of the axis.
    pub a: Vec3,
    /// End of the axis.
    pub b: Vec3,
    /// Radius.
    pub radius: f32,
    /// The segment's [`Segment::key`].
    pub key: u32,
}

impl Segment {
    /// Axis-aligned bounds of the capsule.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let r = Vec3::splat(self.radius);
        (self.a.min(self.b) - r, self.a.max(self.b) + r)
    }

    /// The intersection record of this piece.
    pub fn capsule(&self) -> Capsule {
        Capsule {
            a: self.a,
            b: self.b,
            radius: self.radius,
            key: self.key,
        }
    }

    /// See [`Capsule::intersect`].
    pub fn intersect(&self, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<(f32, f32)> {
        self.capsule().intersect(o, d, t_min, t_max)
    }

    /// The fiber frame at position `v` along the piece.
    pub fn frame(&self, v: f32) -> Frame {
        let t = (self.b - self.a).as_dvec3();
        let x = self.xa.lerp(self.xb, v).as_dvec3();
        Frame::new(t, x)
    }

    /// The point of the axis at position `v`.
    pub fn axis_point(&self, v: f32) -> DVec3 {
        self.a.lerp(self.b, v).as_dvec3()
    }
}

impl Capsule {
    /// Whether `p` lies strictly inside the capsule (closer to its axis than its radius).
    pub fn contains(&self, p: Vec3) -> bool {
        let ba = self.b - self.a;
        let h = ((p - self.a).dot(ba) / ba.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        (p - self.a - ba * h).length_squared() < self.radius * self.radius * (1.0 - 1e-4)
    }

    /// Distance along the unit ray `o + t d` to where it enters the capsule, in `(t_min,
    /// t_max)`, with the position `v` in [0, 1] of the closest axis point. A ray that starts
    /// inside reports no hit: light leaves a fiber in the far-field model, it is not trapped.
    #[inline(always)]
    pub fn intersect(&self, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<(f32, f32)> {
        // Move the origin along the ray to the foot of `a` first: f32 keeps the quadratic's
        // terms small then (a camera a millimetre away would otherwise cost several per cent
        // of a 6 um radius to cancellation).
        let t0 = (self.a - o).dot(d);
        let o = o + d * t0;
        let (t_min, t_max) = (t_min - t0, t_max - t0);
        // Quadratic for the infinite cylinder relative to `a` (the ray's component along the
        // axis removed), then the caps as spheres. Only the nearer root is ever taken, so a
        // ray that starts inside (nearer root behind it) sees nothing.
        let ba = self.b - self.a;
        let oa = o - self.a;
        let baba = ba.dot(ba);
        let bard = ba.dot(d);
        let baoa = ba.dot(oa);
        let rdoa = d.dot(oa);
        let oaoa = oa.dot(oa);
        let r2 = self.radius * self.radius;
        let qa = baba - bard * bard;
        let qb = baba * rdoa - baoa * bard;
        let qc = baba * oaoa - baoa * baoa - r2 * baba;
        let h = qb * qb - qa * qc;
        if h < 0.0 {
            return None;
        }
        let (c, v) = if qa > 1e-12 * baba {
            let t = (-qb - h.sqrt()) / qa;
            let y = baoa + t * bard;
            if y > 0.0 && y < baba {
                return (t > t_min && t < t_max).then(|| (t + t0, y / baba));
            }
            // Past either end of the body: the cap on that side.
            if y <= 0.0 {
                (oa, 0.0)
            } else {
                (o - self.b, 1.0)
            }
        } else if bard > 0.0 {
            // Parallel to the axis: only a cap can be entered.
            (oa, 0.0)
        } else {
            (o - self.b, 1.0)
        };
        sphere(c, d, r2, t_min, t_max).map(|t| (t + t0, v))
    }
}

/// Nearer root of the unit ray into the sphere of squared radius `r2`, `c` = origin - centre.
#[inline]
fn sphere(c: Vec3, d: Vec3, r2: f32, t_min: f32, t_max: f32) -> Option<f32> {
    let b = d.dot(c);
    let cc = c.dot(c) - r2;
    let h = b * b - cc;
    if h < 0.0 {
        return None;
    }
    let t = -b - h.sqrt();
    (t > t_min && t < t_max).then_some(t)
}

/// A fiber before it is cut into segments.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FiberCurve {
    /// Points of the axis, micrometres.
    pub points: Vec<Vec3>,
    /// Cross-section x axis at each point.
    pub x_axes: Vec<Vec3>,
}

impl FiberCurve {
    /// Appends this fiber's segments.
    /// Appends this fiber's segments, numbering their keys from `*key` (which it advances
    /// past the fiber and the gap).
    pub fn push_segments(
        &self,
        radius: f32,
        fiber: u32,
        material: u32,
        key: &mut u32,
        out: &mut Vec<Segment>,
    ) {
        for k in 1..self.points.len() {
            out.push(Segment {
                a: self.points[k - 1],
                b: self.points[k],
                xa: self.x_axes[k - 1],
                xb: self.x_axes[k],
                radius,
                fiber,
                index: (k - 1) as u32,
                material,
                key: *key,
            });
            *key += 1;
        }
        *key += NEIGHBOUR_GAP;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg() -> Segment {
        Segment {
            a: Vec3::ZERO,
            b: Vec3::new(10.0, 0.0, 0.0),
            xa: Vec3::Y,
            xb: Vec3::Z,
            radius: 1.0,
            fiber: 0,
            index: 0,
            material: 0,
            key: 0,
        }
    }

    #[test]
    fn body_caps_and_misses() {
        let s = seg();
        // Straight down onto the body.
        let (t, v) = s
            .intersect(Vec3::new(4.0, 0.0, 5.0), -Vec3::Z, 0.0, 100.0)
            .unwrap();
        assert!((t - 4.0).abs() < 1e-5 && (v - 0.4).abs() < 1e-6);
        // Along the axis into the start cap.
        let (t, v) = s
            .intersect(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, 0.0, 100.0)
            .unwrap();
        assert!((t - 4.0).abs() < 1e-5 && v == 0.0);
        // Down onto the end cap, past the body.
        let (t, v) = s
            .intersect(Vec3::new(10.5, 0.0, 5.0), -Vec3::Z, 0.0, 100.0)
            .unwrap();
        assert!((t - (5.0 - 0.75f32.sqrt())).abs() < 1e-4 && v == 1.0);
        assert!(s
            .intersect(Vec3::new(4.0, 1.5, 5.0), -Vec3::Z, 0.0, 100.0)
            .is_none());
        assert!(s
            .intersect(Vec3::new(4.0, 0.0, 5.0), -Vec3::Z, 0.0, 3.0)
            .is_none());
        // From inside: no hit.
        assert!(s
            .intersect(Vec3::new(4.0, 0.0, 0.5), Vec3::Z, 0.0, 100.0)
            .is_none());
    }

    #[test]
    fn frame_follows_the_ends() {
        let s = seg();
        let f = s.frame(0.0);
        assert!((f.z - DVec3::X).length() < 1e-6 && (f.x - DVec3::Y).length() < 1e-6);
        let f = s.frame(1.0);
        assert!((f.x - DVec3::Z).length() < 1e-6);
    }
}
