//! The foundation used as a library: tabulate the analytic reference fiber, write and reopen
//! the table file (memory-mapped), check its physics, and importance-sample it through the
//! common `Bcsdf` interface.
//!
//! Run: `cargo run --release -p filum-simulate --example reference_fiber`

use filum_core::{check, file, Bcsdf, Dir, Interp, SamplerKind, TabulatedBcsdf};
use filum_simulate::{ChiangFiber, ChiangParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let fiber = ChiangFiber::new(ChiangParams {
        beta_m: 0.25,
        alpha_deg: 2.0,
        sigma_a: [0.1, 0.5, 1.2],
        ..Default::default()
    })?;
    let table = fiber.table(6.0)?;

    let path = std::env::temp_dir().join("filum-example.filum");
    file::write_table(&path, &table)?;
    let table = file::open_table_checked(&path)?;
    println!(
        "{}: {} MB, mapped: {}",
        path.display(),
        table.value_bytes() / 1_000_000,
        table.is_mapped()
    );

    let r = check::check(&table);
    println!(
        "albedo {:?}; reciprocity_nrmse {:.3}; mirror_nrmse {:.3}",
        r.albedo, r.reciprocity_nrmse, r.mirror_nrmse
    );

    let bcsdf: Box<dyn Bcsdf> = Box::new(TabulatedBcsdf::new(
        table,
        SamplerKind::Cdf,
        Interp::Nearest,
    )?);
    let wi = Dir::from_degrees(60.0, 0.0);
    let n = 100_000;
    let mut mean = 0.0;
    for k in 0..n {
        // A simple stratified sequence stands in for a renderer's sampler.
        let u = [
            (k as f64 + 0.5) / n as f64,
            ((k as f64) * 0.618_033_988_7).fract(),
            ((k as f64) * 0.414_213_562_4).fract(),
        ];
        mean += bcsdf.sample(wi, u)?.weight.mean() as f64 / n as f64;
    }
    println!(
        "mean sample weight {mean:.4} = albedo {:.4}",
        bcsdf.albedo(wi).mean()
    );
    std::fs::remove_file(&path)?;
    Ok(())
}
