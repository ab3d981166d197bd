//! Cost per call of the analytic Chiang fiber as a BCSDF (`eval`, `pdf`, `sample`) across
//! azimuthal roughnesses, from the default `beta_n` 0.3 to glossy fibers whose lobes need
//! hundreds to thousands of offsets across the width. The directions are random pairs (`eval`,
//! `pdf`) and the sampler's own (`sample`, which evaluates `f` and the pdf at its direction).
//!
//! Run: `cargo bench -p filum-simulate --bench chiang_calls` (docs/render.md quotes it).

use criterion::{criterion_group, criterion_main, Criterion};
use filum_core::{Bcsdf, Dir};
use filum_simulate::{ChiangBcsdf, ChiangFiber, ChiangParams};
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let dirs: Vec<Dir> = (0..4096)
        .map(|_| {
            Dir::new(
                (1.0 - 2.0 * rng.random::<f64>()).acos(),
                rng.random::<f64>() * std::f64::consts::TAU,
            )
        })
        .collect();
    let us: Vec<[f64; 3]> = (0..4096)
        .map(|_| [rng.random(), rng.random(), rng.random()])
        .collect();
    let mut g = c.benchmark_group("chiang");
    // Short runs: the figures quoted are ratios within one run.
    g.sample_size(20)
        .measurement_time(std::time::Duration::from_secs(2));
    for beta_n in [0.3, 0.1, 0.05, 0.02, 0.005] {
        let fiber = ChiangFiber::new(ChiangParams {
            alpha_deg: 2.0,
            sigma_a: [0.1, 0.2, 0.4],
            beta_n,
            ..Default::default()
        })
        .unwrap();
        let b = ChiangBcsdf::with_default_offsets(fiber);
        eprintln!("beta_n {beta_n}: {} offsets", b.n_offsets());
        let mut i = 0usize;
        g.bench_function(format!("eval_beta_n_{beta_n}"), |bn| {
            bn.iter(|| {
                i = (i + 1) & 4095;
                black_box(b.eval(dirs[i], dirs[(i * 13) & 4095]))
            })
        });
        g.bench_function(format!("pdf_beta_n_{beta_n}"), |bn| {
            bn.iter(|| {
                i = (i + 1) & 4095;
                black_box(b.pdf(dirs[i], dirs[(i * 13) & 4095]))
            })
        });
        g.bench_function(format!("sample_beta_n_{beta_n}"), |bn| {
            bn.iter(|| {
                i = (i + 1) & 4095;
                black_box(b.sample(dirs[i], us[(i * 7) & 4095]))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
