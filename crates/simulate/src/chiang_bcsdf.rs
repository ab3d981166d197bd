//! The analytic Chiang fiber behind the common [`Bcsdf`] interface, so that a renderer can
//! use it without a table.
//!
//! `eval` is filum's `f(wi, wo) = <fsum>_h sin t_o / sin t_i` ([`crate::chiang`]), the far
//! field's mean over the offset `h` across the width, `integral fsum dh / 2`. Its explicit
//! orders (R, TT, TRT) are summed over `n_h` offsets `(h_k, w_k)`, midpoints in
//! `gamma = asin h` with weights `cos gamma` ([`crate::chiang::width_offsets`], which says why
//! not in `h`). Measured against 4096 offsets (`beta_n` 0.3, `alpha` 2 degrees, `sigma_a`
//! (0.1, 0.2, 0.4), green channel, 3000 random direction pairs, relative L2): 16 offsets give
//! 0.013 where midpoints in `h` give 0.049, 32 give 0.0014 against 0.025. By default `n_h`
//! follows the lobes' logistic scale `s`, `clamp(ceil(2 / s), 8, 2^20)`
//! ([`ChiangBcsdf::offsets_for`]; 18 at the default, about 1%; 84 at `beta_n` 0.1 and 197 at
//! 0.05, 0.3-0.4% from 4096; 553 at 0.02 and 2,356 at 0.005, 0.5-0.6% from 8 times as many):
//! fewer leave one glint per offset where the model is smooth. `M_p` does not depend on `h`:
//! it is computed once per evaluation, not once per offset.
//!
//! **Only the offsets whose lobes reach.** A glossy fiber's sum runs over thousands of
//! offsets, but one direction sees few of them. Each lobe is exactly zero farther than
//! `trim = min(pi, 20 s)` from its centre `Phi(p, gamma)` ([`crate::chiang::AZIMUTHAL_TRIM_SCALES`]),
//! and `Phi` moves at most 2 radians per radian of `gamma`:
//! `dPhi / dgamma = 2 p cos gamma / (eta' cos gamma_t) - 2` lies in `[-2, 2]` for `p <= 2`,
//! since `eta' >= 1` and `|sin gamma_t| = |sin gamma| / eta'` make `cos gamma_t >= cos gamma`.
//! So a run of offsets within `r` of `gamma_c` holds no order `p` reaching azimuth `phi` when
//! `|phi - Phi(p, gamma_c)| > trim + 2 r`. A bisection over the offsets' index range drops such
//! runs order by order and sums the rest (`ChiangBcsdf::for_each_reaching`): the same sum
//! without its zero terms, over a number of offsets that does not grow with `n_h` (54 of
//! 2,356 on average at `beta_n` 0.005, over random and sampled direction pairs; test
//! `the_windowed_sums_drop_only_zero_terms`).
//!
//! The remainder (`p >= 3`) has a uniform azimuth, so its integral across the width is smooth:
//! past [`SMOOTH_POINTS`] offsets it takes a Gauss-Legendre rule of that many points in
//! `gamma`, and below it the offsets themselves (so the default fiber sums every offset once,
//! as before).
//!
//! Sampling is pbrt-v4's `HairBxDF::Sample_f` with the fixed direction in pbrt's camera role,
//! made a mixture: `u[2]` takes the remainder with probability `q_3`, its share of the channel
//! means of `A_p` under the remainder's rule (tabulated over `t` and interpolated: any value
//! keeps the mixture's pdf exact), and then a uniform azimuth; otherwise, remapped,
//! an offset `h_k` (probability `w_k`, inverted in closed form: the running sum of the weights
//! is `(1 - cos(k pi / n_h)) / 2`), then, remapped again, the explicit order `p` with probability
//! proportional to the channel mean of `A_p(h_k)`, then the azimuth from the trimmed logistic
//! around `Phi(p, h_k)`; `u[0]`, `u[1]` sample the longitudinal lobe `M_p` (d'Eon et al. 2011,
//! as pbrt). The density of the whole mixture,
//! `pdf = q_3 M_3 / 2 pi + (1 - q_3) sum_k w_k sum_(p<3) P(p | h_k) M_p N_p`, is exact (its
//! sum over offsets windowed as `eval`'s), so `weight = f / pdf` is unbiased.
//!
//! pbrt's sampler follows `fsum` with the *sampled* direction as the light; filum's `f(wi, ·)`
//! has the fixed one as the light. The two agree where the model is reciprocal (the Chiang
//! model is only approximately so): the pdf stays exact, only the variance pays.

use crate::chiang::{big_phi, logistic_cdf, wrapped, ChiangFiber, OutgoingTerms, P_MAX};
use filum_core::quadrature::gauss_legendre;
use filum_core::{Bcsdf, BcsdfSample, Dir, Error, Result, Rgb, SampleError};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Fewest offsets across the width of the default quadrature ([`ChiangBcsdf::offsets_for`]).
pub const MIN_OFFSETS: usize = 8;

/// Most offsets of the default quadrature, 2^20 (`beta_n` down to about 1e-5; the offsets are
/// not stored, and an evaluation visits only those whose lobes reach: module docs).
pub const MAX_OFFSETS: usize = 1 << 20;

/// Points of the Gauss-Legendre rule in `gamma` for the integrals across the width that need no
/// azimuthal resolution (the remainder's `A_3`, the sampler's `q_3`, a glossy fiber's albedo),
/// and the number of offsets up to which those integrals take the offsets themselves.
/// Measured against 10^5 offsets (test `the_smooth_rule_integrates_the_remainder`): 32 points
/// leave 1e-6 of the remainder's `A_3` at worst (24: 2e-5, 48: 3e-9; its `1 / (1 - T f)` peaks
/// towards the edges for a clear channel), and under 1e-9 of the explicit orders'.
pub const SMOOTH_POINTS: usize = 32;

/// Offsets up to which the albedo's explicit orders take `eval`'s own offsets (so that it is
/// exactly `integral eval`); beyond, the smooth rule, which differs from them by their own
/// quadrature error, under 1e-6 there.
const ALBEDO_OFFSETS: usize = 256;

/// Most offsets kept in memory (64 KB); more are computed where needed.
const STORED_OFFSETS: usize = 4096;

/// Offsets per leaf of the bisection of [`ChiangBcsdf::for_each_reaching`].
const LEAF_OFFSETS: u32 = 8;

/// Every explicit order, as a bit mask.
const ALL_ORDERS: u8 = (1 << P_MAX) - 1;

/// The Chiang et al. 2016 fiber as a [`Bcsdf`].
#[derive(Debug, Clone)]
pub struct ChiangBcsdf {
    fiber: ChiangFiber,
    /// The offsets across the width, `n_h`: midpoints `gamma_k = -pi/2 + (k + 1/2) pi / n_h`,
    /// `h_k = sin gamma_k`, `w_k = cos gamma_k sin(pi / 2 n_h)` (the weights' sum in closed
    /// form), computed where needed rather than stored.
    n: usize,
    half_step_sin: f64,
    /// The offsets `(h_k, w_k)` themselves where there are at most [`STORED_OFFSETS`] (a
    /// `sin_cos` each saved per evaluation), else empty.
    stored: Vec<(f64, f64)>,
    /// The rule for the integrals across the width that need no azimuthal resolution:
    /// `(h_j, c_j)`, the offsets themselves up to [`SMOOTH_POINTS`] of them, else Gauss-Legendre
    /// in `gamma` (weights `cos gamma`, summing to 1).
    smooth: Vec<(f64, f64)>,
    /// The sampler's remainder probability `q_3` at [`Q3_NODES`] + 1 evenly spaced `t` in
    /// `[0, pi]`, interpolated linearly between them ([`Self::remainder_share`]).
    q3: Vec<f64>,
}

/// Intervals in `t` of the table of the sampler's remainder probability. Any `q_3` in [0, 1)
/// gives an exact mixture (its pdf is computed with the same `q_3`): a table, rather than the
/// smooth rule's sum at every call, keeps a sample and a pdf to one pass over the offsets.
const Q3_NODES: usize = 256;

impl ChiangBcsdf {
    /// The model averaged over `n_h >= 1` offsets across the width (midpoints in `asin h`;
    /// at most [`MAX_OFFSETS`]).
    pub fn new(fiber: ChiangFiber, n_h: usize) -> Self {
        let n = n_h.clamp(1, MAX_OFFSETS);
        let smooth = if n <= SMOOTH_POINTS {
            crate::chiang::width_offsets(n)
        } else {
            let gl = gauss_legendre(SMOOTH_POINTS);
            let raw: Vec<(f64, f64)> = gl
                .iter()
                .map(|&(x, w)| {
                    let g = x * FRAC_PI_2;
                    (g.sin(), w * g.cos())
                })
                .collect();
            let total: f64 = raw.iter().map(|&(_, w)| w).sum();
            raw.into_iter().map(|(h, w)| (h, w / total)).collect()
        };
        let mut m = ChiangBcsdf {
            fiber,
            n,
            half_step_sin: (FRAC_PI_2 / n as f64).sin(),
            stored: Vec::new(),
            smooth,
            q3: Vec::new(),
        };
        if n <= STORED_OFFSETS {
            m.stored = (0..n).map(|k| m.offset(k)).collect();
        }
        m.q3 = (0..=Q3_NODES)
            .map(|i| m.remainder_share_at(PI * i as f64 / Q3_NODES as f64))
            .collect();
        m
    }

    /// The model with as many offsets as its azimuthal lobes need ([`Self::offsets_for`],
    /// clamped at [`MAX_OFFSETS`]; [`Self::resolving`] refuses a fiber the clamp would leave
    /// unresolved).
    pub fn with_default_offsets(fiber: ChiangFiber) -> Self {
        let n = Self::offsets_for(&fiber);
        Self::new(fiber, n)
    }

    /// [`Self::with_default_offsets`], refused with `beta_n` named where its lobes need more
    /// than [`MAX_OFFSETS`] offsets (`beta_n` under about 1.2e-5), which would leave one glint
    /// per offset instead of the far field.
    pub fn resolving(fiber: ChiangFiber) -> Result<Self> {
        let need = Self::offsets_wanted(&fiber);
        if need > MAX_OFFSETS as f64 {
            return Err(Error::input(format!(
                "beta_n = {:?}: azimuthal lobes this narrow need {need:.0} offsets across the \
                 width, more than the {MAX_OFFSETS} an analytic fiber takes (beta_n >= 1.2e-5 fits)",
                fiber.params.beta_n
            )));
        }
        Ok(Self::with_default_offsets(fiber))
    }

    /// The default number of offsets: `clamp(ceil(2 / s), 8, 2^20)` for the azimuthal logistic
    /// scale `s` (about 1% from the converged far field where the lower clamp leaves it: module
    /// docs).
    pub fn offsets_for(fiber: &ChiangFiber) -> usize {
        let n = Self::offsets_wanted(fiber);
        if n.is_finite() {
            (n as usize).clamp(MIN_OFFSETS, MAX_OFFSETS)
        } else {
            MAX_OFFSETS
        }
    }

    /// `ceil(2 / s)`, the offsets the lobes ask for before any clamp.
    fn offsets_wanted(fiber: &ChiangFiber) -> f64 {
        (2.0 / fiber.azimuthal_scale()).ceil()
    }

    /// The number of offsets across the width.
    pub fn n_offsets(&self) -> usize {
        self.n
    }

    /// Bytes held in memory: the struct, the stored offsets, the smooth rule and the table of
    /// the sampler's remainder probability (at most about 70 KB).
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + std::mem::size_of_val(self.stored.as_slice())
            + std::mem::size_of_val(self.smooth.as_slice())
            + std::mem::size_of_val(self.q3.as_slice())
    }

    /// The underlying model.
    pub fn fiber(&self) -> &ChiangFiber {
        &self.fiber
    }

    /// `gamma` at `x` offsets' widths from the edge `h = -1` (`k + 1/2` for offset k's midpoint).
    fn gamma_at(&self, x: f64) -> f64 {
        -FRAC_PI_2 + x * PI / self.n as f64
    }

    /// Offset k: `(h_k, w_k)`.
    fn offset(&self, k: usize) -> (f64, f64) {
        if let Some(&o) = self.stored.get(k) {
            return o;
        }
        let (s, c) = self.gamma_at(k as f64 + 0.5).sin_cos();
        (s, c * self.half_step_sin)
    }

    /// `w_0 + ... + w_(k-1)`.
    fn offset_cdf(&self, k: usize) -> f64 {
        0.5 * (1.0 - (k as f64 * PI / self.n as f64).cos())
    }

    /// The offset holding `u` in the weights' running sum, and `u` remapped into [0, 1).
    fn pick_offset(&self, u: f64) -> (usize, f64) {
        let n = self.n;
        let guess = n as f64 * (1.0 - 2.0 * u).clamp(-1.0, 1.0).acos() / PI;
        let mut k = (guess as usize).min(n - 1);
        while k > 0 && self.offset_cdf(k) > u {
            k -= 1;
        }
        while k + 1 < n && self.offset_cdf(k + 1) <= u {
            k += 1;
        }
        let (lo, hi) = (self.offset_cdf(k), self.offset_cdf(k + 1));
        let uc = if hi > lo { (u - lo) / (hi - lo) } else { 0.5 };
        (k, uc.clamp(0.0, 1.0 - f64::EPSILON))
    }

    /// Whether the smooth rule is the offsets themselves: every offset is then visited, and
    /// the remainder summed in the same pass.
    fn smooth_is_offsets(&self) -> bool {
        self.n <= SMOOTH_POINTS
    }

    /// Calls `visit(k, orders)` for every offset k at which an explicit order's lobe, centred
    /// at `Phi(p, h_k)` for Bravais' index `etap`, may be nonzero at azimuth difference `dphi`;
    /// bit p of `orders` is set for those orders (the others' lobes are exactly zero there).
    /// A bisection of the offsets' index range, pruned by `|dPhi / dgamma| <= 2` (module
    /// docs); no allocation.
    fn for_each_reaching(&self, etap: f64, dphi: f64, mut visit: impl FnMut(usize, u8)) {
        let trim = self.fiber.azimuthal_trim();
        if trim >= PI || self.smooth_is_offsets() {
            (0..self.n).for_each(|k| visit(k, ALL_ORDERS));
            return;
        }
        // Depth-first, the left half first: at most one pending sibling per level (20 levels
        // at 2^20 offsets).
        let mut stack = [(0u32, 0u32, 0u8); 64];
        stack[0] = (0, self.n as u32, ALL_ORDERS);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (a, b, orders) = stack[top];
            let (g0, g1) = (self.gamma_at(a as f64), self.gamma_at(b as f64));
            let (gc, r) = (0.5 * (g0 + g1), 0.5 * (g1 - g0));
            // The rounding of Phi at the offsets themselves is far below this margin.
            let reach = trim + 2.0 * r + 1e-9;
            let gamma_t = (gc.sin() / etap).clamp(-1.0, 1.0).asin();
            let mut keep = 0u8;
            for p in 0..P_MAX {
                if orders & (1 << p) != 0 && wrapped(dphi - big_phi(p, gc, gamma_t)).abs() <= reach
                {
                    keep |= 1 << p;
                }
            }
            if keep == 0 {
                continue;
            }
            if b - a <= LEAF_OFFSETS {
                (a..b).for_each(|k| visit(k as usize, keep));
            } else {
                let mid = a + (b - a) / 2;
                stack[top] = (mid, b, keep);
                stack[top + 1] = (a, mid, keep);
                top += 2;
            }
        }
    }

    /// The smooth rule's `sum_j c_j A_p(t, h_j)` for every order, per channel.
    fn smooth_attenuations(&self, t: f64) -> [[f64; 3]; P_MAX + 1] {
        let mut acc = [[0.0; 3]; P_MAX + 1];
        let seen = self.fiber.seen_from(t);
        for &(h, c) in &self.smooth {
            let o = self.fiber.terms_at(&seen, h);
            for p in 0..=P_MAX {
                for ch in 0..3 {
                    acc[p][ch] += c * o.ap[p][ch];
                }
            }
        }
        acc
    }

    /// The remainder's share of the channel means of `A_p` seen from `t` under the smooth
    /// rule (0 without energy).
    fn remainder_share_at(&self, t: f64) -> f64 {
        let a = self.smooth_attenuations(t);
        let mean = |p: usize| (a[p][0] + a[p][1] + a[p][2]) / 3.0;
        let total: f64 = (0..=P_MAX).map(mean).sum();
        if total > 0.0 {
            (mean(P_MAX) / total).min(0.999)
        } else {
            0.0
        }
    }

    /// The sampler's probability `q_3` of the remainder seen from the fixed direction at `t`:
    /// [`Self::remainder_share_at`] interpolated in its table.
    fn remainder_share(&self, t: f64) -> f64 {
        let x = (t / PI).clamp(0.0, 1.0) * Q3_NODES as f64;
        let i = (x as usize).min(Q3_NODES - 1);
        let f = x - i as f64;
        self.q3[i] + f * (self.q3[i + 1] - self.q3[i])
    }

    /// The explicit orders' probabilities at one offset (channel means of `A_p`, p < 3,
    /// normalised; all zero without energy).
    fn order_pdf(o: &OutgoingTerms) -> [f64; P_MAX] {
        let mut w = [0.0; P_MAX];
        for (p, v) in w.iter_mut().enumerate() {
            *v = (o.ap[p][0] + o.ap[p][1] + o.ap[p][2]) / 3.0;
        }
        let total: f64 = w.iter().sum();
        if total > 0.0 {
            w.iter_mut().for_each(|v| *v /= total);
        }
        w
    }

    /// The sampling density of `b` from the fixed direction `a` with the remainder's
    /// probability `q3` given (module docs).
    fn pdf_given(&self, a: Dir, b: Dir, q3: f64) -> f64 {
        // The sampled direction's longitudinal lobes, `M_p(t_b, t_a)` (pbrt's roles).
        let m = self.fiber.longitudinal(b.theta, a.theta);
        let dphi = b.phi - a.phi;
        let mut explicit = 0.0;
        let seen = self.fiber.seen_from(a.theta);
        self.for_each_reaching(seen.eta_prime, dphi, |k, orders| {
            let (h, w) = self.offset(k);
            let o = self.fiber.terms_at(&seen, h);
            let lobe = Self::order_pdf(&o);
            for p in 0..P_MAX {
                if orders & (1 << p) != 0 {
                    explicit += w * lobe[p] * m[p] * self.fiber.azimuthal(dphi, o.phi[p]);
                }
            }
        });
        (1.0 - q3) * explicit + q3 * m[P_MAX] / TAU
    }
}

/// Picks the bin of `w` (summing to 1) holding `u`; returns it and `u` remapped into [0, 1).
fn pick(w: &[f64], u: f64) -> (usize, f64) {
    let mut acc = 0.0;
    for (i, &p) in w.iter().enumerate() {
        if p > 0.0 && u < acc + p {
            return (i, ((u - acc) / p).clamp(0.0, 1.0 - f64::EPSILON));
        }
        acc += p;
    }
    let last = w.iter().rposition(|&p| p > 0.0).unwrap_or(0);
    (last, 1.0 - f64::EPSILON)
}

/// The inverse CDF of the logistic of scale `s` trimmed to `[-trim, trim]` (pbrt's, which
/// trims at `pi`).
fn sample_trimmed_logistic(u: f64, s: f64, trim: f64) -> f64 {
    let (ca, cb) = (logistic_cdf(-trim, s), logistic_cdf(trim, s));
    let k = cb - ca;
    let x = -s * (1.0 / (u * k + ca) - 1.0).ln();
    x.clamp(-trim, trim)
}

impl Bcsdf for ChiangBcsdf {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        let m = self.fiber.longitudinal(wi.theta, wo.theta);
        // pbrt's azimuth argument, phi_i - phi_o.
        let dphi = wi.phi - wo.phi;
        let mut acc = [0.0f64; 3];
        let mut rest = [0.0f64; 3];
        let whole = self.smooth_is_offsets();
        let seen = self.fiber.seen_from(wo.theta);
        self.for_each_reaching(seen.eta_prime, dphi, |k, orders| {
            let (h, w) = self.offset(k);
            let o = self.fiber.terms_at(&seen, h);
            for p in 0..P_MAX {
                if orders & (1 << p) != 0 {
                    let n = w * m[p] * self.fiber.azimuthal(dphi, o.phi[p]);
                    for c in 0..3 {
                        acc[c] += n * o.ap[p][c];
                    }
                }
            }
            if whole {
                for c in 0..3 {
                    rest[c] += w * o.ap[P_MAX][c];
                }
            }
        });
        if !whole {
            rest = self.smooth_attenuations(wo.theta)[P_MAX];
        }
        let ratio = wo.sin_theta() / wi.sin_theta().max(1e-12);
        let f: [f64; 3] = std::array::from_fn(|c| (acc[c] + m[P_MAX] * rest[c] / TAU) * ratio);
        Rgb(f.map(|v| v as f32))
    }

    fn sample(&self, wi: Dir, u: [f64; 3]) -> Result<BcsdfSample, SampleError> {
        let q3 = self.remainder_share(wi.theta);
        let (p, dphi) = if u[2] < q3 {
            (P_MAX, TAU * (u[2] / q3).clamp(0.0, 1.0))
        } else {
            let u2 = ((u[2] - q3) / (1.0 - q3)).clamp(0.0, 1.0 - f64::EPSILON);
            let (k, uc) = self.pick_offset(u2);
            let o = self.fiber.outgoing_terms(wi.theta, self.offset(k).0);
            let lobe = Self::order_pdf(&o);
            if lobe.iter().all(|&p| p <= 0.0) {
                return Err(SampleError::NoEnergy);
            }
            let (p, uc) = pick(&lobe, uc);
            let x = sample_trimmed_logistic(
                uc,
                self.fiber.azimuthal_scale(),
                self.fiber.azimuthal_trim(),
            );
            (p, o.phi[p] + x)
        };
        // pbrt's angles of the fixed direction: sin(theta) = cos t, cos(theta) = sin t.
        let (sin_o, cos_o) = self.fiber.tilted(p, wi.theta.cos(), wi.theta.sin());
        let v = self.fiber.v[p];
        let u0 = u[0].max(1e-5);
        let cos_theta = 1.0 + v * (u0 + (1.0 - u0) * (-2.0 / v).exp()).ln();
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let sin_b = (-cos_theta * sin_o + sin_theta * (TAU * u[1]).cos() * cos_o).clamp(-1.0, 1.0);
        let wo = Dir::new(sin_b.acos(), wi.phi + dphi);
        BcsdfSample::from_eval(wo, self.eval(wi, wo), self.pdf_given(wi, wo, q3))
    }

    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        self.pdf_given(wi, wo, self.remainder_share(wi.theta))
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        // `integral f dw_o` with the azimuth integrated exactly: each trimmed logistic `N_p`
        // integrates to 1 over a turn and the remainder is `1 / 2 pi`, so
        // `a = integral sum_p M_p(t_i, t_o) <A_p(t_o, h)>_h sin^2 t_o / sin t_i dt_o`, the
        // width's mean by `eval`'s rules (the explicit orders' offsets up to `ALBEDO_OFFSETS`
        // of them, then the smooth rule), a 1D integral by the midpoint rule in t_o on steps
        // of at most a 2.5th of the narrowest longitudinal lobe (TT's `sqrt(v)`), and 512 at
        // least. (A midpoint grid over directions, 128 x 128 in (cos t, phi), as this was
        // first written, missed lobes narrower than its cells: 0.987 at beta_m = 0.02, 0.16 at
        // 0.005, 0.74 at beta_n = 0.02 where the sampler's mean weight is 1.000, 1.000 and
        // 0.96 +- 0.03.)
        let width = self.fiber.narrowest_longitudinal_width();
        let n = ((2.5 * PI / width).ceil() as usize).max(512);
        let dt = PI / n as f64;
        let explicit_offsets = self.n <= ALBEDO_OFFSETS && !self.smooth_is_offsets();
        let mut a = [0.0f64; 3];
        for j in 0..n {
            let t_o = (j as f64 + 0.5) * dt;
            let m = self.fiber.longitudinal(wi.theta, t_o);
            let w = t_o.sin().powi(2) / wi.sin_theta().max(1e-12) * dt;
            let smooth = self.smooth_attenuations(t_o);
            let mut mean = smooth;
            if explicit_offsets {
                mean[..P_MAX].iter_mut().for_each(|v| *v = [0.0; 3]);
                let seen = self.fiber.seen_from(t_o);
                for k in 0..self.n {
                    let (h, wk) = self.offset(k);
                    let o = self.fiber.terms_at(&seen, h);
                    for p in 0..P_MAX {
                        for c in 0..3 {
                            mean[p][c] += wk * o.ap[p][c];
                        }
                    }
                }
            }
            for (p, mp) in m.iter().enumerate() {
                for c in 0..3 {
                    a[c] += mp * mean[p][c] * w;
                }
            }
        }
        Rgb(a.map(|v| v as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ChiangParams;
    use rand::{RngExt, SeedableRng};

    fn model() -> ChiangBcsdf {
        let fib = ChiangFiber::new(ChiangParams {
            beta_m: 0.3,
            beta_n: 0.4,
            alpha_deg: 2.0,
            sigma_a: [0.2, 0.5, 1.0],
            ..Default::default()
        })
        .unwrap();
        ChiangBcsdf::new(fib, 4)
    }

    #[test]
    fn pdf_integrates_to_one() {
        let m = model();
        let wi = Dir::new(1.0, 0.4);
        let (nt, np) = (200usize, 200usize);
        let mut total = 0.0;
        for i in 0..nt {
            let ct = -1.0 + (i as f64 + 0.5) * 2.0 / nt as f64;
            for j in 0..np {
                let wo = Dir::new(ct.acos(), (j as f64 + 0.5) * TAU / np as f64);
                total += m.pdf(wi, wo) * (2.0 / nt as f64) * (TAU / np as f64);
            }
        }
        assert!((total - 1.0).abs() < 0.01, "pdf integrates to {total}");
    }

    #[test]
    fn sampled_weights_average_to_the_albedo() {
        // The sampler's weight f/pdf estimates the albedo for any exact pdf; pbrt's
        // consistency test, here against filum's quadrature albedo.
        let m = model();
        let wi = Dir::new(1.2, 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let n = 200_000;
        let mut acc = [0.0f64; 3];
        let mut acc2 = [0.0f64; 3];
        for _ in 0..n {
            if let Ok(s) = m.sample(wi, [rng.random(), rng.random(), rng.random()]) {
                for c in 0..3 {
                    let w = s.weight.0[c] as f64;
                    acc[c] += w;
                    acc2[c] += w * w;
                }
                // Returned pdf is the density pdf() reports.
                let p = m.pdf(wi, s.wo);
                assert!((p - s.pdf).abs() <= 1e-9 * p.max(1e-9), "{p} {}", s.pdf);
            }
        }
        let alb = m.albedo(wi);
        for c in 0..3 {
            let mean = acc[c] / n as f64;
            let se = ((acc2[c] / n as f64 - mean * mean) / n as f64).sqrt();
            let want = alb.0[c] as f64;
            assert!(
                (mean - want).abs() < 4.0 * se + 2e-3,
                "channel {c}: mean weight {mean} +- {se}, albedo {want}"
            );
        }
    }

    #[test]
    fn the_albedo_follows_narrow_lobes_and_agrees_with_quadrature_on_wide_ones() {
        // Rough: a dense midpoint quadrature over directions is accurate, and the albedo's
        // exact azimuth and 1D theta integral agree with it.
        let m = model();
        for wi in [Dir::new(1.2, 0.0), Dir::new(0.4, 1.0)] {
            let (nt, np) = (400usize, 400usize);
            let mut q = [0.0f64; 3];
            let dw = (2.0 / nt as f64) * (TAU / np as f64);
            for i in 0..nt {
                let ct = -1.0 + (i as f64 + 0.5) * 2.0 / nt as f64;
                for j in 0..np {
                    let wo = Dir::new(ct.acos(), (j as f64 + 0.5) * TAU / np as f64);
                    let f = m.eval(wi, wo);
                    for c in 0..3 {
                        q[c] += f.0[c] as f64 * dw;
                    }
                }
            }
            let a = m.albedo(wi);
            for c in 0..3 {
                let d = (a.0[c] as f64 - q[c]).abs();
                assert!(
                    d < 2e-3 * q[c],
                    "wi {wi:?} channel {c}: {} against {}",
                    a.0[c],
                    q[c]
                );
            }
        }
        // Glossy and clear: lobes of 0.1 degrees, which a direction grid misses; the model
        // keeps its energy near the cone, and the albedo is the random sampler's mean weight.
        let glossy = ChiangBcsdf::new(
            ChiangFiber::new(ChiangParams {
                beta_m: 0.005,
                ..Default::default()
            })
            .unwrap(),
            MIN_OFFSETS,
        );
        let wi = Dir::new(1.2, 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let n = 100_000;
        let mean: f64 = (0..n)
            .filter_map(|_| {
                glossy
                    .sample(wi, [rng.random(), rng.random(), rng.random()])
                    .ok()
            })
            .map(|s| s.weight.mean() as f64)
            .sum::<f64>()
            / n as f64;
        let a = glossy.albedo(wi).mean() as f64;
        assert!((a - mean).abs() < 2e-3, "albedo {a}, mean weight {mean}");
        assert!((a - 1.0).abs() < 0.01, "albedo {a}");
        // Neither A_p nor the azimuthal lobes' integrals depend on beta_n, so neither does
        // the albedo (for the same offsets): a direction grid read 0.74 at beta_n = 0.02 where
        // it is 0.99.
        let with_beta_n = |beta_n| {
            ChiangBcsdf::new(
                ChiangFiber::new(ChiangParams {
                    beta_n,
                    ..Default::default()
                })
                .unwrap(),
                16,
            )
            .albedo(wi)
        };
        assert_eq!(with_beta_n(0.02), with_beta_n(0.3));
    }

    /// The relative L2 distance of `f` from `reference` (green channel) over `n` random
    /// direction pairs.
    fn relative_l2(
        reference: &ChiangBcsdf,
        f: impl Fn(Dir, Dir) -> f64,
        n: usize,
        rng: &mut rand_pcg::Pcg64Mcg,
    ) -> f64 {
        let (mut d, mut norm) = (0.0, 0.0);
        for _ in 0..n {
            let mut dir = || {
                Dir::new(
                    (1.0 - 2.0 * rng.random::<f64>()).acos(),
                    TAU * rng.random::<f64>(),
                )
            };
            let (wi, wo) = (dir(), dir());
            let r = reference.eval(wi, wo).0[1] as f64;
            d += (f(wi, wo) - r).powi(2);
            norm += r * r;
        }
        (d / norm).sqrt()
    }

    #[test]
    fn the_default_offsets_resolve_the_far_field_where_midpoints_in_h_left_glints() {
        // The far field `integral fsum dh / 2` by 1024 offsets, against the default quadrature
        // and against as many midpoints in h, over random direction pairs.
        let fib = ChiangFiber::new(ChiangParams {
            alpha_deg: 2.0,
            sigma_a: [0.1, 0.2, 0.4],
            ..Default::default()
        })
        .unwrap();
        let m = ChiangBcsdf::with_default_offsets(fib.clone());
        let n = m.n_offsets();
        assert_eq!(n, 18, "2 / s at beta_n 0.3");
        let reference = ChiangBcsdf::new(fib.clone(), 1024);
        let h_midpoints: Vec<(f64, f64)> = (0..n)
            .map(|k| (-1.0 + (2 * k + 1) as f64 / n as f64, 1.0 / n as f64))
            .collect();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
        let e_default = relative_l2(&reference, |a, b| m.eval(a, b).0[1] as f64, 1000, &mut rng);
        let e_h = relative_l2(
            &reference,
            |a, b| fib.f(a, b, &h_midpoints)[1],
            1000,
            &mut rng,
        );
        assert!(e_default < 0.015, "default offsets: {e_default}");
        assert!(
            e_h > 2.0 * e_default,
            "midpoints in h: {e_h}, in asin h: {e_default}"
        );
        // A glossy fiber takes more offsets (197 at beta_n 0.05), and they resolve it too;
        // 64, the first cap, left 0.197.
        let glossy = ChiangFiber::new(ChiangParams {
            beta_n: 0.05,
            ..fib.params
        })
        .unwrap();
        let m = ChiangBcsdf::with_default_offsets(glossy.clone());
        assert_eq!(m.n_offsets(), 197);
        let reference = ChiangBcsdf::new(glossy, 1024);
        let e = relative_l2(&reference, |a, b| m.eval(a, b).0[1] as f64, 300, &mut rng);
        assert!(e < 0.015, "beta_n 0.05: {e}");
        // Narrower lobes take more offsets: 2 / s, at least 8.
        let narrow = |beta_n| {
            ChiangBcsdf::offsets_for(
                &ChiangFiber::new(ChiangParams {
                    beta_n,
                    ..Default::default()
                })
                .unwrap(),
            )
        };
        assert_eq!(narrow(1.0), MIN_OFFSETS);
        assert_eq!(narrow(0.01), 1153);
        assert_eq!(narrow(1e-6), MAX_OFFSETS);
        // The clamp would leave such a fiber unresolved: `resolving` refuses it by name.
        let fiber = |beta_n| {
            ChiangFiber::new(ChiangParams {
                beta_n,
                ..Default::default()
            })
            .unwrap()
        };
        let e = ChiangBcsdf::resolving(fiber(1e-6)).unwrap_err().to_string();
        assert!(e.contains("beta_n = 1e-6") && e.contains("12043"), "{e}");
        assert_eq!(
            ChiangBcsdf::resolving(fiber(1.2e-5)).unwrap().n_offsets(),
            1_003_575
        );
    }

    /// A glossy, absorbing, tilted fiber of azimuthal roughness `beta_n`.
    fn glossy(beta_n: f64) -> ChiangFiber {
        ChiangFiber::new(ChiangParams {
            beta_n,
            alpha_deg: 2.0,
            sigma_a: [0.1, 0.2, 0.4],
            ..Default::default()
        })
        .unwrap()
    }

    /// Direction pairs: random ones, and the sampler's own (which fall on the lobes).
    fn pairs(m: &ChiangBcsdf, n: usize, rng: &mut rand_pcg::Pcg64Mcg) -> Vec<(Dir, Dir)> {
        let dir = |rng: &mut rand_pcg::Pcg64Mcg| {
            Dir::new(
                (1.0 - 2.0 * rng.random::<f64>()).acos(),
                TAU * rng.random::<f64>(),
            )
        };
        (0..n)
            .filter_map(|i| {
                let wi = dir(rng);
                if i % 2 == 0 {
                    Some((wi, dir(rng)))
                } else {
                    let u = [rng.random(), rng.random(), rng.random()];
                    m.sample(wi, u).ok().map(|s| (wi, s.wo))
                }
            })
            .collect()
    }

    #[test]
    fn the_windowed_sums_drop_only_zero_terms() {
        // `eval` and `pdf` against the same sums over every offset, written out here without
        // the bisection, on a glossy fiber (thousands of offsets, of which few reach).
        let m = ChiangBcsdf::with_default_offsets(glossy(0.005));
        let n = m.n_offsets();
        assert_eq!(n, 2356);
        let fib = m.fiber();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(21);
        let (mut visited, mut count) = (0usize, 0usize);
        let mut nonzero = 0;
        for (wi, wo) in pairs(&m, 400, &mut rng) {
            let mm = fib.longitudinal(wi.theta, wo.theta);
            let rest = m.smooth_attenuations(wo.theta)[P_MAX];
            let mut f = [0.0f64; 3];
            for k in 0..n {
                let (h, w) = m.offset(k);
                let o = fib.outgoing_terms(wo.theta, h);
                for p in 0..P_MAX {
                    let a = w * mm[p] * fib.azimuthal(wi.phi - wo.phi, o.phi[p]);
                    for c in 0..3 {
                        f[c] += a * o.ap[p][c];
                    }
                }
            }
            let ratio = wo.sin_theta() / wi.sin_theta().max(1e-12);
            let got = m.eval(wi, wo);
            for c in 0..3 {
                let want = ((f[c] + mm[P_MAX] * rest[c] / TAU) * ratio) as f32;
                assert!(
                    (got.0[c] - want).abs() <= 1e-6 * want.abs() + 1e-30,
                    "eval {wi:?} {wo:?} channel {c}: {} against every offset's {want}",
                    got.0[c]
                );
            }
            // The pdf, every offset's mixture term.
            let q3 = m.remainder_share(wi.theta);
            let mb = fib.longitudinal(wo.theta, wi.theta);
            let mut explicit = 0.0;
            for k in 0..n {
                let (h, w) = m.offset(k);
                let o = fib.outgoing_terms(wi.theta, h);
                let lobe = ChiangBcsdf::order_pdf(&o);
                for p in 0..P_MAX {
                    explicit += w * lobe[p] * mb[p] * fib.azimuthal(wo.phi - wi.phi, o.phi[p]);
                }
            }
            let want = (1.0 - q3) * explicit + q3 * mb[P_MAX] / TAU;
            let got = m.pdf(wi, wo);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "pdf {wi:?} {wo:?}: {got} against every offset's {want}"
            );
            if explicit > 0.0 {
                nonzero += 1;
            }
            m.for_each_reaching(
                fib.seen_from(wo.theta).eta_prime,
                wi.phi - wo.phi,
                |_, _| visited += 1,
            );
            count += 1;
        }
        assert!(nonzero > 150, "{nonzero} pairs on the lobes");
        let mean = visited as f64 / count as f64;
        assert!(mean < 0.05 * n as f64, "{mean} of {n} offsets visited");
        eprintln!("mean offsets visited {mean} of {n}");
    }

    #[test]
    fn the_smooth_rule_integrates_the_remainder() {
        // The Gauss-Legendre rule in gamma against 10^5 offsets, for every order's
        // attenuation (the remainder's is what `eval` takes from it), across theta.
        let fib = glossy(0.01);
        let m = ChiangBcsdf::with_default_offsets(fib.clone());
        let fine = ChiangBcsdf::new(fib.clone(), 100_000);
        let mut worst = 0.0f64;
        for t in [0.05, 0.4, 1.0, 1.5, 2.2, 3.0] {
            let a = m.smooth_attenuations(t);
            let mut b = [[0.0f64; 3]; P_MAX + 1];
            for k in 0..fine.n_offsets() {
                let (h, w) = fine.offset(k);
                let o = fib.outgoing_terms(t, h);
                for p in 0..=P_MAX {
                    for c in 0..3 {
                        b[p][c] += w * o.ap[p][c];
                    }
                }
            }
            for p in 0..=P_MAX {
                for c in 0..3 {
                    worst = worst.max((a[p][c] - b[p][c]).abs() / b[p][c]);
                }
            }
        }
        eprintln!("smooth rule worst relative error {worst:e}");
        assert!(worst < 2e-6, "{worst}");
    }

    #[test]
    fn glossy_fibers_are_resolved_and_sampled_exactly() {
        // Far below the old cap's reach (256 offsets resolved beta_n 0.04): the default
        // offsets against eight times as many, and the sampler's mean weight against the
        // albedo, its returned pdf the one `pdf` reports.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(23);
        for beta_n in [0.02, 0.005] {
            let m = ChiangBcsdf::with_default_offsets(glossy(beta_n));
            let reference = ChiangBcsdf::new(glossy(beta_n), 8 * m.n_offsets());
            // The old cap's 256 offsets, on the same pairs.
            let capped = ChiangBcsdf::new(glossy(beta_n), 256);
            let (mut d, mut d_capped, mut norm) = (0.0, 0.0, 0.0);
            for (wi, wo) in pairs(&reference, 2000, &mut rng) {
                let r = reference.eval(wi, wo).0[1] as f64;
                d += (m.eval(wi, wo).0[1] as f64 - r).powi(2);
                d_capped += (capped.eval(wi, wo).0[1] as f64 - r).powi(2);
                norm += r * r;
            }
            let (e, e_capped) = ((d / norm).sqrt(), (d_capped / norm).sqrt());
            eprintln!(
                "beta_n {beta_n}: {} offsets, {e} from 8x; 256 offsets {e_capped}",
                m.n_offsets()
            );
            assert!(e < 0.01, "beta_n {beta_n}: {e}");
            assert!(e_capped > 3.0 * e, "256 offsets: {e_capped}, default {e}");
            let wi = Dir::new(1.2, 0.3);
            let n = 40_000;
            let (mut acc, mut acc2) = ([0.0f64; 3], [0.0f64; 3]);
            for _ in 0..n {
                let u = [rng.random(), rng.random(), rng.random()];
                if let Ok(s) = m.sample(wi, u) {
                    let p = m.pdf(wi, s.wo);
                    assert!((p - s.pdf).abs() <= 1e-9 * p, "{p} {}", s.pdf);
                    for c in 0..3 {
                        let w = s.weight.0[c] as f64;
                        acc[c] += w;
                        acc2[c] += w * w;
                    }
                }
            }
            let alb = m.albedo(wi);
            for c in 0..3 {
                let mean = acc[c] / n as f64;
                let se = ((acc2[c] / n as f64 - mean * mean) / n as f64).sqrt();
                let want = alb.0[c] as f64;
                eprintln!("  channel {c}: mean weight {mean} +- {se}, albedo {want}");
                assert!(
                    (mean - want).abs() < 4.0 * se + 1e-3,
                    "beta_n {beta_n} channel {c}: mean weight {mean} +- {se}, albedo {want}"
                );
            }
        }
    }

    #[test]
    fn histogram_matches_pdf() {
        // pbrt-v4's chi-square test: 10^5 samples against the integrated pdf on a theta-phi
        // grid, cells expecting fewer than 5 samples pooled.
        let m = model();
        for wi in [Dir::new(0.8, 1.0), Dir::new(2.2, 4.0)] {
            let stat = filum_testing::chi_square(&m, wi, 16, 32, 100_000, 9);
            assert!(stat.p_value > 0.001, "wi {wi:?}: {stat:?}");
        }
        // Past 32 offsets: the windowed sums, the remainder's Gauss-Legendre rule and its
        // tabulated probability (48 offsets at beta_n 0.15, lobes of 2.4 degrees).
        let m = ChiangBcsdf::with_default_offsets(glossy(0.15));
        assert_eq!(m.n_offsets(), 48);
        for wi in [Dir::new(0.8, 1.0), Dir::new(2.2, 4.0)] {
            let stat = filum_testing::chi_square(&m, wi, 16, 32, 100_000, 9);
            assert!(stat.p_value > 0.001, "beta_n 0.15, wi {wi:?}: {stat:?}");
        }
    }
}
