//! Cost per call of the analytic Chiang fiber as a BCSDF (`eval`, `pdf`, `sample`) across
//! azimuthal roughnesses, from the default `beta_n` 0.3 to glossy fibers whose lobes need
//! hundreds to thousands of offsets across the width. The directions are random pairs (`eval`,
//! `pdf`) and the sampler's own (`sample`, which evaluates `f` and the pdf at its direction).
//!
//! Run: `cargo bench -p filum-simulate --bench chiang_calls` (docs/render.md quotes it).

use criterion::{criterion_group, criterion_main, Criterion};
use filum_core::Bcsdf;
use filum_simulate::{ChiangBcsdf, ChiangFiber, ChiangParams};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (dirs, us) = filum_testing::random_queries(4096, 5);
    // The three calls, each on index i of the direction (and uniform) lists.
    type Call<'a> = Box<dyn Fn(&ChiangBcsdf, usize) + 'a>;
    let calls: [(&str, Call); 3] = [
        (
            "eval",
            Box::new(|b, i| {
                black_box(b.eval(dirs[i], dirs[(i * 13) & 4095]));
            }),
        ),
        (
            "pdf",
            Box::new(|b, i| {
                black_box(b.pdf(dirs[i], dirs[(i * 13) & 4095]));
            }),
        ),
        (
            "sample",
            Box::new(|b, i| {
                let _ = black_box(b.sample(dirs[i], us[(i * 7) & 4095]));
            }),
        ),
    ];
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
        for (call, run) in &calls {
            let mut i = 0usize;
            g.bench_function(format!("{call}_beta_n_{beta_n}"), |bn| {
                bn.iter(|| {
                    i = (i + 1) & 4095;
                    run(&b, i)
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
