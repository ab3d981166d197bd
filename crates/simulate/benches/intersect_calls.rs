//! Cost per call of a cross-section's ray crossing (`CrossSection::intersect`), a quarter of a
//! polygon fiber's trace, on the presets' outlines. The rays are those a path casts inside the
//! material: each starts where a ray from outside enters the outline (a random azimuth and
//! offset across the width the outline shows) and leaves in a random direction of the inward
//! half-plane, with the transport's own `t_min` (a millionth of the diameter). Each preset
//! twice: `grid/` walks the edge grid (`intersect`, as a ray that does not start on an edge
//! does), `views/` tests the edges the ray's starting edge sees in its direction
//! (`intersect_from`, as the transport does after its first crossing).
//!
//! Run: `cargo bench -p filum-simulate --bench intersect_calls` (docs/simulate.md quotes it).

use criterion::{criterion_group, criterion_main, Criterion};
use filum_simulate::fiber;
use rand::{RngExt, SeedableRng};
use std::f64::consts::{PI, TAU};
use std::hint::black_box;

/// A ray: origin, unit direction, `t_min`, the edge it starts on.
type Ray = ([f64; 2], [f64; 2], f64, u32);

fn inner_rays(cs: &filum_simulate::cross_section::CrossSection, n: usize) -> Vec<Ray> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let d_ref = cs.reference_diameter();
    let mut rays = Vec::with_capacity(n);
    while rays.len() < n {
        let phi = rng.random::<f64>() * TAU;
        let d = [phi.cos(), phi.sin()];
        let (lo, hi) = cs.extent(d);
        let h = lo + (hi - lo) * rng.random::<f64>();
        let o = [
            -2.0 * d_ref * d[0] - h * d[1],
            -2.0 * d_ref * d[1] + h * d[0],
        ];
        let Some(hit) = cs.intersect(o, d, 0.0) else {
            continue;
        };
        let p = [o[0] + hit.t * d[0], o[1] + hit.t * d[1]];
        // A direction into the material: within a right angle of the inward normal.
        let a = hit.normal[1].atan2(hit.normal[0]) + PI + (rng.random::<f64>() - 0.5) * PI;
        rays.push((p, [a.cos(), a.sin()], 1e-6 * d_ref, hit.edge));
    }
    rays
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("intersect");
    g.sample_size(30)
        .measurement_time(std::time::Duration::from_secs(2));
    for preset in ["cotton", "silk", "nylon", "viscose"] {
        let (cs, _) = fiber::load(preset).unwrap().build(0.0).unwrap();
        let rays = inner_rays(&cs, 4096);
        let mut i = 0usize;
        g.bench_function(format!("grid/{preset}"), |b| {
            b.iter(|| {
                i = (i + 1) & 4095;
                let (o, d, t_min, _) = rays[i];
                black_box(cs.intersect(o, d, t_min))
            })
        });
        g.bench_function(format!("views/{preset}"), |b| {
            b.iter(|| {
                i = (i + 1) & 4095;
                let (o, d, t_min, from) = rays[i];
                black_box(cs.intersect_from(from, o, d, t_min))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
