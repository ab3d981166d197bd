//! The Gaussian-mixture model: EM recovers known mixtures and survives pathological slices;
//! the model passes the foundation's sampling tests, keeps the albedo, and round-trips.

use filum_compress::em::{self, EmScratch, EmSettings, Point};
use filum_compress::gaussian::{Gauss2, Param, Prepared};
use filum_compress::{file, fit_table, FitOptions, GmmModel, Symmetry};
use filum_core::{compare, Bcsdf, Dir, Grid, Table};
use filum_simulate::{tabulate_chiang, ChiangFiber, ChiangParams, Quadrature};
use filum_testing::{chi_square, consistency, pdf_integral, sample_weights, sidak};
use std::f64::consts::PI;

fn chiang(res: f64, p: ChiangParams) -> Table {
    tabulate_chiang(
        &ChiangFiber::new(p).unwrap(),
        Grid::from_res_deg(res).unwrap(),
        Quadrature::default(),
        &|_| {},
    )
    .unwrap()
}

fn dyed() -> ChiangParams {
    ChiangParams {
        beta_m: 0.25,
        beta_n: 0.35,
        alpha_deg: 2.0,
        sigma_a: [0.1, 0.5, 1.2],
        ..Default::default()
    }
}

/// Points of a 2-degree grid in the (t, phi) domain weighted by the cell masses of `density`
/// (a density per unit (t, phi) area, integrated by 3 x 3 midpoints per cell).
fn binned(grid: Grid, density: &dyn Fn([f64; 2]) -> f64) -> Vec<Point> {
    let mut pts = Vec::new();
    for i in 0..grid.n_theta {
        for j in 0..grid.n_phi {
            let (ta, tb) = grid.theta_bounds(i);
            let (pa, pb) = grid.phi_bounds(j);
            let mut m = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    let x = [
                        ta + (tb - ta) * (a as f64 + 0.5) / 3.0,
                        pa + (pb - pa) * (b as f64 + 0.5) / 3.0,
                    ];
                    m += density(x) * (tb - ta) * (pb - pa) / 9.0;
                }
            }
            let spread = [grid.dtheta().powi(2) / 12.0, grid.dphi().powi(2) / 12.0];
            pts.push(Point {
                x: [0.5 * (ta + tb), 0.5 * (pa + pb)],
                w: m,
                spread,
            });
        }
    }
    pts
}

fn settings(k: usize, grid: Grid) -> EmSettings {
    EmSettings {
        components: k,
        max_iter: 500,
        tol: 1e-9,
        seed: 3,
        cell: [grid.dtheta(), grid.dphi()],
        param: Param::ThetaPhiWrapped,
    }
}

#[test]
fn em_recovers_a_known_mixture() {
    let grid = Grid::from_res_deg(2.0).unwrap();
    let truth = [
        (
            0.5,
            Gauss2 {
                mean: [1.2, 0.3],
                cov: [0.02, 0.004, 0.05],
            },
        ),
        (
            0.3,
            Gauss2 {
                mean: [2.0, 3.5],
                cov: [0.04, -0.01, 0.2],
            },
        ),
        (
            0.2,
            Gauss2 {
                mean: [1.6, 5.9],
                cov: [0.01, 0.0, 0.03],
            },
        ), // crosses phi = 2 pi
    ];
    let prepared: Vec<(f64, Prepared)> = truth
        .iter()
        .map(|(w, g)| (*w, Prepared::new(g, Param::ThetaPhiWrapped)))
        .collect();
    let density = |x: [f64; 2]| prepared.iter().map(|(w, p)| w * p.density(x)).sum::<f64>();
    let pts = binned(grid, &density);
    let mix = em::fit(&pts, &settings(3, grid), &mut EmScratch::default());
    for (w, g) in &truth {
        // The fitted component nearest this one (phi distance wrapped).
        let (j, _) = mix
            .gauss
            .iter()
            .enumerate()
            .map(|(j, h)| {
                (
                    j,
                    (h.mean[0] - g.mean[0]).abs()
                        + filum_compress::gaussian::wrap_diff(h.mean[1] - g.mean[1]).abs(),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let h = &mix.gauss[j];
        assert!(
            (mix.weights[j] - w).abs() < 0.01,
            "weight {} vs {w}",
            mix.weights[j]
        );
        assert!(
            (h.mean[0] - g.mean[0]).abs() < 0.01,
            "mean {:?} vs {:?}",
            h.mean,
            g.mean
        );
        assert!(
            filum_compress::gaussian::wrap_diff(h.mean[1] - g.mean[1]).abs() < 0.01,
            "mean {:?} vs {:?}",
            h.mean,
            g.mean
        );
        for c in [0, 2] {
            assert!(
                (h.cov[c] / g.cov[c] - 1.0).abs() < 0.05,
                "cov {:?} vs {:?}",
                h.cov,
                g.cov
            );
        }
        assert!(
            (h.cov[1] - g.cov[1]).abs() < 0.05 * (g.cov[0] * g.cov[2]).sqrt(),
            "cov {:?} vs {:?}",
            h.cov,
            g.cov
        );
    }
    assert!(mix.converged);
}

#[test]
fn em_survives_pathological_slices() {
    let grid = Grid::from_res_deg(6.0).unwrap();
    let mut hot = binned(grid, &|_| 0.0);
    hot[345].w = 5.0;
    let zero = binned(grid, &|_| 0.0);
    let uniform = binned(grid, &|x| x[0].sin());
    for (name, pts) in [
        ("single hot cell", &hot),
        ("all zero", &zero),
        ("uniform", &uniform),
        ("empty", &vec![]),
    ] {
        for k in [1, 4, 9] {
            let mix = em::fit(pts, &settings(k, grid), &mut EmScratch::default());
            assert_eq!(mix.gauss.len(), k);
            for g in &mix.gauss {
                assert!(g.is_valid(), "{name}, K {k}: {g:?}");
            }
            let s: f64 = mix.weights.iter().sum();
            assert!(
                mix.weights.iter().all(|w| w.is_finite() && *w >= 0.0),
                "{name}: {:?}",
                mix.weights
            );
            let total: f64 = pts.iter().map(|p| p.w).sum();
            assert!(
                if total > 0.0 {
                    (s - 1.0).abs() < 1e-9
                } else {
                    s == 0.0
                },
                "{name}, K {k}: weights sum {s}"
            );
        }
    }
}

fn model(t: &Table, opts: FitOptions) -> GmmModel {
    fit_table(t, &opts, &|_| {}).unwrap().0
}

fn incoming() -> [Dir; 3] {
    // Between nodes (the model's nodes are every 12 degrees), and one past 90 degrees.
    [
        Dir::from_degrees(40.0, 17.0),
        Dir::from_degrees(87.0, 200.0),
        Dir::from_degrees(131.0, 301.0),
    ]
}

#[test]
fn model_passes_the_sampling_tests() {
    let t = chiang(6.0, dyed());
    let m = model(
        &t,
        FitOptions {
            components: 6,
            incoming_res: Some(12.0),
            ..Default::default()
        },
    );
    let alpha = sidak(0.01, incoming().len());
    for wi in incoming() {
        let r = chi_square(&m, wi, 80, 160, 1_000_000, 21);
        assert!(r.p_value > alpha, "{wi:?}: {r:?}");
        let (we, pe) = sample_weights(&m, wi, 20_000, 4);
        assert!(
            we < 1e-4 && pe < 1e-6,
            "{wi:?}: weight error {we}, pdf error {pe}"
        );
        let integral = pdf_integral(&m, wi, 360, 720);
        assert!(
            (integral - 1.0).abs() < 2e-3,
            "{wi:?}: pdf integrates to {integral}"
        );
        let g = |w: Dir| 1.0 + 0.5 * w.to_vec().x + 0.3 * w.to_vec().z.powi(2);
        let (is, un) = consistency(&m, wi, 400_000, 8, &g);
        assert!(
            (is - un).abs() < 0.05 * un,
            "{wi:?}: IS {is} vs uniform {un}"
        );
    }
}

#[test]
fn model_keeps_the_albedo() {
    let t = chiang(6.0, dyed());
    let g = t.grid();
    let m = model(&t, FitOptions::with_components(6));
    let albedo = t.albedo_per_cell();
    for (ti, pi) in [(2, 0), (9, 13), (20, 40), (27, 59)] {
        let wi = g.cell_center(ti, pi);
        let k = ti * g.n_phi + pi;
        let a = m.albedo(wi);
        for c in 0..3 {
            assert!(
                (a.0[c] as f64 - albedo[3 * k + c]).abs() < 1e-4 * albedo[3 * k + c],
                "cell ({ti},{pi}) ch {c}"
            );
        }
        // And the model's f integrates to that albedo (components are normalised on the sphere).
        let (is, _) = consistency(&m, wi, 200_000, 1, &|_| 1.0);
        assert!(
            (is - a.mean() as f64).abs() < 2e-3 * a.mean() as f64,
            "{is} vs {}",
            a.mean()
        );
    }
    // A lossless fiber: the model's albedo is the table's, near 1 away from the axis.
    let clear = chiang(10.0, ChiangParams::default());
    let mc = model(&clear, FitOptions::with_components(4));
    let a = mc.albedo(Dir::from_degrees(95.0, 0.0)).mean();
    assert!((a - 1.0).abs() < 0.02, "{a}");
}

#[test]
fn symmetries_save_nodes_and_keep_continuity() {
    let t = chiang(
        10.0,
        ChiangParams {
            sigma_a: [0.2, 0.3, 0.4],
            ..Default::default()
        },
    );
    let both = model(&t, FitOptions::with_components(4));
    assert!(both.meta().mirror && both.meta().circular);
    assert_eq!(both.meta().stored_nodes(), 9);
    let none = model(
        &t,
        FitOptions {
            components: 4,
            symmetry: Symmetry::None,
            ..Default::default()
        },
    );
    assert_eq!(none.meta().stored_nodes(), 18 * 36);
    // Mirror: f(wi, wo) = f(mirror wi, mirror wo); continuity across 90 degrees and in phi.
    let wo = Dir::from_degrees(70.0, 150.0);
    for (m, name) in [(&both, "both"), (&none, "none")] {
        // With the mirror symmetry used, the mirrored half is exact by construction.
        for wi in [
            Dir::from_degrees(33.0, 10.0),
            Dir::from_degrees(61.0, 250.0),
        ] {
            let (a, b) = (
                m.eval(wi, wo).mean(),
                m.eval(wi.mirror_z(), wo.mirror_z()).mean(),
            );
            assert!(
                name == "none" || (a - b).abs() <= 1e-5 * a.max(1e-3),
                "{name}: {a} vs {b}"
            );
        }
        let f = |t: f64, p: f64| m.eval(Dir::from_degrees(t, p), wo).mean();
        for (t, p) in [(90.0, 10.0), (45.0, 0.0), (5.0, 359.99)] {
            let (x, y) = (f(t - 1e-6, p), f(t + 1e-6, p + 1e-6));
            assert!(
                (x - y).abs() <= 1e-3 * x.abs().max(1e-3),
                "{name}: discontinuous at ({t}, {p}): {x} vs {y}"
            );
        }
    }
}

#[test]
fn model_files_round_trip_and_reject_damage() {
    let t = chiang(10.0, dyed());
    let m = model(&t, FitOptions::with_components(5));
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.gmm");
    let bytes = file::write_model(&p, &m).unwrap();
    assert_eq!(bytes, std::fs::metadata(&p).unwrap().len());
    assert_eq!(
        filum_core::file::detect(&p).unwrap(),
        filum_core::file::FileKind::GmmModel
    );
    let r = file::read_model(&p).unwrap();
    assert_eq!(r.meta(), m.meta());
    assert_eq!(r.components(), m.components());
    let (wi, wo) = (
        Dir::from_degrees(50.0, 3.0),
        Dir::from_degrees(120.0, 170.0),
    );
    assert_eq!(r.eval(wi, wo), m.eval(wi, wo));
    let json = dir.path().join("m.json");
    file::export_json(&json, &m).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(
        v["components"].as_array().unwrap().len(),
        m.components().len()
    );

    let good = std::fs::read(&p).unwrap();
    let check = |b: &[u8], needle: &str| {
        let q = dir.path().join("bad");
        std::fs::write(&q, b).unwrap();
        let e = file::read_model(&q).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().contains(needle) && e.to_string().contains("bad"),
            "{e}"
        );
    };
    let mut b = good.clone();
    b[0] = b'X';
    check(&b, "bad magic");
    check(&good[..good.len() - 7], "truncated");
    check(&good[..20], "truncated");
    let mut b = good.clone();
    b[8] = 7;
    check(&b, "unknown model format version 7");
    let mut b = good.clone();
    let n = b.len();
    b[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
    check(&b, "invalid values");
    let mut b = good.clone();
    b.extend_from_slice(&[0u8; 32]);
    check(&b, "size mismatch");
}

#[test]
fn fits_are_deterministic_for_any_thread_count() {
    let t = chiang(10.0, dyed());
    let run = |n| {
        filum_testing::on_threads(n, || {
            model(
                &t,
                FitOptions {
                    components: 4,
                    symmetry: Symmetry::None,
                    incoming_res: Some(20.0),
                    ..Default::default()
                },
            )
        })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.components(), b.components());
    // The whole file, metadata included: a model is reproducible byte for byte, so that a
    // dataset's manifest can name it by hash (the fit's wall-clock time is not stored).
    assert_eq!(
        filum_compress::file::to_bytes(&a),
        filum_compress::file::to_bytes(&b)
    );
    let _ = PI;
}

#[test]
fn joint_mixture_samples_exactly_and_keeps_energy() {
    use filum_compress::joint::JointMixture;
    let t = chiang(
        10.0,
        ChiangParams {
            sigma_a: [0.1, 0.3, 0.6],
            ..Default::default()
        },
    );
    let j = JointMixture::fit(&t, 12, 2, 300).unwrap();
    let alpha = sidak(0.01, 2);
    for wi in [
        Dir::from_degrees(50.0, 30.0),
        Dir::from_degrees(115.0, 200.0),
    ] {
        // 40 x 80 bins (4.5 degrees): the joint mixture's pdf costs microseconds, and pbrt's
        // 80 x 160 took 10 s per direction for the 144 quadrature points of every bin.
        let r = chi_square(&j, wi, 40, 80, 400_000, 9);
        assert!(r.p_value > alpha, "{wi:?}: {r:?}");
        let (we, pe) = sample_weights(&j, wi, 5000, 3);
        assert!(we < 1e-4 && pe < 1e-6, "{we} {pe}");
        let (is, _) = consistency(&j, wi, 200_000, 1, &|_| 1.0);
        let a = j.albedo(wi).mean() as f64;
        assert!((is - a).abs() < 3e-3 * a, "{is} vs albedo {a}");
    }
    // More components fit better; and the error is a real figure, not zero.
    let e = |k| compare::compare(&t, &JointMixture::fit(&t, k, 2, 300).unwrap(), 10.0).nrmse;
    let (e4, e16) = (e(4), e(16));
    assert!(e16 < e4 && e16 > 0.0, "{e4} {e16}");
    assert!(JointMixture::fit(&chiang(10.0, dyed()), 4, 1, 10).is_ok());
}
