//! The goniometer on every preset: white furnace (smooth, rough, with internal scattering),
//! Beer-Lambert absorption against the exact smooth cylinder, Russian roulette unbiased.

use filum_core::{check, Grid, Source};
use filum_simulate::cross_section::CrossSection;
use filum_simulate::fiber::presets;
use filum_simulate::goniometer::simulate;
use filum_simulate::interface::fresnel_dielectric;
use filum_simulate::transport::{Medium, Optics, Roulette};

fn source(name: &str) -> Source {
    Source {
        kind: "simulated".into(),
        model: name.into(),
        params: serde_json::Value::Null,
    }
}

/// No absorption anywhere: every incoming cell's albedo plus the counted losses is 1.
#[test]
fn white_furnace_for_every_preset_smooth_rough_and_scattering() {
    let grid = Grid::from_res_deg(30.0).unwrap();
    for fiber in presets() {
        let (cs, base) = fiber.build(0.0).unwrap();
        let base = Optics {
            sigma_a: [0.0; 3],
            ..base
        };
        for (variant, optics) in [
            (
                "smooth",
                Optics {
                    alpha: 0.0,
                    medium: None,
                    ..base
                },
            ),
            ("as described", base),
            (
                "rough, scattering",
                Optics {
                    alpha: base.alpha.max(0.1),
                    medium: Some(Medium {
                        sigma_s: 0.2,
                        g: 0.5,
                    }),
                    ..base
                },
            ),
        ] {
            let (t, r) =
                simulate(&cs, &optics, grid, 1500, 11, source(&fiber.name), &|_| {}).unwrap();
            let a = check::albedo_mean_per_cell(&t);
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            let total = mean + r.microfacet_loss + r.energy_lost + r.missed;
            // Without absorption a weight never changes (roulette never fires on weights near
            // 1): the sum is exact up to f32 rounding.
            assert!(
                (total - 1.0).abs() < 1e-5,
                "{} {variant}: albedo {mean} + {r:?} = {total}",
                fiber.name
            );
            // Rough interfaces walk the microsurface and wool's scales are walked explicitly:
            // nothing is masked away, every cell keeps its energy.
            let worst = a.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(
                worst > 0.99 && a.iter().all(|v| *v < 1.0 + 1e-5),
                "{} {variant}: albedo per cell in [{worst}, ..]",
                fiber.name
            );
            assert!(r.microfacet_loss < 1e-3, "{} {variant}: {r:?}", fiber.name);
            assert!(r.energy_lost < 1e-3, "{} {variant}: {r:?}", fiber.name);
            eprintln!(
                "{:22} {variant:18} albedo {mean:.4} microfacet_loss {:.4} lost {:.1e} {:.2} Mpaths/s",
                fiber.name,
                r.microfacet_loss,
                r.energy_lost,
                r.paths_per_s / 1e6
            );
        }
    }
}

/// The exact albedo of a smooth cylinder of radius `r` at incidence `t_i`: per offset,
/// `F + (1 - F)^2 T / (1 - F T)` (R plus every internal bounce, Fresnel `F` the same inside
/// by symmetry, `T` the Beer-Lambert transmittance of one chord), averaged over the offset.
fn exact_albedo(t_i: f64, eta: f64, sigma: f64, r: f64) -> f64 {
    let n = 4000;
    let (st, ct) = (t_i.sin(), t_i.cos());
    let eta_p = (eta * eta - ct * ct).sqrt() / st;
    let sin_t = (1.0 - ct * ct / (eta * eta)).sqrt();
    (0..n)
        .map(|k| {
            let x = -1.0 + (2.0 * k as f64 + 1.0) / n as f64;
            let f = fresnel_dielectric(st * x.asin().cos(), eta);
            let t = (-sigma * 2.0 * r * (x / eta_p).asin().cos() / sin_t).exp();
            f + (1.0 - f) * (1.0 - f) * t / (1.0 - f * t)
        })
        .sum::<f64>()
        / n as f64
}

/// Doubling sigma_a in a smooth round fiber changes its albedo (and so its TT and higher lobes)
/// as Beer-Lambert predicts, row by row; with each roulette rule (all unbiased) and without.
#[test]
fn absorption_doubling_matches_beer_lambert_on_the_table() {
    let grid = Grid::from_res_deg(15.0).unwrap();
    let cs = CrossSection::circle(15.0).unwrap();
    let sigma = 0.03;
    for roulette in [Roulette::Dimmed, Roulette::Faint, Roulette::Off] {
        let optics = Optics {
            roulette,
            ..Optics::smooth(1.6, [sigma, 2.0 * sigma, 4.0 * sigma])
        };
        let (t, _) = simulate(&cs, &optics, grid, 3000, 2, source("round"), &|_| {}).unwrap();
        let albedo = t.albedo_per_cell();
        for ti in 2..grid.n_theta - 2 {
            let (a, b) = grid.theta_bounds(ti);
            for c in 0..3 {
                let s = optics.sigma_a[c];
                // The cell average over t_i, weighted by solid angle (8-point midpoint rule).
                let (mut num, mut den) = (0.0, 0.0);
                for q in 0..8 {
                    let t_i = a + (b - a) * (q as f64 + 0.5) / 8.0;
                    num += exact_albedo(t_i, 1.6, s, 7.5) * t_i.sin();
                    den += t_i.sin();
                }
                let exact = num / den;
                let got = (0..grid.n_phi)
                    .map(|pi| albedo[3 * (ti * grid.n_phi + pi) + c])
                    .sum::<f64>()
                    / grid.n_phi as f64;
                // Noise: 3000 x 24 paths per row, per-path spread below 0.5: about 2e-3.
                assert!(
                    (got - exact).abs() < 8e-3,
                    "roulette {roulette:?}, row {ti}, sigma {s}: albedo {got} vs exact {exact}"
                );
            }
        }
    }
}

/// The default rule ends the long, dimmed paths of a dyed cotton (the faint rule almost none),
/// and its table is the one traced without roulette, within the noise: unbiased.
#[test]
fn the_dimmed_roulette_ends_dyed_paths_without_bias() {
    use filum_simulate::transport::{trace, PathEnd};
    use rand::{RngExt, SeedableRng};
    let fiber = presets().into_iter().find(|f| f.name == "cotton").unwrap();
    let (cs, dyed) = fiber.build(2.0).unwrap();
    assert_eq!(dyed.roulette, Roulette::Dimmed, "the default");
    let ended = |roulette| {
        let o = Optics { roulette, ..dyed };
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let n = 20_000;
        let mut count = 0;
        for _ in 0..n {
            let z: f64 = rng.random::<f64>() * 1.8 - 0.9;
            let p: f64 = rng.random::<f64>() * std::f64::consts::TAU;
            let s = (1.0 - z * z).sqrt();
            let wi = glam::DVec3::new(s * p.cos(), s * p.sin(), z);
            let h = (rng.random::<f64>() * 2.0 - 1.0) * 4.0;
            count += matches!(trace(&cs, &o, wi, h, || rng.random()).0, PathEnd::Absorbed) as u32;
        }
        count as f64 / n as f64
    };
    let (dimmed, faint) = (ended(Roulette::Dimmed), ended(Roulette::Faint));
    assert!(
        dimmed > 0.1 && faint < 0.02,
        "ended: dimmed {dimmed}, faint {faint}"
    );
    let grid = Grid::from_res_deg(30.0).unwrap();
    let run = |roulette, seed| {
        let o = Optics { roulette, ..dyed };
        simulate(&cs, &o, grid, 4000, seed, source("cotton"), &|_| {}).unwrap()
    };
    let ((a, ra), (b, rb)) = (run(Roulette::Dimmed, 1), run(Roulette::Off, 2));
    let d = filum_core::compare::table_nrmse(&b, &a).unwrap();
    // Each table's own noise is its split-half figure over sqrt(2).
    let noise = ((ra.split_half_nrmse.powi(2) + rb.split_half_nrmse.powi(2)) / 2.0).sqrt();
    eprintln!("ended: dimmed {dimmed}, faint {faint}; tables differ by {d:.4}, noise {noise:.4}");
    assert!(
        d <= 1.5 * noise,
        "dimmed against none: {d} with noise {noise}"
    );
    // It keeps no path past the one that loses its energy: the books close within the noise.
    let albedo = |t: &filum_core::Table| {
        let a = check::albedo_mean_per_cell(t);
        a.iter().sum::<f64>() / a.len() as f64
    };
    assert!(
        (albedo(&a) - albedo(&b)).abs() < 2e-3,
        "albedo {} vs {}",
        albedo(&a),
        albedo(&b)
    );
}
