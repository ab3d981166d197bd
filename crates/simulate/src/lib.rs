//! filum-simulate: where tables come from.
//!
//! Today: the analytic reference fiber of Chiang et al. 2016 ([`chiang`]) and its tabulation
//! into a filum table by quadrature ([`tabulate`]). The Monte Carlo virtual goniometer over
//! explicit fiber cross-sections joins it here.

#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same loop variable.
#![allow(clippy::needless_range_loop)]

pub mod chiang;
pub mod cross_section;
pub mod fiber;
pub mod goniometer;
pub mod tabulate;
pub mod transport;

pub use chiang::{ChiangFiber, ChiangParams};
pub use tabulate::{tabulate_chiang, Quadrature};
