//! The virtual goniometer: Monte Carlo tabulation of a fiber into a filum table.
//!
//! For each incoming cell, `samples` paths: `wi` uniform in the cell's solid angle, the offset
//! uniform across the width the cross-section shows along `wi`'s azimuth (so each path carries
//! an equal share of the intercepted power), traced by [`crate::transport::trace`]; each exit
//! adds `weight / (samples * Omega(O))` to its outgoing cell O, which estimates the cell
//! average of f over both cells (CONVENTIONS.md). Each incoming cell's random stream depends
//! only on (seed, cell), so the table is identical for any thread count. Even and odd paths
//! also fill two half tables, whose difference gives `split_half_nrmse`, the table's own noise.
//!
//! Still to come (issue 3): scattering media, presets, `filum simulate`, shards.

use crate::cross_section::CrossSection;
use crate::transport::{trace, Optics, PathEnd};
use filum_core::{Error, Grid, Result, Source, Table, TableMeta};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;

/// Figures of one simulation.
#[derive(Debug, Clone, Serialize)]
pub struct SimulationReport {
    /// Paths traced.
    pub paths: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Paths per second (all threads).
    pub paths_per_s: f64,
    /// Fraction of the intercepted energy still inside at the event limit (mean of channels).
    pub energy_lost: f64,
    /// Fraction of paths that missed the outline (numerical grazing only).
    pub missed: f64,
    /// Fraction of the intercepted energy removed by single-scattering microfacets (their
    /// shadowing-masking and wrong-side directions; 0 for smooth fibers), mean of channels.
    pub microfacet_loss: f64,
    /// nrmse between the tables of the even and the odd paths, divided by sqrt(2).
    pub split_half_nrmse: f64,
}

/// Tabulates a smooth fiber on `grid` with `samples` paths per incoming cell.
pub fn simulate(
    cs: &CrossSection,
    optics: &Optics,
    grid: Grid,
    samples: u64,
    seed: u64,
    source: Source,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(Table, SimulationReport)> {
    if samples < 2 {
        return Err(Error::input(format!(
            "--samples {samples}: need at least 2 paths per incoming cell"
        )));
    }
    if optics.eta.is_nan()
        || optics.eta <= 1.0
        || optics.sigma_a.iter().any(|s| !(s.is_finite() && *s >= 0.0))
    {
        return Err(Error::input("eta must be > 1 and sigma_a finite and >= 0"));
    }
    let start = std::time::Instant::now();
    let n = grid.cells() * 3;
    let d_ref = cs.reference_diameter();
    // Per incoming cell: the full slice, and (even - odd) and full squared sums for the noise.
    let per: Vec<(Vec<f32>, f64, f64, f64, f64, f64)> = (0..grid.cells())
        .into_par_iter()
        .map(|k| {
            let (ti, pi) = (k / grid.n_phi, k % grid.n_phi);
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(
                seed ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let mut even = vec![0.0f64; n];
            let mut odd = vec![0.0f64; n];
            let (mut lost, mut missed, mut mf) = (0.0, 0u64, 0.0);
            for s in 0..samples {
                let wi = grid.point_in_cell(ti, pi, [rng.random(), rng.random()]);
                let v = wi.to_vec();
                // The offset spans the outline's extent across the beam's 2D direction.
                let (lo, hi) = extent(cs, -v.x, -v.y);
                let h = lo + (hi - lo) * rng.random::<f64>();
                let (end, loss) = trace(cs, optics, v, h, || rng.random());
                mf += (loss[0] + loss[1] + loss[2]) / 3.0;
                match end {
                    PathEnd::Exit { wo, weight, .. } => {
                        let (to, po) = grid.cell_of(filum_core::Dir::from_vec(wo));
                        let o = (to * grid.n_phi + po) * 3;
                        let buf = if s % 2 == 0 { &mut even } else { &mut odd };
                        for c in 0..3 {
                            buf[o + c] += weight[c];
                        }
                    }
                    PathEnd::Lost { weight } => lost += (weight[0] + weight[1] + weight[2]) / 3.0,
                    PathEnd::Missed => missed += 1,
                    PathEnd::MicrofacetLost { .. } => {}
                }
            }
            let (ne, no) = (samples.div_ceil(2) as f64, (samples / 2) as f64);
            let mut slice = vec![0.0f32; n];
            let (mut diff2, mut full2) = (0.0, 0.0);
            for o in 0..n {
                let omega = grid.cell_solid_angle(o / 3 / grid.n_phi);
                let full = (even[o] + odd[o]) / (samples as f64 * omega);
                let d = even[o] / (ne * omega) - odd[o] / (no * omega);
                slice[o] = full as f32;
                diff2 += d * d * omega;
                full2 += full * full * omega;
            }
            progress(1);
            let w = grid.cell_solid_angle(ti);
            (
                slice,
                diff2 * w,
                full2 * w,
                lost / samples as f64,
                missed as f64 / samples as f64,
                mf / samples as f64,
            )
        })
        .collect();
    let (mut diff2, mut full2, mut lost, mut missed, mut mf) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut values = Vec::with_capacity(grid.cells() * n);
    for (slice, d, f, l, m, q) in per {
        mf += q;
        values.extend_from_slice(&slice);
        diff2 += d;
        full2 += f;
        lost += l;
        missed += m;
    }
    let cells = grid.cells() as f64;
    let mut meta = TableMeta::rgb(grid, source);
    meta.samples_per_cell = Some(samples);
    meta.seed = Some(seed);
    meta.projected_width = Some(
        (0..grid.n_phi)
            .map(|j| {
                let (a, b) = grid.phi_bounds(j);
                (0..16)
                    .map(|q| {
                        cs.outer
                            .projected_width(a + (b - a) * (q as f64 + 0.5) / 16.0)
                    })
                    .sum::<f64>()
                    / 16.0
                    / d_ref
            })
            .collect(),
    );
    let table = Table::new(meta, values)?;
    let seconds = start.elapsed().as_secs_f64();
    let paths = samples * grid.cells() as u64;
    // Each half has half the paths: its noise variance is twice the full table's.
    let split = if full2 > 0.0 {
        (diff2 / full2).sqrt() / 2.0
    } else {
        0.0
    };
    Ok((
        table,
        SimulationReport {
            paths,
            seconds,
            paths_per_s: paths as f64 / seconds.max(1e-9),
            energy_lost: lost / cells,
            missed: missed / cells,
            microfacet_loss: mf / cells,
            split_half_nrmse: split,
        },
    ))
}

/// The outline's extent `[lo, hi]` across a 2D beam direction `(dx, dy)`, measured along the
/// perpendicular `(-dy, dx) / |d|` that [`trace`] uses for the offset.
fn extent(cs: &CrossSection, dx: f64, dy: f64) -> (f64, f64) {
    let s = (dx * dx + dy * dy).sqrt().max(1e-300);
    let perp = [-dy / s, dx / s];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &cs.outer.points {
        let v = p[0] * perp[0] + p[1] * perp[1];
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cross_section::shapes;
    use filum_core::check;

    fn source() -> Source {
        Source {
            kind: "simulated".into(),
            model: "test".into(),
            params: serde_json::Value::Null,
        }
    }

    fn optics(sigma: f64) -> Optics {
        Optics {
            eta: 1.55,
            alpha: 0.0,
            sigma_a: [0.0, sigma, 2.0 * sigma],
            max_events: 64,
        }
    }

    #[test]
    fn white_furnace_for_smooth_shapes() {
        let grid = Grid::from_res_deg(30.0).unwrap();
        for (name, o) in [
            ("circle", shapes::circle(20.0, 128)),
            ("kidney", shapes::kidney(24.0, 14.0, 0.3, 128)),
            ("trilobal", shapes::trilobal(12.0, 0.3, 128)),
        ] {
            let cs = CrossSection::new(o, vec![]).unwrap();
            let (t, r) = simulate(&cs, &optics(0.0), grid, 2000, 5, source(), &|_| {}).unwrap();
            let albedo = t.albedo_per_cell();
            for k in 0..grid.cells() {
                let a = albedo[3 * k];
                // Every path leaves or is counted as lost: albedo + lost = 1 up to the misses.
                assert!(
                    (1.0 - 0.02..=1.0 + 1e-6).contains(&a),
                    "{name}, cell {k}: albedo {a}"
                );
            }
            assert!(r.energy_lost < 0.01 && r.missed < 1e-3, "{name}: {r:?}");
        }
    }

    #[test]
    fn rough_furnace_accounts_for_every_joule() {
        let grid = Grid::from_res_deg(30.0).unwrap();
        let cs = CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![]).unwrap();
        for alpha in [0.05, 0.2] {
            let o = Optics {
                alpha,
                ..optics(0.0)
            };
            let (t, r) = simulate(&cs, &o, grid, 2000, 3, source(), &|_| {}).unwrap();
            let a = check::albedo_mean_per_cell(&t);
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            let total = mean + r.microfacet_loss + r.energy_lost + r.missed;
            // Exact up to the f32 rounding of the stored table.
            assert!(
                (total - 1.0).abs() < 1e-6,
                "alpha {alpha}: albedo {mean} + losses {r:?} = {total}"
            );
            assert!(
                r.microfacet_loss > 0.0 && r.microfacet_loss < 0.4,
                "alpha {alpha}: {r:?}"
            );
            eprintln!(
                "alpha {alpha}: albedo {mean:.4}, microfacet_loss {:.4}, lost {:.1e}",
                r.microfacet_loss, r.energy_lost
            );
        }
    }

    #[test]
    fn symmetries_within_noise_and_thread_independence() {
        let grid = Grid::from_res_deg(20.0).unwrap();
        let cs = CrossSection::new(shapes::ellipse(24.0, 16.0, 128), vec![]).unwrap();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| simulate(&cs, &optics(0.02), grid, 4000, 9, source(), &|_| {}).unwrap())
        };
        let (t1, r1) = run(1);
        let (t2, _) = run(2);
        assert_eq!(
            t1.values(),
            t2.values(),
            "tables differ between 1 and 2 threads"
        );
        let noise = r1.split_half_nrmse;
        let (m, rec) = (check::mirror_nrmse(&t1), check::reciprocity_nrmse(&t1));
        eprintln!("split_half {noise:.4}, mirror {m:.4}, reciprocity {rec:.4}");
        // The table's own noise is that of one table; a comparison of two noisy tables carries
        // about sqrt(2) of it; allow a margin for binning.
        assert!(m < 3.0 * noise, "mirror_nrmse {m} vs noise {noise}");
        assert!(
            rec < 3.0 * noise,
            "reciprocity_nrmse {rec} vs noise {noise}"
        );
    }
}
