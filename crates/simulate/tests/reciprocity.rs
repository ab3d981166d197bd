//! Reciprocal estimates (`filum simulate --reciprocity`) against forward-only tables: the same
//! table within the noise (round, concave with a lumen, trilobal; rough and smooth; clear and
//! dyed; binned and split exits; with and without symmetries), an honest split-half noise,
//! the white furnace, less noise than forward tables, thread independence, and the runs that
//! cannot be reciprocal refused.

mod common;

use common::{fibers, whole_table};
use filum_core::{check, compare, Grid, Table};
use filum_simulate::cross_section::{shapes, CrossSection};
use filum_simulate::goniometer::{simulate_cells, Estimator, Setup, SimulationReport};
use filum_simulate::symmetry::FiberSymmetry;
use filum_simulate::transport::Optics;

/// The kidney of the tests below (concave, mirror symmetric) with rough interfaces of
/// roughness `alpha` and a light dye.
fn kidney(alpha: f64) -> (CrossSection, Optics) {
    let cs = CrossSection::new(shapes::kidney(24.0, 14.0, 0.3, 128), vec![]).unwrap();
    let o = Optics {
        alpha,
        ..Optics::smooth(1.55, [0.0, 0.02, 0.04])
    };
    (cs, o)
}

/// The split-exit runs of `cs` on the 20-degree grid, without and with its symmetries.
fn split_runs<'a>(cs: &'a CrossSection, optics: &'a Optics, samples: u64) -> [Run<'a>; 2] {
    [false, true].map(|symmetric| Run {
        cs,
        optics,
        grid: Grid::from_res_deg(20.0).unwrap(),
        samples,
        symmetric,
        estimator: Estimator::Split,
    })
}

struct Run<'a> {
    cs: &'a CrossSection,
    optics: &'a Optics,
    grid: Grid,
    samples: u64,
    symmetric: bool,
    estimator: Estimator,
}

impl Run<'_> {
    fn setup(&self, seed: u64, reciprocal: bool) -> Setup<'_> {
        Setup {
            symmetry: if self.symmetric {
                FiberSymmetry::detect(self.cs, self.optics)
            } else {
                FiberSymmetry::none()
            },
            estimator: self.estimator,
            reciprocal,
            ..Setup::plain(self.cs, self.optics, self.grid, self.samples, seed)
        }
    }

    fn table(&self, seed: u64, reciprocal: bool) -> (Table, SimulationReport) {
        whole_table(&self.setup(seed, reciprocal))
    }
}

#[test]
fn reciprocal_and_forward_tables_agree_within_the_noise() {
    // Each case: the forward table (seed 1) against the reciprocal one (seed 2); the nrmse of
    // their difference within 1.5x their combined noise. The reciprocal tables are also less
    // noisy: over all cases their variance is at most 0.8x the forward tables'.
    let grid = Grid::from_res_deg(30.0).unwrap();
    let (mut var_f, mut var_r) = (0.0, 0.0);
    for (name, cs) in fibers() {
        for (alpha, sigma) in [(0.1, 0.0), (0.3, 0.03), (0.0, 0.03)] {
            let o = Optics {
                alpha,
                ..Optics::smooth(1.55, [sigma, 2.0 * sigma, 4.0 * sigma])
            };
            for (estimator, symmetric) in [(Estimator::Bin, false), (Estimator::Split, true)] {
                let run = Run {
                    cs: &cs,
                    optics: &o,
                    grid,
                    samples: 1500,
                    symmetric,
                    estimator,
                };
                let (f, rf) = run.table(1, false);
                let (r, rr) = run.table(2, true);
                let d = compare::table_nrmse(&f, &r).unwrap();
                let noise =
                    ((rf.split_half_nrmse.powi(2) + rr.split_half_nrmse.powi(2)) / 2.0).sqrt();
                let e = estimator.name();
                eprintln!(
                    "{name} alpha {alpha} sigma {sigma} {e} symmetric {symmetric}: nrmse {d:.4}, \
                     noise forward {:.4} reciprocal {:.4}",
                    rf.split_half_nrmse, rr.split_half_nrmse
                );
                assert!(
                    d <= 1.5 * noise,
                    "{name} alpha {alpha} sigma {sigma} {e}: reciprocal vs forward {d} against \
                     noise {noise}"
                );
                var_f += rf.split_half_nrmse.powi(2);
                var_r += rr.split_half_nrmse.powi(2);
            }
        }
    }
    eprintln!("variance ratio, reciprocal / forward: {:.3}", var_r / var_f);
    assert!(var_r < 0.8 * var_f, "{var_r} against {var_f}");
}

#[test]
fn the_split_half_noise_of_a_reciprocal_table_is_its_error() {
    // Two independent reciprocal tables differ by sqrt(2) times one table's noise, which is
    // its split-half figure over sqrt(2); the figure must describe the stored table although
    // no half table is kept (the weighted sums of docs/simulate.md). A kidney at 20 degrees,
    // with and without its symmetries.
    let (cs, o) = kidney(0.2);
    for run in split_runs(&cs, &o, 4000) {
        let symmetric = run.symmetric;
        let ((a, ra), (b, rb)) = (run.table(1, true), run.table(2, true));
        let measured = compare::table_nrmse(&a, &b).unwrap() / std::f64::consts::SQRT_2;
        let claimed = 0.5 * (ra.split_half_nrmse + rb.split_half_nrmse) / std::f64::consts::SQRT_2;
        eprintln!("symmetric {symmetric}: claimed {claimed:.4}, measured {measured:.4}");
        assert!(
            (claimed / measured - 1.0).abs() < 0.15,
            "symmetric {symmetric}: claimed noise {claimed:.4}, measured {measured:.4}"
        );
    }
}

#[test]
fn a_lossless_reciprocal_table_keeps_the_energy_and_is_reciprocal() {
    // A clear, rough, multiple-scattering ellipse: every incoming cell's albedo is 1 within
    // its noise and the mean over cells within 3e-3 (in expectation each entry is the
    // forward one, so the furnace holds as for binning, with more noise per cell: the
    // reciprocal estimates of a row come from every other cell). Its reciprocity figure is
    // smaller than a forward table's.
    let cs = CrossSection::new(shapes::ellipse(24.0, 16.0, 128), vec![]).unwrap();
    let o = Optics {
        alpha: 0.3,
        ..Optics::smooth(1.55, [0.0; 3])
    };
    let grid = Grid::from_res_deg(20.0).unwrap();
    let run = Run {
        cs: &cs,
        optics: &o,
        grid,
        samples: 6000,
        symmetric: true,
        estimator: Estimator::Split,
    };
    let (t, r) = run.table(3, true);
    let (f, _) = run.table(3, false);
    let albedo = t.albedo_per_cell();
    let losses = r.microfacet_loss + r.energy_lost + r.missed;
    let mut sum = 0.0;
    for k in 0..grid.cells() {
        let a = (albedo[3 * k] + albedo[3 * k + 1] + albedo[3 * k + 2]) / 3.0 + losses;
        assert!(
            (a - 1.0).abs() < 0.03,
            "incoming cell {k}: albedo + losses {a}"
        );
        sum += a - 1.0;
    }
    let mean = sum / grid.cells() as f64;
    assert!(mean.abs() < 3e-3, "mean albedo + losses - 1 = {mean}");
    let (rec, fwd) = (check::reciprocity_nrmse(&t), check::reciprocity_nrmse(&f));
    eprintln!("reciprocity nrmse: reciprocal {rec:.4}, forward {fwd:.4}");
    assert!(rec < 0.5 * fwd, "reciprocal {rec} against forward {fwd}");
}

#[test]
fn reciprocal_tables_do_not_depend_on_the_thread_count() {
    let (cs, o) = kidney(0.1);
    for run in split_runs(&cs, &o, 600) {
        let [(_, r1), (_, r2)] = filum_testing::on_one_and_two_threads(|| run.table(9, true));
        assert_eq!(r1.split_half_nrmse, r2.split_half_nrmse);
    }
}

#[test]
fn runs_that_cannot_be_reciprocal_are_refused() {
    let cs = CrossSection::circle(20.0).unwrap();
    let o = Optics {
        alpha: 0.1,
        ..Optics::smooth(1.55, [0.0; 3])
    };
    let grid = Grid::from_res_deg(30.0).unwrap();
    let run = Run {
        cs: &cs,
        optics: &o,
        grid,
        samples: 10,
        symmetric: false,
        estimator: Estimator::Bin,
    };
    let setup = run.setup(1, true);
    let e = simulate_cells(&setup, 0..5, &|_| {}, None).unwrap_err();
    assert!(e.to_string().contains("need the whole table"), "{e}");
    let splat = Setup {
        estimator: Estimator::Splat,
        ..setup
    };
    let e = simulate_cells(&splat, 0..grid.cells(), &|_| {}, None).unwrap_err();
    assert!(e.to_string().starts_with("reciprocity = on"), "{e}");
}

#[test]
fn where_every_entry_pairs_with_itself_the_reciprocal_run_is_the_forward_run() {
    // A smooth circle traced with its symmetries: every exit lies on the specular cone, in
    // the mirror row of its incoming cell, which the z-mirror puts in the same orbit; so no
    // entry has an independent reciprocal estimate, and the run must give the forward table
    // and the same noise figure (up to the f32 rounding of a different summation order).
    let cs = CrossSection::circle(20.0).unwrap();
    let o = Optics::smooth(1.55, [0.0, 0.03, 0.06]);
    let run = Run {
        cs: &cs,
        optics: &o,
        grid: Grid::from_res_deg(30.0).unwrap(),
        samples: 1500,
        symmetric: true,
        estimator: Estimator::Split,
    };
    let ((f, rf), (r, rr)) = (run.table(2, false), run.table(2, true));
    for (a, b) in f.values().iter().zip(r.values()) {
        assert!((a - b).abs() <= 1e-5 * a.abs().max(1e-3), "{a} against {b}");
    }
    assert!(
        (rf.split_half_nrmse - rr.split_half_nrmse).abs() < 1e-6,
        "{} against {}",
        rf.split_half_nrmse,
        rr.split_half_nrmse
    );
}
