//! Depths of shade: the values of a sweep, and what a DoS means for a fiber's absorption.
//!
//! A dyed fiber absorbs `sigma_a(c) = sigma_a_fiber(c) + DoS * epsilon(c)` per channel
//! (docs/conventions.md), DoS in % on weight of fiber. Appearance changes with the
//! transmittance `exp(-sigma_a L)` along the paths, so equal steps in DoS are not equal steps
//! in appearance: light shades change fast, dark ones slowly. A sweep is therefore spaced
//! geometrically by default (equal ratios, the textile practice of shade ladders), or linearly
//! on request; a range that starts at 0 can only be linear.

use filum_core::{Error, Result, TableMeta};
use filum_simulate::fiber::Fiber;
use serde::{Deserialize, Serialize};

/// How the DoS values of a sweep are spaced between its ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spacing {
    /// Equal differences.
    Linear,
    /// Equal ratios (needs a range that starts above 0).
    Geometric,
}

/// `count` DoS values from `a` to `b` (both included), ascending.
pub fn dos_values(a: f64, b: f64, count: usize, spacing: Spacing) -> Result<Vec<f64>> {
    if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a) {
        return Err(Error::input(format!(
            "dos_range = {a}..{b}: need 0 <= A < B, finite (% owf)"
        )));
    }
    if count < 2 {
        return Err(Error::input(format!(
            "count = {count}: a sweep needs at least its two ends"
        )));
    }
    if count > 1000 {
        return Err(Error::input(format!(
            "count = {count}: more than 1000 DoS values (one table each)"
        )));
    }
    if spacing == Spacing::Geometric && a <= 0.0 {
        return Err(Error::input(format!(
            "dos_range = {a}..{b}: geometric `spacing` needs A > 0 (use linear spacing from 0)"
        )));
    }
    let s = |i: usize| i as f64 / (count - 1) as f64;
    Ok((0..count)
        .map(|i| match spacing {
            _ if i == 0 => a,
            _ if i == count - 1 => b,
            Spacing::Linear => a + (b - a) * s(i),
            Spacing::Geometric => a * (b / a).powf(s(i)),
        })
        .collect())
}

/// The fiber's absorption per channel (1/um) at depth of shade `dos`, with its own dye or with
/// a dye of absorptivity `epsilon` (1/um per % owf) given instead.
pub fn absorption(fiber: &Fiber, dos: f64, epsilon: Option<[f64; 3]>) -> Result<[f64; 3]> {
    match epsilon {
        None => Ok(fiber.build(dos)?.1.sigma_a),
        Some(eps) => {
            if let Some((i, e)) = eps
                .iter()
                .enumerate()
                .find(|(_, e)| !(e.is_finite() && **e >= 0.0))
            {
                return Err(Error::input(format!(
                    "epsilon[{i}] = {e}: a dye's absorptivity is finite and >= 0 (1/um per % owf)"
                )));
            }
            // Checks the fiber and the DoS; the fiber's own dye is replaced.
            let clear = Fiber {
                dye: None,
                ..fiber.clone()
            };
            let mut s = clear.build(0.0)?.1.sigma_a;
            if !(dos.is_finite() && dos >= 0.0) {
                return Err(Error::input(format!(
                    "dos = {dos}: the depth of shade is a concentration in % owf, >= 0"
                )));
            }
            for c in 0..3 {
                s[c] += dos * eps[c];
            }
            Ok(s)
        }
    }
}

/// The fiber description a simulated table (or a table made from one) records in its metadata
/// (`source.params.fiber`), if any.
pub fn fiber_of(meta: &TableMeta) -> Option<Fiber> {
    serde_json::from_value(meta.source.params.get("fiber")?.clone()).ok()
}

/// The dye absorptivity a table was made with (`source.params.epsilon`, written by
/// recolouring with another dye), if it records one.
pub fn epsilon_of(meta: &TableMeta) -> Option<[f64; 3]> {
    serde_json::from_value(meta.source.params.get("epsilon")?.clone()).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_include_their_ends_and_ascend() {
        for sp in [Spacing::Linear, Spacing::Geometric] {
            let v = dos_values(0.1, 5.0, 10, sp).unwrap();
            assert_eq!((v[0], v[9]), (0.1, 5.0));
            assert!(v.windows(2).all(|w| w[1] > w[0]));
        }
        let g = dos_values(0.1, 10.0, 3, Spacing::Geometric).unwrap();
        assert!((g[1] - 1.0).abs() < 1e-12);
        assert!(dos_values(0.0, 1.0, 5, Spacing::Geometric).is_err());
        assert!(dos_values(1.0, 1.0, 5, Spacing::Linear).is_err());
        assert!(dos_values(0.0, 1.0, 1, Spacing::Linear).is_err());
    }

    #[test]
    fn absorption_adds_the_dye_to_the_fiber() {
        let f = filum_simulate::fiber::preset("cotton").unwrap();
        let own = absorption(&f, 2.0, None).unwrap();
        let eps = f.dye.as_ref().unwrap().epsilon;
        let other = absorption(&f, 2.0, Some([0.01, 0.0, 0.0])).unwrap();
        for c in 0..3 {
            let base = f.optics.sigma_a[c];
            assert!((own[c] - (base + 2.0 * eps[c])).abs() < 1e-15);
            assert!((other[c] - (base + 2.0 * [0.01, 0.0, 0.0][c])).abs() < 1e-15);
        }
        let e = absorption(&f, 1.0, Some([0.0, f64::NAN, 0.0])).unwrap_err();
        assert!(e.to_string().contains("epsilon[1]"), "{e}");
    }
}
