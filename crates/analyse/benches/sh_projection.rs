//! Cost of projecting one outgoing slice (one channel) of a 2-degree table onto L = 30 SH
//! levels: filum's separable least-squares transform (real FFT per ring + QR-factored Legendre
//! sums), its reconstruction, and a naive per-cell projection (`c_lm = sum_cells Omega f
//! Y_lm(centre)` with the basis precomputed as a matrix), measured side by side.
//!
//! Run: `cargo bench -p filum-analyse --bench sh_projection`

use criterion::{criterion_group, criterion_main, Criterion};
use filum_analyse::sh::{eval_basis, ShScratch};
use filum_analyse::ShProjector;
use filum_core::{Dir, Grid};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let grid = Grid::from_res_deg(2.0).unwrap();
    let levels = 30;
    let n = levels * levels;
    // A fiber-like slice: a lobe on a cone plus an azimuthal bump.
    let slice: Vec<f64> = (0..grid.cells())
        .map(|k| {
            let d = grid.cell_center(k / grid.n_phi, k % grid.n_phi);
            (-((d.theta - 2.0) / 0.2).powi(2)).exp() * (1.0 + (2.0 * (d.phi.cos() - 1.0)).exp())
        })
        .collect();
    let proj = ShProjector::new(grid, levels).unwrap();
    let mut ws = proj.workspace();
    let mut group = c.benchmark_group("sh_slice_2deg_L30");
    // Short runs (30 samples, 3 s): the figures quoted are ratios within one run.
    group
        .sample_size(30)
        .measurement_time(std::time::Duration::from_secs(3));
    group.bench_function("separable_lstsq_project", |b| {
        b.iter(|| black_box(proj.project(&mut ws, |i, j| slice[i * grid.n_phi + j])))
    });
    group.bench_function("separable_reconstruct", |b| {
        b.iter(|| black_box(proj.reconstruct(&mut ws, levels)))
    });
    // Naive baseline: the basis at every cell centre, then one dot product per coefficient.
    let mut basis = vec![0.0; n * grid.cells()];
    let mut s = ShScratch::new(levels);
    let mut y = vec![0.0; n];
    for k in 0..grid.cells() {
        let d: Dir = grid.cell_center(k / grid.n_phi, k % grid.n_phi);
        eval_basis(levels, d, &mut s, &mut y);
        let w = grid.cell_solid_angle(k / grid.n_phi);
        for a in 0..n {
            basis[a * grid.cells() + k] = y[a] * w;
        }
    }
    let mut coeffs = vec![0.0; n];
    group.bench_function("naive_per_cell_project", |b| {
        b.iter(|| {
            for (a, c) in coeffs.iter_mut().enumerate() {
                *c = basis[a * grid.cells()..(a + 1) * grid.cells()]
                    .iter()
                    .zip(&slice)
                    .map(|(x, f)| x * f)
                    .sum();
            }
            black_box(&coeffs);
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
