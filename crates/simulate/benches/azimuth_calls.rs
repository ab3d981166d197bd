//! Cost per call of a path's azimuth from a uniform: `interface::sin_cos_turns(u)` against
//! libm's `(2 pi u).sin_cos()`, on 4096 uniforms; and of a whole visible-normal sample, which
//! takes one azimuth (a microsurface walk takes one per step).
//!
//! Run: `cargo bench -p filum-simulate --bench azimuth_calls`.

use criterion::{criterion_group, criterion_main, Criterion};
use filum_simulate::interface::{sample_visible_normal, sin_cos_turns};
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let us: Vec<f64> = (0..4096).map(|_| rng.random()).collect();
    let mut g = c.benchmark_group("azimuth");
    g.throughput(criterion::Throughput::Elements(us.len() as u64));
    g.bench_function("libm_sin_cos", |b| {
        b.iter(|| {
            us.iter()
                .map(|u| {
                    let (s, c) = (std::f64::consts::TAU * black_box(*u)).sin_cos();
                    s + c
                })
                .sum::<f64>()
        })
    });
    g.bench_function("sin_cos_turns", |b| {
        b.iter(|| {
            us.iter()
                .map(|u| {
                    let (s, c) = sin_cos_turns(black_box(*u));
                    s + c
                })
                .sum::<f64>()
        })
    });
    let v = DVec3::new(0.6, 0.0, 0.8);
    g.bench_function("visible_normal", |b| {
        b.iter(|| {
            us.windows(2)
                .map(|u| sample_visible_normal(black_box(v), 0.1, u[0], u[1]).z)
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
