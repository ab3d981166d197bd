//! Physics of the tabulated Chiang fiber: white furnace in both senses, symmetries, absorption.

use filum_core::check::{self, CheckReport};
use filum_simulate::{ChiangFiber, ChiangParams};

fn table(p: ChiangParams, res: f64) -> filum_core::Table {
    let fiber = ChiangFiber::new(p).unwrap();
    fiber.table(res).unwrap()
}

fn print_rows(name: &str, r: &CheckReport) {
    eprintln!("{name}: albedo {:?}", r.albedo);
    for (i, t) in r.theta_deg.iter().enumerate() {
        eprintln!(
            "  theta {t:6.1}: albedo {:.4}  furnace {:.4}",
            r.albedo_by_theta_i[i], r.furnace_by_theta_o[i]
        );
    }
    eprintln!(
        "  reciprocity_nrmse {:.4}, mirror_nrmse {:.2e}",
        r.reciprocity_nrmse, r.mirror_nrmse
    );
}

#[test]
fn white_furnace_both_senses() {
    for &(bm, bn) in &[(0.3, 0.3), (0.2, 0.6), (0.5, 0.3)] {
        let t = table(
            ChiangParams {
                beta_m: bm,
                beta_n: bn,
                ..Default::default()
            },
            10.0,
        );
        let r = check::check(&t);
        print_rows(&format!("beta_m {bm} beta_n {bn}"), &r);
        for (i, &th) in r.theta_deg.iter().enumerate() {
            if (30.0..=150.0).contains(&th) {
                let (a, f) = (r.albedo_by_theta_i[i], r.furnace_by_theta_o[i]);
                assert!(
                    (a - 1.0).abs() < 0.05,
                    "beta_m {bm} beta_n {bn} theta {th}: albedo {a}"
                );
                assert!(
                    (f - 1.0).abs() < 0.05,
                    "beta_m {bm} beta_n {bn} theta {th}: furnace {f}"
                );
            }
        }
        assert_eq!(r.nan_cells + r.negative_cells, 0);
    }
}

#[test]
fn symmetries_of_the_analytic_fiber() {
    // Untilted: exact z-mirror symmetry; circular: depends on p_o - p_i only.
    let t = table(
        ChiangParams {
            sigma_a: [0.3, 0.5, 0.9],
            ..Default::default()
        },
        15.0,
    );
    let g = t.grid();
    assert_eq!(check::mirror_nrmse(&t), 0.0);
    let mut worst = 0.0f32;
    for ti in 0..g.n_theta {
        for to in 0..g.n_theta {
            for (pi, po) in [(0, 5), (3, 1), (7, 7)] {
                for s in [1, 6, 13] {
                    for c in 0..3 {
                        let a = t.get(ti, pi, to, po, c);
                        let b = t.get(ti, (pi + s) % g.n_phi, to, (po + s) % g.n_phi, c);
                        worst = worst.max((a - b).abs() / a.abs().max(1e-6));
                    }
                }
            }
        }
    }
    assert!(worst < 1e-6, "azimuthal shift changes the table by {worst}");
    // Tilted scales break the mirror symmetry on purpose.
    let tilted = table(
        ChiangParams {
            alpha_deg: 3.0,
            ..Default::default()
        },
        15.0,
    );
    let m = check::mirror_nrmse(&tilted);
    assert!(
        m > 0.05,
        "alpha = 3 degrees should break the z-mirror symmetry: {m}"
    );
    eprintln!("mirror_nrmse alpha 3: {m:.4}");
}

#[test]
fn absorption_darkens_and_colours() {
    // More absorption lowers every channel's albedo, and more in the channel that absorbs more.
    let clear = check::albedo_mean_per_cell(&table(ChiangParams::default(), 10.0));
    let one = table(
        ChiangParams {
            sigma_a: [0.1, 0.4, 1.0],
            ..Default::default()
        },
        10.0,
    );
    let two = table(
        ChiangParams {
            sigma_a: [0.2, 0.8, 2.0],
            ..Default::default()
        },
        10.0,
    );
    let (a1, a2) = (one.albedo_per_cell(), two.albedo_per_cell());
    let k = 9 * one.grid().n_phi; // theta row at 90-100 degrees
    for c in 0..3 {
        assert!(a2[3 * k + c] < a1[3 * k + c] && a1[3 * k + c] < clear[k]);
    }
    assert!(
        a1[3 * k] > a1[3 * k + 2],
        "more absorption in blue gives a red fiber"
    );
}

#[test]
fn tabulation_is_identical_for_any_thread_count() {
    let run = |threads| {
        filum_testing::on_threads(threads, || {
            table(
                ChiangParams {
                    alpha_deg: 2.0,
                    sigma_a: [0.1, 0.2, 0.3],
                    ..Default::default()
                },
                15.0,
            )
        })
    };
    assert_eq!(run(1).values(), run(2).values());
}
