//! Shapes generated from parameters, `n` vertices each (all lengths in um).

use super::Outline;
use std::f64::consts::TAU;

/// A circle of diameter `d`.
pub fn circle(d: f64, n: usize) -> Outline {
    ellipse(d, d, n)
}

/// An ellipse with axes `a` (along x) and `b`.
pub fn ellipse(a: f64, b: f64, n: usize) -> Outline {
    Outline::new(
        (0..n)
            .map(|k| {
                let t = TAU * k as f64 / n as f64;
                [0.5 * a * t.cos(), 0.5 * b * t.sin()]
            })
            .collect(),
    )
}

/// A kidney (bean): an ellipse of axes `a x b` whose top is pushed in by `depth` (a
/// fraction of b), the collapsed-tube shape of a cotton fiber.
pub fn kidney(a: f64, b: f64, depth: f64, n: usize) -> Outline {
    Outline::new(
        (0..n)
            .map(|k| {
                let t = TAU * k as f64 / n as f64;
                let (x, y) = (0.5 * a * t.cos(), 0.5 * b * t.sin());
                let dent =
                    depth * b * (1.0 - (2.0 * x / a).powi(2)).max(0.0).powi(2) * t.sin().max(0.0);
                [x, y - dent]
            })
            .collect(),
    )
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
    Outline::new(
        (0..n)
            .map(|k| {
                let t = TAU * k as f64 / n as f64;
                let r = 0.5 * d * (1.0 - s * (0.5 + 0.5 * (teeth as f64 * t).cos()));
                [r * t.cos(), r * t.sin()]
            })
            .collect(),
    )
}

fn lobed(r: f64, s: f64, lobes: usize, n: usize) -> Outline {
    Outline::new(
        (0..n)
            .map(|k| {
                let t = TAU * k as f64 / n as f64;
                let rr = r * (1.0 + s * (lobes as f64 * t).cos()) / (1.0 + s.abs());
                [rr * t.cos(), rr * t.sin()]
            })
            .collect(),
    )
}
