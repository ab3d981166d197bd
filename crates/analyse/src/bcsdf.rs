//! A truncated SH expansion of a table behind the common `Bcsdf` interface.
//!
//! Each incoming cell of the source table holds `L^2` coefficients per channel (the
//! least-squares fit of [`crate::project`]). `eval` evaluates the expansion at `wo` for the
//! incoming cell holding `wi`; `albedo` is `sqrt(4 pi) c_00`. SH expansions of peaked lobes
//! ring negative, so they cannot be sampled: `sample` says so and `pdf` is 0.

use crate::project::ShProjector;
use crate::sh::{eval_sum, ShScratch};
use filum_core::{Bcsdf, BcsdfSample, Dir, Error, Grid, Result, Rgb, SampleError, Table};
use rayon::prelude::*;
use std::cell::RefCell;

/// An SH representation of a tabulated BCSDF.
pub struct ShBcsdf {
    grid: Grid,
    levels: usize,
    /// `[incoming cell][channel][L^2]`.
    coeffs: Vec<f32>,
}

thread_local! {
    static SCRATCH: RefCell<Option<ShScratch>> = const { RefCell::new(None) };
}

impl ShBcsdf {
    /// Fits every slice of an RGB table with `levels` levels.
    pub fn from_table(table: &Table, levels: usize) -> Result<Self> {
        if table.channels() != 3 {
            return Err(Error::input(format!(
                "an SH BCSDF needs an RGB table; this one has {} channels",
                table.channels()
            )));
        }
        let g = table.grid();
        let proj = ShProjector::new(g, levels)?;
        let n = levels * levels;
        let mut coeffs = vec![0.0f32; g.cells() * 3 * n];
        coeffs.par_chunks_mut(3 * n).enumerate().for_each_init(
            || (proj.workspace(), vec![0.0f64; n]),
            |(ws, c), (k, out)| {
                let s = table.slice_flat(k);
                for ch in 0..3 {
                    proj.project(ws, |i, j| s[(i * g.n_phi + j) * 3 + ch] as f64);
                    proj.coefficients(&ws.q, levels, c);
                    for (o, v) in out[ch * n..(ch + 1) * n].iter_mut().zip(c.iter()) {
                        *o = *v as f32;
                    }
                }
            },
        );
        Ok(ShBcsdf {
            grid: g,
            levels,
            coeffs,
        })
    }

    /// Number of levels.
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// Bytes of the coefficients.
    pub fn bytes(&self) -> usize {
        4 * self.coeffs.len()
    }

    /// The `L^2` coefficients of incoming cell `k`, channel `ch`.
    pub fn coefficients(&self, k: usize, ch: usize) -> &[f32] {
        let n = self.levels * self.levels;
        &self.coeffs[(k * 3 + ch) * n..(k * 3 + ch + 1) * n]
    }
}

impl Bcsdf for ShBcsdf {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        let k = self.grid.flat_of(wi);
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            let s = s.get_or_insert_with(|| ShScratch::new(self.levels));
            if s.levels() < self.levels {
                *s = ShScratch::new(self.levels);
            }
            let mut out = [0.0f32; 3];
            for (ch, o) in out.iter_mut().enumerate() {
                *o = eval_sum(self.levels, self.coefficients(k, ch), wo, s) as f32;
            }
            Rgb(out)
        })
    }

    fn sample(&self, _wi: Dir, _u: [f64; 3]) -> Result<BcsdfSample, SampleError> {
        Err(SampleError::Unsupported(
            "spherical harmonics ring negative on peaked lobes; sample the table or a Gaussian-mixture model",
        ))
    }

    fn flags(&self) -> filum_core::BcsdfFlags {
        filum_core::BcsdfFlags {
            sampling: false,
            non_negative: false,
        }
    }

    fn pdf(&self, _wi: Dir, _wo: Dir) -> f64 {
        0.0
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        let k = self.grid.flat_of(wi);
        let s = (4.0 * std::f64::consts::PI).sqrt() as f32;
        Rgb([0, 1, 2].map(|ch| self.coefficients(k, ch)[0] * s))
    }
}
