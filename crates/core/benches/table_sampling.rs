//! Cost per call of the tabulated BCSDF at the paper's 2-degree resolution: `sample` with the
//! paper's CDF sampler and with the alias table, `pdf`, and `eval` (nearest and quadrilinear).
//! The table is a synthetic fiber-like lobe (a specular cone with an azimuthal lobe), filled
//! in memory: 90 x 180 x 90 x 180 x 3 f32 = 3.1 GB. Memory of each sampler is printed.
//!
//! Run: `cargo bench -p filum-core --bench table_sampling` (add `-- --quick` for a fast pass).

use criterion::{criterion_group, criterion_main, Criterion};
use filum_core::{Bcsdf, Dir, Grid, Interp, SamplerKind, Source, Table, TableMeta, TabulatedBcsdf};
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn synthetic_table(res: f64) -> Table {
    let g = Grid::from_res_deg(res).unwrap();
    let meta = TableMeta::rgb(
        g,
        Source {
            kind: "synthetic".into(),
            model: "cone-lobe".into(),
            params: serde_json::Value::Null,
        },
    );
    Table::from_fn(
        meta,
        |ti, pi, out| {
            let wi = g.cell_center(ti, pi);
            for to in 0..g.n_theta {
                let t_o = (to as f64 + 0.5) * g.dtheta();
                let cone = (-((t_o - (std::f64::consts::PI - wi.theta)) / 0.15).powi(2)).exp();
                for po in 0..g.n_phi {
                    let dphi = (po as f64 + 0.5) * g.dphi() - wi.phi;
                    let az = 0.2
                        + (2.0 * (dphi.cos() - 1.0)).exp()
                        + 0.5 * (3.0 * (-dphi.cos() - 1.0)).exp();
                    let v = (cone * az) as f32;
                    let o = 3 * (to * g.n_phi + po);
                    out[o] = v;
                    out[o + 1] = 0.8 * v;
                    out[o + 2] = 0.5 * v;
                }
            }
        },
        &|_| {},
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let res = std::env::var("FILUM_BENCH_RES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let dirs: Vec<Dir> = (0..4096)
        .map(|_| {
            Dir::new(
                rng.random::<f64>() * std::f64::consts::PI,
                rng.random::<f64>() * std::f64::consts::TAU,
            )
        })
        .collect();
    let us: Vec<[f64; 3]> = (0..4096)
        .map(|_| [rng.random(), rng.random(), rng.random()])
        .collect();
    let mut group = c.benchmark_group(format!("table_{res}deg"));
    // Short runs (30 samples, 3 s): the figures quoted are ratios within one run.
    group
        .sample_size(30)
        .measurement_time(std::time::Duration::from_secs(3));
    for kind in [SamplerKind::Cdf, SamplerKind::Alias] {
        let b = TabulatedBcsdf::new(synthetic_table(res), kind, Interp::Nearest).unwrap();
        b.prebuild_sampler();
        eprintln!(
            "{kind:?}: table {} MB, sampler {} MB built ({} MB for all cells)",
            b.table().value_bytes() / 1_000_000,
            b.sampler_bytes_built() / 1_000_000,
            b.sampler_bytes_full() / 1_000_000
        );
        let mut k = 0usize;
        group.bench_function(format!("sample_{kind:?}"), |bn| {
            bn.iter(|| {
                k = (k + 1) & 4095;
                black_box(b.sample(dirs[k], us[(k * 7) & 4095]))
            })
        });
        group.bench_function(format!("pdf_{kind:?}"), |bn| {
            bn.iter(|| {
                k = (k + 1) & 4095;
                black_box(b.pdf(dirs[k], dirs[(k * 13) & 4095]))
            })
        });
        if kind == SamplerKind::Cdf {
            group.bench_function("eval_nearest", |bn| {
                bn.iter(|| {
                    k = (k + 1) & 4095;
                    black_box(b.eval(dirs[k], dirs[(k * 13) & 4095]))
                })
            });
        }
        drop(b);
    }
    let lin = TabulatedBcsdf::new(synthetic_table(res), SamplerKind::Cdf, Interp::Linear).unwrap();
    let mut k = 0usize;
    group.bench_function("eval_linear", |bn| {
        bn.iter(|| {
            k = (k + 1) & 4095;
            black_box(lin.eval(dirs[k], dirs[(k * 13) & 4095]))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
