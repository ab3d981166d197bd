//! Cost of the three microsurface walks into which exit splitting turns one of cotton's rough
//! interfaces at 2 degrees (alpha 0.1): `microsurface::walk` three times, one after another,
//! against `microsurface::walk_many`, which takes the three through their first facet side by
//! side; arriving from the air (`entry`, index 1.55 below) and from the fiber (`exit`), from
//! 4096 directions within 87 degrees of the normal.
//!
//! Run: `cargo bench -p filum-simulate --bench walk_calls` (docs/simulate-measurements.md
//! quotes it).
use criterion::{criterion_group, criterion_main, Criterion};
use filum_simulate::microsurface::{walk, walk_many};
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let dirs: Vec<DVec3> = (0..4096)
        .map(|_| {
            let cz: f64 = 0.05 + 0.95 * rng.random::<f64>();
            let p: f64 = std::f64::consts::TAU * rng.random::<f64>();
            let s = (1.0 - cz * cz).sqrt();
            DVec3::new(s * p.cos(), s * p.sin(), cz)
        })
        .collect();
    let mut g = c.benchmark_group("walks3");
    for (name, eta) in [("entry", 1.55), ("exit", 1.0 / 1.55)] {
        let mut i = 0usize;
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        g.bench_function(format!("loop_{name}"), |b| {
            b.iter(|| {
                i = (i + 1) & 4095;
                let mut acc = DVec3::ZERO;
                for _ in 0..3 {
                    if let Some((w, _)) = walk(dirs[i], 0.1, eta, || r.random()) {
                        acc += w;
                    }
                }
                black_box(acc)
            })
        });
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        g.bench_function(format!("many_{name}"), |b| {
            b.iter(|| {
                i = (i + 1) & 4095;
                let mut out = [None; 3];
                walk_many(dirs[i], 0.1, eta, &mut || r.random(), &mut out);
                let mut acc = DVec3::ZERO;
                for (w, _) in out.iter().flatten() {
                    acc += *w;
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
