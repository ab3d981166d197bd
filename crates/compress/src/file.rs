//! The model file: `b"FILUMGMM"`, u32 format version, u32 0, u64 JSON length, the metadata
//! as UTF-8 JSON, then the components as little-endian f32 (8 per component: `a[3]`,
//! `mean[2]`, `cov[3]`), node-major. Written atomically. [`export_json`] writes the same model
//! as one readable JSON document.

use crate::model::{GmmModel, ModelMeta, StoredComponent, MODEL_FORMAT_VERSION};
use filum_core::file::{atomic_write, GMM_MAGIC};
use filum_core::{Error, Result};
use std::io::Write;
use std::path::Path;

const HEADER: usize = 24;

/// The bytes of a model file.
pub fn to_bytes(model: &GmmModel) -> Vec<u8> {
    let meta = serde_json::to_vec(model.meta()).expect("model metadata serialises");
    let comps: &[u8] = bytemuck::cast_slice(model.components());
    let mut out = Vec::with_capacity(HEADER + meta.len() + comps.len());
    out.extend_from_slice(GMM_MAGIC);
    out.extend_from_slice(&MODEL_FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    out.extend_from_slice(&meta);
    #[cfg(target_endian = "little")]
    out.extend_from_slice(comps);
    #[cfg(not(target_endian = "little"))]
    for v in bytemuck::cast_slice::<_, f32>(model.components()) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Writes a model file (atomically); returns its size in bytes.
pub fn write_model(path: &Path, model: &GmmModel) -> Result<u64> {
    let bytes = to_bytes(model);
    atomic_write(path, |w| w.write_all(&bytes))?;
    Ok(bytes.len() as u64)
}

/// Reads a model file, checking magic, version, lengths and every value.
pub fn read_model(path: &Path) -> Result<GmmModel> {
    // A model is a few MB at most; 1 GB leaves room for any fit.
    let bytes = filum_core::file::read_input(path, 1 << 30, "filum model")?;
    from_bytes(&bytes).map_err(|e| Error::bad_file(path, e))
}

/// Parses the bytes of a model file.
pub fn from_bytes(bytes: &[u8]) -> std::result::Result<GmmModel, String> {
    if bytes.len() < 8 || &bytes[..8] != GMM_MAGIC {
        return Err("bad magic: not a filum Gaussian-mixture model".into());
    }
    if bytes.len() < HEADER {
        return Err(format!(
            "truncated: {} bytes, the header alone needs {HEADER}",
            bytes.len()
        ));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != MODEL_FORMAT_VERSION {
        return Err(format!("unknown model format version {version} (this filum reads version {MODEL_FORMAT_VERSION})"));
    }
    let json_len = u64::from_le_bytes(bytes[16..24].try_into().unwrap());
    // Checked: a damaged length near 2^64 must not wrap around into a small one.
    let json_end = (json_len as usize)
        .checked_add(HEADER)
        .filter(|e| *e <= bytes.len() && json_len <= usize::MAX as u64)
        .ok_or_else(|| {
            format!(
                "truncated: metadata of {json_len} bytes after the {HEADER}-byte header, the                  file has {}",
                bytes.len()
            )
        })?;
    let json_len = json_end - HEADER;
    let meta: ModelMeta = serde_json::from_slice(&bytes[HEADER..HEADER + json_len])
        .map_err(|e| format!("metadata: {e}"))?;
    if meta.format_version != MODEL_FORMAT_VERSION {
        return Err(format!(
            "metadata: unknown format_version {}",
            meta.format_version
        ));
    }
    let payload = &bytes[HEADER + json_len..];
    let each = std::mem::size_of::<StoredComponent>();
    let want = meta
        .stored_nodes()
        .checked_mul(meta.components)
        .and_then(|n| n.checked_mul(each))
        .ok_or_else(|| {
            format!(
                "metadata: {} nodes x {} components is larger than any file",
                meta.stored_nodes(),
                meta.components
            )
        })?;
    if payload.len() != want {
        return Err(format!(
            "{}: the metadata describes {} nodes x {} components = {want} bytes of components, the file holds {}",
            if payload.len() < want { "truncated" } else { "size mismatch" },
            meta.stored_nodes(),
            meta.components,
            payload.len()
        ));
    }
    let comps: Vec<StoredComponent> = payload
        .chunks_exact(each)
        .map(|c| {
            let f: Vec<f32> = c
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect();
            StoredComponent {
                a: [f[0], f[1], f[2]],
                mean: [f[3], f[4]],
                cov: [f[5], f[6], f[7]],
            }
        })
        .collect();
    GmmModel::new(meta, comps)
}

/// Writes the model as one readable JSON document (metadata and components).
pub fn export_json(path: &Path, model: &GmmModel) -> Result<()> {
    let v = serde_json::json!({ "metadata": model.meta(), "components": model.components() });
    let text = serde_json::to_vec_pretty(&v).expect("model serialises");
    atomic_write(path, |w| w.write_all(&text))
}

/// What [`export_file`] did: `filum export --json`.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportReport {
    /// The JSON file written.
    pub output: std::path::PathBuf,
    /// Components exported.
    pub components: usize,
    /// Bytes written.
    pub bytes: u64,
}

/// Reads the model file `model` and writes it to `output` as JSON ([`export_json`]).
pub fn export_file(model: &Path, output: &Path) -> Result<ExportReport> {
    filum_core::output::refuse_clobber(&[model], &[("output", output)])?;
    let m = read_model(model)?;
    export_json(output, &m)?;
    Ok(ExportReport {
        output: output.to_path_buf(),
        components: m.components().len(),
        bytes: filum_core::output::file_bytes(output)?,
    })
}

/// What a model file holds (`filum info`).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct ModelInfo {
    /// Its kind and its source table's grid.
    #[serde(flatten)]
    pub grid: filum_core::info::FileGrid,
    /// Bytes in memory.
    pub memory_bytes: usize,
    /// Components per node and channel.
    pub components: usize,
    /// The parameterisation.
    pub param: crate::Param,
    /// Spacing of the incoming nodes, degrees.
    pub incoming_res_deg: f64,
    /// Nodes stored.
    pub stored_nodes: usize,
    /// Whether the z mirror is exploited.
    pub mirror: bool,
    /// Whether the circular symmetry is exploited.
    pub circular: bool,
    /// Albedo statistics over the source grid's incoming cell centres.
    pub albedo: filum_core::check::Stats,
    /// The model's metadata.
    pub metadata: crate::model::ModelMeta,
}

/// Reads the model at `path` and describes it: its own and its source table's grid, storage,
/// albedo statistics over the source table's incoming cell centres.
pub fn model_info(path: &Path) -> Result<ModelInfo> {
    use filum_core::Bcsdf;
    let m = read_model(path)?;
    let meta = m.meta();
    let res = meta.source["res_deg"]
        .as_f64()
        .unwrap_or(meta.incoming_res_deg);
    let g = filum_core::Grid::from_res_deg(res)
        .map_err(|e| Error::bad_file(path, format!("source res_deg: {e}")))?;
    let albedo = filum_core::check::Stats::of(
        (0..g.cells()).map(|k| m.albedo(g.cell_center(k / g.n_phi, k % g.n_phi)).mean() as f64),
    );
    Ok(ModelInfo {
        grid: filum_core::info::FileGrid::of(path, "model", g, 3)?,
        memory_bytes: m.memory_bytes(),
        components: meta.components,
        param: meta.param,
        incoming_res_deg: meta.incoming_res_deg,
        stored_nodes: meta.stored_nodes(),
        mirror: meta.mirror,
        circular: meta.circular,
        albedo,
        metadata: meta.clone(),
    })
}
