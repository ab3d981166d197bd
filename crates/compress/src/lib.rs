//! filum-compress: compact fiber BCSDFs as Gaussian mixtures fitted to tables by weighted EM
//! (Alejandre et al. 2018), with exact importance sampling.
//!
//! - [`gaussian`]: components on the equal-area domain (cos t, phi), wrapped in phi and
//!   truncated in cos t; the paper's (t, phi) domain for comparison.
//! - [`em`]: weighted EM where each cell enters once, weighted by its mass.
//! - [`fit`]: fitting every incoming node of a table, in parallel, exploiting symmetries.
//! - [`model`]: the mixtures behind the common `Bcsdf` interface, interpolated in `wi`.
//! - [`mod@file`]: the compact binary model file and its JSON export.
//! - [`jobs`]: a table file fitted and measured, and the rate-distortion sweep, with their
//!   typed reports (what `filum fit` runs).

#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same loop variable.
#![allow(clippy::needless_range_loop)]

pub mod em;
mod estep;
pub mod file;
pub mod fit;
pub mod gaussian;
pub mod jobs;
pub mod joint;
pub mod model;
mod seeding;

pub use fit::{fit_table, FitOptions, FitReport, Symmetry};
pub use gaussian::Param;
pub use model::GmmModel;
