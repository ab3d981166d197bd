//! Cost per call of finding the grid cell of a direction vector, as a goniometer does for
//! every exit: [`CellLocator::cell_of_vec`] against `Grid::cell_of(Dir::from_vec(v))` (an
//! arccosine and an arctangent), on 4096 random unit vectors, at 2 and 10 degrees.
//!
//! Run: `cargo bench -p filum-core --bench cell_lookup`.

use criterion::{criterion_group, criterion_main, Criterion};
use filum_core::frame::CellLocator;
use filum_core::{Dir, Grid};
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let dirs: Vec<DVec3> = (0..4096)
        .map(|_| {
            let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
            let p = std::f64::consts::TAU * rng.random::<f64>();
            let s = (1.0 - z * z).sqrt();
            DVec3::new(s * p.cos(), s * p.sin(), z)
        })
        .collect();
    for res in [2.0, 10.0] {
        let grid = Grid::from_res_deg(res).unwrap();
        let loc = CellLocator::new(grid);
        let mut g = c.benchmark_group(format!("cell_of_{res}deg"));
        g.throughput(criterion::Throughput::Elements(dirs.len() as u64));
        g.bench_function("angles", |b| {
            b.iter(|| {
                dirs.iter()
                    .map(|v| {
                        let (i, j) = grid.cell_of(Dir::from_vec(black_box(*v)));
                        i + j
                    })
                    .sum::<usize>()
            })
        });
        g.bench_function("locator", |b| {
            b.iter(|| {
                dirs.iter()
                    .map(|v| {
                        let (i, j) = loc.cell_of_vec(black_box(*v));
                        i + j
                    })
                    .sum::<usize>()
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
