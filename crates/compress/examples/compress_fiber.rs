//! Compression used as a library: tabulate a fiber, fit Gaussian mixtures, measure the error,
//! and importance-sample the compact model through the common `Bcsdf` interface.
//!
//! Run: `cargo run --release -p filum-compress --example compress_fiber`

use filum_compress::{file, fit_table, FitOptions};
use filum_core::{compare, Bcsdf, Dir};
use filum_simulate::{ChiangFiber, ChiangParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let fiber = ChiangFiber::new(ChiangParams {
        beta_m: 0.3,
        beta_n: 0.4,
        sigma_a: [0.1, 0.4, 0.9],
        ..Default::default()
    })?;
    let table = fiber.table(6.0)?;
    let (model, report) = fit_table(&table, &FitOptions::with_components(8), &|_| {})?;
    let errors = compare::compare(&table, &model, 10.0);
    println!(
        "{} nodes (mirror {}, circular {}) in {:.2} s: {} bytes vs {} MB, nrmse {:.4}, edge {:?}",
        report.nodes,
        report.mirror,
        report.circular,
        report.seconds,
        file::to_bytes(&model).len(),
        table.value_bytes() / 1_000_000,
        errors.nrmse,
        errors.edge_nrmse
    );
    let wi = Dir::from_degrees(70.0, 30.0);
    let n = 100_000;
    let mut mean = [0.0f64; 3];
    for k in 0..n {
        let u = [
            (k as f64 + 0.5) / n as f64,
            (k as f64 * 0.618_033_988_7).fract(),
            (k as f64 * 0.414_213_562_4).fract(),
        ];
        let s = model.sample(wi, u)?;
        for (m, w) in mean.iter_mut().zip(s.weight.0) {
            *m += w as f64 / n as f64;
        }
    }
    println!(
        "mean sample weight {mean:.4?} = albedo {:?}",
        model.albedo(wi).0
    );
    Ok(())
}
