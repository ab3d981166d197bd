//! Queries of a BCSDF file for callers outside filum, each written as an `.npy` array with a
//! typed report: batched `eval` / `sample` / `albedo` over an array of directions
//! ([`query_file`], `filum eval`, through [`filum_core::batch`] so values are those of every
//! other door), and importance-sampled outgoing directions for one incoming direction
//! ([`sample_file`], `filum sample`, for histogram and chi-square checks of a sampler).

use crate::bcsdf_file;
use filum_core::batch::{self, Query};
use filum_core::{file, npy, output, Dir, Error, Result, SamplerKind};
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What [`query_file`] did: `filum eval --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueryReport {
    /// The BCSDF file.
    pub file: PathBuf,
    /// What it is (`table`, `model`, ...).
    pub kind: String,
    /// The directions read.
    pub input: PathBuf,
    /// The values written.
    pub output: PathBuf,
    /// The query.
    pub query: String,
    /// Rows.
    pub rows: usize,
    /// The output's columns.
    pub columns: Vec<String>,
}

/// Runs `query` on every row of the `.npy` direction array `input` against the BCSDF file
/// `file` (a table sampled with `sampler`, a model, an analytic fiber or a family) and writes
/// the rows to `output` (f64 `.npy`).
pub fn query_file(
    file: &Path,
    sampler: SamplerKind,
    query: Query,
    input: &Path,
    output: &Path,
) -> Result<QueryReport> {
    output::refuse_clobber(&[file, input], &[("output", output)])?;
    output::check_file("output", output)?;
    let loaded = bcsdf_file::open(file, sampler)?;
    let rows = batch::query_npy(loaded.bcsdf(), query, input, output)?;
    Ok(QueryReport {
        file: file.to_path_buf(),
        kind: loaded.kind().to_string(),
        input: input.to_path_buf(),
        output: output.to_path_buf(),
        query: query.name().into(),
        rows,
        columns: query.columns().1.iter().map(|c| c.to_string()).collect(),
    })
}

/// The columns of [`sample_file`]'s array.
pub const SAMPLE_COLUMNS: [&str; 4] = ["theta", "phi", "pdf", "weight"];

/// What [`sample_file`] did: `filum sample --json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleReport {
    /// The samples written (.npy, N x 4).
    pub output: PathBuf,
    /// Samples.
    pub n: usize,
    /// The incoming direction `[theta, phi]`, degrees.
    pub incoming: [f64; 2],
    /// Mean sample weight (estimates the albedo).
    pub mean_weight: f64,
    /// The albedo at the incoming direction.
    pub albedo: f64,
    /// The columns.
    pub columns: Vec<String>,
}

/// Draws `n` outgoing directions for `wi` from the BCSDF file `file` by its own importance
/// sampler (`sampler` for a table), with random numbers seeded by `seed`, and writes them to
/// `output` as an `n x 4` f32 `.npy` array of theta and phi (radians), pdf (1/sr) and the
/// weight `eval(wi, wo) / pdf` (the mean of the channels, docs/conventions.md "Sampling"),
/// whose mean estimates the albedo.
pub fn sample_file(
    file: &Path,
    sampler: SamplerKind,
    wi: Dir,
    n: usize,
    seed: u64,
    output: &Path,
) -> Result<SampleReport> {
    output::refuse_clobber(&[file], &[("output", output)])?;
    if n == 0 {
        return Err(Error::input("n = 0: ask for at least one sample"));
    }
    output::check_memory(
        (n as u128) * 16,
        &format!("n = {n}"),
        "ask for fewer samples",
    )?;
    let loaded = bcsdf_file::open(file, sampler)?;
    let b = loaded.bcsdf();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut data = Vec::with_capacity(4 * n);
    let mut sum_w = 0.0f64;
    for _ in 0..n {
        let u = [rng.random(), rng.random(), rng.random()];
        let s = b
            .sample(wi, u)
            .map_err(|e| Error::input(format!("{}: {e}", file.display())))?;
        let w = s.weight.mean();
        sum_w += w as f64;
        data.extend_from_slice(&[s.wo.theta as f32, s.wo.phi as f32, s.pdf as f32, w]);
    }
    file::atomic_write(output, |w| {
        npy::write_f32(w, &[n, SAMPLE_COLUMNS.len()], &data)?;
        w.flush()
    })?;
    Ok(SampleReport {
        output: output.to_path_buf(),
        n,
        incoming: [wi.theta.to_degrees(), wi.phi.to_degrees()],
        mean_weight: sum_w / n as f64,
        albedo: b.albedo(wi).mean() as f64,
        columns: SAMPLE_COLUMNS.map(String::from).to_vec(),
    })
}
