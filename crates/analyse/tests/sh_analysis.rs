//! Physics and numerics of the SH analysis: known coefficients recovered, the fitted basis
//! orthonormal on the 2-degree grid, Parseval, rotation invariance of per-(l, |m|) energy.

use filum_analyse::legendre::gauss_legendre;
use filum_analyse::sh::{eval_basis, sh_index, ShScratch};
use filum_analyse::{analyse_table, ShBcsdf, ShProjector};
use filum_core::{Bcsdf, Dir, Grid, SampleError, Source, Table, TableMeta};
use filum_simulate::{tabulate_chiang, ChiangFiber, ChiangParams, Quadrature};
use rand::{RngExt, SeedableRng};

/// Random SH coefficients of degree < `levels`, decaying with degree, with a large constant
/// term so the function stays positive-ish.
fn known_coeffs(levels: usize, seed: u64) -> Vec<f64> {
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut c: Vec<f64> = (0..levels * levels)
        .map(|_| r.random::<f64>() - 0.5)
        .collect();
    c[0] = 3.0;
    c
}

/// Cell averages of `sum c Y` by an independent brute-force quadrature (8 x 8 Gauss-Legendre
/// points in (t, p) per cell, weighted by sin t).
fn cell_averages(grid: Grid, levels: usize, c: &[f64]) -> Vec<f64> {
    let gl = gauss_legendre(8);
    let mut s = ShScratch::new(levels);
    let mut y = vec![0.0; levels * levels];
    let mut out = vec![0.0; grid.cells()];
    for i in 0..grid.n_theta {
        let (ta, tb) = grid.theta_bounds(i);
        for j in 0..grid.n_phi {
            let (pa, pb) = grid.phi_bounds(j);
            let (mut acc, mut wsum) = (0.0, 0.0);
            for &(xt, wt) in &gl {
                let t = 0.5 * (ta + tb) + 0.5 * (tb - ta) * xt;
                for &(xp, wp) in &gl {
                    let p = 0.5 * (pa + pb) + 0.5 * (pb - pa) * xp;
                    eval_basis(levels, Dir::new(t, p), &mut s, &mut y);
                    let v: f64 = y.iter().zip(c).map(|(a, b)| a * b).sum();
                    let w = wt * wp * t.sin();
                    acc += w * v;
                    wsum += w;
                }
            }
            out[i * grid.n_phi + j] = acc / wsum;
        }
    }
    out
}

fn chiang_table(res: f64, alpha: f64) -> Table {
    let f = ChiangFiber::new(ChiangParams {
        beta_m: 0.2,
        beta_n: 0.3,
        alpha_deg: alpha,
        sigma_a: [0.1, 0.4, 0.9],
        ..Default::default()
    })
    .unwrap();
    f.table(res).unwrap()
}

#[test]
fn known_combination_is_recovered() {
    let grid = Grid::from_res_deg(6.0).unwrap();
    let levels = 12;
    let c = known_coeffs(levels, 4);
    let f = cell_averages(grid, levels, &c);
    let proj = ShProjector::new(grid, levels).unwrap();
    let mut ws = proj.workspace();
    proj.project(&mut ws, |i, j| f[i * grid.n_phi + j]);
    let mut got = vec![0.0; levels * levels];
    proj.coefficients(&ws.q, levels, &mut got);
    let scale = c.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let worst = got
        .iter()
        .zip(&c)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale;
    assert!(worst < 1e-6, "worst relative coefficient error {worst}");
    // The fit with all the levels reproduces the cells; with fewer it does not.
    let (lo, _) = proj.reconstruct(&mut ws, levels);
    let fitted = proj.fitted(&ws);
    let err = fitted
        .iter()
        .zip(&f)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-9, "reconstruction error {err}");
    assert!(lo <= f.iter().cloned().fold(f64::INFINITY, f64::min) + 1e-9);
}

#[test]
fn table_of_a_known_combination_through_the_whole_pipeline() {
    // Every incoming cell holds the same band-limited slice: the analysis reaches zero error at
    // exactly `levels`, and the SH BCSDF stores the known coefficients.
    let grid = Grid::from_res_deg(10.0).unwrap();
    let levels = 7;
    let c = known_coeffs(levels, 9);
    let f = cell_averages(grid, levels, &c);
    let meta = TableMeta::rgb(
        grid,
        Source {
            kind: "test".into(),
            model: "sh".into(),
            params: serde_json::Value::Null,
        },
    );
    let t = Table::from_fn(
        meta,
        |_, _, out| {
            for (k, v) in f.iter().enumerate() {
                for ch in 0..3 {
                    out[3 * k + ch] = (*v * (1.0 + 0.5 * ch as f64)) as f32;
                }
            }
        },
        &|_| {},
    )
    .unwrap();
    let a = analyse_table(&t, 10, &|_| {}).unwrap();
    assert!(a.nrmse[levels - 1] < 1e-6, "{:?}", a.nrmse);
    assert!(a.nrmse[levels - 2] > 1e-3, "{:?}", a.nrmse);
    assert!(a.levels_for_nrmse["0.01"].unwrap() <= levels);
    let b = ShBcsdf::from_table(&t, levels).unwrap();
    for k in [0, 100, 647] {
        for (ch, s) in [(0, 1.0), (2, 2.0)] {
            let got = b.coefficients(k, ch);
            for (g, w) in got.iter().zip(&c) {
                assert!(
                    (*g as f64 - w * s).abs() < 1e-5 * 3.0 * s,
                    "cell {k} ch {ch}: {g} vs {}",
                    w * s
                );
            }
        }
    }
    // Albedo: sqrt(4 pi) c_00, the table's albedo.
    let wi = Dir::from_degrees(45.0, 10.0);
    let table_albedo = t.albedo_per_cell()[3 * grid.flat_of(wi)];
    assert!((b.albedo(wi).0[0] as f64 - table_albedo).abs() < 1e-5 * table_albedo);
    assert!(matches!(
        b.sample(wi, [0.5, 0.5, 0.5]),
        Err(SampleError::Unsupported(_))
    ));
}

#[test]
fn fitted_basis_is_orthonormal_on_the_2_degree_grid() {
    let grid = Grid::from_res_deg(2.0).unwrap();
    let max = grid.n_theta; // the largest level count the grid supports
    let proj = ShProjector::new(grid, max).unwrap();
    for l in [10, 30, 64, max] {
        let (plain, fitted) = proj.cell_basis_residual(l);
        eprintln!(
            "L = {l}: plain cell-averaged basis |G - I| = {plain:.3e}, fitted basis {fitted:.3e}"
        );
        assert!(fitted < 1e-10, "L = {l}: {fitted}");
    }
    assert!(ShProjector::new(grid, max + 1).is_err());
}

#[test]
fn parseval_energy_matches_the_measured_error() {
    let t = chiang_table(6.0, 2.0);
    let g = t.grid();
    let levels = 20;
    let proj = ShProjector::new(g, levels).unwrap();
    let mut ws = proj.workspace();
    for k in [0, 377, 901] {
        let s = t.slice_flat(k);
        let f = |i: usize, j: usize| s[(i * g.n_phi + j) * 3 + 1] as f64;
        let total = proj.project(&mut ws, f);
        let direct: f64 = (0..g.cells())
            .map(|c| g.cell_solid_angle(c / g.n_phi) * f(c / g.n_phi, c % g.n_phi).powi(2))
            .sum();
        assert!((total - direct).abs() < 1e-12 * direct);
        let energy = ws.energy_by_degree.clone();
        for l in [1, 5, 12, levels] {
            let captured: f64 = energy[..l].iter().sum();
            proj.reconstruct(&mut ws, l);
            let fit = proj.fitted(&ws);
            let measured: f64 = (0..g.cells())
                .map(|c| {
                    g.cell_solid_angle(c / g.n_phi) * (fit[c] - f(c / g.n_phi, c % g.n_phi)).powi(2)
                })
                .sum();
            assert!(
                (total - captured - measured).abs() < 1e-9 * total,
                "slice {k}, L {l}: {} vs {measured}",
                total - captured
            );
        }
        // Continuous Parseval: sum c^2 is the integral of the expansion squared.
        let mut c = vec![0.0; levels * levels];
        proj.coefficients(&ws.q, levels, &mut c);
        let sum_c2: f64 = c.iter().map(|v| v * v).sum();
        let gl = gauss_legendre(levels + 2);
        let mut sc = ShScratch::new(levels);
        let mut y = vec![0.0; levels * levels];
        let np = 2 * levels + 2;
        let mut integral = 0.0;
        for &(x, w) in &gl {
            for j in 0..np {
                eval_basis(
                    levels,
                    Dir::new(x.acos(), j as f64 * std::f64::consts::TAU / np as f64),
                    &mut sc,
                    &mut y,
                );
                let v: f64 = y.iter().zip(&c).map(|(a, b)| a * b).sum();
                integral += w * std::f64::consts::TAU / np as f64 * v * v;
            }
        }
        assert!(
            (sum_c2 - integral).abs() < 1e-9 * integral,
            "{sum_c2} vs {integral}"
        );
    }
}

#[test]
fn rotation_about_the_axis_keeps_energy_per_l_and_m() {
    let t = chiang_table(6.0, 2.0);
    let g = t.grid();
    let levels = 25;
    let proj = ShProjector::new(g, levels).unwrap();
    let mut ws = proj.workspace();
    let s = t.slice_flat(400);
    let f = |i: usize, j: usize| s[(i * g.n_phi + j) * 3] as f64;
    proj.project(&mut ws, f);
    let q0 = ws.q.clone();
    let mut c0 = vec![0.0; levels * levels];
    proj.coefficients(&q0, levels, &mut c0);
    for shift in [1, 7, 31] {
        proj.project(&mut ws, |i, j| f(i, (j + shift) % g.n_phi));
        let mut c1 = vec![0.0; levels * levels];
        proj.coefficients(&ws.q, levels, &mut c1);
        let scale: f64 = q0.iter().map(|v| v * v).sum();
        for l in 0..levels {
            for m in 0..=l as i64 {
                let pair = |v: &[f64]| {
                    v[sh_index(l, m)].powi(2)
                        + if m > 0 {
                            v[sh_index(l, -m)].powi(2)
                        } else {
                            0.0
                        }
                };
                assert!(
                    (pair(&q0) - pair(&ws.q)).abs() < 1e-12 * scale,
                    "q: shift {shift}, l {l}, m {m}"
                );
                assert!(
                    (pair(&c0) - pair(&c1)).abs() < 1e-10 * scale,
                    "c: shift {shift}, l {l}, m {m}"
                );
            }
        }
    }
}

#[test]
fn smoother_fibers_need_fewer_levels() {
    let rough = ChiangFiber::new(ChiangParams {
        beta_m: 0.5,
        beta_n: 0.6,
        ..Default::default()
    })
    .unwrap();
    let sharp = ChiangFiber::new(ChiangParams {
        beta_m: 0.1,
        beta_n: 0.15,
        ..Default::default()
    })
    .unwrap();
    let grid = Grid::from_res_deg(6.0).unwrap();
    let a = |f: &ChiangFiber| {
        analyse_table(
            &tabulate_chiang(f, grid, Quadrature::default(), &|_| {}).unwrap(),
            30,
            &|_| {},
        )
        .unwrap()
    };
    let (ra, sa) = (a(&rough), a(&sharp));
    for l in [5, 10, 20] {
        assert!(
            ra.nrmse[l - 1] < sa.nrmse[l - 1],
            "L {l}: rough {} sharp {}",
            ra.nrmse[l - 1],
            sa.nrmse[l - 1]
        );
    }
    // Error decreases with levels.
    assert!(ra.nrmse.windows(2).all(|w| w[1] <= w[0] + 1e-12));
    assert!(sa.min_value < 0.0, "peaked lobes ring negative");
}
