//! Projection of a table's outgoing slices onto spherical harmonics, and the error of the
//! truncated expansion for every number of levels at once.
//!
//! **Quadrature: a least-squares fit to the cell averages.** A table holds cell averages, so
//! the natural question is: which combination of the first L levels has cell averages closest
//! to the table, in the `nrmse` norm of docs/conventions.md (cell solid-angle weights)? filum solves
//! exactly that least-squares problem, for every L, with a separable transform:
//!
//! 1. In phi, the cell averages of `cos(m p)` and `sin(m p)` over an equiangular ring are
//!    orthogonal (for `m < n_phi / 2`), and `sum_j f_j integral_cell_j e^{i m p} dp =
//!    K_m conj(F_m)`, with `F` the ring's DFT (realfft) and `K_m = (e^{i m dp} - 1)/(i m)`.
//!    The problem splits into one small problem per signed m.
//! 2. In theta, for each `|m|`, the design matrix `A[i, l] = Theta_lm(i) sqrt(S_m) /
//!    sqrt(Omega_i)` (`Theta_lm(i)` the integral of `P̄_lm(cos t) sin t` over row i, by
//!    24-point Gauss-Legendre; `S_m` the ring norm) is factored once, `A = Q R`, by modified
//!    Gram-Schmidt with re-orthogonalisation. A slice's coefficients in the orthonormal basis
//!    are `q = Q^T y` (Legendre sums), and because the columns are ordered by degree, the
//!    least-squares error with L levels is `|f|^2 - sum_{l < L} sum_m q_lm^2`: one projection
//!    gives the whole error curve. The SH coefficients for a chosen L are `c = R^-1 q`.
//!
//! This is exact for any table whose cells are averages of a band-limited function (the test
//! recovers known coefficients to 1e-6), it needs `L <= n_theta` (the largest level the grid
//! supports), and it avoids the loss of orthogonality of sin(t)-weighted Riemann sums that
//! a known pitfall: the plain cell-averaged basis is not orthonormal on the grid
//! (its residual is reported by [`ShProjector::cell_basis_residual`]); the factored one is to
//! 1e-13.

use crate::legendre::{gauss_legendre, normalised_legendre, tri_index, tri_len};
use crate::sh::sh_index;
use filum_core::{Error, Grid, Result};
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use std::f64::consts::SQRT_2;
use std::sync::Arc;

/// The precomputed transform of one grid and level count.
pub struct ShProjector {
    grid: Grid,
    levels: usize,
    /// Per `|m|`: Q column-major (`L - |m|` columns of `n_theta`), R upper triangular row-major.
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    /// Per `|m|`: the unfactored design matrix, column-major.
    a: Vec<Vec<f64>>,
    /// `sqrt(Omega_i)` per theta row.
    sqrt_omega: Vec<f64>,
    /// `K_m` per `|m|`.
    k_m: Vec<Complex<f64>>,
    /// `sqrt(S_m)` per `|m|`.
    ring_norm: Vec<f64>,
    fft: Arc<dyn RealToComplex<f64>>,
    ifft: Arc<dyn ComplexToReal<f64>>,
}

/// Per-thread buffers, so that projecting a slice allocates nothing.
pub struct Workspace {
    row: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    scratch_fwd: Vec<Complex<f64>>,
    scratch_inv: Vec<Complex<f64>>,
    /// `y` per signed m: index `(m + L - 1) * n_theta + i`.
    y: Vec<f64>,
    /// Orthonormal-basis coefficients, `L^2`, by `sh_index`.
    pub q: Vec<f64>,
    /// Per-degree captured energy.
    pub energy_by_degree: Vec<f64>,
    fitted: Vec<f64>,
}

impl ShProjector {
    /// Refuses a number of levels that `grid` cannot resolve: at most one per theta row.
    pub fn check_levels(grid: Grid, levels: usize) -> Result<()> {
        if levels == 0 || levels > grid.n_theta {
            return Err(Error::input(format!(
                "max_level = {levels}: a {} degree grid supports 1 to {} levels",
                grid.res_deg(),
                grid.n_theta
            )));
        }
        Ok(())
    }

    /// The transform for `levels` levels (degrees `0..levels`) on `grid`.
    pub fn new(grid: Grid, levels: usize) -> Result<Self> {
        Self::check_levels(grid, levels)?;
        let (nt, np) = (grid.n_theta, grid.n_phi);
        let dp = grid.dphi();
        let sqrt_omega: Vec<f64> = (0..nt).map(|i| grid.cell_solid_angle(i).sqrt()).collect();
        // Theta integrals of P̄_lm(cos t) sin t over each row, Gauss-Legendre in t.
        let gl = gauss_legendre(24);
        let mut theta_int = vec![0.0; nt * tri_len(levels)];
        let mut p = vec![0.0; tri_len(levels)];
        for i in 0..nt {
            let (ta, tb) = grid.theta_bounds(i);
            let (mid, half) = (0.5 * (ta + tb), 0.5 * (tb - ta));
            for &(x, w) in &gl {
                let t = mid + half * x;
                normalised_legendre(levels, t.cos(), t.sin(), &mut p);
                let wt = w * half * t.sin();
                for (k, v) in p.iter().enumerate() {
                    theta_int[i * tri_len(levels) + k] += wt * v;
                }
            }
        }
        let mut k_m = Vec::with_capacity(levels);
        let mut ring_norm = Vec::with_capacity(levels);
        for m in 0..levels {
            if m == 0 {
                k_m.push(Complex::new(dp, 0.0));
                ring_norm.push((np as f64 * dp * dp).sqrt());
            } else {
                let mf = m as f64;
                // (e^{i m dp} - 1) / (i m)
                let e = Complex::new((mf * dp).cos() - 1.0, (mf * dp).sin());
                let k = e / Complex::new(0.0, mf);
                // Ring norm of sqrt2 cos(m p) cell integrals: n_p |K_m|^2.
                ring_norm.push((np as f64).sqrt() * k.norm());
                k_m.push(k);
            }
        }
        let mut qs = Vec::with_capacity(levels);
        let mut rs = Vec::with_capacity(levels);
        let mut as_ = Vec::with_capacity(levels);
        for m in 0..levels {
            let cols = levels - m;
            let mut a = vec![0.0; cols * nt];
            for c in 0..cols {
                let l = m + c;
                for i in 0..nt {
                    a[c * nt + i] = theta_int[i * tri_len(levels) + tri_index(l, m)] * ring_norm[m]
                        / sqrt_omega[i];
                }
            }
            let (q, r) = gram_schmidt(&a, nt, cols);
            qs.push(q);
            rs.push(r);
            as_.push(a);
        }
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(np);
        let ifft = planner.plan_fft_inverse(np);
        Ok(ShProjector {
            grid,
            levels,
            q: qs,
            r: rs,
            a: as_,
            sqrt_omega,
            k_m,
            ring_norm,
            fft,
            ifft,
        })
    }

    /// Number of levels.
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Fresh buffers for one thread.
    pub fn workspace(&self) -> Workspace {
        let (nt, np) = (self.grid.n_theta, self.grid.n_phi);
        Workspace {
            row: vec![0.0; np],
            spectrum: self.fft.make_output_vec(),
            scratch_fwd: self.fft.make_scratch_vec(),
            scratch_inv: self.ifft.make_scratch_vec(),
            y: vec![0.0; (2 * self.levels - 1) * nt],
            q: vec![0.0; self.levels * self.levels],
            energy_by_degree: vec![0.0; self.levels],
            fitted: vec![0.0; nt * np],
        }
    }

    /// Projects one channel of one slice (`value(i, j)` for theta row i, phi column j). Fills
    /// `ws.q` and `ws.energy_by_degree`; returns the slice's energy `sum Omega f^2`.
    pub fn project(&self, ws: &mut Workspace, value: impl Fn(usize, usize) -> f64) -> f64 {
        let (nt, np, lv) = (self.grid.n_theta, self.grid.n_phi, self.levels);
        let mut total = 0.0;
        for i in 0..nt {
            let mut e = 0.0;
            for j in 0..np {
                let v = value(i, j);
                ws.row[j] = v;
                e += v * v;
            }
            total += e * self.sqrt_omega[i] * self.sqrt_omega[i];
            self.fft
                .process_with_scratch(&mut ws.row, &mut ws.spectrum, &mut ws.scratch_fwd)
                .expect("FFT buffers have the planned sizes");
            for m in 0..lv {
                let z = self.k_m[m] * ws.spectrum[m].conj();
                let s = self.sqrt_omega[i] / self.ring_norm[m];
                if m == 0 {
                    ws.y[(lv - 1) * nt + i] = z.re * s;
                } else {
                    ws.y[(lv - 1 + m) * nt + i] = SQRT_2 * z.re * s;
                    ws.y[(lv - 1 - m) * nt + i] = SQRT_2 * z.im * s;
                }
            }
        }
        ws.energy_by_degree.iter_mut().for_each(|e| *e = 0.0);
        for mi in 0..2 * lv - 1 {
            let m = mi as i64 - (lv as i64 - 1);
            let a = m.unsigned_abs() as usize;
            let y = &ws.y[mi * nt..(mi + 1) * nt];
            let q = &self.q[a];
            for c in 0..lv - a {
                let col = &q[c * nt..(c + 1) * nt];
                let v: f64 = col.iter().zip(y).map(|(x, y)| x * y).sum();
                let l = a + c;
                ws.q[sh_index(l, m)] = v;
                ws.energy_by_degree[l] += v * v;
            }
        }
        total
    }

    /// The cell averages of the least-squares fit with `levels` levels, after [`Self::project`],
    /// into `ws` (this overwrites the projection's intermediate `y`, not `q`); returns
    /// `(min, max)` of the fitted cells.
    pub fn reconstruct(&self, ws: &mut Workspace, levels: usize) -> (f64, f64) {
        let (nt, np, lv) = (self.grid.n_theta, self.grid.n_phi, self.levels);
        let levels = levels.min(lv);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        // Fitted y per signed m (overwriting the projection's y): y_hat = Q q, as contiguous
        // axpy over Q's columns.
        for mi in 0..2 * lv - 1 {
            let m = mi as i64 - (lv as i64 - 1);
            let a = m.unsigned_abs() as usize;
            let y = &mut ws.y[mi * nt..(mi + 1) * nt];
            y.iter_mut().for_each(|v| *v = 0.0);
            if a >= levels {
                continue;
            }
            let q = &self.q[a];
            for c in 0..levels - a {
                let qv = ws.q[sh_index(a + c, m)];
                for (v, col) in y.iter_mut().zip(&q[c * nt..(c + 1) * nt]) {
                    *v += qv * col;
                }
            }
        }
        for i in 0..nt {
            ws.spectrum
                .iter_mut()
                .for_each(|z| *z = Complex::new(0.0, 0.0));
            let s = 1.0 / self.sqrt_omega[i];
            ws.spectrum[0] = Complex::new(
                ws.y[(lv - 1) * nt + i] * s / self.ring_norm[0] * self.k_m[0].re,
                0.0,
            );
            for a in 1..levels {
                let yp = ws.y[(lv - 1 + a) * nt + i];
                let ym = ws.y[(lv - 1 - a) * nt + i];
                ws.spectrum[a] =
                    self.k_m[a] * Complex::new(yp, -ym) * (SQRT_2 * 0.5 * s / self.ring_norm[a]);
            }
            ws.spectrum[0].im = 0.0;
            if let Some(last) = ws.spectrum.last_mut() {
                last.im = 0.0;
            }
            let row = &mut ws.fitted[i * np..(i + 1) * np];
            self.ifft
                .process_with_scratch(&mut ws.spectrum, row, &mut ws.scratch_inv)
                .expect("FFT buffers have the planned sizes");
            for v in row.iter() {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
        (lo, hi)
    }

    /// The fitted cell values of the last [`Self::reconstruct`], row-major `n_theta x n_phi`.
    pub fn fitted<'a>(&self, ws: &'a Workspace) -> &'a [f64] {
        &ws.fitted
    }

    /// SH coefficients `c = R^-1 q` of the least-squares fit with `levels` levels (from the
    /// orthonormal-basis coefficients `q` of [`Self::project`]), into `out[0..levels^2]`.
    pub fn coefficients(&self, q: &[f64], levels: usize, out: &mut [f64]) {
        let lv = self.levels;
        let levels = levels.min(lv);
        for m in -(levels as i64 - 1)..levels as i64 {
            let a = m.unsigned_abs() as usize;
            let k = levels - a;
            let r = &self.r[a];
            let stride = lv - a;
            for row in (0..k).rev() {
                let mut s = q[sh_index(a + row, m)];
                for col in row + 1..k {
                    s -= r[row * stride + col] * out[sh_index(a + col, m)];
                }
                out[sh_index(a + row, m)] = s / r[row * stride + row];
            }
        }
    }

    /// Largest `|G - I|` of the Gram matrix of the plain cell-averaged SH basis on this grid
    /// (weights: cell solid angles), over degrees below `levels`; and the same for the factored
    /// basis Q. The first shows why a least-squares fit is needed; the second that it is exact.
    pub fn cell_basis_residual(&self, levels: usize) -> (f64, f64) {
        let nt = self.grid.n_theta;
        let (mut plain, mut fact) = (0.0f64, 0.0f64);
        for a in 0..levels.min(self.levels) {
            let cols = levels.min(self.levels) - a;
            for c1 in 0..cols {
                for c2 in 0..cols {
                    let want = if c1 == c2 { 1.0 } else { 0.0 };
                    let dot = |m: &[f64]| -> f64 {
                        (0..nt).map(|i| m[c1 * nt + i] * m[c2 * nt + i]).sum()
                    };
                    plain = plain.max((dot(&self.a[a]) - want).abs());
                    fact = fact.max((dot(&self.q[a]) - want).abs());
                }
            }
        }
        (plain, fact)
    }
}

/// Modified Gram-Schmidt with one re-orthogonalisation pass ("twice is enough"), column-major
/// `n x k`: returns Q (same layout) and R (`k x k` row-major, upper triangular).
fn gram_schmidt(a: &[f64], n: usize, k: usize) -> (Vec<f64>, Vec<f64>) {
    let mut q = a.to_vec();
    let mut r = vec![0.0; k * k];
    for j in 0..k {
        for _pass in 0..2 {
            for p in 0..j {
                let d: f64 = (0..n).map(|i| q[p * n + i] * q[j * n + i]).sum();
                r[p * k + j] += d;
                for i in 0..n {
                    q[j * n + i] -= d * q[p * n + i];
                }
            }
        }
        let norm: f64 = (0..n)
            .map(|i| q[j * n + i] * q[j * n + i])
            .sum::<f64>()
            .sqrt();
        r[j * k + j] = norm;
        for i in 0..n {
            q[j * n + i] /= norm;
        }
    }
    (q, r)
}
