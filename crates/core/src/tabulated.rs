//! The tabulated BCSDF: a [`Table`] behind the common [`Bcsdf`] interface, with the paper's
//! baseline importance sampling.
//!
//! Sampling draws an outgoing cell with probability proportional to its energy
//! `mean_c f(I, O) * Omega(O)` (the per-incoming-cell 2D distribution of Aliaga et al.), then a
//! point uniform in the cell's solid angle, so `pdf(wo) = P(O) / Omega(O)`. With nearest-cell
//! lookup the pdf is then exactly proportional to the channel mean of `f`. The per-cell
//! distributions are built lazily, on the first sample from each incoming cell, because at 2
//! degrees all of them take about 1 GB (CDF) or 3 GB (alias) on top of the 3 GB table.

use crate::bcsdf::{Bcsdf, BcsdfSample, SampleError};
use crate::sampling::{AliasTable, Cdf2D};
use crate::{Dir, Error, Grid, Result, Rgb, Table};
use std::sync::OnceLock;

/// How outgoing cells are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SamplerKind {
    /// Marginal CDF over theta rows, then conditional CDF over phi, by binary search (the paper).
    #[default]
    Cdf,
    /// Walker's alias table over all outgoing cells: O(1), more memory.
    Alias,
}

/// How `eval` reads the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interp {
    /// The value of the cells holding `wi` and `wo` (piecewise constant; pdf proportional to f).
    #[default]
    Nearest,
    /// Quadrilinear interpolation between cell centres (periodic in phi, clamped in theta).
    Linear,
}

enum SliceSampler {
    Cdf(Cdf2D),
    Alias(AliasTable),
}

/// A tabulated BCSDF.
pub struct TabulatedBcsdf {
    table: Table,
    grid: Grid,
    albedo: Vec<Rgb>,
    sampler: SamplerKind,
    interp: Interp,
    dists: Vec<OnceLock<SliceSampler>>,
    width: crate::WidthProfile,
}

impl TabulatedBcsdf {
    /// Wraps a table (1 or 3 channels: one channel is used as grey). Computes every incoming
    /// cell's albedo, one pass over the table.
    pub fn new(table: Table, sampler: SamplerKind, interp: Interp) -> Result<Self> {
        let c = table.channels();
        if c != 1 && c != 3 {
            return Err(Error::input(format!(
                "a tabulated BCSDF needs 1 or 3 channels (RGB); this table has {c} ({:?})",
                table.meta().channel_names
            )));
        }
        let raw = table.albedo_per_cell();
        let albedo = raw
            .chunks(c)
            .map(|a| {
                if c == 3 {
                    Rgb([a[0] as f32, a[1] as f32, a[2] as f32])
                } else {
                    Rgb::splat(a[0] as f32)
                }
            })
            .collect();
        let grid = table.grid();
        let dists = (0..grid.cells()).map(|_| OnceLock::new()).collect();
        let width = crate::WidthProfile::from_cells(table.meta().projected_width.clone())
            .map_err(Error::input)?;
        Ok(TabulatedBcsdf {
            table,
            grid,
            albedo,
            sampler,
            interp,
            dists,
            width,
        })
    }

    /// The underlying table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// Albedo of flat incoming cell `k`.
    pub fn cell_albedo(&self, k: usize) -> Rgb {
        self.albedo[k]
    }

    #[inline]
    fn value(&self, ki: usize, ko: usize) -> Rgb {
        let c = self.table.channels();
        let s = &self.table.slice_flat(ki)[ko * c..ko * c + c];
        if c == 3 {
            Rgb([s[0], s[1], s[2]])
        } else {
            Rgb::splat(s[0])
        }
    }

    fn dist(&self, ki: usize) -> &SliceSampler {
        self.dists[ki].get_or_init(|| {
            let g = self.grid;
            let c = self.table.channels();
            let s = self.table.slice_flat(ki);
            let w: Vec<f64> = (0..g.cells())
                .map(|ko| {
                    let m: f64 =
                        s[ko * c..ko * c + c].iter().map(|&v| v as f64).sum::<f64>() / c as f64;
                    m * g.cell_solid_angle(ko / g.n_phi)
                })
                .collect();
            match self.sampler {
                SamplerKind::Cdf => SliceSampler::Cdf(Cdf2D::new(&w, g.n_theta, g.n_phi)),
                SamplerKind::Alias => SliceSampler::Alias(AliasTable::new(&w)),
            }
        })
    }

    /// Builds every incoming cell's distribution now (in parallel) instead of on first use.
    pub fn prebuild_sampler(&self) {
        use rayon::prelude::*;
        (0..self.grid.cells()).into_par_iter().for_each(|k| {
            self.dist(k);
        });
    }

    /// Bytes held by the distributions built so far.
    pub fn sampler_bytes_built(&self) -> usize {
        self.dists
            .iter()
            .filter_map(|d| d.get())
            .map(|d| match d {
                SliceSampler::Cdf(c) => c.bytes(),
                SliceSampler::Alias(a) => a.bytes(),
            })
            .sum()
    }

    /// Bytes the distributions of all incoming cells take once built.
    pub fn sampler_bytes_full(&self) -> usize {
        sampler_bytes_full(self.grid, self.sampler)
    }

    fn theta_taps(&self, t: f64) -> (usize, usize, f64) {
        let x = t / self.grid.dtheta() - 0.5;
        let n = self.grid.n_theta;
        if x <= 0.0 {
            (0, 0, 0.0)
        } else if x >= (n - 1) as f64 {
            (n - 1, n - 1, 0.0)
        } else {
            let i = x as usize;
            (i, i + 1, x - i as f64)
        }
    }

    fn phi_taps(&self, p: f64) -> (usize, usize, f64) {
        let n = self.grid.n_phi;
        let x = p / self.grid.dphi() - 0.5;
        // For p in [0, 2 pi) only the first half cell wraps: an add, not `rem_euclid`'s fmod.
        let x = if (-(n as f64)..0.0).contains(&x) {
            x + n as f64
        } else {
            x.rem_euclid(n as f64)
        };
        let j = (x as usize).min(n - 1);
        (j, (j + 1) % n, x - j as f64)
    }

    fn eval_linear(&self, wi: Dir, wo: Dir) -> Rgb {
        let np = self.grid.n_phi;
        let (a0, a1, wa) = self.theta_taps(wi.theta);
        let (b0, b1, wb) = self.phi_taps(wi.phi);
        let (c0, c1, wc) = self.theta_taps(wo.theta);
        let (d0, d1, wd) = self.phi_taps(wo.phi);
        let mut acc = Rgb::ZERO;
        for (ti, fa) in [(a0, 1.0 - wa), (a1, wa)] {
            for (pi, fb) in [(b0, 1.0 - wb), (b1, wb)] {
                let ki = ti * np + pi;
                for (to, fc) in [(c0, 1.0 - wc), (c1, wc)] {
                    for (po, fd) in [(d0, 1.0 - wd), (d1, wd)] {
                        let w = (fa * fb * fc * fd) as f32;
                        if w > 0.0 {
                            acc += self.value(ki, to * np + po) * w;
                        }
                    }
                }
            }
        }
        acc
    }
}

/// Bytes the sampling distributions of a whole table take for `kind` on `grid`.
pub fn sampler_bytes_full(grid: Grid, kind: SamplerKind) -> usize {
    let n = grid.cells();
    match kind {
        SamplerKind::Cdf => n * 4 * (grid.n_theta + n),
        SamplerKind::Alias => n * 12 * n,
    }
}

impl Bcsdf for TabulatedBcsdf {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        match self.interp {
            Interp::Nearest => self.value(self.grid.flat_of(wi), self.grid.flat_of(wo)),
            Interp::Linear => self.eval_linear(wi, wo),
        }
    }

    fn sample(&self, wi: Dir, u: [f64; 3]) -> Result<BcsdfSample, SampleError> {
        let ki = self.grid.flat_of(wi);
        let (r, c, uu, p) = match self.dist(ki) {
            SliceSampler::Cdf(d) => {
                if d.total() <= 0.0 {
                    return Err(SampleError::NoEnergy);
                }
                let (r, c, uu) = d.sample([u[0], u[1]]);
                (r, c, uu, d.prob(r, c))
            }
            SliceSampler::Alias(a) => {
                if a.total() <= 0.0 {
                    return Err(SampleError::NoEnergy);
                }
                let (k, v) = a.sample(u[0]);
                (
                    k / self.grid.n_phi,
                    k % self.grid.n_phi,
                    [v, u[1]],
                    a.prob(k),
                )
            }
        };
        let wo = self.grid.point_in_cell(r, c, uu);
        let pdf = p / self.grid.cell_solid_angle(r);
        BcsdfSample::from_eval(wo, self.eval(wi, wo), pdf)
    }

    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        let ki = self.grid.flat_of(wi);
        let (r, c) = self.grid.cell_of(wo);
        let p = match self.dist(ki) {
            SliceSampler::Cdf(d) => d.prob(r, c),
            SliceSampler::Alias(a) => a.prob(r * self.grid.n_phi + c),
        };
        p / self.grid.cell_solid_angle(r)
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        self.albedo[self.grid.flat_of(wi)]
    }

    fn projected_width(&self, phi: f64) -> f64 {
        self.width.at(phi)
    }

    fn max_projected_width(&self) -> f64 {
        self.width.max()
    }
}
