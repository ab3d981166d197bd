//! filum-render: the last stage of the pipeline, cloth rendered with any fiber BCSDF.
//!
//! - [`bcsdf_file`]: any BCSDF file (table, mixture, analytic fiber) into a `dyn Bcsdf`;
//! - [`mod@bench`]: ray throughput and strategies timed side by side;
//! - [`yarn`], [`weave`]: procedural yarns (Zhao et al. 2016) on woven centrelines;
//! - [`geometry`], [`bvh`]: fibers as chains of round segments, and their BVH;
//! - [`camera`], [`light`]: a pinhole camera, environment and area lights;
//! - [`integrator`]: the path tracer, with the far-field coupling derived in its doc;
//! - [`film`], [`mod@render`]: progressive rendering, OpenEXR and PNG output, the report;
//! - [`compare`]: strategies at equal quality against converged references (Figure 1);
//! - [`scene`]: scene files (TOML), the built-in scenes, the built scene;
//! - [`job`]: `filum render` as one call, a scene into images on disk and a typed report.

#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

pub mod bcsdf_file;
pub mod bench;
pub mod bvh;
pub mod camera;
pub mod compare;
pub mod dye;
pub mod film;
pub mod geometry;
pub mod integrator;
pub mod job;
pub mod light;
pub mod queries;
pub mod render;
pub mod scene;
pub mod weave;
pub mod yarn;

pub use integrator::{Settings, Strategy};
pub use render::{render, render_until, Progressive, RenderOptions, RenderReport};
pub use scene::{BuildOptions, Scene, SceneFile};
