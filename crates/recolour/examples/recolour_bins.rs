//! The error of the recolourable record's length bins alone, with the library:
//! `cargo run --release -p filum-recolour --example recolour_bins -- [FIBER] [RES] [SAMPLES]`.
//!
//! With Russian roulette off, a dyed simulation and the clear recolourable one draw the same
//! uniforms (roulette is the only step that looks at the weight), so they trace the same paths
//! and differ only by how the record summarises each cell's path lengths: the nrmse printed is
//! the representation's error with no Monte Carlo noise in it, per number of bins and DoS.
//! With `EDGES=1` in the environment it also measures other placements of 4 bins (edges in
//! units of the reference diameter), the comparison behind [`default_edges`].

use filum_core::compare::table_nrmse;
use filum_core::Grid;
use filum_recolour::recolourable::{default_edges, record_with, Settings};
use filum_simulate::goniometer::{assemble, simulate_cells, Setup};
use filum_simulate::sampler::Sampler;

fn main() -> filum_core::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let fiber = filum_simulate::fiber::load(args.first().map_or("cotton", |s| s.as_str()))?;
    let res: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let samples: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let grid = Grid::from_res_deg(res)?;
    let (cs, base) = fiber.build(0.0)?;
    let optics = filum_simulate::transport::Optics {
        roulette: filum_simulate::transport::Roulette::Off,
        ..base
    };
    let dos_list = [0.3, 1.0, 3.0, 8.0];
    let mut brute = Vec::new();
    for &dos in &dos_list {
        let mut o = optics;
        o.sigma_a = fiber.build(dos)?.1.sigma_a;
        let setup = Setup {
            estimator: filum_simulate::goniometer::Estimator::Bin,
            ..Setup::plain(&cs, &o, grid, samples, 3)
        };
        let part = simulate_cells(&setup, 0..grid.cells(), &|_| {}, None)?;
        let source = filum_core::Source {
            kind: "simulated".into(),
            model: fiber.name.clone(),
            params: serde_json::Value::Null,
        };
        brute.push(assemble(setup.table_meta(source), vec![part])?.0);
    }
    let s = Settings {
        tracing: filum_simulate::job::Tracing {
            grid,
            samples,
            seed: 3,
            symmetry: false,
            estimator: filum_simulate::goniometer::Estimator::Bin,
            reciprocal: false,
            sampler: Sampler::Sobol,
        },
        bins: 0,
    };
    print!("{:>5} {:>7}", "bins", "floats");
    for d in dos_list {
        print!("  DoS {d:<5}");
    }
    println!();
    let d = cs.reference_diameter();
    let mut variants: Vec<(String, Vec<f64>)> = [1, 2, 3, 4, 6, 8, 16]
        .iter()
        .map(|&b| (format!("{b}"), default_edges(d, b)))
        .collect();
    if std::env::var_os("EDGES").is_some() {
        for e in [
            vec![1.0, 2.0, 4.0],
            vec![1.5, 3.0, 6.0],
            vec![1.2, 2.5, 5.0],
            vec![1.0, 2.5, 6.0],
            vec![1.5, 4.0, 10.0],
            vec![2.0, 4.0, 8.0],
        ] {
            variants.push((format!("{e:?}"), e.iter().map(|x| x * d).collect()));
        }
    }
    for (label, edges) in variants {
        let bins = label;
        let (rec, _) = record_with(&fiber, &cs, &optics, &edges, &s)?;
        print!("{bins:>5} {:>7}", rec.floats_per_cell());
        for (d, b) in dos_list.iter().zip(&brute) {
            print!("  {:<9.2e}", table_nrmse(b, &rec.at_dos(*d, None)?)?);
        }
        println!();
    }
    Ok(())
}
