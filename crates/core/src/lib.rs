//! filum-core: the foundation every pipeline stage of filum plugs into.
//!
//! It owns the fiber frame and directions ([`frame`]), the one scattering interface that every
//! representation implements ([`Bcsdf`]), the tabulated BCSDF ([`Table`], [`TabulatedBcsdf`])
//! with the paper's baseline sampler ([`sampling`]), the table file format ([`mod@file`]) and the
//! physical checks any table can be put through ([`check`]). Conventions are those of
//! `docs/conventions.md`.

#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same loop variable.
#![allow(clippy::needless_range_loop)]

pub mod batch;
pub mod bcsdf;
pub mod check;
pub mod color;
pub mod compare;
pub mod error;
pub mod file;
pub mod frame;
pub mod info;
pub mod interrupt;
pub mod npy;
pub mod output;
pub mod quadrature;
pub mod sampling;
pub mod table;
pub mod tabulated;
pub mod width;

pub use bcsdf::{Bcsdf, BcsdfFlags, BcsdfSample, SampleError};
pub use color::Rgb;
pub use error::{Error, Result};
pub use frame::{Dir, Frame, Grid};
pub use table::{Source, Table, TableMeta};
pub use tabulated::{Interp, SamplerKind, TabulatedBcsdf};
pub use width::WidthProfile;
