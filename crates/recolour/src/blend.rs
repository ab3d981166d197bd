//! A BCSDF between two anchors, evaluated lazily: `f_c = (1 - t_c) f_lo + t_c f_hi` with the
//! weights of [`crate::interpolate`], the same function as the union model of `filum dos
//! interpolate` but with nothing allocated, so that a renderer can make one per shading point
//! ([`crate::family::DosFamily::at`]). Its sampling picks the lower anchor with
//! probability `1 - mean(t)`, samples it, and reports the pdf of the two-part mixture
//! `beta_lo pdf_lo + beta_hi pdf_hi`, exact for any `t`.

use crate::interpolate::Weights;
use filum_core::{Bcsdf, BcsdfFlags, BcsdfSample, Dir, Rgb, SampleError};

/// `(1 - t_c) lo + t_c hi` per channel, without building the union.
pub struct DosBlend<'a> {
    lo: &'a dyn Bcsdf,
    hi: &'a dyn Bcsdf,
    t: [f64; 3],
    beta_hi: f64,
}

impl<'a> DosBlend<'a> {
    /// The blend of `lo` and `hi` with weights `w` (its `t` per channel).
    pub fn new(lo: &'a dyn Bcsdf, hi: &'a dyn Bcsdf, w: Weights) -> Self {
        let t = w.t.map(|t| t.clamp(0.0, 1.0));
        DosBlend {
            lo,
            hi,
            t,
            beta_hi: (t[0] + t[1] + t[2]) / 3.0,
        }
    }

    fn mix(&self, a: Rgb, b: Rgb) -> Rgb {
        let t = self.t;
        Rgb([0, 1, 2].map(|c| ((1.0 - t[c]) * a.0[c] as f64 + t[c] * b.0[c] as f64) as f32))
    }
}

impl Bcsdf for DosBlend<'_> {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        self.mix(self.lo.eval(wi, wo), self.hi.eval(wi, wo))
    }

    fn sample(&self, wi: Dir, u: [f64; 3]) -> std::result::Result<BcsdfSample, SampleError> {
        // u[2] picks the anchor and is stretched back to [0, 1) for the anchor's own choices.
        let (pick_hi, u2) = if u[2] < self.beta_hi {
            (true, u[2] / self.beta_hi)
        } else {
            (false, (u[2] - self.beta_hi) / (1.0 - self.beta_hi))
        };
        let inner = [u[0], u[1], u2.min(1.0 - f64::EPSILON)];
        let s = if pick_hi {
            self.hi.sample(wi, inner)?
        } else {
            self.lo.sample(wi, inner)?
        };
        let (f, pdf) = self.eval_pdf(wi, s.wo);
        if pdf.is_nan() || pdf <= 0.0 {
            return Err(SampleError::NoEnergy);
        }
        Ok(BcsdfSample {
            wo: s.wo,
            weight: Rgb(f.0.map(|v| (v as f64 / pdf) as f32)),
            pdf,
        })
    }

    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        let (pl, ph) = (
            if self.beta_hi < 1.0 {
                self.lo.pdf(wi, wo)
            } else {
                0.0
            },
            if self.beta_hi > 0.0 {
                self.hi.pdf(wi, wo)
            } else {
                0.0
            },
        );
        (1.0 - self.beta_hi) * pl + self.beta_hi * ph
    }

    fn eval_pdf(&self, wi: Dir, wo: Dir) -> (Rgb, f64) {
        let (fl, pl) = self.lo.eval_pdf(wi, wo);
        let (fh, ph) = self.hi.eval_pdf(wi, wo);
        (
            self.mix(fl, fh),
            (1.0 - self.beta_hi) * pl + self.beta_hi * ph,
        )
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        self.mix(self.lo.albedo(wi), self.hi.albedo(wi))
    }

    fn flags(&self) -> BcsdfFlags {
        let (a, b) = (self.lo.flags(), self.hi.flags());
        BcsdfFlags {
            sampling: a.sampling && b.sampling,
            non_negative: a.non_negative && b.non_negative,
        }
    }

    fn projected_width(&self, phi: f64) -> f64 {
        self.lo.projected_width(phi)
    }

    fn max_projected_width(&self) -> f64 {
        self.lo.max_projected_width()
    }
}
