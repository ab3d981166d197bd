//! Weighted expectation-maximisation for 2D Gaussian mixtures on a slice's cells.
//!
//! As in the paper (after Kawamura 2008), every cell enters once, as its centre in the
//! parameter domain with weight equal to its mass `f * Omega` (the integral of f over the
//! cell, the same in any parameterisation: the Jacobian is in the coordinates, not the
//! weight). Beyond the paper:
//! - each cell also carries its own spread (a box of size `du x dp` has variances `du^2/12`,
//!   `dp^2/12`), added to the M-step's second moments: EM on binned data, which also keeps a
//!   component from collapsing onto one cell;
//! - a covariance floor, correlation clamp and phi spread cap keep every covariance positive
//!   definite;
//! - phi is periodic: each point enters a component's sums at its image nearest the mean;
//! - weighted k-means++ seeding (deterministic for a seed), log-sum-exp responsibilities,
//!   re-seeding of empty components at the worst-explained cell, and a stopping test on the
//!   relative change of the weighted log-likelihood.

use crate::estep;
use crate::gaussian::{wrap_diff, Gauss2, Param, Prepared, MAX_WRAP_SD};
use rand::SeedableRng;
use std::f64::consts::{PI, TAU};

/// One weighted data point: a cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Cell centre in domain coordinates.
    pub x: [f64; 2],
    /// Cell mass `f * Omega` (any non-negative weight).
    pub w: f64,
    /// The cell's own variance along each coordinate (`size^2 / 12`).
    pub spread: [f64; 2],
}

/// Settings of one fit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EmSettings {
    /// Number of components K.
    pub components: usize,
    /// Iteration limit.
    pub max_iter: usize,
    /// Stop when the weighted mean log-likelihood changes by less than this.
    pub tol: f64,
    /// Seed of the k-means++ initialisation.
    pub seed: u64,
    /// The table's cell size `(d theta, d phi)` in radians: no component may be narrower than
    /// half a cell (its standard deviation at its own position), since a table cannot resolve
    /// narrower detail and a narrower component would fit cell averages as a comb of spikes.
    pub cell: [f64; 2],
    /// The parameter domain.
    pub param: Param,
}

/// A fitted mixture.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    /// Component weights (sum 1, or all 0 for an empty slice).
    pub weights: Vec<f64>,
    /// Components.
    pub gauss: Vec<Gauss2>,
    /// Iterations run.
    pub iterations: usize,
    /// Weighted mean log-likelihood at the end.
    pub log_likelihood: f64,
    /// Whether the stopping test was met before `max_iter`.
    pub converged: bool,
}

/// Reusable buffers (responsibilities, the points' phases), so repeated fits allocate nothing.
#[derive(Default)]
pub struct EmScratch {
    resp: Vec<f64>,
    /// `(cos phi, sin phi)` of every point, for the M-step's circular moments.
    phase: Vec<[f64; 2]>,
    /// The components as the E-step reads them.
    comps: estep::Components,
}

struct Comp {
    g: Prepared,
    log_w: f64,
}

fn prepare(g: &Gauss2, w: f64, param: Param) -> Comp {
    Comp {
        g: Prepared::untruncated(g, param),
        log_w: w.max(1e-300).ln(),
    }
}

#[inline]
fn delta(x: [f64; 2], mean: [f64; 2], wraps: bool) -> [f64; 2] {
    let dp = x[1] - mean[1];
    [x[0] - mean[0], if wraps { wrap_diff(dp) } else { dp }]
}

#[inline]
fn log_weighted_density(c: &Comp, x: [f64; 2]) -> f64 {
    c.log_w + c.g.log_density(x)
}

/// The smallest variances of a component at `mean`: half a cell's width, squared, in each
/// coordinate (in cos t the cell width shrinks as `sin t`, down to the polar cell's).
fn floor_at(mean: [f64; 2], s: &EmSettings) -> [f64; 2] {
    let [dt, dp] = s.cell;
    let du = match s.param {
        Param::CosTheta => (dt * (1.0 - mean[0] * mean[0]).max(0.0).sqrt()).max(1.0 - dt.cos()),
        Param::ThetaPhi | Param::ThetaPhiWrapped => dt,
    };
    [0.25 * du * du, 0.25 * dp * dp]
}

/// Makes a covariance valid: floor on the variances, correlation within 0.99, phi spread at
/// most pi (so that a wrapped component stays a lobe, not a band).
fn regularise(cov: [f64; 3], floor: [f64; 2], wraps: bool) -> [f64; 3] {
    let mut a = if cov[0].is_finite() {
        cov[0].max(floor[0])
    } else {
        floor[0]
    };
    let mut c = if cov[2].is_finite() {
        cov[2].max(floor[1])
    } else {
        floor[1]
    };
    if wraps {
        c = c.min(MAX_WRAP_SD * MAX_WRAP_SD);
    }
    a = a.max(1e-12);
    let lim = 0.99 * (a * c).sqrt();
    let b = if cov[1].is_finite() {
        cov[1].clamp(-lim, lim)
    } else {
        0.0
    };
    [a, b, c]
}

/// Weighted k-means++ seeds (scaled distances, wrapped in phi where the domain wraps).
fn seeds(
    points: &[Point],
    k: usize,
    wraps: bool,
    scale: [f64; 2],
    rng: &mut rand_pcg::Pcg64Mcg,
) -> Vec<[f64; 2]> {
    let dist = |a: &[f64; 2], c: &[f64; 2]| {
        let d = delta(*a, *c, wraps);
        d[0] * d[0] / scale[0] + d[1] * d[1] / scale[1]
    };
    crate::seeding::kmeans_pp(points.len(), |i| points[i].x, |i| points[i].w, k, dist, rng)
}

/// Fits a K-component mixture to weighted points. Points of zero weight are ignored; an
/// empty or all-zero input gives all-zero weights. Deterministic for `settings.seed`.
pub fn fit(points: &[Point], settings: &EmSettings, scratch: &mut EmScratch) -> Mixture {
    fit_from(points, settings, None, scratch)
}

/// Like [`fit`], starting from `init` (a neighbouring slice's mixture, say) instead of
/// k-means++ when it has the right number of components and some weight: a warm start that
/// converges in a fraction of the iterations on smoothly varying slices.
pub fn fit_from(
    points: &[Point],
    settings: &EmSettings,
    init: Option<&Mixture>,
    scratch: &mut EmScratch,
) -> Mixture {
    let k = settings.components.max(1);
    let total: f64 = points.iter().map(|p| p.w.max(0.0)).sum();
    if points.is_empty() || total <= 0.0 || !total.is_finite() {
        return empty_mixture(k);
    }
    let (mut gauss, mut weights) = initial_mixture(points, settings, init, total);
    scratch.resp.resize(points.len() * k, 0.0);
    scratch.phase.clear();
    if settings.param.wraps() {
        scratch.phase.extend(points.iter().map(|p| {
            let (s, c) = p.x[1].sin_cos();
            [c, s]
        }));
    }
    let mut prev_ll = f64::NEG_INFINITY;
    let (mut iterations, mut converged, mut ll) = (0, false, f64::NEG_INFINITY);
    while iterations < settings.max_iter {
        iterations += 1;
        scratch.comps.fill(
            gauss.iter().zip(&weights).map(|(g, &w)| {
                let c = prepare(g, w, settings.param);
                (c.g.em_terms(), c.log_w)
            }),
            settings.param.wraps(),
        );
        let worst;
        (ll, worst) = estep::e_step(points, &mut scratch.comps, &mut scratch.resp, total);
        for j in 0..k {
            (gauss[j], weights[j]) = m_step(
                points,
                &scratch.phase,
                &scratch.resp,
                j,
                k,
                &gauss[j],
                total,
                settings,
            )
            .unwrap_or_else(|| reseeded(points[worst].x, settings));
        }
        let sw: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= sw);
        if (ll - prev_ll).abs() <= settings.tol * ll.abs().max(1.0) {
            converged = true;
            break;
        }
        prev_ll = ll;
    }
    Mixture {
        weights,
        gauss,
        iterations,
        log_likelihood: ll,
        converged,
    }
}

/// The mixture of an empty or all-zero input: all-zero weights.
fn empty_mixture(k: usize) -> Mixture {
    let g = Gauss2 {
        mean: [0.0, PI],
        cov: [1.0, 0.0, 1.0],
    };
    Mixture {
        weights: vec![0.0; k],
        gauss: vec![g; k],
        iterations: 0,
        log_likelihood: 0.0,
        converged: true,
    }
}

/// The starting mixture: k-means++ centres with the data's spread shared among the
/// components, or `init` (kept alive: no component starts empty) when it fits.
fn initial_mixture(
    points: &[Point],
    settings: &EmSettings,
    init: Option<&Mixture>,
    total: f64,
) -> (Vec<Gauss2>, Vec<f64>) {
    let k = settings.components.max(1);
    let wraps = settings.param.wraps();
    let var = data_variance(points, settings, total);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(settings.seed);
    let centres = seeds(points, k, wraps, var, &mut rng);
    let kf = k as f64;
    let mut gauss: Vec<Gauss2> = centres
        .iter()
        .map(|&c| Gauss2 {
            mean: c,
            cov: regularise(
                [var[0] / kf, 0.0, var[1] / kf],
                floor_at(c, settings),
                wraps,
            ),
        })
        .collect();
    let mut weights = vec![1.0 / kf; k];
    if let Some(m) = init.filter(|m| m.gauss.len() == k && m.weights.iter().sum::<f64>() > 0.0) {
        for j in 0..k {
            gauss[j] = Gauss2 {
                mean: m.gauss[j].mean,
                cov: regularise(m.gauss[j].cov, floor_at(m.gauss[j].mean, settings), wraps),
            };
            weights[j] = m.weights[j].max(1e-3);
        }
        let sw: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= sw);
    }
    (gauss, weights)
}

/// The weighted variance of the points about their mean (cell spreads included), floored:
/// the scale of seeding distances and initial covariances.
fn data_variance(points: &[Point], settings: &EmSettings, total: f64) -> [f64; 2] {
    let wraps = settings.param.wraps();
    let inv_total = 1.0 / total;
    let mut m = [0.0; 2];
    let ref_phi = points
        .iter()
        .max_by(|a, b| a.w.total_cmp(&b.w))
        .map(|p| p.x[1])
        .unwrap_or(PI);
    for p in points {
        let d = delta(p.x, [0.0, ref_phi], wraps);
        m[0] += p.w * inv_total * d[0];
        m[1] += p.w * inv_total * d[1];
    }
    let mut var = [0.0; 2];
    for p in points {
        let d = delta(p.x, [m[0], ref_phi + m[1]], wraps);
        var[0] += p.w * inv_total * (d[0] * d[0] + p.spread[0]);
        var[1] += p.w * inv_total * (d[1] * d[1] + p.spread[1]);
    }
    let global_floor = floor_at([0.0, 0.0], settings);
    [var[0].max(global_floor[0]), var[1].max(global_floor[1])]
}

/// The E-step with log-sum-exp: responsibilities into `resp` (points x components); returns
/// the weighted log-likelihood and the index of the worst-explained point of positive weight.
/// The E-step by libm's exponential and the log-sum-exp of whole log-densities: the
/// reference the vectorised pass ([`estep`]) is tested against.
#[cfg(test)]
fn e_step(points: &[Point], comps: &[Comp], resp: &mut [f64], total: f64) -> (f64, usize) {
    let k = comps.len();
    let inv_total = 1.0 / total;
    let mut ll = 0.0;
    let mut worst = (f64::INFINITY, 0usize);
    for (i, p) in points.iter().enumerate() {
        let r = &mut resp[i * k..(i + 1) * k];
        let mut mx = f64::NEG_INFINITY;
        for (j, c) in comps.iter().enumerate() {
            let v = log_weighted_density(c, p.x);
            r[j] = v;
            mx = mx.max(v);
        }
        let mut s = 0.0;
        for v in r.iter_mut() {
            *v = (*v - mx).exp();
            s += *v;
        }
        let inv = 1.0 / s;
        r.iter_mut().for_each(|v| *v *= inv);
        let lp = mx + s.ln();
        ll += p.w * inv_total * lp;
        if p.w > 0.0 && lp < worst.0 {
            worst = (lp, i);
        }
    }
    (ll, worst.1)
}

/// The M-step of component `j`, centred on its current mean (the phi images nearest it):
/// its new Gaussian and (unnormalised) weight, or `None` when it explains nothing. `phase`
/// holds each point's `(cos phi, sin phi)` where the domain wraps.
#[allow(clippy::too_many_arguments)]
fn m_step(
    points: &[Point],
    phase: &[[f64; 2]],
    resp: &[f64],
    j: usize,
    k: usize,
    current: &Gauss2,
    total: f64,
    settings: &EmSettings,
) -> Option<(Gauss2, f64)> {
    let wraps = settings.param.wraps();
    let mean = current.mean;
    let (mut n, mut s1, mut s2) = (0.0, [0.0; 2], [0.0; 3]);
    // The circular moments `sum w r e^(i phi)` and the cells' phi spread, for wrapped domains.
    let (mut cs, mut sn, mut spread) = (0.0, 0.0, 0.0);
    for (i, p) in points.iter().enumerate() {
        let wr = p.w * resp[i * k + j];
        if wr == 0.0 {
            continue;
        }
        let d = delta(p.x, mean, wraps);
        n += wr;
        s1[0] += wr * d[0];
        s1[1] += wr * d[1];
        s2[0] += wr * (d[0] * d[0] + p.spread[0]);
        s2[1] += wr * d[0] * d[1];
        s2[2] += wr * (d[1] * d[1] + p.spread[1]);
        if wraps {
            let [c, s] = phase[i];
            cs += wr * c;
            sn += wr * s;
            spread += wr * p.spread[1];
        }
    }
    if n <= 1e-12 * total {
        return None;
    }
    let mu = [s1[0] / n, s1[1] / n];
    let mut cov = [
        s2[0] / n - mu[0] * mu[0],
        s2[1] / n - mu[0] * mu[1],
        s2[2] / n - mu[1] * mu[1],
    ];
    if wraps {
        // On the circle the linear variance of wrapped differences saturates at pi^2/3;
        // the wrapped normal's own estimate is -2 ln R (mean resultant length R). R is the
        // length of the phases' weighted mean, the same about any centre, so the phases are
        // taken once per fit instead of a sine and cosine per point, component and
        // iteration. The cells' phi spread is added as for the linear variance.
        let r = ((cs * cs + sn * sn).sqrt() / n).clamp(1e-12, 1.0);
        let circ = -2.0 * r.ln() + spread / n;
        if circ > cov[2] {
            cov[2] = circ;
        }
    }
    let mut new_mean = [mean[0] + mu[0], mean[1] + mu[1]];
    if wraps {
        let (lo, hi) = settings.param.bounds();
        new_mean[1] = new_mean[1].rem_euclid(TAU);
        new_mean[0] = new_mean[0].clamp(lo, hi);
    }
    let g = Gauss2 {
        mean: new_mean,
        cov: regularise(cov, floor_at(new_mean, settings), wraps),
    };
    Some((g, n * (1.0 / total)))
}

/// An empty component re-seeded at the worst-explained point, with a small weight.
fn reseeded(c: [f64; 2], settings: &EmSettings) -> (Gauss2, f64) {
    let f = floor_at(c, settings);
    let g = Gauss2 {
        mean: c,
        cov: regularise([f[0] * 4.0, 0.0, f[1] * 4.0], f, settings.param.wraps()),
    };
    (g, 1e-3)
}

/// Responsibilities of the final mixture at each point (for per-channel weights): calls
/// `visit(point index, responsibilities)` for every point, including zero-weight ones.
pub fn responsibilities(
    points: &[Point],
    mix: &Mixture,
    param: Param,
    mut visit: impl FnMut(usize, &[f64]),
) {
    let comps: Vec<Comp> = mix
        .gauss
        .iter()
        .zip(&mix.weights)
        .map(|(g, &w)| prepare(g, w, param))
        .collect();
    let mut r = vec![0.0; comps.len()];
    for (i, p) in points.iter().enumerate() {
        let mut mx = f64::NEG_INFINITY;
        for (j, c) in comps.iter().enumerate() {
            r[j] = if mix.weights[j] > 0.0 {
                log_weighted_density(c, p.x)
            } else {
                f64::NEG_INFINITY
            };
            mx = mx.max(r[j]);
        }
        if !mx.is_finite() {
            r.iter_mut().for_each(|v| *v = 0.0);
        } else {
            let mut s = 0.0;
            for v in r.iter_mut() {
                *v = (*v - mx).exp();
                s += *v;
            }
            r.iter_mut().for_each(|v| *v /= s);
        }
        visit(i, &r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn e_step_agrees_with_the_library_form() {
        // Narrow and wide components (one and two phi images), correlated and not, in the
        // wrapped domain and the plain one, at cells near and far (up to the far tails where
        // e^x underflows): the vectorised pass gives libm's responsibilities and likelihood.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        for param in [Param::ThetaPhiWrapped, Param::ThetaPhi, Param::CosTheta] {
            for k in [1, 3, 8, 32] {
                let gauss: Vec<Gauss2> = (0..k)
                    .map(|_| {
                        let (a, c) = (
                            10f64.powf(rng.random_range(-5.0..0.0)),
                            10f64.powf(rng.random_range(-4.0..0.3)),
                        );
                        let b = rng.random_range(-0.9..0.9) * (a * c).sqrt();
                        Gauss2 {
                            mean: [rng.random_range(-1.0..3.0), rng.random_range(0.0..TAU)],
                            cov: [a, b, c],
                        }
                    })
                    .collect();
                let weights: Vec<f64> = (0..k).map(|_| rng.random_range(0.01..1.0)).collect();
                let points: Vec<Point> = (0..2000)
                    .map(|_| Point {
                        x: [rng.random_range(-1.0..3.2), rng.random_range(0.0..TAU)],
                        w: rng.random_range(0.0..2.0),
                        spread: [0.0, 0.0],
                    })
                    .collect();
                let total: f64 = points.iter().map(|p| p.w).sum();
                let comps: Vec<Comp> = gauss
                    .iter()
                    .zip(&weights)
                    .map(|(g, &w)| prepare(g, w, param))
                    .collect();
                let mut want = vec![0.0; points.len() * k];
                let (ll, worst) = e_step(&points, &comps, &mut want, total);
                let mut arrays = estep::Components::default();
                arrays.fill(
                    comps.iter().map(|c| (c.g.em_terms(), c.log_w)),
                    param.wraps(),
                );
                let mut got = vec![0.0; points.len() * k];
                let (ll2, worst2) = estep::e_step(&points, &mut arrays, &mut got, total);
                assert!((ll - ll2).abs() <= 1e-12 * ll.abs().max(1.0), "{ll} {ll2}");
                assert_eq!(worst, worst2);
                for (a, b) in want.iter().zip(&got) {
                    assert!((a - b).abs() <= 1e-12, "{param:?} K {k}: {a} {b}");
                }
            }
        }
    }
}
