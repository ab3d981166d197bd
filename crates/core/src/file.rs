//! filum's table file: a NumPy `.npy` array followed by a metadata trailer.
//!
//! Layout (all little-endian):
//! ```text
//! [.npy v1.0 header, padded to 64 bytes] [f32 data, shape (n_t, n_p, n_t, n_p, C)]
//! [metadata: UTF-8 JSON, TableMeta] [footer: b"FILUMTAB", u32 format version, u32 0, u64 JSON length]
//! ```
//! Why this layout: the file *is* an `.npy` file, so `numpy.load(path, mmap_mode="r")` reads it
//! with one call (NumPy ignores bytes after the array) and any tool can memory-map it; the
//! metadata sits after the data so that the data offset is known from the header alone. Files
//! are recognised by content: the `.npy` magic at the start and `FILUMTAB` at the end.
//!
//! Writing goes to a temporary file in the same folder, then a rename, so an interrupted or
//! failed write never leaves a truncated file under the final name.

use crate::npy;
use crate::table::{Table, TableMeta, FORMAT_VERSION};
use crate::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::Path;

/// The footer magic of a table file.
pub const TABLE_MAGIC: &[u8; 8] = b"FILUMTAB";
const FOOTER_LEN: usize = 24;

/// The footer magic of a simulation shard (`filum-simulate`): a table file's layout holding
/// only some incoming cells, joined into a table by `filum merge`.
pub const SHARD_MAGIC: &[u8; 8] = b"FILUMPRT";

/// The footer magic of a recolourable record (`filum-recolour`): a table file's layout whose
/// channels are a clear fiber's path weights binned by their length inside the material, from
/// which `filum dos recolour` writes the table of any depth of shade and dye.
pub const RECOLOURABLE_MAGIC: &[u8; 8] = b"FILUMRCL";

/// The magic number at the start of a Gaussian-mixture model file (`filum-compress`).
pub const GMM_MAGIC: &[u8; 8] = b"FILUMGMM";

/// What a file holds, judged by its content.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A filum table.
    Table,
    /// A filum Gaussian-mixture model.
    GmmModel,
    /// A shard of a simulation (some incoming cells of a table).
    Shard,
    /// A recolourable record (`filum simulate --recolourable`).
    Recolourable,
    /// A plain `.npy` array without filum's trailer.
    PlainNpy,
    /// Something else.
    Unknown,
}

/// Reads a whole input file of at most `max_bytes`, refusing what cannot be one: a folder, a
/// device (`/dev/zero` would grow without end), a socket, or a file over the limit; `what`
/// names the expected content in messages ("fiber description"). Pipes are read (up to the
/// limit), so `<(...)` works.
pub fn read_input(path: &Path, max_bytes: u64, what: &str) -> Result<Vec<u8>> {
    use std::io::Read;
    use std::os::unix::fs::FileTypeExt;
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let ft = meta.file_type();
    if !(ft.is_file() || ft.is_fifo()) {
        return Err(Error::bad_file(
            path,
            format!(
                "is a {}, not a {what} file",
                if ft.is_dir() {
                    "folder"
                } else {
                    "device or socket"
                }
            ),
        ));
    }
    if meta.len() > max_bytes {
        return Err(Error::bad_file(
            path,
            format!(
                "{} bytes: larger than any {what} ({max_bytes} bytes at most)",
                meta.len()
            ),
        ));
    }
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    f.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max_bytes {
        return Err(Error::bad_file(
            path,
            format!("more than {max_bytes} bytes: larger than any {what}"),
        ));
    }
    Ok(bytes)
}

/// Reads the manifest `name` (64 MB at most) of a folder that a command writes as a whole (a
/// sweep, a family, a dataset): a missing folder, or a folder without it, is told as what the
/// user gave, `what` ("a sweep's"), and the command that writes one (`made_by`).
pub fn read_folder_manifest(
    dir: &Path,
    name: &str,
    what: &str,
    made_by: &str,
) -> Result<(std::path::PathBuf, Vec<u8>)> {
    let path = dir.join(name);
    if !dir.is_dir() {
        let why = if dir.exists() {
            "is a file"
        } else {
            "does not exist"
        };
        return Err(Error::bad_file(
            dir,
            format!("{why}: {what} folder is what `{made_by}` writes"),
        ));
    }
    if !path.exists() {
        return Err(Error::bad_file(
            dir,
            format!("no {name} here, so not {what} folder (`{made_by}` writes one)"),
        ));
    }
    let text = read_input(&path, 64 << 20, name)?;
    Ok((path, text))
}

/// Writes `path` atomically: `write` fills a temporary file in the same folder, which is then
/// flushed, synced and renamed over `path`. On any error the temporary file is removed.
pub fn atomic_write(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    atomic_write_with(path, ".tmp", |file, _| {
        let mut w = BufWriter::with_capacity(1 << 20, file);
        write(&mut w)?;
        w.flush()
    })
}

/// Like [`atomic_write`], for writers that need a path (e.g. an image library that picks the
/// format from the extension): `write` gets the open temporary file and its path, which ends
/// in `suffix`.
pub fn atomic_write_with(
    path: &Path,
    suffix: &str,
    write: impl FnOnce(&std::fs::File, &Path) -> std::io::Result<()>,
) -> Result<()> {
    // A target that exists and is not a regular file (/dev/null, a named pipe, /dev/stdout)
    // is written in place: renaming over it would replace the device with a plain file, and
    // atomicity means nothing there.
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() {
            if m.is_dir() {
                return Err(Error::input(format!(
                    "{}: is a folder, not a file to write",
                    path.display()
                )));
            }
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| Error::io(path, e))?;
            if suffix == ".tmp" {
                return write(&f, path).map_err(|e| Error::io(path, e));
            }
            // A writer that picks its format from the name (`.png`) cannot take the device's
            // name: it writes a temporary of the right suffix, which is then copied over.
            let tmp = tempfile::Builder::new()
                .prefix(".filum-")
                .suffix(suffix)
                .tempfile()
                .map_err(|e| Error::io(path, e))?;
            write(tmp.as_file(), tmp.path()).map_err(|e| Error::io(path, e))?;
            let mut src = std::fs::File::open(tmp.path()).map_err(|e| Error::io(path, e))?;
            let mut dst = f;
            std::io::copy(&mut src, &mut dst).map_err(|e| Error::io(path, e))?;
            return Ok(());
        }
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".filum-")
        .suffix(suffix)
        .tempfile_in(dir)
        .map_err(|e| Error::io(path, e))?;
    write(tmp.as_file(), tmp.path()).map_err(|e| {
        // A writer that stopped on a stop request (see `write_trailed`) is an interruption.
        if e.kind() == std::io::ErrorKind::Interrupted && crate::interrupt::requested() {
            Error::Interrupted(format!("{} not written", path.display()))
        } else {
            Error::io(path, e)
        }
    })?;
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    // Temporary files are created 0600; a result is an ordinary file. A file system without
    // Unix permissions (vfat, some network mounts) refuses: the file is still right, so the
    // refusal is not an error.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    // Interrupted while writing: drop the temporary (deleting it) instead of committing.
    crate::interrupt::check_before_commit(path)?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Writes a table file (atomically).
pub fn write_table(path: &Path, table: &Table) -> Result<()> {
    let meta = serde_json::to_vec(table.meta()).expect("table metadata serialises");
    write_trailed(
        path,
        &table.meta().shape(),
        table.values(),
        &meta,
        TABLE_MAGIC,
    )
}

/// Writes (atomically) an `.npy` array of `shape` followed by a JSON trailer and the footer
/// `magic`, version, 0, JSON length: the layout of table files, shared by simulation shards.
pub fn write_trailed(
    path: &Path,
    shape: &[usize],
    values: &[f32],
    json: &[u8],
    magic: &[u8; 8],
) -> Result<()> {
    atomic_write(path, |w| {
        w.write_all(&npy::header_f32(shape))?;
        // In 64 MB pieces, so that a stop request ends a multi-GB write within a piece (the
        // temporary is then deleted) rather than after it.
        for piece in values.chunks(16 << 20) {
            if crate::interrupt::requested() && !crate::interrupt::writes_kept() {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::Interrupted,
                    "stopped on request",
                ));
            }
            npy::write_f32_data(w, piece)?;
        }
        w.write_all(json)?;
        w.write_all(magic)?;
        w.write_all(&FORMAT_VERSION.to_le_bytes())?;
        w.write_all(&0u32.to_le_bytes())?;
        w.write_all(&(json.len() as u64).to_le_bytes())
    })
}

/// A memory-mapped `.npy` array with a JSON trailer, its structure checked.
pub struct Trailed {
    /// The whole file.
    pub map: memmap2::Mmap,
    /// The array's header.
    pub header: npy::Header,
    /// Byte range of the JSON trailer in `map`.
    pub json: std::ops::Range<usize>,
}

impl Trailed {
    /// The JSON trailer's bytes.
    pub fn json(&self) -> &[u8] {
        &self.map[self.json.clone()]
    }

    /// The array's values (the data offset is checked to be 4-byte aligned).
    pub fn values(&self) -> &[f32] {
        let n: usize = self.header.shape.iter().product();
        bytemuck::cast_slice(&self.map[self.header.data_offset..self.header.data_offset + 4 * n])
    }
}

/// Opens a file written by [`write_trailed`] with footer `magic`, checking magic, version,
/// lengths and alignment; `what` names the kind of file in messages ("filum table").
pub fn open_trailed(path: &Path, magic: &[u8; 8], what: &str) -> Result<Trailed> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        // A table is memory-mapped: a pipe or a device cannot be (and /dev/zero would read as
        // "empty").
        return Err(Error::bad_file(
            path,
            format!("is not a regular file (a pipe, device or folder), so not a {what}"),
        ));
    }
    let len = meta.len() as usize;
    if len == 0 {
        return Err(Error::bad_file(path, format!("empty file: not a {what}")));
    }
    // SAFETY: the map is read-only; filum never writes a file in place (writes are atomic
    // renames), so the mapped bytes do not change under us unless another program edits it.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
    let bytes = &map[..];
    let header = npy::parse_header(bytes).map_err(|e| Error::bad_file(path, e))?;
    let bad_shape = || {
        Error::bad_file(
            path,
            format!("array shape {:?}: larger than any file", header.shape),
        )
    };
    let data_len = header
        .shape
        .iter()
        .try_fold(4usize, |a, &d| a.checked_mul(d))
        .ok_or_else(bad_shape)?;
    let data_end = header
        .data_offset
        .checked_add(data_len)
        .ok_or_else(bad_shape)?;
    let bad = |m: String| Error::bad_file(path, m);
    if len < data_end {
        return Err(bad(format!(
            "truncated: the array of shape {:?} needs {data_end} bytes, the file has {len}",
            header.shape
        )));
    }
    if len < data_end + FOOTER_LEN || &bytes[len - FOOTER_LEN..len - 16] != magic {
        return Err(bad(format!(
            "no {what} trailer (bad magic at the end): a plain .npy array, another kind of \
             filum file, or a file truncated while it was written"
        )));
    }
    let foot = &bytes[len - 16..];
    let version = u32::from_le_bytes(foot[0..4].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(bad(format!(
            "unknown {what} format version {version} (this filum reads version \
             {FORMAT_VERSION}; a newer filum may read it)"
        )));
    }
    let json_len = u64::from_le_bytes(foot[8..16].try_into().unwrap());
    // Checked: a damaged length near 2^64 must not wrap around to the file's size.
    let total = usize::try_from(json_len)
        .ok()
        .and_then(|j| data_end.checked_add(j))
        .and_then(|x| x.checked_add(FOOTER_LEN));
    if total != Some(len) {
        return Err(bad(format!(
            "size mismatch: header, data ({data_len} bytes), metadata ({json_len} bytes) and \
             footer add up to {} bytes, the file has {len}",
            total.map_or_else(|| "more than 2^64".to_string(), |t| t.to_string())
        )));
    }
    let json_len = json_len as usize;
    if !header.data_offset.is_multiple_of(4) {
        return Err(bad("array data is not 4-byte aligned".into()));
    }
    Ok(Trailed {
        map,
        header,
        json: data_end..data_end + json_len,
    })
}

/// Recognises a file by its first and last bytes.
pub fn detect(path: &Path) -> Result<FileKind> {
    use std::io::{Read, Seek, SeekFrom};
    if path.is_dir() {
        return Err(Error::bad_file(path, "is a folder, not a filum file"));
    }
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut head = [0u8; 8];
    let n = f.read(&mut head).map_err(|e| Error::io(path, e))?;
    if n == 8 && &head == GMM_MAGIC {
        return Ok(FileKind::GmmModel);
    }
    if n < 6 || &head[..6] != npy::MAGIC {
        return Ok(FileKind::Unknown);
    }
    if len < FOOTER_LEN as u64 {
        return Ok(FileKind::PlainNpy);
    }
    let mut foot = [0u8; 8];
    f.seek(SeekFrom::End(-(FOOTER_LEN as i64)))
        .map_err(|e| Error::io(path, e))?;
    f.read_exact(&mut foot).map_err(|e| Error::io(path, e))?;
    Ok(if &foot == TABLE_MAGIC {
        FileKind::Table
    } else if &foot == SHARD_MAGIC {
        FileKind::Shard
    } else if &foot == RECOLOURABLE_MAGIC {
        FileKind::Recolourable
    } else {
        FileKind::PlainNpy
    })
}

/// Opens a table file by memory-mapping it, checking its structure (magic, version, metadata,
/// shape, length) but not its values; see [`open_table_checked`].
pub fn open_table(path: &Path) -> Result<Table> {
    match detect(path)? {
        FileKind::Shard => {
            return Err(Error::bad_file(
                path,
                "a shard of a simulation (part of the incoming cells), not a whole table: join \
                 the shards with `filum merge`",
            ))
        }
        FileKind::Recolourable => {
            return Err(Error::bad_file(
                path,
                "a recolourable record, not a table: write the table of a depth of shade with \
                 `filum dos recolour FILE --dos X -o TABLE`",
            ))
        }
        FileKind::GmmModel => {
            return Err(Error::bad_file(
                path,
                "a Gaussian-mixture model, not a table: this needs the table (a model is \
                 compared with its table by `filum compare TABLE MODEL`)",
            ))
        }
        _ => {}
    }
    let t = open_trailed(path, TABLE_MAGIC, "filum table")?;
    let bad = |m: String| Error::bad_file(path, m);
    let meta: TableMeta =
        serde_json::from_slice(t.json()).map_err(|e| bad(format!("metadata: {e}")))?;
    meta.validate().map_err(|e| bad(format!("metadata: {e}")))?;
    if t.header.shape != meta.shape() {
        return Err(bad(format!(
            "shape mismatch: the array has shape {:?}, the metadata says {:?}",
            t.header.shape,
            meta.shape()
        )));
    }
    Table::from_map(meta, t.map, t.header.data_offset)
}

/// Opens a table and checks every value (no NaN, no negative value).
pub fn open_table_checked(path: &Path) -> Result<Table> {
    let t = open_table(path)?;
    t.validate_values().map_err(|e| Error::bad_file(path, e))?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::Source;
    use crate::Grid;

    fn small_table() -> Table {
        let g = Grid::from_res_deg(30.0).unwrap();
        let meta = TableMeta::rgb(
            g,
            Source {
                kind: "test".into(),
                model: "ramp".into(),
                params: serde_json::json!({"a": 1}),
            },
        );
        let n: usize = meta.shape().iter().product();
        Table::new(meta, (0..n).map(|i| i as f32 * 0.5).collect()).unwrap()
    }

    fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn round_trip_and_mapped_slice() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.filum");
        let t = small_table();
        write_table(&p, &t).unwrap();
        assert_eq!(detect(&p).unwrap(), FileKind::Table);
        let r = open_table_checked(&p).unwrap();
        assert!(r.is_mapped());
        assert_eq!(r.meta(), t.meta());
        assert_eq!(r.values(), t.values());
        assert_eq!(r.slice(3, 7), t.slice(3, 7));
        assert_eq!(r.get(2, 5, 1, 11, 2), t.get(2, 5, 1, 11, 2));
        // No temporary file is left beside the result.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[cfg(unix)]
    #[test]
    fn special_files_are_written_in_place_not_replaced() {
        // Through a symlink to /dev/null: were the write a rename, it would replace the link
        // (harmless here), not the device; written in place, the link survives.
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("sink");
        // Every Unix CI machine has both: fail, rather than pass without testing, if not.
        assert!(Path::new("/dev/null").exists(), "no /dev/null to test with");
        std::os::unix::fs::symlink("/dev/null", &link).expect("a symlink in a temporary folder");
        write_table(&link, &small_table()).unwrap();
        let lt = std::fs::symlink_metadata(&link).unwrap().file_type();
        assert!(
            lt.is_symlink(),
            "the link to /dev/null was replaced by a {lt:?}"
        );
        let e = write_table(dir.path(), &small_table()).unwrap_err();
        assert!(e.to_string().contains("is a folder"), "{e}");
    }

    #[test]
    fn damaged_files_give_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("good");
        write_table(&good, &small_table()).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let err = |p: &Path| {
            let e = open_table_checked(p).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{e}");
            let s = e.to_string();
            assert!(s.contains(&p.display().to_string()), "{s}");
            s
        };

        let mut b = bytes.clone();
        b[0] = b'X';
        assert!(err(&write_bytes(dir.path(), "magic", &b)).contains("bad magic"));

        let p = write_bytes(dir.path(), "trunc", &bytes[..bytes.len() / 2]);
        assert!(err(&p).contains("truncated"));

        let p = write_bytes(dir.path(), "trunc_tail", &bytes[..bytes.len() - 3]);
        assert!(err(&p).contains("trailer"));

        let mut b = bytes.clone();
        let n = b.len();
        b[n - 16] = 9;
        assert!(err(&write_bytes(dir.path(), "version", &b))
            .contains("unknown filum table format version 9"));

        // Shape mismatch: the array header says another shape than the metadata.
        let mut t = small_table();
        t.meta_mut().channels = 1;
        t.meta_mut().channel_names = vec!["Y".into()];
        let meta = serde_json::to_vec(t.meta()).unwrap();
        let mut b = npy::header_f32(&[6, 12, 6, 12, 3]);
        b.extend(std::iter::repeat_n(0u8, 4 * 6 * 12 * 6 * 12 * 3));
        b.extend(&meta);
        b.extend(TABLE_MAGIC);
        b.extend(1u32.to_le_bytes());
        b.extend(0u32.to_le_bytes());
        b.extend((meta.len() as u64).to_le_bytes());
        assert!(err(&write_bytes(dir.path(), "shape", &b)).contains("shape mismatch"));

        let h = npy::header_f32(&[6, 12, 6, 12, 3]).len();
        let mut b = bytes.clone();
        b[h + 4 * 10..h + 4 * 11].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(err(&write_bytes(dir.path(), "nan", &b)).contains("non-finite"));

        let mut b = bytes.clone();
        b[h + 4 * 10..h + 4 * 11].copy_from_slice(&(-1.0f32).to_le_bytes());
        assert!(err(&write_bytes(dir.path(), "neg", &b)).contains("negative"));

        let p = write_bytes(dir.path(), "empty", b"");
        assert!(err(&p).contains("empty"));
        let e = open_table(&dir.path().join("missing")).unwrap_err();
        assert_eq!(e.exit_code(), 2);
    }
}
