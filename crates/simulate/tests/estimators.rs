//! Next-event splatting and exit splitting against binning: the same tables within the noise
//! (round, concave with a lumen, trilobal; rough and smooth; clear and dyed), the white
//! furnace per cell, reciprocity and the mirror within the noise, and thread independence.

mod common;

use common::{fibers, whole_table};
use filum_core::{check, compare, Grid, Table};
use filum_simulate::cross_section::{shapes, CrossSection};
use filum_simulate::goniometer::{simulate_cells, Estimator, Setup};
use filum_simulate::transport::Optics;
use rayon::prelude::*;

fn run(
    cs: &CrossSection,
    optics: &Optics,
    grid: Grid,
    samples: u64,
    seed: u64,
    estimator: Estimator,
) -> (Table, filum_simulate::goniometer::SimulationReport) {
    let setup = Setup {
        estimator,
        ..Setup::plain(cs, optics, grid, samples, seed)
    };
    whole_table(&setup)
}

#[test]
fn splat_and_bin_agree_within_the_noise() {
    agree_with_binning(Estimator::Splat);
}

#[test]
fn split_and_bin_agree_within_the_noise() {
    agree_with_binning(Estimator::Split);
}

fn agree_with_binning(estimator: Estimator) {
    let grid = Grid::from_res_deg(30.0).unwrap();
    let e = estimator.name();
    for (name, cs) in fibers() {
        for (alpha, sigma) in [(0.1, 0.0), (0.3, 0.03), (0.0, 0.03)] {
            let o = Optics {
                alpha,
                ..Optics::smooth(1.55, [sigma, 2.0 * sigma, 4.0 * sigma])
            };
            let (b, rb) = run(&cs, &o, grid, 1500, 1, Estimator::Bin);
            let (s, rs) = run(&cs, &o, grid, 1500, 2, estimator);
            if alpha == 0.0 && estimator == Estimator::Splat {
                // Delta lobes are binned: splatting changes nothing but the seed.
                let (s1, _) = run(&cs, &o, grid, 1500, 1, Estimator::Splat);
                assert_eq!(b.values(), s1.values(), "{name}: smooth tables differ");
            }
            let d = compare::table_nrmse(&b, &s).unwrap();
            // Each table's own noise is its split-half figure over sqrt(2); the difference of
            // two independent tables carries both.
            let noise = ((rb.split_half_nrmse.powi(2) + rs.split_half_nrmse.powi(2)) / 2.0).sqrt();
            eprintln!(
                "{name} alpha {alpha} sigma {sigma}: nrmse {d:.4}, noise bin {:.4} {e} {:.4}",
                rb.split_half_nrmse, rs.split_half_nrmse
            );
            assert!(
                d <= 1.5 * noise,
                "{name} alpha {alpha} sigma {sigma}: {e} vs bin {d} against noise {noise}"
            );
        }
    }
}

#[test]
fn splatted_white_furnace_keeps_every_cell() {
    white_furnace_keeps_every_cell(Estimator::Splat, 0.015);
}

#[test]
fn split_white_furnace_keeps_every_cell() {
    // A split path still carries its whole weight or nothing on: only the exits' directions
    // are spread, so a cell's total has binning's noise.
    white_furnace_keeps_every_cell(Estimator::Split, 0.015);
}

fn white_furnace_keeps_every_cell(estimator: Estimator, tolerance: f64) {
    // Incoming cells from the pole to the equator on a 10-degree grid, where the lobes of
    // alpha 0.3 span several cells: every path's energy is in the table in expectation, each
    // incoming cell's albedo with the losses is 1 within its noise, and their mean within 2e-3.
    let grid = Grid::from_res_deg(10.0).unwrap();
    let o = Optics {
        alpha: 0.3,
        ..Optics::smooth(1.55, [0.0; 3])
    };
    let fibers = fibers();
    let cases: Vec<(usize, usize, u64)> = (0..fibers.len())
        .flat_map(|f| {
            [0, 1, 3, 6, 8, 11, 17]
                .into_iter()
                .flat_map(move |row| [3, 4].map(move |seed| (f, row, seed)))
        })
        .collect();
    // One incoming cell per case, the cases in parallel (each cell's paths depend only on its
    // seed, so the figures do not depend on the order).
    let totals: Vec<f64> = cases
        .par_iter()
        .map(|&(f, row, seed)| {
            let (name, cs) = &fibers[f];
            let k = row * grid.n_phi + 5;
            let setup = Setup {
                estimator,
                ..Setup::plain(cs, &o, grid, 20_000, seed)
            };
            let part = simulate_cells(&setup, k..k + 1, &|_| {}, None).unwrap();
            let albedo: f64 = (0..grid.cells())
                .map(|c| {
                    let v = &part.values[3 * c..3 * c + 3];
                    (v[0] + v[1] + v[2]) as f64 / 3.0 * grid.cell_solid_angle(c / grid.n_phi)
                })
                .sum();
            let s = &part.sums;
            let total = albedo + s.microfacet_loss + s.lost + s.missed;
            // Next-event estimation gives each path the expected energy of every exit it
            // might take, not the one it takes: a path's total varies (sd about 0.6 here),
            // so a cell's sum has the noise 0.6 / sqrt(paths) = 0.004 that binning lacks.
            assert!(
                (total - 1.0).abs() < tolerance,
                "{name}, incoming cell {k}: albedo {albedo} + losses = {total}"
            );
            total - 1.0
        })
        .collect();
    let (sum, count) = (totals.iter().sum::<f64>(), totals.len());
    // Over all 42 cells the noise is 0.0006: the mean must be 1 to 2e-3 (it is 6e-4).
    let mean = sum / count as f64;
    assert!(mean.abs() < 2e-3, "mean albedo + losses - 1 = {mean}");
}

#[test]
fn splatted_tables_are_reciprocal_mirror_symmetric_and_thread_independent() {
    symmetric_and_thread_independent(Estimator::Splat);
}

#[test]
fn split_tables_are_reciprocal_mirror_symmetric_and_thread_independent() {
    symmetric_and_thread_independent(Estimator::Split);
}

fn symmetric_and_thread_independent(estimator: Estimator) {
    let grid = Grid::from_res_deg(20.0).unwrap();
    let cs = CrossSection::new(shapes::ellipse(24.0, 16.0, 128), vec![]).unwrap();
    let o = Optics {
        alpha: 0.1,
        ..Optics::smooth(1.55, [0.0, 0.02, 0.04])
    };
    let [(t1, r1), _] =
        filum_testing::on_one_and_two_threads(|| run(&cs, &o, grid, 1500, 9, estimator));
    let noise = r1.split_half_nrmse;
    let (m, rec) = (check::mirror_nrmse(&t1), check::reciprocity_nrmse(&t1));
    eprintln!(
        "{}: split_half {noise:.4}, mirror {m:.4}, reciprocity {rec:.4}",
        estimator.name()
    );
    assert!(m < 1.5 * noise, "mirror_nrmse {m} vs noise {noise}");
    assert!(
        rec < 1.5 * noise,
        "reciprocity_nrmse {rec} vs noise {noise}"
    );
}
