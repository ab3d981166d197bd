//! filum's recolouring stage: the BCSDF of a dyed fiber at any depth of shade (DoS, dye
//! amount in % owf) without a new brute-force simulation per colour.
//!
//! The pipeline, one module a step:
//! - [`dos`]: DoS values of a sweep and a fiber's absorption at a DoS
//!   (`sigma_a = sigma_a_fiber + DoS * epsilon`, docs/conventions.md);
//! - [`sweep`]: brute-force tables over a range of DoS, with a manifest (`filum dos sweep`);
//! - [`interpolate`]: tables between anchors (linear in DoS, in log f, or in transmittance)
//!   and mixtures blended exactly as unions of their lobes (`filum dos interpolate`);
//! - [`study`]: the paper's Figure 3, the error of three-anchor interpolation for every choice
//!   of the middle anchor (`filum dos study`);
//! - [`recolourable`]: one simulation of the clear fiber that records, per cell, its paths'
//!   weights by length inside the material, from which the table of any DoS and any dye
//!   spectrum follows (`filum simulate --recolourable`, `filum dos recolour`);
//! - [`family`]: mixtures fitted at a few DoS of one recolourable record, and the BCSDF of any
//!   DoS between them ([`blend`], evaluated lazily), so that a renderer can give every fiber its
//!   own DoS from a handful of mixtures;
//! - [`jobs`]: each of the above as one call from files to files with its typed report (what
//!   the `filum dos` subcommands and `filum simulate --recolourable` run).
//!
//! Design and measured figures: docs/recolour.md.

pub mod blend;
pub mod dos;
pub mod family;
pub mod interpolate;
pub mod jobs;
pub mod recolourable;
pub mod study;
pub mod sweep;
