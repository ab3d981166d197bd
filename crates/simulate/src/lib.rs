//! filum-simulate: where tables come from.
//!
//! - [`fiber`]: fiber descriptions (TOML) and the built-in presets;
//! - [`cross_section`]: outlines and their 2D intersection;
//! - [`interface`]: the optics of one dielectric interface (Fresnel, Snell, GGX), shared by
//!   the transport, the microsurface walk and the analytic fiber;
//! - [`transport`]: one Monte Carlo path through an extruded fiber;
//! - [`microsurface`]: multiple scattering on rough interfaces (Heitz et al. 2016);
//! - [`goniometer`]: the virtual goniometer, paths into a table;
//! - [`sampler`]: each path's uniforms, Owen-scrambled Sobol points then the cell's stream;
//! - [`splat`]: next-event splatting, rough exits integrated over the cells their lobes cover;
//! - [`split`]: exit splitting, rough interfaces where leaving is final walked several times;
//! - [`reciprocity`]: every path also estimates the entry with its directions swapped;
//! - [`job`]: `filum simulate` as one call, a fiber into a table or shard on disk;
//! - [`rounds`]: tracing in rounds until a table reaches a target noise;
//! - [`shard`]: a simulation split into ranges of incoming cells, and their merge;
//! - [`dataset`]: reference tables traced to a target noise, with a manifest (sha256);
//! - [`bench`](mod@bench): the transport's measured speed and time to a target noise;
//! - [`chiang_bcsdf`]: the analytic fiber behind the `Bcsdf` interface, for renderers;
//! - [`chiang`], [`tabulate`]: the analytic reference fiber of Chiang et al. 2016 tabulated by
//!   quadrature (for tests and for the later stages before simulated tables exist).

#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same loop variable.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod chiang;
pub mod chiang_bcsdf;
pub mod cross_section;
pub mod dataset;
pub mod fiber;
pub mod goniometer;
pub mod interface;
pub mod job;
pub mod microsurface;
pub mod reciprocity;
pub mod rounds;
pub mod sampler;
pub mod shard;
pub mod splat;
pub mod split;
pub mod symmetry;
pub mod tabulate;
pub mod transport;

pub use chiang::{ChiangFiber, ChiangParams};
pub use chiang_bcsdf::ChiangBcsdf;
pub use fiber::Fiber;
pub use tabulate::{tabulate_chiang, Quadrature};
