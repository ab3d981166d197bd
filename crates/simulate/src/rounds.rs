//! Tracing in rounds until a table reaches a target noise (`filum simulate --target-noise`).
//!
//! Round `r` traces every incoming cell with its own seed (round 0 with the run's seed, so a
//! run that stops after one round is exactly `filum simulate --samples N`) and `n_r` paths per
//! cell; the table is the path-weighted mean of the rounds, `T = sum n_r T_r / N` with
//! `N = sum n_r`. The rounds are independent (each its own cell streams and Sobol scrambles,
//! `sampler::scramble_seed`) and unbiased, so the variance of the mean is
//! `sum (n_r / N)^2 var_r`. A round's split-half sums are `diff2_r`, the squared difference of
//! its halves (`4 V_r` in expectation, `V_r` the noise variance of its table summed over the
//! cells), and `full2_r`, the mean of its halves' squares (`F + 2 V_r`, `F` the noise-free
//! table's squared norm): its own figure `e_r^2 = diff2_r / (2 full2_r)` is measured against a
//! norm inflated by its own noise, by 5% for a first round at `e_r = 0.22`, so the rounds' `e_r`
//! cannot simply be added. The mean's sums are formed as a single run's would be:
//! `D = sum (n_r / N)^2 diff2_r` and `F_est = sum (n_r / N) (full2_r - diff2_r / 2)`, an
//! unbiased estimate of `F`, give `diff2 = D` and `full2 = F_est + D / 2`, and
//! `e^2 = D / (2 full2)` is the quantity the target is checked against after every round (one
//! round: exactly its own figure). The next round asks for the paths the Monte Carlo rate
//! predicts ([`next_round`]): `D` falls as `1 / N` and `F_est` stays, so the target is met at
//! `N* = N D (1 - t^2) / (2 t^2 F_est)` paths in all (the noise-free norm, where the naive
//! `N (e / t)^2` would under-ask by the first round's inflated norm, 5% at `e = 0.22`). The
//! second round asks for 80% of what is left, and later rounds top up (at most as many paths
//! as traced so far; every round at least the first's). Few long rounds, because one run of
//! scrambled Sobol points converges faster than the Monte Carlo rate and rounds, each its own
//! scramble, do not share that gain: measured (docs/simulate-measurements.md), one round
//! reaches a noise with 8-9% fewer paths than rounds doubling to the same count, and one
//! round needs 79-80% of the paths a first round predicts (polyester at 2 degrees, cotton at
//! 10; cotton at 2 degrees, where Sobol points gain 1-2%, needs the same paths either way),
//! whence the 80%. A
//! round also has a fixed cost (about 9 s at 2 degrees, whatever its paths). The second round
//! is at most 256 times the first: what a wild first estimate (a norm near 0) can cost.
//!
//! The same gain makes a top-up's paths worth less than the long round's: a round of `n`
//! paths per cell adds `n c_n` to `N^2 D` (`c_n = n diff2_n`, its noise per path), and a short
//! round's `c_n` is nearer the first round's than the mean's (2-degree silk: 263 for the first
//! round of 4000, 244 for the long round of 80,754, 260 for the top-up of 13,058; the mean's
//! rate predicted the top-up to land at 0.0500 and it landed at 0.0502). So a top-up is sized
//! with the larger of the first round's and the mean's rate, 2% above it for the rounds'
//! scatter: the smallest `n` with `(N^2 D + n c) <= D_t (N + n)^2`, `D_t = 2 t^2 F_est / (1 -
//! t^2)` the mean's squared difference at the target, a quadratic in `n` ([`top_up`]).
//! Under a time cap the round that would end after it is shortened to what fits in the time
//! left, so the cap's time goes into paths rather than being left unused. What fits is
//! predicted with the round's fixed cost apart ([`RoundCost`]): a short last round pays the
//! same work after its last cell as a long one, which a rate per path alone would spread over
//! the paths. Measured on dyed cotton at 2 degrees (`--symmetry auto`): 8.5-8.8 s a round
//! after its last traced cell, whether the round traced 1000 or 11,313 paths per cell; sized
//! by a rate alone, a last round of 3,527 paths ended 9 s after a cap of 900 s. The cap holds
//! to within the machine's changes of speed during the last round, which the 10% margin
//! covers only in part: measured, 906 s under 900 where the last round's paths went 35%
//! slower than the rate so far.

use crate::goniometer::{simulate_cells, Part, PartSums, Setup};
use filum_core::{Error, Result};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// The smallest target accepted: below it the paths needed are beyond any machine (each
/// factor of 10 in noise costs 100 in paths) and f32 values carry the rounding of the sum.
pub const MIN_TARGET: f64 = 1e-4;

/// One round's figures.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Round {
    /// Paths per incoming cell in this round.
    pub samples: u64,
    /// Paths traced in this round.
    pub paths: u64,
    /// Seconds of this round.
    pub seconds: f64,
    /// This round's own split-half noise.
    pub round_split_half_nrmse: f64,
    /// Paths per incoming cell so far.
    pub total_samples: u64,
    /// The split-half noise of the mean of the rounds so far.
    pub split_half_nrmse: f64,
}

/// How [`simulate_to_noise`] ended.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Outcome {
    /// The rounds, in order.
    pub rounds: Vec<Round>,
    /// Whether the target was reached (false: the time limit came first).
    pub reached: bool,
}

/// The seed of round `r`.
pub fn round_seed(seed: u64, r: u64) -> u64 {
    if r == 0 {
        seed
    } else {
        seed ^ r.wrapping_mul(0xD1B5_4A32_D192_ED03)
    }
}

/// Refuses a time cap that is not a positive number of seconds.
pub fn check_max_seconds(max_seconds: Option<f64>) -> Result<()> {
    match max_seconds {
        Some(m) if !(m.is_finite() && m > 0.0) => Err(Error::input(format!(
            "max_seconds = {m}: need a positive number of seconds"
        ))),
        _ => Ok(()),
    }
}

/// Refuses a target noise no run can reach or show.
pub fn check_target(target: f64) -> Result<()> {
    if !(target.is_finite() && target > 0.0 && target < 1.0) {
        return Err(Error::input(format!(
            "target_noise = {target}: need a split_half_nrmse in (0, 1) (0.05 is a converged \
             2-degree table)"
        )));
    }
    if target < MIN_TARGET {
        return Err(Error::input(format!(
            "target_noise = {target}: below {MIN_TARGET}, which no run can reach (each factor \
             of 10 in noise costs 100 in paths) and f32 table values do not resolve"
        )));
    }
    Ok(())
}

/// Traces `setup` (its `samples` are the first round's paths per cell, `seed` round 0's) over
/// every incoming cell in rounds until the mean's split-half noise is at or below `target`,
/// or until `max_seconds`: a round that would end after it is shortened to the paths that fit
/// ([`fit_in_time`]), and the run stops where too few would. `progress(round, samples, noise)` is
/// called before each round with its paths per cell and the noise of the rounds before it
/// (`None` before the first); `cell` after each traced cell.
pub fn simulate_to_noise(
    setup: &Setup,
    target: f64,
    max_seconds: Option<f64>,
    progress: &mut dyn FnMut(usize, u64, Option<f64>),
    cell: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<(Part, Outcome)> {
    let plan = Plan {
        next: &next_round,
        target,
        max_seconds,
    };
    trace_in_rounds(setup, &plan, progress, cell, cancel)
}

/// When a run in rounds stops and how long its next round is: [`next_round`]'s arguments.
pub(crate) struct Plan<'a> {
    pub next: &'a dyn Fn(&SoFar, f64) -> u64,
    pub target: f64,
    pub max_seconds: Option<f64>,
}

/// What a run in rounds has measured when it sizes its next round ([`next_round`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoFar {
    /// Paths per cell of the first round, every round's floor.
    pub first: u64,
    /// Paths per cell traced in all.
    pub total: u64,
    /// Rounds traced.
    pub done: usize,
    /// The mean's squared difference of its halves (module docs).
    pub diff2: f64,
    /// The mean's squared norm, inflated by its noise as one run's would be.
    pub full2: f64,
    /// The first round's own squared difference of its halves.
    pub first_diff2: f64,
}

/// [`simulate_to_noise`] with the rounds' lengths from `plan.next` (tests drive many short
/// rounds through it, which the planner avoids).
pub(crate) fn trace_in_rounds(
    setup: &Setup,
    plan: &Plan,
    progress: &mut dyn FnMut(usize, u64, Option<f64>),
    cell: &(dyn Fn(usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<(Part, Outcome)> {
    let (target, max_seconds) = (plan.target, plan.max_seconds);
    check_target(target)?;
    check_max_seconds(max_seconds)?;
    let start = Instant::now();
    let cells = 0..setup.grid.cells();
    let mut acc: Option<Part> = None;
    let mut rounds: Vec<Round> = Vec::new();
    let mut total = 0u64;
    let mut noise = MeanNoise::default();
    let mut e2 = 0.0f64;
    let mut first_diff2 = 0.0f64;
    let mut next = setup.samples;
    let mut fixed = FixedCost::default();
    loop {
        let r = rounds.len();
        progress(r, next, (r > 0).then(|| e2.sqrt()));
        let round = Setup {
            samples: next,
            seed: round_seed(setup.seed, r as u64),
            ..*setup
        };
        let t0 = Instant::now();
        // When the round's last traced cell finished, ns after `t0`: the rest is its fixed cost.
        let last_cell = AtomicU64::new(0);
        let traced = |k: usize| {
            last_cell.fetch_max(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
            cell(k);
        };
        let part = simulate_cells(&round, cells.clone(), &traced, cancel)?;
        let seconds = t0.elapsed().as_secs_f64();
        let rep = part.sums.report(setup.grid.cells());
        let round_paths = part.sums.paths;
        let n_new = total + next;
        let (a, b) = (total as f64 / n_new as f64, next as f64 / n_new as f64);
        let (diff2, full2) = noise.add(next, &part.sums);
        if r == 0 {
            first_diff2 = part.sums.diff2;
        }
        e2 = if full2 > 0.0 {
            diff2 / full2 / 2.0
        } else {
            0.0
        };
        acc = Some(match acc {
            // The sums as `noise` formed them: one round's `full2 - diff2 / 2 + diff2 / 2` can
            // differ from its own `full2` in the last bit, and the table's figure must be the
            // round's.
            None => {
                let mut p = part;
                (p.sums.diff2, p.sums.full2) = (diff2, full2);
                p
            }
            Some(mut m) => {
                for (x, y) in m.values.iter_mut().zip(&part.values) {
                    *x = (a * *x as f64 + b * *y as f64) as f32;
                }
                // Loss fractions are those of the mean too; paths and seconds add.
                let (o, q) = (&m.sums, &part.sums);
                m.sums = PartSums {
                    paths: o.paths + q.paths,
                    seconds: o.seconds + q.seconds,
                    diff2,
                    full2,
                    lost: a * o.lost + b * q.lost,
                    missed: a * o.missed + b * q.missed,
                    microfacet_loss: a * o.microfacet_loss + b * q.microfacet_loss,
                };
                m
            }
        });
        total = n_new;
        fixed.add(t0.elapsed().as_secs_f64() - last_cell.into_inner() as f64 * 1e-9);
        rounds.push(Round {
            samples: next,
            paths: round_paths,
            seconds,
            round_split_half_nrmse: rep.split_half_nrmse,
            total_samples: total,
            split_half_nrmse: e2.sqrt(),
        });
        let e = e2.sqrt();
        if e <= target {
            return finish(acc, rounds, true, start);
        }
        let so_far = SoFar {
            first: setup.samples,
            total,
            done: rounds.len(),
            diff2,
            full2,
            first_diff2,
        };
        next = (plan.next)(&so_far, target);
        if let Some(m) = max_seconds {
            let elapsed = start.elapsed().as_secs_f64();
            let cost = fixed.cost(elapsed, total);
            match fit_in_time(next, cost, elapsed, m, setup.samples) {
                Some(n) => next = n,
                None => return finish(acc, rounds, false, start),
            }
        }
    }
}

/// The paths per cell of the next round (module docs), after `s.done` rounds of `s.total`
/// paths per cell in all: what the Monte Carlo rate predicts for `target`, 80% of it (at most
/// 256 times `total`) after the first round; after later ones a top-up at the first round's
/// rate (or the mean's, if larger) with [`TOP_UP_MARGIN`], at most `total`; never under
/// `first`. Where the sums cannot predict (no noise or no signal measured), a doubling.
pub fn next_round(s: &SoFar, target: f64) -> u64 {
    // The noise-free squared norm, estimated without the noise that inflates `full2`.
    let norm = s.full2 - s.diff2 / 2.0;
    if !(s.diff2 > 0.0 && norm > 0.0) {
        return s.total.max(s.first);
    }
    let t2 = target * target;
    let n = s.total as f64;
    // The mean's squared difference at the target: e^2 = D / (2 F + D) = t^2.
    let at_target = 2.0 * t2 * norm / (1.0 - t2);
    let next = if s.done == 1 {
        let rest = (n * s.diff2 / at_target - n).max(0.0);
        ((0.8 * rest).ceil() as u64).min(s.total.saturating_mul(256))
    } else {
        let rate = TOP_UP_MARGIN * (s.first as f64 * s.first_diff2).max(n * s.diff2);
        (top_up(n * n * s.diff2, n, rate, at_target).ceil() as u64).min(s.total)
    };
    next.max(s.first)
}

/// How much above the rate it is sized with a top-up is planned: the noise per path of two
/// rounds of one length differs by a few tenths of a percent at 2 degrees (cotton: 688.5 and
/// 689.4), and the margin costs only its share of the top-up's own paths (a 2% higher rate
/// lengthens a top-up by 2%), where falling short costs a whole round of `first` paths.
pub const TOP_UP_MARGIN: f64 = 1.02;

/// The smallest `x >= 0` paths per cell with `(sum + x rate) <= at_target (n + x)^2`: after
/// `n` paths per cell whose mean has `n^2 D = sum`, a round of `x` paths per cell at `rate`
/// noise per path brings the mean's `D` to `at_target` (module docs).
pub fn top_up(sum: f64, n: f64, rate: f64, at_target: f64) -> f64 {
    // at_target x^2 + b x - c >= 0 with c = sum - at_target n^2 > 0 where the target is not
    // yet met; the positive root, in the form that does not cancel when b > 0.
    let c = sum - at_target * n * n;
    if c <= 0.0 {
        return 0.0;
    }
    let b = 2.0 * at_target * n - rate;
    let root = (b * b + 4.0 * at_target * c).sqrt();
    if b > 0.0 {
        2.0 * c / (b + root)
    } else {
        (root - b) / (2.0 * at_target)
    }
}

/// The factor on a run's paths that takes its split-half noise from `noise` to `target` at the
/// Monte Carlo rate: `u(noise) / u(target)` with `u(e) = e^2 / (1 - e^2)`, since a run's figure
/// is `e^2 = u / (1 + u)` with `u = 2 V / F` falling as `1 / N` (module docs: its norm carries
/// its noise). The naive `(noise / target)^2` is low by `1 + u(noise)`: 4% at 0.2, 19% at 0.4.
pub fn paths_factor_to_noise(noise: f64, target: f64) -> f64 {
    let u = |e: f64| e * e / (1.0 - e * e);
    u(noise) / u(target)
}

/// The split-half sums of the mean of the rounds so far (module docs): `sum n_r^2 diff2_r`,
/// `sum n_r (full2_r - diff2_r / 2)` and `N = sum n_r`.
#[derive(Debug, Default)]
struct MeanNoise {
    n2_diff2: f64,
    n_norm2: f64,
    paths: f64,
}

impl MeanNoise {
    /// Adds a round of `n` paths per cell with sums `q`; returns the mean's `(diff2, full2)`.
    fn add(&mut self, n: u64, q: &PartSums) -> (f64, f64) {
        let n = n as f64;
        self.n2_diff2 += n * n * q.diff2;
        self.n_norm2 += n * (q.full2 - q.diff2 / 2.0);
        self.paths += n;
        let diff2 = self.n2_diff2 / (self.paths * self.paths);
        (diff2, self.n_norm2 / self.paths + diff2 / 2.0)
    }
}

/// What a round costs, as the rounds so far measured it: `fixed + per_sample * n` seconds for
/// `n` paths per cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundCost {
    /// Seconds a round spends after its last traced cell, whatever its paths (the reciprocal
    /// estimates' combination, the symmetry copies, the blend into the mean).
    pub fixed: f64,
    /// Seconds per path per cell of the rest.
    pub per_sample: f64,
}

/// The rounds' fixed costs so far, measured one by one.
#[derive(Debug, Clone, Copy, Default)]
struct FixedCost {
    sum: f64,
    max: f64,
}

impl FixedCost {
    fn add(&mut self, seconds: f64) {
        let s = seconds.max(0.0);
        self.sum += s;
        self.max = self.max.max(s);
    }

    /// The cost model after `elapsed` seconds for `total` paths per cell: the largest fixed
    /// cost seen (the safe side of a cap), and the rate of the time that was not fixed.
    fn cost(&self, elapsed: f64, total: u64) -> RoundCost {
        RoundCost {
            fixed: self.max,
            per_sample: (elapsed - self.sum).max(0.0) / total.max(1) as f64,
        }
    }
}

/// The next round's paths per cell under a time cap, after `elapsed` seconds: `next`, or as
/// many as `cost` fits in 90% of the time left after the round's fixed cost where `next` does
/// not (the rate varies by 10-20% on a shared machine: a round planned to end at the cap
/// would pass it half the time), and `None` where that is under a quarter of the first round
/// (`first`): a shorter round would spend its time on the per-cell work that does not grow
/// with the paths.
pub fn fit_in_time(
    next: u64,
    cost: RoundCost,
    elapsed: f64,
    max_seconds: f64,
    first: u64,
) -> Option<u64> {
    let fit = (0.9 * (max_seconds - elapsed - cost.fixed) / cost.per_sample.max(1e-300)).floor();
    if fit >= next as f64 {
        return Some(next);
    }
    let floor = (first / 4).max(2);
    (fit >= floor as f64).then_some(fit as u64)
}

fn finish(
    acc: Option<Part>,
    rounds: Vec<Round>,
    reached: bool,
    start: Instant,
) -> Result<(Part, Outcome)> {
    let mut part = acc.expect("at least one round");
    // The sums are already the mean's; its time is the whole run's.
    part.sums.seconds = start.elapsed().as_secs_f64();
    Ok((part, Outcome { rounds, reached }))
}

#[cfg(test)]
mod tests {
    use super::{
        fit_in_time, next_round, paths_factor_to_noise, top_up, MeanNoise, PartSums, RoundCost,
        SoFar,
    };

    fn sums(diff2: f64, full2: f64) -> PartSums {
        PartSums {
            paths: 0,
            seconds: 0.0,
            diff2,
            full2,
            lost: 0.0,
            missed: 0.0,
            microfacet_loss: 0.0,
        }
    }

    #[test]
    fn the_mean_of_rounds_has_the_sums_of_one_run_of_all_their_paths() {
        // A table of squared norm F whose noise variance is V at n paths per cell: a run of n
        // expects diff2 = 4 V and full2 = F + 2 V (the halves' squares carry the noise).
        let (f, v) = (1.0, 0.024); // a first round at split-half noise 0.21
        let run = |n: f64| sums(4.0 * v / n, f + 2.0 * v / n);
        // Rounds of 1, 1, 2 and 4 (units of paths) expect what one run of 8 expects; adding
        // the rounds' own figures in quadrature would claim less noise (their norms are
        // inflated by their larger noise).
        let mut m = MeanNoise::default();
        let mut quadrature = 0.0;
        let mut total = 0.0;
        for n in [1u64, 1, 2, 4] {
            let (d, g) = m.add(n, &run(n as f64));
            total += n as f64;
            let one = run(total);
            assert!((d - one.diff2).abs() < 1e-15 && (g - one.full2).abs() < 1e-15);
            let e2 = one.diff2 / one.full2 / 2.0;
            quadrature = ((total - n as f64) / total).powi(2) * quadrature
                + (n as f64 / total).powi(2) * run(n as f64).diff2 / run(n as f64).full2 / 2.0;
            assert!(quadrature <= e2);
        }
        assert!(quadrature < 0.99 * (run(8.0).diff2 / run(8.0).full2 / 2.0));
    }

    /// What the planner sees after rounds whose mean has sums `(diff2, full2)`.
    fn so_far(first: u64, total: u64, done: usize, (diff2, full2): (f64, f64), d1: f64) -> SoFar {
        SoFar {
            first,
            total,
            done,
            diff2,
            full2,
            first_diff2: d1,
        }
    }

    #[test]
    fn the_next_round_asks_for_what_the_monte_carlo_rate_predicts() {
        // A table of squared norm 1 whose noise variance is 600 / n at n paths per cell (a
        // first round of 4000 at split-half noise 0.48), traced to 0.05: one run needs
        // N* = 2 600 (1 - t^2) / t^2 = 478,800 paths per cell.
        let (v, t) = (600.0, 0.05);
        let sums = |n: u64| (4.0 * v / n as f64, 1.0 + 2.0 * v / n as f64);
        let e_at = |n: f64| (2.0 * v / (n + 2.0 * v)).sqrt();
        let at = |n: u64| {
            let (d, g) = sums(n);
            (d / g / 2.0).sqrt()
        };
        let exact = 2.0 * v * (1.0 - t * t) / (t * t);
        assert!((e_at(exact) - t).abs() < 1e-12);
        let d1 = sums(4000).0;
        // After the first round, 80% of what is left: 379,840.
        let second = next_round(&so_far(4000, 4000, 1, sums(4000), d1), t);
        assert!(
            (second as f64 - 0.8 * (exact - 4000.0)).abs() <= 1.0,
            "{second}"
        );
        // `N (e / t)^2` would have asked for 23% too little: the first norm carries its noise.
        assert!(4000.0 * (at(4000) / t).powi(2) < 0.78 * exact);
        // The top-up lands on the target, past it by its margin only: 2% more noise per path
        // than it will carry asks for 2% more of its own paths (near the target the mean's
        // `D (N + x)^2` grows by `2 D N` a path, twice the `D N` a path of its rate adds).
        let total = 4000 + second;
        let top = next_round(&so_far(4000, total, 2, sums(total), d1), t);
        let over = (total + top) as f64 - exact;
        assert!(
            over >= 0.0 && over <= 0.021 * top as f64,
            "{top}: {over} over"
        );
        assert!(at(total + top) <= t);
        // A later round is at most a doubling, every round at least the first.
        assert_eq!(next_round(&so_far(4000, 8000, 2, sums(8000), d1), t), 8000);
        let near = exact as u64 - 10;
        assert_eq!(next_round(&so_far(4000, near, 3, sums(near), d1), t), 4000);
        // A wild first estimate (a norm near 0) costs at most 256 first rounds; no measured
        // noise or signal, a doubling.
        let wild = (1.0, 0.5 + 1e-12);
        assert_eq!(next_round(&so_far(4000, 4000, 1, wild, 1.0), t), 256 * 4000);
        assert_eq!(next_round(&so_far(4000, 4000, 1, (0.0, 1.0), 0.0), t), 4000);
        assert_eq!(next_round(&so_far(4000, 6000, 2, (1.0, 0.5), 1.0), t), 6000);
    }

    #[test]
    fn a_top_up_is_sized_for_a_short_rounds_noise_per_path() {
        // The rounds of 2-degree silk (docs/simulate-measurements.md): noise per path
        // `n diff2_n` 2 x 263 for the first round of 4000, 2 x 244 for the long round, 2 x 260
        // for the top-up (a short round's Sobol points gain less). Squared norm 1.
        let t = 0.05;
        let rate = |n: u64| {
            2.0 * if n == 4000 {
                263.0
            } else if n > 50_000 {
                244.0
            } else {
                260.0
            }
        };
        let mut m = MeanNoise::default();
        let mut total = 0;
        let round = |n: u64, m: &mut MeanNoise| {
            let c = rate(n);
            m.add(n, &sums(c / n as f64, 1.0 + c / n as f64 / 2.0))
        };
        let first = round(4000, &mut m);
        total += 4000;
        let second = next_round(&so_far(4000, total, 1, first, first.0), t);
        let mean = round(second, &mut m);
        total += second;
        let e = |(d, g): (f64, f64)| (d / g / 2.0).sqrt();
        assert!(e(mean) > t, "the long round is 80% of the prediction");
        let top = next_round(&so_far(4000, total, 2, mean, first.0), t);
        let after = round(top, &mut m);
        assert!(e(after) <= t, "{top}: {}", e(after));
        // Sized at the mean's rate it would land short, as it did before (0.0502).
        let (d, g) = mean;
        let norm = g - d / 2.0;
        let at_target = 2.0 * t * t * norm / (1.0 - t * t);
        let n = total as f64;
        let naive = top_up(n * n * d, n, n * d, at_target).ceil() as u64;
        assert!(naive < top);
        let mut m2 = MeanNoise::default();
        round(4000, &mut m2);
        round(second, &mut m2);
        assert!(e(round(naive, &mut m2)) > t);
        // The top-up costs the margin's 2% of its paths and the shortfall it no longer has
        // more than the silk run's own 13,058, not a fourth round of 4000.
        assert!((top as f64) < 1.12 * 13_058.0, "{top}");
    }

    #[test]
    fn the_paths_to_a_noise_follow_the_runs_own_figure() {
        // One run of n paths per cell of a table of norm 1 and noise variance 600 / n.
        let e = |n: f64| (1200.0 / (n + 1200.0)).sqrt();
        for (n, t) in [(4000.0, 0.05), (65_536.0, 0.05), (1000.0, 0.3)] {
            let k = paths_factor_to_noise(e(n), t);
            assert!((e(k * n) - t).abs() < 1e-12, "{n} {t}");
            assert!(k > (e(n) / t).powi(2));
        }
    }

    #[test]
    fn the_top_up_root_solves_its_quadratic() {
        for (sum, n, rate, at) in [
            (10.0, 100.0, 0.02, 1e-4),
            (5.0, 10.0, 1.0, 1e-3),
            (1e6, 1e5, 300.0, 1e-6),
        ] {
            let x = top_up(sum, n, rate, at);
            assert!(x > 0.0);
            let lhs = sum + x * rate;
            let rhs = at * (n + x) * (n + x);
            assert!(
                (lhs - rhs).abs() <= 1e-9 * lhs,
                "{sum} {n} {rate} {at}: {lhs} {rhs}"
            );
        }
        assert_eq!(top_up(1.0, 100.0, 1.0, 1.0), 0.0);
    }

    #[test]
    fn a_round_that_would_overrun_the_cap_is_shortened_to_what_fits() {
        // 100 s so far, 0.01 s per path per cell; a round of 10,000 paths per cell is asked
        // for, the first round had 10,000 (so fewer than 2500 are not worth a round).
        let cost = |fixed| RoundCost {
            fixed,
            per_sample: 0.01,
        };
        let cases = [
            // No fixed cost. The round ends at 200 s, within 90% of the 150 s left: as asked.
            (0.0, 250.0, Some(10_000)),
            // 90% of the 105 s left: one planned to the second would pass the cap as often as
            // the rate turns out slower than measured.
            (0.0, 205.0, Some(9450)),
            (0.0, 150.0, Some(4500)),
            // 900 fit: under a quarter of the first round, so the run stops; past the cap
            // nothing fits.
            (0.0, 110.0, None),
            (0.0, 90.0, None),
            // A rate alone runs 2700 under 130 s ...
            (0.0, 130.0, Some(2700)),
            // ... where a fixed 10 s a round leaves 20 s, too few: the run stops.
            (10.0, 130.0, None),
            (10.0, 250.0, Some(10_000)),
            (10.0, 205.0, Some(8550)),
            (10.0, 150.0, Some(3600)),
        ];
        for (fixed, cap, expect) in cases {
            assert_eq!(
                fit_in_time(10_000, cost(fixed), 100.0, cap, 10_000),
                expect,
                "fixed {fixed} s, cap {cap} s"
            );
        }
    }

    #[test]
    fn the_fixed_cost_is_the_largest_measured_and_the_rate_the_rest() {
        let mut f = super::FixedCost::default();
        // Two rounds of 10,000 and 30,000 paths per cell in 52 s and 148 s, 2 s and 8 s of
        // each after their last cell; a clock that runs back gives no negative cost.
        f.add(2.0);
        f.add(8.0);
        f.add(-1e-9);
        let c = f.cost(200.0, 40_000);
        assert_eq!(c.fixed, 8.0);
        assert!((c.per_sample - 190.0 / 40_000.0).abs() < 1e-15);
    }
}
