//! Shapes generated from parameters, `n` vertices each (all lengths in um). Each samples a
//! smooth closed curve `c(t)`, `t` in `[0, 2 pi)`, and carries that curve's exact normals at
//! its vertices ([`Outline::normals`]): paths scatter about interpolated normals.

use super::Outline;
use std::f64::consts::TAU;

/// `n` points of the closed curve `c` at equal steps of its parameter, with the outward
/// normals of the curve there: its tangent `c'(t)` by a central difference (step 1e-6 rad:
/// truncation 1e-12, rounding 1e-10, both far below the interpolation's own error), turned
/// to the right as a counter-clockwise curve's outward normal is.
fn curve(n: usize, c: impl Fn(f64) -> [f64; 2]) -> Outline {
    const H: f64 = 1e-6;
    let (points, normals) = (0..n)
        .map(|k| {
            let t = TAU * k as f64 / n as f64;
            let (a, b) = (c(t - H), c(t + H));
            let d = [b[0] - a[0], b[1] - a[1]];
            let l = d[0].hypot(d[1]);
            (c(t), [d[1] / l, -d[0] / l])
        })
        .unzip();
    Outline::with_normals(points, normals)
}

/// A circle of diameter `d`.
pub fn circle(d: f64, n: usize) -> Outline {
    ellipse(d, d, n)
}

/// An ellipse with axes `a` (along x) and `b`.
pub fn ellipse(a: f64, b: f64, n: usize) -> Outline {
    curve(n, |t| [0.5 * a * t.cos(), 0.5 * b * t.sin()])
}

/// A kidney (bean): an ellipse of axes `a x b` whose top is pushed in by `depth` (a
/// fraction of b), the collapsed-tube shape of a cotton fiber.
pub fn kidney(a: f64, b: f64, depth: f64, n: usize) -> Outline {
    curve(n, |t| {
        let (x, y) = (0.5 * a * t.cos(), 0.5 * b * t.sin());
        let dent = depth * b * (1.0 - (2.0 * x / a).powi(2)).max(0.0).powi(2) * t.sin().max(0.0);
        [x, y - dent]
    })
}

/// A rounded triangle of circumradius `r`, rounding `s` in [0, 1) (0: circle-like, near 1:
/// sharp), the shape of a silk fibroin filament.
pub fn rounded_triangle(r: f64, s: f64, n: usize) -> Outline {
    lobed(r, s, 3, n)
}

/// A trilobal outline (nylon): three lobes of relative depth `s`.
pub fn trilobal(r: f64, s: f64, n: usize) -> Outline {
    lobed(r, -s, 3, n)
}

/// A serrated outline (viscose): `teeth` small waves of relative depth `s`.
pub fn serrated(d: f64, s: f64, teeth: usize, n: usize) -> Outline {
    curve(n, |t| {
        let r = 0.5 * d * (1.0 - s * (0.5 + 0.5 * (teeth as f64 * t).cos()));
        [r * t.cos(), r * t.sin()]
    })
}

fn lobed(r: f64, s: f64, lobes: usize, n: usize) -> Outline {
    curve(n, |t| {
        let rr = r * (1.0 + s * (lobes as f64 * t).cos()) / (1.0 + s.abs());
        [rr * t.cos(), rr * t.sin()]
    })
}
