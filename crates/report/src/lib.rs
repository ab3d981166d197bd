//! filum's figures and pages, the last stage of the pipeline: it owns the pictures every stage
//! draws ([`plot`] for the drawing, [`figures`] for what is drawn: a table's slice, a table
//! against its approximation, SH error curves, the depth-of-shade study), the demo pipeline
//! that runs every stage on the built-in fibers into one folder ([`demo`], typed report
//! [`demo::DemoReport`]), the static HTML page of its results ([`page`]), and the study of a
//! set of reference tables ([`dataset`]: SH levels, mixture sizes against an independent table).
//!
//! The CLI's `filum demo`, `filum report`, `slice`, `compare --plot`, `sh --plot` and
//! `dos study --plot` are thin calls into this crate; a script can call it the same way.

pub mod compare;
pub mod dataset;
pub mod demo;
pub mod figures;
pub mod page;
pub mod plot;
pub mod spectra;
