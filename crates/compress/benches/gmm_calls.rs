//! Cost per call of the Gaussian-mixture BCSDF (`eval`, `sample`, `pdf`) against the table's
//! CDF sampler on the same fiber, measured side by side in one run, with both memory
//! footprints. Fiber: the analytic cotton stand-in (Chiang, eta 1.555, beta_m 0.4,
//! beta_n 0.6) at `FILUM_BENCH_RES` degrees (default 2), K = `FILUM_BENCH_K` (default 8).
//!
//! Run: `cargo bench -p filum-compress --bench gmm_calls`

use criterion::{criterion_group, criterion_main, Criterion};
use filum_compress::{fit_table, FitOptions};
use filum_core::{Bcsdf, Interp, SamplerKind, TabulatedBcsdf};
use filum_simulate::{ChiangFiber, ChiangParams};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let res = env("FILUM_BENCH_RES", 2.0);
    let k = env("FILUM_BENCH_K", 8.0) as usize;
    let fiber = ChiangFiber::new(ChiangParams {
        eta: 1.555,
        beta_m: 0.4,
        beta_n: 0.6,
        ..Default::default()
    })
    .unwrap();
    let table = fiber.table(res).unwrap();
    let (model, _) = fit_table(&table, &FitOptions::with_components(k), &|_| {}).unwrap();
    let tab = TabulatedBcsdf::new(table, SamplerKind::Cdf, Interp::Nearest).unwrap();
    let (dirs, us) = filum_testing::random_queries(4096, 5);
    // Warm the table sampler's lazily built distributions for the incoming directions used.
    for d in &dirs {
        let _ = tab.sample(*d, [0.5, 0.5, 0.5]);
    }
    eprintln!(
        "memory: table {} MB + CDF sampler {} MB (all cells); model {} KB in memory, {} KB on disk",
        tab.table().value_bytes() / 1_000_000,
        tab.sampler_bytes_full() / 1_000_000,
        model.memory_bytes() / 1000,
        filum_compress::file::to_bytes(&model).len() / 1000
    );
    let mut g = c.benchmark_group(format!("bcsdf_{res}deg_K{k}"));
    // Short runs (30 samples, 3 s): the figures quoted are ratios within one run.
    g.sample_size(30)
        .measurement_time(std::time::Duration::from_secs(3));
    let reps: [(&str, &dyn Bcsdf); 2] = [("gmm", &model), ("table_cdf", &tab)];
    for (name, b) in reps {
        let mut i = 0usize;
        g.bench_function(format!("{name}_eval"), |bn| {
            bn.iter(|| {
                i = (i + 1) & 4095;
                black_box(b.eval(dirs[i], dirs[(i * 13) & 4095]))
            })
        });
        g.bench_function(format!("{name}_sample"), |bn| {
            bn.iter(|| {
                i = (i + 1) & 4095;
                black_box(b.sample(dirs[i], us[(i * 7) & 4095]))
            })
        });
        g.bench_function(format!("{name}_pdf"), |bn| {
            bn.iter(|| {
                i = (i + 1) & 4095;
                black_box(b.pdf(dirs[i], dirs[(i * 13) & 4095]))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
