//! Exit splitting at the interfaces through which leaving is final (`--estimator split`).
//!
//! Most of a binned table's noise is *where* exits land: a path that leaves a rough fiber
//! puts its whole weight into one of the many cells its last lobe covers. Next-event
//! splatting ([`crate::splat`]) integrates that lobe over every cell, at the price of
//! hundreds of density evaluations per exit. Splitting estimates the same lobe with a few
//! independent samples instead.
//!
//! Where a path meets the outer boundary on an edge of the outline's convex hull (so that
//! whatever leaves into the air there is gone for good), the interface is scattered `M`
//! times independently from the same arrival (each copy a whole microsurface walk of
//! [`crate::microsurface`], multiple scattering included; the `M` walks go through their first
//! facet side by side, [`crate::microsurface::walk_many`], so that the processor overlaps their
//! chains of square roots and divisions). Every copy that leaves into the air
//! is binned with weight `w / M`. If `n` of the copies stay in the fiber's system (refracted
//! into the material at entry, reflected back in at an internal hit), the path goes on with
//! probability `n / M`, weight `w` unchanged, along one of them chosen uniformly; otherwise it
//! ends.
//!
//! Unbiased: let `g(x)` be what a path contributes to a cell from its state `x` right after
//! the interface: `g = 1_cell(x)` for an exit into the air, `g = E[rest | x]` for a state that
//! stays. One walk gives `E[w g(X)]`. The split gives `w / M` times the sum of `g` over the
//! leaving copies, plus, with probability `n / M`, `w g` of a staying copy chosen uniformly,
//! whose conditional expectation is `w / M` times the sum of `g` over the staying copies. In
//! all, `w / M` times the sum of `g` over all `M` copies, whose expectation is `E[w g(X)]`.
//! Walks that stay on the microsurface (over its step limit) carry `w / M` each into
//! `microfacet_loss`, as one walk carries `w`.
//!
//! Why the path goes on with probability `n / M` rather than always with weight `w n / M`: a
//! path then goes on exactly as often as a binned one, so splitting adds `M - 1` walks per
//! final interface and nothing else. Continuing always (tried) makes paths bounce inside
//! many more times with small weights: at a dyed cotton's internal hits only a few percent of
//! the copies reflect, and measured on cotton at 2 degrees (M = 4) that cost 1.5x the time for
//! a 10% smaller variance. Taking Fresnel's choice of the first facet in expectation instead
//! of splitting (tried as well) removed less noise than one extra walk: what remains after
//! binning is the exit direction, not the choice of lobe.
//!
//! A smooth interface is split exactly (`M` plays no part): the direction into the air is
//! binned with `w` times its Fresnel probability (reflection at entry, refraction out of the
//! material), and the path goes on with the other probability, as above.
//!
//! Kept: `split_half_nrmse`'s honesty (a path's copies all go to its own half, so the halves
//! stay independent) and determinism (the copies draw from the path's own stream). Concave
//! edges, lumens, wool's scales and single-scattering microfacets are scattered once, as by
//! binning: leaving there is not final, or the interface is not a walk.

use crate::interface::{fresnel_dielectric, reflect, refract, tangent_frame};
use crate::microsurface;
use crate::transport::{ExitSink, Optics, Walked};
use glam::DVec3;

/// A path where it meets an interface through which leaving into the air is final.
#[derive(Clone, Copy)]
pub(crate) struct Arrival {
    /// Its direction.
    pub d: DVec3,
    /// The macro normal, facing `d`.
    pub n: DVec3,
    /// Relative index, incident over transmitted.
    pub eta_rel: f64,
    /// It arrives from the material.
    pub inside: bool,
    /// Its length inside the absorbing material so far, um.
    pub length: f64,
}

/// Scatters a path at an interface through which leaving into the air is final, split into
/// `m` walks (see the module doc). Copies into the air go to `sink.exit`; a path that goes on
/// keeps its `weight`.
pub(crate) fn split_scatter(
    at: &Arrival,
    m: u32,
    optics: &Optics,
    u: &mut impl FnMut() -> f64,
    weight: &[f64; 3],
    mf_loss: &mut [f64; 3],
    sink: &mut impl ExitSink,
) -> Walked {
    if optics.alpha == 0.0 {
        return split_smooth(at, u, weight, sink);
    }
    let (d, n) = (at.d, at.n);
    let (t1, t2) = tangent_frame(n);
    let wi_l = DVec3::new(-d.dot(t1), -d.dot(t2), -d.dot(n));
    // The walk's upper side is the one the path arrives from: the air's when it enters.
    let air_upper = !at.inside;
    let share = weight.map(|w| w / m as f64);
    let mut staying = 0u32;
    let mut chosen = DVec3::ZERO;
    let mut chosen_upper = false;
    let mut walks = [None; microsurface::MAX_WALKS];
    let walks = &mut walks[..m as usize];
    microsurface::walk_many(wi_l, optics.alpha, 1.0 / at.eta_rel, &mut *u, walks);
    for walked in walks.iter() {
        let &Some((w, upper)) = walked else {
            for c in 0..3 {
                mf_loss[c] += share[c];
            }
            continue;
        };
        if upper == air_upper {
            sink.exit(w.x * t1 + w.y * t2 + w.z * n, &share, at.length);
        } else {
            // Reservoir sampling: each staying copy is kept with probability 1 / staying.
            staying += 1;
            if u() * staying as f64 <= 1.0 {
                chosen = w;
                chosen_upper = upper;
            }
        }
    }
    // The path goes on with the probability that one walk stays, its weight unchanged.
    if staying == 0 || u() * m as f64 >= staying as f64 {
        return Walked::Splatted;
    }
    Walked::On(Some((
        chosen.x * t1 + chosen.y * t2 + chosen.z * n,
        !chosen_upper,
    )))
}

/// Fresnel's expectation at a smooth interface: the part into the air is binned, the rest
/// goes on (the module doc).
fn split_smooth(
    at: &Arrival,
    u: &mut impl FnMut() -> f64,
    weight: &[f64; 3],
    sink: &mut impl ExitSink,
) -> Walked {
    let Arrival {
        d,
        n,
        eta_rel,
        inside,
        length,
    } = *at;
    let cos_i = (-d.dot(n)).clamp(0.0, 1.0);
    // fresnel_dielectric takes the index of the far side over the near side.
    let f = fresnel_dielectric(cos_i, 1.0 / eta_rel);
    let (leaving, staying, p_stay) = match (inside, refract(d, n, eta_rel)) {
        // Total internal reflection: nothing leaves.
        (true, None) => return Walked::On(Some((reflect(d, n), false))),
        (true, Some(t)) => (t, (reflect(d, n), false), f),
        (false, t) => (reflect(d, n), (t.unwrap_or(d), true), 1.0 - f),
    };
    let p_leave = 1.0 - p_stay;
    if p_leave > 0.0 {
        sink.exit(leaving, &weight.map(|w| w * p_leave), length);
    }
    if u() >= p_stay {
        return Walked::Splatted;
    }
    Walked::On(Some(staying))
}
