//! Opening any BCSDF file by its content, into the one interface a renderer holds: a table
//! (`FILUMTAB` trailer), a Gaussian-mixture model (`FILUMGMM` header), or an analytic Chiang
//! fiber described by a small TOML file with a `[chiang]` table (the fields of
//! [`ChiangParams`]), or a folder holding a family of mixtures for any depth of shade
//! (`family.json`, `filum dos family`). Shards, recolourable records and plain arrays are
//! refused with what to do instead. [`info`] describes any filum file, whatever it holds.

use filum_compress::GmmModel;
use filum_core::file::{self, FileKind};
use filum_core::{Bcsdf, Error, Interp, Result, SamplerKind, TabulatedBcsdf};
use filum_recolour::family::DosFamily;
use filum_simulate::{ChiangBcsdf, ChiangFiber, ChiangParams};
use serde::Deserialize;
use std::path::Path;

/// A BCSDF read from a file.
pub enum Loaded {
    /// A table.
    Table(TabulatedBcsdf),
    /// A Gaussian-mixture model.
    Model(GmmModel),
    /// The analytic Chiang et al. 2016 fiber.
    Analytic(ChiangBcsdf),
    /// Mixtures at a few depths of shade, blended for any DoS between them; a scene gives
    /// each material's DoS ([`crate::dye::DosSource`]).
    Family(DosFamily),
}

/// What kind of representation a [`Loaded`] holds, as named in reports.
pub type Kind = &'static str;

impl Loaded {
    /// The common interface (a family's lightest anchor: what its projected width is read
    /// from; shading points ask the family for their own DoS).
    pub fn bcsdf(&self) -> &dyn Bcsdf {
        match self {
            Loaded::Table(t) => t,
            Loaded::Model(m) => m,
            Loaded::Analytic(c) => c,
            Loaded::Family(f) => &f.models()[0],
        }
    }

    /// The family of mixtures, if this is one.
    pub fn family(&self) -> Option<&DosFamily> {
        match self {
            Loaded::Family(f) => Some(f),
            _ => None,
        }
    }

    /// `"table"`, `"gmm"` or `"analytic"`.
    pub fn kind(&self) -> Kind {
        match self {
            Loaded::Table(_) => "table",
            Loaded::Model(_) => "gmm",
            Loaded::Analytic(_) => "analytic",
            Loaded::Family(_) => "gmm family",
        }
    }

    /// Bytes the representation holds in memory (values, components, sampling structures
    /// built so far).
    pub fn bytes(&self) -> usize {
        match self {
            Loaded::Table(t) => t.table().value_bytes() + t.sampler_bytes_built(),
            Loaded::Model(m) => std::mem::size_of_val(m.components()),
            Loaded::Analytic(a) => a.memory_bytes(),
            Loaded::Family(f) => f
                .models()
                .iter()
                .map(|m| std::mem::size_of_val(m.components()))
                .sum(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnalyticFile {
    chiang: ChiangParams,
}

/// An analytic fiber from its parameters.
pub fn analytic(params: ChiangParams) -> Result<Loaded> {
    Ok(Loaded::Analytic(ChiangBcsdf::resolving(ChiangFiber::new(
        params,
    )?)?))
}

/// Opens a table (values checked), a model, or an analytic fiber, whichever the file holds.
pub fn open(path: &Path, sampler: SamplerKind) -> Result<Loaded> {
    if path.is_dir() {
        if path.join(filum_recolour::family::MANIFEST).is_file() {
            return Ok(Loaded::Family(DosFamily::open(path)?));
        }
        return Err(Error::input(format!(
            "{}: a folder without family.json; a BCSDF is a table, a model, an analytic fiber \
             TOML, or a family folder written by `filum dos family`",
            path.display()
        )));
    }
    match file::detect(path)? {
        // A .npy without a table's trailer is a plain array or a table cut short: the table
        // reader says which (the array's own length against the file's).
        FileKind::Table | FileKind::PlainNpy => Ok(Loaded::Table(TabulatedBcsdf::new(
            file::open_table_checked(path)?,
            sampler,
            Interp::Nearest,
        )?)),
        FileKind::GmmModel => Ok(Loaded::Model(filum_compress::file::read_model(path)?)),
        FileKind::Shard => Err(Error::bad_file(
            path,
            "a shard of a simulation (part of the incoming cells), not a whole table: join the \
             shards with `filum merge`",
        )),
        FileKind::Recolourable => Err(Error::bad_file(
            path,
            "a recolourable record, not a BCSDF: write the table of a depth of shade with \
             `filum dos recolour FILE --dos X -o TABLE`",
        )),
        FileKind::Unknown => open_analytic(path),
    }
}

fn open_analytic(path: &Path) -> Result<Loaded> {
    const NOT: &str = "neither a filum table, a filum model, nor an analytic fiber (a TOML file with a [chiang] table)";
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.len() > 1 << 20 {
        return Err(Error::bad_file(path, NOT));
    }
    let bytes = file::read_input(path, 1 << 20, "analytic fiber TOML")?;
    let Ok(text) = std::str::from_utf8(&bytes) else {
        return Err(Error::bad_file(path, NOT));
    };
    let value: toml::Table = toml::from_str(text).map_err(|_| Error::bad_file(path, NOT))?;
    if !value.contains_key("chiang") {
        return Err(Error::bad_file(path, NOT));
    }
    let f: AnalyticFile = toml::from_str(text)
        .map_err(|e| Error::bad_file(path, format!("analytic fiber: {}", e.message())))?;
    analytic(f.chiang).map_err(|e| Error::bad_file(path, e))
}

/// What a filum file holds: `filum info --json`, a table's, a model's, a shard's or a
/// recolourable record's figures.
#[derive(Debug, serde::Serialize, Deserialize)]
#[serde(untagged)]
pub enum FileInfo {
    /// A table.
    Table(filum_core::info::TableInfo),
    /// A Gaussian-mixture model.
    Model(filum_compress::file::ModelInfo),
    /// A simulation's shard.
    Shard(filum_simulate::shard::ShardInfo),
    /// A recolourable record.
    Recolourable(filum_recolour::recolourable::RecordInfo),
}

/// The figures of the filum file at `path`, by its content.
pub fn info(path: &Path) -> Result<FileInfo> {
    Ok(match file::detect(path)? {
        FileKind::GmmModel => FileInfo::Model(filum_compress::file::model_info(path)?),
        FileKind::Shard => FileInfo::Shard(filum_simulate::shard::shard_info(path)?),
        FileKind::Recolourable => {
            FileInfo::Recolourable(filum_recolour::recolourable::record_info(path)?)
        }
        _ => FileInfo::Table(filum_core::info::table_info(path)?),
    })
}
