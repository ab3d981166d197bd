//! Equal-quality comparison of sampling strategies (the paper's Figure 1): a converged
//! reference, then each strategy rendered until its relMSE against the reference reaches a
//! target (or a time cap), and the ratios of the times at equal quality. The strategies
//! take turns, a pass each, so that a change in the machine's load weighs on all of them
//! alike; each one's time is the sum of its own passes.
//!
//! Each representation is compared with its *own* reference: the table's strategies
//! (uniform, the table's importance sampling) with a long render of the table, the mixture's
//! with a long render of the mixture. The time to a target then measures sampling efficiency
//! alone, which is what the speed-ups mean; how far the mixture's image is from the table's
//! (its approximation error, which no number of samples removes) is reported on its own as
//! `model_rel_mse`. A reference's own noise is estimated from its per-pixel variance
//! (`reference_rel_mse`); a target far below it cannot be measured, and is refused.

use crate::film::{rel_mse, rel_weight, Film};
use crate::integrator::{Settings, Strategy};
use crate::render::{render_until, Progressive, RenderOptions};
use crate::scene::Scene;
use filum_core::{Error, Result};
use glam::DVec3;
use serde::Serialize;
use std::sync::atomic::AtomicBool;

/// Settings of a comparison.
#[derive(Debug, Clone, Copy)]
pub struct CompareOptions {
    /// relMSE each strategy must reach.
    pub target_rel_mse: f64,
    /// Time cap per strategy, seconds.
    pub max_seconds: f64,
    /// Time for each reference, seconds.
    pub reference_seconds: f64,
    /// Light sampling with MIS for every strategy.
    pub mis: bool,
    /// Seed (references use other seeds than the strategies, so their noise is independent).
    pub seed: u64,
}

impl CompareOptions {
    /// Refuses a target or a time that is not positive.
    pub fn check(&self) -> Result<()> {
        if !(self.target_rel_mse.is_finite() && self.target_rel_mse > 0.0) {
            return Err(Error::input(format!(
                "target_rel_mse = {}: must be > 0",
                self.target_rel_mse
            )));
        }
        for (name, v) in [
            ("max_seconds", self.max_seconds),
            ("reference_seconds", self.reference_seconds),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(format!(
                    "{name} = {v}: must be a positive time"
                )));
            }
        }
        Ok(())
    }
}

/// One strategy's result.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct StrategyResult {
    /// `uniform`, `table` or `gmm`.
    pub name: String,
    /// Seconds until the target (or the cap).
    pub seconds: f64,
    /// Samples per pixel then.
    pub spp: u32,
    /// relMSE against its reference then.
    pub rel_mse: f64,
    /// Whether the target was reached within the cap (if not, `seconds` is a lower bound).
    pub reached: bool,
    /// Bytes of the BCSDF it renders with.
    pub bcsdf_bytes: usize,
    /// Wall-clock nanoseconds per scattering path (all threads together).
    pub ns_per_path: f64,
    /// Wall-clock nanoseconds per scattering event (a path's rays included), all threads
    /// together.
    pub ns_per_bounce: f64,
    /// Mean scattering events per path.
    pub bounces_per_path: f64,
}

/// A reference image's figures.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ReferenceResult {
    /// What it renders (`table` or `gmm`).
    pub name: String,
    /// Seconds.
    pub seconds: f64,
    /// Samples per pixel.
    pub spp: u32,
    /// Its own relMSE, estimated from its per-pixel variance.
    pub reference_rel_mse: f64,
}

/// A time ratio at equal relMSE.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize)]
pub struct Speedup {
    /// `seconds(other) / seconds(gmm)`.
    pub value: f64,
    /// True when the other strategy did not reach the target: the ratio is a lower bound.
    pub lower_bound: bool,
}

/// The whole comparison.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Comparison {
    /// The target relMSE.
    pub target_rel_mse: f64,
    /// Time cap per strategy.
    pub max_seconds: f64,
    /// The references (table, then model).
    pub references: Vec<ReferenceResult>,
    /// relMSE of the mixture's reference against the table's: the model's own error.
    pub model_rel_mse: f64,
    /// The strategies: uniform, table, gmm (rendered in turns, a pass each).
    pub strategies: Vec<StrategyResult>,
    /// Uniform sampling's time over the mixture's (null if the mixture missed the target).
    pub speedup_gmm_vs_uniform: Option<Speedup>,
    /// The table's importance sampling's time over the mixture's.
    pub speedup_gmm_vs_table: Option<Speedup>,
}

/// The images of a comparison, for its figure.
pub struct CompareImages {
    /// The table's reference.
    pub reference: Film,
    /// Each strategy's final image, in [`Comparison::strategies`] order.
    pub strategies: Vec<Film>,
    /// Each strategy's reference (index into `[table, model]` references).
    pub reference_of: Vec<usize>,
    /// The model's reference.
    pub model_reference: Film,
}

/// relMSE that a reference's own noise contributes: mean of `Var[mean] / (r^2 + 1e-2)`.
pub fn own_rel_mse(f: &Film) -> f64 {
    let (m, v) = (f.mean(), f.variance_of_mean());
    let mut s = 0.0;
    for (a, b) in m.iter().zip(&v) {
        for c in 0..3 {
            s += b[c] * rel_weight(a[c]);
        }
    }
    s / (3 * m.len().max(1)) as f64
}

/// The most samples per pixel the next pass of a strategy may take, from its relMSE `e`
/// after `spp` samples: an unbiased image's error falls as `1 / spp`, so about
/// `spp (e / target - 1)` more reach the target; the pass takes half of that (at least one),
/// so that the time to the target is measured within about a pass of one sample rather than
/// the schedule's 16.
fn next_pass(spp: u32, e: f64, target: f64) -> u32 {
    let more = spp as f64 * (e / target - 1.0);
    if more.is_finite() {
        (more / 2.0).clamp(1.0, u32::MAX as f64) as u32
    } else {
        u32::MAX
    }
}

fn settings(strategy: Strategy, mis: bool) -> Settings {
    Settings {
        strategy,
        mis,
        max_depth: 32,
    }
}

/// A strategy being rendered: its name, which reference it is measured against, its
/// BCSDF's bytes, its render, its last relMSE, and whether it has stopped.
struct Run<'a> {
    name: &'static str,
    r: usize,
    bytes: usize,
    render: Progressive<'a>,
    last: f64,
    ended: bool,
}

/// Runs the comparison: `table` and `model` are the same scene built with the table and with
/// its mixture; `progress(what)` is told each stage as it starts.
pub fn compare(
    table: &Scene,
    model: &Scene,
    table_bytes: usize,
    model_bytes: usize,
    opts: &CompareOptions,
    stop: &AtomicBool,
    progress: &dyn Fn(&str),
) -> Result<(Comparison, CompareImages)> {
    opts.check()?;
    let seed_ref = opts.seed.wrapping_add(0x5eed_0000_0000);
    let reference = |scene, name: &str, seed| {
        progress(&format!("reference ({name})"));
        render_reference(scene, name, seed, opts, stop)
    };
    let (ref_t, rr_t) = reference(table, "table", seed_ref)?;
    let (ref_m, rr_m) = reference(model, "gmm", seed_ref.wrapping_add(1))?;
    let floor = rr_t.reference_rel_mse.max(rr_m.reference_rel_mse);
    if opts.target_rel_mse < 2.0 * floor {
        return Err(Error::input(format!(
            "target_rel_mse = {}: the references' own noise is {floor:.2e}; ask for at least {:.2e} or render the references longer",
            opts.target_rel_mse,
            2.0 * floor
        )));
    }
    let model_rel_mse = rel_mse(&ref_m.mean(), &ref_t.mean());
    let runs: [(&str, &Scene, Strategy, usize, usize); 3] = [
        ("uniform", table, Strategy::Uniform, 0, table_bytes),
        ("table", table, Strategy::Bcsdf, 0, table_bytes),
        ("gmm", model, Strategy::Bcsdf, 1, model_bytes),
    ];
    let refs: [Vec<DVec3>; 2] = [ref_t.mean(), ref_m.mean()];
    // Turns of a pass each (module doc): shared machines drift by 2x over minutes.
    let mut live = Vec::new();
    for (name, scene, strategy, r, bytes) in runs {
        let o = RenderOptions {
            settings: settings(strategy, opts.mis),
            spp: None,
            seconds: Some(opts.max_seconds),
            seed: opts.seed,
        };
        live.push(Run {
            name,
            r,
            bytes,
            render: Progressive::new(scene, o)?,
            last: f64::INFINITY,
            ended: false,
        });
    }
    progress("uniform, table and gmm, a pass each in turn");
    take_turns(&mut live, &refs, opts.target_rel_mse, stop);
    let mut results = Vec::new();
    let mut films = Vec::new();
    let mut reference_of = Vec::new();
    for l in live {
        let (film, rep) = l.render.finish();
        let paths = (film.width * film.height) as f64 * rep.spp as f64;
        results.push(StrategyResult {
            name: l.name.into(),
            seconds: rep.seconds,
            spp: rep.spp,
            rel_mse: l.last,
            reached: l.last <= opts.target_rel_mse,
            bcsdf_bytes: l.bytes,
            ns_per_path: rep.seconds * 1e9 / paths.max(1.0),
            ns_per_bounce: rep.ns_per_bounce,
            bounces_per_path: rep.bounces as f64 / paths.max(1.0),
        });
        films.push(film);
        reference_of.push(l.r);
    }
    let gmm = &results[2];
    let ratio = |k: usize| {
        gmm.reached.then(|| Speedup {
            value: results[k].seconds / gmm.seconds.max(1e-9),
            lower_bound: !results[k].reached,
        })
    };
    let cmp = Comparison {
        target_rel_mse: opts.target_rel_mse,
        max_seconds: opts.max_seconds,
        references: vec![rr_t, rr_m],
        model_rel_mse,
        speedup_gmm_vs_uniform: ratio(0),
        speedup_gmm_vs_table: ratio(1),
        strategies: results,
    };
    Ok((
        cmp,
        CompareImages {
            reference: ref_t,
            strategies: films,
            reference_of,
            model_reference: ref_m,
        },
    ))
}

/// Renders a reference of `scene`: BCSDF sampling with MIS for `opts.reference_seconds`.
fn render_reference(
    scene: &Scene,
    name: &str,
    seed: u64,
    opts: &CompareOptions,
    stop: &AtomicBool,
) -> Result<(Film, ReferenceResult)> {
    let o = RenderOptions {
        settings: settings(Strategy::Bcsdf, true),
        spp: None,
        seconds: Some(opts.reference_seconds),
        seed,
    };
    let (film, r) = render_until(scene, &o, stop, &mut |_| Some(u32::MAX))?;
    let own = own_rel_mse(&film);
    Ok((
        film,
        ReferenceResult {
            name: name.into(),
            seconds: r.seconds,
            spp: r.spp,
            reference_rel_mse: own,
        },
    ))
}

/// Renders the strategies a pass each in turn until each reaches `target` against its
/// reference (`refs[run.r]`), its time runs out or `stop` is set.
fn take_turns(live: &mut [Run], refs: &[Vec<DVec3>; 2], target: f64, stop: &AtomicBool) {
    while live.iter().any(|l| !l.ended) {
        for l in live.iter_mut().filter(|l| !l.ended) {
            if !l.render.pass(stop) {
                l.ended = true;
                continue;
            }
            l.last = rel_mse(&l.render.film().mean(), &refs[l.r]);
            if l.last > target {
                let f = l.render.film();
                l.render.cap_next_pass(next_pass(f.spp, l.last, target));
            } else {
                l.ended = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::next_pass;

    #[test]
    fn passes_shrink_as_the_error_nears_its_target() {
        // Twice the target after 32 spp: 32 more expected, a pass of half of them.
        assert_eq!(next_pass(32, 0.04, 0.02), 16);
        // Just above it: one sample at a time.
        assert_eq!(next_pass(60, 0.0201, 0.02), 1);
        // An error that says nothing (infinite) leaves the schedule alone.
        assert_eq!(next_pass(4, f64::INFINITY, 0.02), u32::MAX);
        // Simulated 1/spp decay from 16 spp at twice the target: stops within 2 spp of the
        // 32 spp where the error crosses it.
        let (mut spp, e) = (16u32, |n: u32| 0.04 * 16.0 / n as f64);
        while e(spp) > 0.02 {
            spp += next_pass(spp, e(spp), 0.02).min(16);
        }
        assert!((32..=34).contains(&spp), "{spp}");
    }
}
