//! filum-analyse: spherical-harmonic analysis of tabulated fiber BCSDFs.
//!
//! How many SH levels does a fiber need? [`analysis::analyse_table`] projects every outgoing
//! slice of a table onto real orthonormal spherical harmonics ([`sh`], built on the normalised
//! Legendre recurrence of [`legendre`]) with the separable least-squares transform of
//! [`project`], and returns the error for every level count at once. [`ShBcsdf`] is the
//! truncated expansion behind the common `Bcsdf` interface.

#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same loop variable.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod bcsdf;
pub mod legendre;
pub mod project;
pub mod sh;

pub use analysis::{analyse_table, default_levels, ShAnalysis};
pub use bcsdf::ShBcsdf;
pub use project::ShProjector;
