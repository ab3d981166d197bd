//! A BCSDF for any depth of shade from a few anchor models, evaluated lazily: what a renderer
//! needs to give every fiber its own DoS (a dye texture over a cloth) without one table or one
//! mixture per colour.
//!
//! [`DosFamily`] holds the anchors (mixtures fitted at a few DoS, for example to tables
//! recoloured from one recolourable record) and [`DosFamily::at`] returns a [`DosBlend`]:
//! `f_c = (1 - t_c) f_lo + t_c f_hi` with the weights of [`crate::interpolate`], the same
//! function as the union model of `filum dos interpolate` but with nothing allocated, so a
//! renderer can make one per shading point. Its sampling picks the lower anchor with
//! probability `1 - mean(t)`, samples it, and reports the pdf of the two-part mixture
//! `beta_lo pdf_lo + beta_hi pdf_hi`, exact for any `t`.

use crate::interpolate::{model_source_meta, AnchorSet, Space, Weights};
use filum_compress::model::GmmModel;
use filum_core::{Bcsdf, BcsdfFlags, BcsdfSample, Dir, Error, Result, Rgb, SampleError, TableMeta};

/// Anchor models of one fiber and dye at several DoS.
pub struct DosFamily {
    set: AnchorSet,
    models: Vec<GmmModel>,
    space: Space,
}

impl DosFamily {
    /// A family from models fitted by filum (their source metadata records the DoS), named by
    /// `names` in messages; `space` is `dos` or `transmittance`.
    pub fn new(names: &[String], models: Vec<GmmModel>, space: Space) -> Result<DosFamily> {
        if space == Space::Log {
            return Err(Error::input(
                "space log: a geometric blend of two mixtures is not a mixture; use dos or \
                 transmittance",
            ));
        }
        let metas = models
            .iter()
            .map(|m| model_source_meta(m.meta()))
            .collect::<Result<Vec<TableMeta>>>()?;
        let refs: Vec<&TableMeta> = metas.iter().collect();
        let set = AnchorSet::new(names, &refs)?;
        Ok(DosFamily { set, models, space })
    }

    /// The anchors' DoS range.
    pub fn range(&self) -> (f64, f64) {
        self.set.range()
    }

    /// Bytes the anchors hold in memory.
    pub fn memory_bytes(&self) -> usize {
        self.models.iter().map(|m| m.memory_bytes()).sum()
    }

    /// The BCSDF at DoS `x` (inside the anchors' range).
    pub fn at(&self, x: f64) -> Result<DosBlend<'_>> {
        let w = self.set.weights(x, self.space, false)?;
        Ok(DosBlend::new(&self.models[w.lo], &self.models[w.hi], w))
    }
}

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
