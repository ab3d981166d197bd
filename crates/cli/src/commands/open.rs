//! Opening any BCSDF file by its content: a table or a Gaussian-mixture model.

use filum_compress::GmmModel;
use filum_core::file::{self, FileKind};
use filum_core::{Bcsdf, Error, Interp, Result, SamplerKind, TabulatedBcsdf};
use std::path::Path;

/// A BCSDF read from a file.
pub enum Loaded {
    /// A table.
    Table(TabulatedBcsdf),
    /// A Gaussian-mixture model.
    Model(GmmModel),
}

impl Loaded {
    /// The common interface.
    pub fn bcsdf(&self) -> &dyn Bcsdf {
        match self {
            Loaded::Table(t) => t,
            Loaded::Model(m) => m,
        }
    }
}

/// Opens a table (values checked) or a model, whichever the file holds.
pub fn open(path: &Path, sampler: SamplerKind) -> Result<Loaded> {
    match file::detect(path)? {
        FileKind::Table => Ok(Loaded::Table(TabulatedBcsdf::new(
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
        FileKind::PlainNpy => Err(Error::bad_file(
            path,
            "a plain .npy array, not a filum table (no FILUMTAB trailer)",
        )),
        FileKind::Unknown => Err(Error::bad_file(
            path,
            "bad magic: neither a filum table nor a filum model",
        )),
    }
}
