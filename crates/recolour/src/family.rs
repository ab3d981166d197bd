//! Recolouring the compact model: mixtures at a few depths of shade from one recolourable
//! record, and the BCSDF of any DoS between them.
//!
//! A renderer shades with mixtures, not tables, and a dye texture asks for a different DoS per
//! fiber. Fitting a mixture per DoS would be a fresh EM fit per colour; instead
//! [`DosFamily::fit`] recolours the record at a few anchor DoS (by default the two ends of
//! the range and the middle anchor the study prefers) and fits each once. [`DosFamily::at`]
//! then gives the BCSDF of any DoS in the range as the blend of the two bracketing anchors,
//! linear per channel in the transmittance over the fiber's mean chord
//! ([`crate::interpolate::Space::Transmittance`]): a lazily evaluated union of their lobes
//! ([`DosBlend`]), exact as a mixture, with no allocation, so it can be made per shading
//! point. Every anchor is fitted to a table of the same record with the same options, so all
//! share one node layout (the symmetries detected from the record's tables are the same).
//!
//! A family on disk is a folder: one model file per anchor and `family.json` listing them.
//!
//! API for a renderer:
//! ```no_run
//! # fn main() -> filum_core::Result<()> {
//! use filum_core::{Bcsdf, Dir};
//! let family = filum_recolour::family::DosFamily::open(std::path::Path::new("cotton_family"))?;
//! let (lo, hi) = family.range();
//! // One fiber's DoS, from a texture for example:
//! let bcsdf = family.at(0.5 * (lo + hi))?;
//! let f = bcsdf.eval(Dir::from_degrees(60.0, 0.0), Dir::from_degrees(120.0, 180.0));
//! # let _ = f; Ok(()) }
//! ```

use crate::blend::DosBlend;
use crate::interpolate::{model_source_meta, AnchorSet, Space};
use crate::recolourable::Recolourable;
use filum_compress::fit::{fit_table, FitOptions};
use filum_compress::model::GmmModel;
use filum_core::{file, Error, Result, TableMeta};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file that lists a family's anchors.
pub const MANIFEST: &str = "family.json";

/// What `family.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FamilyManifest {
    /// Always `"filum dos family"`.
    pub kind: String,
    /// Fiber name.
    pub fiber: String,
    /// Anchor DoS, ascending.
    pub dos: Vec<f64>,
    /// Model file names in the folder, one per anchor.
    pub models: Vec<String>,
    /// Components per node of each model.
    pub components: usize,
    /// Fit seconds per anchor.
    pub fit_seconds: Vec<f64>,
}

/// Anchor models of one fiber and dye at several DoS.
pub struct DosFamily {
    set: AnchorSet,
    dos: Vec<f64>,
    models: Vec<GmmModel>,
    space: Space,
}

impl DosFamily {
    /// A family from models fitted by filum (their source metadata records the DoS), named by
    /// `names` in messages, blended in the transmittance space.
    pub fn new(names: &[String], models: Vec<GmmModel>) -> Result<DosFamily> {
        let metas = models
            .iter()
            .map(|m| model_source_meta(m.meta()))
            .collect::<Result<Vec<TableMeta>>>()?;
        let refs: Vec<&TableMeta> = metas.iter().collect();
        let set = AnchorSet::new(names, &refs)?;
        let dos = set.dos.clone();
        let (lo, hi) = set.range();
        // Every pair must blend: the same nodes (checked once here, not per shading point).
        for (n, m) in names.iter().zip(&models).skip(1) {
            crate::interpolate::check_same_nodes(&models[0], m)
                .map_err(|e| Error::input(format!("{n}: {e}")))?;
        }
        debug_assert!(lo < hi);
        Ok(DosFamily {
            set,
            dos,
            models,
            space: Space::Transmittance,
        })
    }

    /// Recolours `rec` at each of `anchors` (DoS, with the fiber's dye or `epsilon`) and fits
    /// a mixture to each with `opts`; `progress(i)` is called after anchor `i`.
    pub fn fit(
        rec: &Recolourable,
        anchors: &[f64],
        epsilon: Option<[f64; 3]>,
        opts: &FitOptions,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<(DosFamily, Vec<f64>)> {
        if anchors.len() < 2 {
            return Err(Error::input(format!(
                "anchors = {anchors:?}: a family needs at least two DoS"
            )));
        }
        // Checked before the first fit, which takes seconds to minutes per anchor.
        for (i, &d) in anchors.iter().enumerate() {
            if !(d.is_finite() && d >= 0.0) {
                return Err(Error::input(format!(
                    "anchors[{i}] = {d}: a depth of shade is a dye concentration in % owf, >= 0"
                )));
            }
            if anchors[..i].contains(&d) {
                return Err(Error::input(format!(
                    "anchors[{i}] = {d}: given twice; anchors need distinct depths of shade"
                )));
            }
        }
        let mut models = Vec::with_capacity(anchors.len());
        let mut seconds = Vec::with_capacity(anchors.len());
        for (i, &d) in anchors.iter().enumerate() {
            let t = rec.at_dos(d, epsilon)?;
            let (m, r) = fit_table(&t, opts, &|_| {})?;
            models.push(m);
            seconds.push(r.seconds);
            progress(i);
        }
        let names: Vec<String> = anchors
            .iter()
            .map(|d| format!("anchor at DoS {d}"))
            .collect();
        Ok((DosFamily::new(&names, models)?, seconds))
    }

    /// Writes the family into `dir` (created if missing): the models, then `family.json`.
    pub fn write(&self, dir: &Path, fiber: &str, fit_seconds: &[f64]) -> Result<FamilyManifest> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut names = Vec::new();
        let mut order: Vec<usize> = (0..self.models.len()).collect();
        order.sort_by(|a, b| self.dos[*a].total_cmp(&self.dos[*b]));
        for (k, &i) in order.iter().enumerate() {
            let name = format!("anchor_{k:02}.gmm");
            filum_compress::file::write_model(&dir.join(&name), &self.models[i])?;
            names.push(name);
        }
        let m = FamilyManifest {
            kind: "filum dos family".into(),
            fiber: fiber.to_string(),
            dos: order.iter().map(|&i| self.dos[i]).collect(),
            models: names,
            components: self.models[0].meta().components,
            fit_seconds: order
                .iter()
                .map(|&i| fit_seconds.get(i).copied().unwrap_or(0.0))
                .collect(),
        };
        let json = serde_json::to_vec_pretty(&m).expect("a manifest serialises");
        file::atomic_write(&dir.join(MANIFEST), |w| {
            use std::io::Write;
            w.write_all(&json)
        })?;
        Ok(m)
    }

    /// Opens a family folder written by [`DosFamily::write`].
    pub fn open(dir: &Path) -> Result<DosFamily> {
        let (path, text) =
            file::read_folder_manifest(dir, MANIFEST, "a family's", "filum dos family -o DIR")?;
        let m: FamilyManifest =
            serde_json::from_slice(&text).map_err(|e| Error::bad_file(&path, e.to_string()))?;
        if m.kind != "filum dos family" {
            return Err(Error::bad_file(
                &path,
                format!("kind {:?}: not a family manifest", m.kind),
            ));
        }
        let mut names = Vec::new();
        let mut models = Vec::new();
        for name in &m.models {
            if Path::new(name).components().count() != 1 {
                return Err(Error::bad_file(
                    &path,
                    format!("model {name:?}: must be a file name inside the family's folder"),
                ));
            }
            let p = dir.join(name);
            models.push(filum_compress::file::read_model(&p)?);
            names.push(p.display().to_string());
        }
        if models.len() < 2 {
            return Err(Error::bad_file(&path, "a family needs at least two models"));
        }
        DosFamily::new(&names, models)
    }

    /// The anchors' DoS range.
    pub fn range(&self) -> (f64, f64) {
        self.set.range()
    }

    /// The anchors' DoS, in the order the models were given.
    pub fn anchors(&self) -> &[f64] {
        &self.dos
    }

    /// The anchor models.
    pub fn models(&self) -> &[GmmModel] {
        &self.models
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
