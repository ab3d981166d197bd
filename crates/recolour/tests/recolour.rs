//! Recolouring against its physics: interpolation hits its anchors and is monotone between
//! them, bad anchor sets are refused, one recolourable simulation agrees with brute force at
//! DoS and dyes it never saw (round and kidney fibers), exactly so on shared paths, the white
//! furnace holds at DoS 0 for a clear fiber, and mixture blends are exact and sample right.

use filum_core::compare::table_nrmse;
use filum_core::{check, Bcsdf, Dir, Grid, Table};
use filum_recolour::blend::DosBlend;
use filum_recolour::interpolate::{blend_models, interpolate_tables, AnchorSet, Space};
use filum_recolour::recolourable::{self, default_edges, record_with, Settings};
use filum_recolour::sweep;
use filum_simulate::fiber::{self, Fiber};
use filum_simulate::goniometer::{assemble, simulate_cells, Estimator, Setup};
use filum_simulate::sampler::Sampler;

/// A sweep's settings: binned exits (what filum takes at these coarse grids) with reciprocal
/// estimates (its default for whole tables).
fn settings(res: f64, samples: u64, seed: u64) -> sweep::Settings {
    sweep::Settings {
        grid: Grid::from_res_deg(res).unwrap(),
        samples,
        seed,
        symmetry: true,
        estimator: Estimator::Bin,
        reciprocal: true,
        sampler: Sampler::Sobol,
    }
}

/// A record's settings with the estimator binned and the reciprocity given.
fn record_settings(
    res: f64,
    samples: u64,
    seed: u64,
    symmetry: bool,
    bins: usize,
    reciprocal: bool,
) -> Settings {
    Settings {
        tracing: sweep::Settings {
            reciprocal,
            symmetry,
            ..settings(res, samples, seed)
        },
        bins,
    }
}

fn brute(f: &Fiber, dos: f64, s: &sweep::Settings) -> (Table, f64) {
    let (t, r) = sweep::simulate_at(f, dos, s, &|_| {}, None).unwrap();
    (t, r.split_half_nrmse / std::f64::consts::SQRT_2)
}

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("anchor{i}")).collect()
}

#[test]
fn interpolation_returns_anchors_exactly_and_moves_monotonically_between_them() {
    let f = fiber::preset("polyester").unwrap();
    let s = settings(30.0, 300, 1);
    let anchors: Vec<Table> = [0.5, 1.0, 3.0]
        .iter()
        .map(|d| brute(&f, *d, &s).0)
        .collect();
    let refs: Vec<&Table> = anchors.iter().collect();
    for space in Space::ALL {
        for (i, d) in [0.5, 1.0, 3.0].iter().enumerate() {
            let t = interpolate_tables(&names(3), &refs, *d, space, false).unwrap();
            assert_eq!(t.values(), anchors[i].values(), "{space:?} at anchor {d}");
            assert_eq!(t.meta().depth_of_shade, Some(*d));
        }
        // Between two anchors each cell moves monotonically from one to the other.
        let xs = [1.0, 1.4, 1.9, 2.5, 3.0];
        let ts: Vec<Table> = xs
            .iter()
            .map(|x| interpolate_tables(&names(3), &refs, *x, space, false).unwrap())
            .collect();
        for i in 0..anchors[1].values().len() {
            let v: Vec<f32> = ts.iter().map(|t| t.values()[i]).collect();
            let up = v.windows(2).all(|w| w[1] >= w[0] - 1e-7 * w[0].abs());
            let down = v.windows(2).all(|w| w[1] <= w[0] + 1e-7 * w[0].abs());
            assert!(up || down, "{space:?}: cell {i} is not monotone: {v:?}");
        }
    }
}

#[test]
fn anchor_sets_that_cannot_be_interpolated_are_refused() {
    let poly = fiber::preset("polyester").unwrap();
    let silk = fiber::preset("silk").unwrap();
    let s = settings(30.0, 50, 1);
    let a = brute(&poly, 0.5, &s).0;
    let b = brute(&poly, 2.0, &s).0;
    let dup = brute(&poly, 2.0, &settings(30.0, 50, 9)).0;
    let other_fiber = brute(&silk, 1.0, &s).0;
    let other_grid = brute(&poly, 1.0, &settings(45.0, 50, 1)).0;
    let err = |tables: &[&Table], x: f64, extrapolate: bool| {
        interpolate_tables(&names(tables.len()), tables, x, Space::Dos, extrapolate)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(err(&[&a, &b], 3.0, false).contains("outside the anchors' range 0.5..2"));
    assert!(err(&[&a, &b], 0.1, false).contains("outside"));
    assert!(err(&[&a, &b, &dup], 1.0, false).contains("both at DoS 2"));
    assert!(err(&[&a, &other_fiber], 1.0, false).contains("different fibers"));
    assert!(err(&[&a, &other_grid], 1.0, false).contains("different grids"));
    assert!(err(&[&a], 1.0, false).contains("at least two"));
    // Extrapolation only when asked, and never negative.
    let t = interpolate_tables(&names(2), &[&a, &b], 4.0, Space::Dos, true).unwrap();
    assert!(t.values().iter().all(|v| *v >= 0.0));
}

#[test]
fn recolouring_agrees_with_brute_force_at_unseen_dos_and_dyes() {
    // A clear round fiber and the kidney cotton with its lumen; DoS the record never saw, and
    // a dye spectrum that is not the fiber's; records traced forward only and with reciprocal
    // estimates. The record and the brute-force tables are independent (other seeds), so
    // their difference holds both noises. On the kidney, whose swapped entries mostly lie in
    // other orbits, reciprocal estimates must cut the record's variance (to about half).
    let mut cotton_noise = Vec::new();
    for (name, samples, reciprocal) in [
        ("polyester", 3000, false),
        ("cotton", 3000, false),
        ("polyester", 3000, true),
        ("cotton", 3000, true),
    ] {
        let f = fiber::preset(name).unwrap();
        let rs = record_settings(
            30.0,
            3 * samples,
            21,
            true,
            recolourable::DEFAULT_BINS,
            reciprocal,
        );
        let (rec, report) = recolourable::simulate(&f, &rs, &|_| {}, None).unwrap();
        let rec_noise = report.split_half_nrmse / std::f64::consts::SQRT_2;
        if name == "cotton" {
            cotton_noise.push(rec_noise);
        }
        let other_dye = [0.002, 0.03, 0.09];
        let redyed = Fiber {
            dye: Some(fiber::Dye {
                name: "test blue".into(),
                epsilon: other_dye,
            }),
            ..f.clone()
        };
        for (fib, eps, dos) in [
            (&f, None, 0.7),
            (&f, None, 4.0),
            (&redyed, Some(other_dye), 2.0),
        ] {
            let (b, noise) = brute(fib, dos, &settings(30.0, samples, 5));
            let e = table_nrmse(&b, &rec.at_dos(dos, eps).unwrap()).unwrap();
            let floor = (noise * noise + rec_noise * rec_noise).sqrt();
            assert!(
                e < 1.5 * floor + 0.01,
                "{name} (reciprocal {reciprocal}) DoS {dos} dye {eps:?}: nrmse {e:.4} vs the \
                 two tables' noise {floor:.4}"
            );
        }
    }
    let ratio = (cotton_noise[1] / cotton_noise[0]).powi(2);
    assert!(
        ratio < 0.8,
        "cotton record: reciprocal variance {ratio:.3} x forward's"
    );
}

#[test]
fn on_shared_paths_recolouring_is_exact_up_to_its_length_bins() {
    // With roulette off, the dyed brute-force run and the clear record draw the same uniforms
    // and trace the same paths: what remains is the bins' Jensen gap, which shrinks with more
    // bins (down to the open last bin's share), and vanishes without absorption. Reciprocal
    // estimates keep it so: the reversed path has the same length, and each entry's two
    // estimates are combined with the same weights at every absorption.
    for reciprocal in [false, true] {
        shared_paths_case(reciprocal);
    }
}

fn shared_paths_case(reciprocal: bool) {
    let f = fiber::preset("cotton").unwrap();
    let grid = Grid::from_res_deg(30.0).unwrap();
    let (cs, base) = f.build(0.0).unwrap();
    let optics = filum_simulate::transport::Optics {
        roulette: filum_simulate::transport::Roulette::Off,
        ..base
    };
    let s = record_settings(30.0, 400, 3, false, 0, reciprocal);
    let dyed = |sigma_a: [f64; 3]| {
        let o = filum_simulate::transport::Optics { sigma_a, ..optics };
        let setup = Setup {
            reciprocal,
            ..Setup::plain(&cs, &o, grid, 400, 3)
        };
        let part = simulate_cells(&setup, 0..grid.cells(), &|_| {}, None).unwrap();
        let source = filum_core::Source {
            kind: "simulated".into(),
            model: "cotton".into(),
            params: serde_json::Value::Null,
        };
        assemble(setup.table_meta(source), vec![part]).unwrap().0
    };
    let errs: Vec<f64> = [1, 4, 16]
        .iter()
        .map(|&bins| {
            let edges = default_edges(cs.reference_diameter(), bins);
            let (rec, _) = record_with(&f, &cs, &optics, &edges, &s).unwrap();
            let source = filum_core::Source {
                kind: "recoloured".into(),
                model: "cotton".into(),
                params: serde_json::Value::Null,
            };
            let clear = rec.table([0.0; 3], source).unwrap();
            let at0 = table_nrmse(&dyed([0.0; 3]), &clear).unwrap();
            assert!(
                at0 < 1e-5,
                "{bins} bins, reciprocal {reciprocal}, clear: {at0}"
            );
            let sigma = f.build(2.0).unwrap().1.sigma_a;
            table_nrmse(&dyed(sigma), &rec.at_dos(2.0, None).unwrap()).unwrap()
        })
        .collect();
    // More bins never hurt; 4 bins are within 1% (docs/recolour.md: 0.3-0.5% on cotton).
    assert!(
        errs[0] > 3.0 * errs[1] && errs[2] <= errs[1] * 1.0001,
        "reciprocal {reciprocal}: {errs:?}"
    );
    assert!(
        errs[1] < 0.01,
        "reciprocal {reciprocal}, 4 bins: {}",
        errs[1]
    );
}

#[test]
fn a_clear_fibers_record_passes_the_white_furnace_at_dos_0() {
    // Forward only, every path leaves with its weight into its own row: albedo + losses is 1
    // per incoming cell. With reciprocal estimates a row's entries also come from other
    // rows' paths, so it is 1 in expectation: per cell within the noise, and on the mean.
    let f = fiber::preset("polyester").unwrap();
    for (reciprocal, per_cell) in [(false, 2e-3), (true, 0.03)] {
        let s = record_settings(30.0, 2000, 4, true, recolourable::DEFAULT_BINS, reciprocal);
        let (rec, report) = recolourable::simulate(&f, &s, &|_| {}, None).unwrap();
        let t = rec.at_dos(0.0, None).unwrap();
        let lost = report.energy_lost + report.microfacet_loss;
        let albedo = check::albedo_mean_per_cell(&t);
        for (k, a) in albedo.iter().enumerate() {
            assert!(
                (a + lost - 1.0).abs() < per_cell,
                "reciprocal {reciprocal}, incoming cell {k}: albedo {a}"
            );
        }
        let mean = albedo.iter().sum::<f64>() / albedo.len() as f64;
        assert!(
            (mean + lost - 1.0).abs() < 2e-3,
            "reciprocal {reciprocal}: mean albedo {mean}"
        );
    }
}

#[test]
fn a_record_survives_its_file_and_refuses_bad_absorption() {
    let f = fiber::preset("polyester").unwrap();
    let s = Settings {
        tracing: sweep::Settings::preferred(&f, Grid::from_res_deg(45.0).unwrap(), 50, 4, false)
            .unwrap(),
        bins: 3,
    };
    let (rec, _) = recolourable::simulate(&f, &s, &|_| {}, None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("r.rcl");
    rec.write(&p).unwrap();
    let back = recolourable::Recolourable::open(&p).unwrap();
    assert_eq!(
        back.at_dos(1.5, None).unwrap().values(),
        rec.at_dos(1.5, None).unwrap().values()
    );
    assert_eq!(back.floats_per_cell(), 7);
    // A record is not a table, and a table reader says what to do with it.
    let e = filum_core::file::open_table(&p).err().unwrap().to_string();
    assert!(e.contains("filum dos recolour"), "{e}");
    let e = rec.at_dos(-1.0, None).err().unwrap().to_string();
    assert!(e.contains("-1"), "{e}");
    let e = rec
        .at_dos(1.0, Some([0.1, -0.2, 0.0]))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("epsilon[1]"), "{e}");
    // A truncated record is refused.
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    assert!(recolourable::Recolourable::open(&p).is_err());
}

#[test]
fn mixture_blends_are_exact_unions_and_sample_their_own_pdf() {
    let f = fiber::preset("polyester").unwrap();
    let s = settings(20.0, 400, 1);
    let opts = filum_compress::fit::FitOptions {
        components: 3,
        max_iter: 30,
        ..Default::default()
    };
    let fit = |d: f64| {
        filum_compress::fit::fit_table(&brute(&f, d, &s).0, &opts, &|_| {})
            .unwrap()
            .0
    };
    let (lo, hi) = (fit(0.5), fit(2.0));
    let metas = [
        filum_recolour::interpolate::model_source_meta(lo.meta()).unwrap(),
        filum_recolour::interpolate::model_source_meta(hi.meta()).unwrap(),
    ];
    let set = AnchorSet::new(&names(2), &[&metas[0], &metas[1]]).unwrap();
    let w = set.weights(1.1, Space::Transmittance, false).unwrap();
    assert!(w.t.iter().all(|t| (0.0..=1.0).contains(t)) && w.t[0] != w.t[2]);
    let union = blend_models(&lo, &hi, w.t).unwrap();
    assert_eq!(union.meta().components, 6);
    let lazy = DosBlend::new(&lo, &hi, w);
    let wi = Dir::from_degrees(60.0, 30.0);
    // eval: (1 - t_c) lo + t_c hi, both ways.
    for k in 0..50 {
        let wo = Dir::from_degrees(3.0 + 3.5 * k as f64, 7.0 * k as f64);
        let (a, b) = (lo.eval(wi, wo), hi.eval(wi, wo));
        let (u, l) = (union.eval(wi, wo), lazy.eval(wi, wo));
        for c in 0..3 {
            let want = (1.0 - w.t[c]) * a.0[c] as f64 + w.t[c] * b.0[c] as f64;
            let tol = 1e-5 * want.abs() + 1e-7;
            assert!((u.0[c] as f64 - want).abs() < tol, "union {u:?} vs {want}");
            assert!((l.0[c] as f64 - want).abs() < tol, "lazy {l:?} vs {want}");
        }
    }
    // The lazy blend's pdf integrates to 1 and its samples follow it (mean of f/pdf over
    // samples = the albedo, the estimator a renderer relies on).
    let n = 200_000usize;
    let mut rng = 0x1234_5678_9abc_def0u64;
    let mut uni = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut est = [0.0f64; 3];
    for _ in 0..n {
        let smp = lazy.sample(wi, [uni(), uni(), uni()]).unwrap();
        let p = lazy.pdf(wi, smp.wo);
        assert!(
            (p - smp.pdf).abs() <= 1e-9 * p.max(1e-12),
            "{p} vs {}",
            smp.pdf
        );
        for (e, w) in est.iter_mut().zip(smp.weight.0) {
            *e += w as f64 / n as f64;
        }
    }
    let alb = lazy.albedo(wi);
    for (c, (e, a)) in est.iter().zip(alb.0).enumerate() {
        let a = a as f64;
        assert!(
            (e - a).abs() < 0.02 * a + 1e-3,
            "channel {c}: E[f/pdf] {e} vs albedo {a}"
        );
    }
}
