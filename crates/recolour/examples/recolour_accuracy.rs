//! One recolourable simulation against brute-force simulations at several depths of shade,
//! with the library alone: `cargo run --release -p filum-recolour --example recolour_accuracy
//! -- [FIBER] [RES_DEG] [SAMPLES] [BINS]` (defaults: cotton 10 4000 4).
//!
//! Prints, per DoS, the recoloured table's nrmse against the brute-force one and the
//! brute-force table's own noise (`split_half_nrmse / sqrt 2`): recolouring is exact up to its
//! length bins, so the first should sit near `sqrt(2)` times the second (two independent
//! noisy tables), whatever the DoS.

use filum_core::compare::table_nrmse;
use filum_core::Grid;
use filum_recolour::recolourable::{self, Settings};
use filum_recolour::sweep;

fn main() -> filum_core::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let fiber = filum_simulate::fiber::load(args.first().map_or("cotton", |s| s.as_str()))?;
    let res: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let samples: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4000);
    let bins: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(4);
    let grid = Grid::from_res_deg(res)?;
    let t0 = std::time::Instant::now();
    let (rec, report) = recolourable::simulate(
        &fiber,
        &Settings {
            tracing: sweep::Settings::preferred(&fiber, grid, samples, 11, true)?,
            bins,
        },
        &|_| {},
        None,
    )?;
    println!(
        "{}: recolourable record, {bins} bins ({} floats per cell), {:.1} s, clear split_half_nrmse {:.4}",
        fiber.name,
        rec.floats_per_cell(),
        t0.elapsed().as_secs_f64(),
        report.split_half_nrmse
    );
    let s = sweep::Settings::preferred(&fiber, grid, samples, 1, true)?;
    for dos in [0.0, 0.3, 1.0, 3.0, 8.0] {
        let (brute, r) = sweep::simulate_at(&fiber, dos, &s, &|_| {}, None)?;
        let t1 = std::time::Instant::now();
        let rc = rec.at_dos(dos, None)?;
        let secs = t1.elapsed().as_secs_f64();
        println!(
            "DoS {dos:>4}: recoloured in {secs:.3} s, nrmse vs brute force {:.4}, brute-force noise {:.4}",
            table_nrmse(&brute, &rc)?,
            r.split_half_nrmse / std::f64::consts::SQRT_2
        );
    }
    Ok(())
}
