//! The one interface every fiber scattering representation offers (tables, Gaussian mixtures,
//! spherical harmonics, analytic models), in the spirit of Mitsuba's BSDFs: a renderer or a test
//! holds a `&dyn Bcsdf` and never needs to know which representation it has.
//!
//! Meaning of the values (docs/conventions.md): `eval` is `f(wi, wo)` in 1/sr, the fraction of the
//! power a fiber intercepts from a beam arriving from `wi` that it scatters into `wo`, per
//! steradian. Hence `albedo(wi) = integral of f(wi, wo) dwo`, and a sample's
//! `weight = f(wi, wo) / pdf(wo)` (both per steradian, no cosine: the projection onto the beam is
//! already in f's normalisation), whose expectation is the albedo.

use crate::{Dir, Rgb};

/// One sampled outgoing direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BcsdfSample {
    /// The sampled outgoing direction.
    pub wo: Dir,
    /// `eval(wi, wo) / pdf`, per channel.
    pub weight: Rgb,
    /// Density of `wo`, per steradian.
    pub pdf: f64,
}

impl BcsdfSample {
    /// The sample for direction `wo` with value `f` and density `pdf` (`weight = f / pdf`);
    /// a non-positive or non-finite pdf means nothing can be scattered there.
    pub fn from_eval(wo: Dir, f: Rgb, pdf: f64) -> Result<Self, SampleError> {
        if !(pdf > 0.0 && pdf.is_finite()) {
            return Err(SampleError::NoEnergy);
        }
        Ok(BcsdfSample {
            wo,
            weight: f / pdf as f32,
            pdf,
        })
    }
}

/// Why a representation could not sample.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// The representation cannot be sampled (for example spherical harmonics, which may be
    /// negative); the message says what to use instead.
    #[error("sampling is not supported by this representation: {0}")]
    Unsupported(&'static str),
    /// The fiber scatters nothing from this incoming direction.
    #[error("no energy is scattered from this incoming direction")]
    NoEnergy,
}

/// What a representation can do, so that a renderer can choose its strategy without knowing
/// which representation it holds (Mitsuba's BSDF flags).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BcsdfFlags {
    /// [`Bcsdf::sample`] draws directions and [`Bcsdf::pdf`] is their exact density.
    pub sampling: bool,
    /// `eval` is never negative (false for spherical harmonics, which ring).
    pub non_negative: bool,
}

impl BcsdfFlags {
    /// A representation that samples exactly and is never negative.
    pub const SAMPLED: BcsdfFlags = BcsdfFlags {
        sampling: true,
        non_negative: true,
    };
}

/// A bidirectional curve scattering distribution function of a fiber.
pub trait Bcsdf: Send + Sync {
    /// `f(wi, wo)` in 1/sr, per channel.
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb;

    /// Draws an outgoing direction for `wi` from three uniform numbers in [0, 1): `u[0]` and
    /// `u[1]` place the direction, `u[2]` makes the discrete choices (a mixture's node and
    /// component, a lobe), so that no dimension is reused.
    fn sample(&self, wi: Dir, u: [f64; 3]) -> Result<BcsdfSample, SampleError>;

    /// The density (per steradian) with which [`Bcsdf::sample`] produces `wo`.
    fn pdf(&self, wi: Dir, wo: Dir) -> f64;

    /// `eval` and `pdf` together; representations that share work between them override it
    /// (a renderer with MIS needs both for every light sample).
    fn eval_pdf(&self, wi: Dir, wo: Dir) -> (Rgb, f64) {
        (self.eval(wi, wo), self.pdf(wi, wo))
    }

    /// Directional albedo `integral of f(wi, wo) dwo`, per channel.
    fn albedo(&self, wi: Dir) -> Rgb;

    /// What this representation can do.
    fn flags(&self) -> BcsdfFlags {
        BcsdfFlags::SAMPLED
    }

    /// The fiber's projected width seen along azimuth `phi`, relative to its reference
    /// diameter (`D_proj(p) / D`, 1 for a circular fiber): a renderer needs it to know how
    /// much of a round proxy's silhouette the real cross-section covers.
    fn projected_width(&self, _phi: f64) -> f64 {
        1.0
    }

    /// The largest [`Bcsdf::projected_width`] over all azimuths (the proxy's diameter).
    fn max_projected_width(&self) -> f64 {
        1.0
    }
}
