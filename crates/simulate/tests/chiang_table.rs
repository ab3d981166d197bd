//! Physics of the tabulated Chiang fiber: white furnace in both senses, symmetries, absorption.

use filum_core::check::{self, CheckReport};
use filum_simulate::{tabulate_chiang, ChiangFiber, ChiangParams, Quadrature};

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

/// Albedo and viewer-side furnace within `tol` of 1 on every row in [30, 150] degrees (the
/// model is not reciprocal, and near the axis its lobes are wide), no NaN, nothing negative.
fn assert_furnaces(p: ChiangParams, tol: f64) {
    let r = check::check(&table(p, 10.0));
    let name = format!("beta_m {} beta_n {}", p.beta_m, p.beta_n);
    print_rows(&name, &r);
    for (i, &th) in r.theta_deg.iter().enumerate() {
        if (30.0..=150.0).contains(&th) {
            let (a, f) = (r.albedo_by_theta_i[i], r.furnace_by_theta_o[i]);
            assert!((a - 1.0).abs() < tol, "{name} theta {th}: albedo {a}");
            assert!((f - 1.0).abs() < tol, "{name} theta {th}: furnace {f}");
        }
    }
    assert_eq!(r.nan_cells + r.negative_cells, 0);
}

#[test]
fn white_furnace_both_senses() {
    // pbrt's 5%; the roughest lobes leave it slightly: at beta_m 0.5 the model's albedo at 35
    // degrees is 1.0502 (the same with 4096 offsets across the width in either rule; the
    // 64 midpoints in h of the first tabulation read 1.0498).
    for &(beta_m, beta_n, tol) in &[(0.3, 0.3, 0.05), (0.2, 0.6, 0.05), (0.5, 0.3, 0.055)] {
        assert_furnaces(
            ChiangParams {
                beta_m,
                beta_n,
                ..Default::default()
            },
            tol,
        );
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

#[test]
fn glossy_fibers_keep_the_furnace() {
    // Longitudinal lobes much narrower than a cell (TT's is 0.4 degrees at beta_m = 0.02, the
    // cells 10): a fixed four points per cell sat on the lobes' crest in mirrored cells and
    // gave albedo 1.95 at beta_m = 0.02 and 12.8 at 0.003. (Tilted scales move the cone, and
    // the model's albedo then differs from 1 by the ratio of the sines: 0.85 at 35 degrees for
    // alpha 3; `narrow_lobes_agree_with_a_dense_quadrature` checks those.)
    for beta_m in [0.02, 0.003] {
        assert_furnaces(
            ChiangParams {
                beta_m,
                ..Default::default()
            },
            0.02,
        );
    }
}

#[test]
fn narrow_lobes_agree_with_a_dense_quadrature() {
    // The refined quadrature (59 points per cell near the crests, 4 elsewhere and for the
    // azimuthal sums) against the plain rule on 150 points everywhere: 0.0066 (its error falls
    // as the square of the knots' spacing: 0.0017 with 8), where 4 points everywhere were off
    // by about the ratio of their spacing to the lobes' width. The tilt puts TT's crest on
    // the pole for outgoing directions near it.
    let fiber = ChiangFiber::new(ChiangParams {
        beta_m: 0.03,
        alpha_deg: 3.0,
        sigma_a: [0.2, 0.5, 1.0],
        ..Default::default()
    })
    .unwrap();
    let grid = filum_core::Grid::from_res_deg(15.0).unwrap();
    let q = Quadrature::default();
    assert!(q.theta_points_for(&fiber, grid) > 50);
    let refined = tabulate_chiang(&fiber, grid, q, &|_| {}).unwrap();
    let dense = Quadrature {
        theta_points: 150,
        ..q
    };
    assert_eq!(dense.theta_points_for(&fiber, grid), 150);
    let reference = tabulate_chiang(&fiber, grid, dense, &|_| {}).unwrap();
    let e = filum_core::compare::table_nrmse(&reference, &refined).unwrap();
    eprintln!("refined against dense: nrmse {e:.5}");
    assert!(e < 0.01, "nrmse {e}");
}

#[test]
fn the_polar_cells_converge_with_few_points() {
    // The table's f carries 1 / sin t_i, singular at the poles: in the polar rows the points
    // are weighted by sin t. With equal steps in cos t the polar albedo at 10 degrees was 2.23
    // with 4 points and 2.54 with 256; now 4 points give the 64-point figure within 1e-3.
    let fiber = ChiangFiber::new(ChiangParams::default()).unwrap();
    let grid = filum_core::Grid::from_res_deg(10.0).unwrap();
    let albedo = |theta_points| {
        let q = Quadrature {
            theta_points,
            ..Quadrature::default()
        };
        check::check(&tabulate_chiang(&fiber, grid, q, &|_| {}).unwrap()).albedo_by_theta_i
    };
    let (few, many) = (albedo(4), albedo(64));
    for row in [0, grid.n_theta - 1] {
        let (a, b) = (few[row], many[row]);
        eprintln!("polar row {row}: albedo {a:.5} with 4 points, {b:.5} with 64");
        assert!((a / b - 1.0).abs() < 1e-3, "row {row}: {a} against {b}");
    }
}
