//! `filum eval`: a BCSDF evaluated, sampled or integrated at directions given in an `.npy`
//! array, for scripts and tools outside filum (the values are those of the Python package,
//! bit for bit: both go through `filum_core::batch`).

use super::print_report;
use filum_core::{batch, file, npy, Error, Result};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What to compute for each row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Query {
    /// Rows `wi_x wi_y wi_z wo_x wo_y wo_z` in, rows `f_r f_g f_b pdf` out.
    Eval,
    /// Rows `wi_x wi_y wi_z u0 u1 u2` (uniform numbers in [0, 1)) in, rows
    /// `wo_x wo_y wo_z weight_r weight_g weight_b pdf` out (zeros where nothing scatters).
    Sample,
    /// Rows `wi_x wi_y wi_z` in, rows `albedo_r albedo_g albedo_b` out.
    Albedo,
}

impl Query {
    fn columns(self) -> (usize, &'static [&'static str]) {
        match self {
            Query::Eval => (6, &["f_r", "f_g", "f_b", "pdf"]),
            Query::Sample => (
                6,
                &[
                    "wo_x", "wo_y", "wo_z", "weight_r", "weight_g", "weight_b", "pdf",
                ],
            ),
            Query::Albedo => (3, &["albedo_r", "albedo_g", "albedo_b"]),
        }
    }
}

/// Arguments of `filum eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A table, model, analytic fiber TOML or family folder.
    pub file: PathBuf,
    /// An .npy array (f32 or f64, shape N x 6, or N x 3 for --query albedo) of unit
    /// directions in the fiber frame (axis +z; wi towards the light, wo towards the viewer).
    pub input: PathBuf,
    /// What to compute for each row.
    #[arg(long, value_enum, default_value = "eval")]
    pub query: Query,
    /// Table sampler (for --query sample).
    #[arg(long, value_enum, default_value = "cdf")]
    pub sampler: super::sample::Sampler,
    /// Output .npy file (f64, one row per input row; columns listed in the JSON report).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Input arrays larger than this are refused (about 40 million f64 rows of six).
const MAX_INPUT_BYTES: u64 = 2 << 30;

fn read_rows(path: &Path, width: usize, what: &str) -> Result<Vec<f64>> {
    let bytes = file::read_input(path, MAX_INPUT_BYTES, what)?;
    let (shape, values) = npy::read_f64(&bytes).map_err(|e| Error::bad_file(path, e))?;
    if shape.len() != 2 || shape[1] != width {
        return Err(Error::bad_file(
            path,
            format!("an array of shape {shape:?}; this query reads N x {width} rows"),
        ));
    }
    Ok(values)
}

fn triples(v: &[f64], width: usize, first: usize) -> Vec<[f64; 3]> {
    v.chunks_exact(width)
        .map(|r| [r[first], r[first + 1], r[first + 2]])
        .collect()
}

/// The `--json` report of `filum eval`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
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

/// Runs `filum eval`.
pub fn run(a: Args) -> Result<()> {
    super::refuse_clobber(&[&a.file, &a.input], &[("-o", &a.output)])?;
    super::check_output(&a.output)?;
    let (width, columns) = a.query.columns();
    let rows = read_rows(&a.input, width, "direction array")?;
    let loaded = filum_render::bcsdf_file::open(&a.file, a.sampler.kind())?;
    let b = loaded.bcsdf();
    let wi = triples(&rows, width, 0);
    let out: Vec<f64> = match a.query {
        Query::Eval => {
            let wo = triples(&rows, width, 3);
            let f = batch::eval(b, &wi, &wo)?;
            let p = batch::pdf(b, &wi, &wo)?;
            f.iter()
                .zip(&p)
                .flat_map(|(f, p)| [f[0], f[1], f[2], *p])
                .collect()
        }
        Query::Sample => {
            let u = triples(&rows, width, 3);
            batch::sample(b, &wi, &u)?
                .iter()
                .flat_map(|s| {
                    [
                        s.wo[0],
                        s.wo[1],
                        s.wo[2],
                        s.weight[0],
                        s.weight[1],
                        s.weight[2],
                        s.pdf,
                    ]
                })
                .collect()
        }
        Query::Albedo => batch::albedo(b, &wi)?.into_iter().flatten().collect(),
    };
    let n = wi.len();
    file::atomic_write(&a.output, |w| {
        npy::write_f64(w, &[n, columns.len()], &out)?;
        w.flush()
    })?;
    let r = Report {
        file: a.file.clone(),
        kind: loaded.kind().to_string(),
        input: a.input.clone(),
        output: a.output.clone(),
        query: format!("{:?}", a.query).to_lowercase(),
        rows: n,
        columns: columns.iter().map(|c| c.to_string()).collect(),
    };
    if a.json {
        print_report(&r);
    } else {
        println!(
            "wrote {n} rows ({}) to {}",
            columns.join(" "),
            a.output.display()
        );
    }
    Ok(())
}
