//! `filum eval`: a BCSDF evaluated, sampled or integrated at directions given in an `.npy`
//! array, for scripts and tools outside filum (the values are those of the Python package,
//! bit for bit: both go through `filum_core::batch`).

use super::print_report;
use filum_core::batch::{self, Query};
use filum_core::Result;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What to compute for each row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QueryArg {
    /// Rows `wi_x wi_y wi_z wo_x wo_y wo_z` in, rows `f_r f_g f_b pdf` out.
    Eval,
    /// Rows `wi_x wi_y wi_z u0 u1 u2` (uniform numbers in [0, 1)) in, rows
    /// `wo_x wo_y wo_z weight_r weight_g weight_b pdf` out (zeros where nothing scatters).
    Sample,
    /// Rows `wi_x wi_y wi_z` in, rows `albedo_r albedo_g albedo_b` out.
    Albedo,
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
    pub query: QueryArg,
    /// Table sampler (for --query sample).
    #[arg(long, value_enum, default_value = "cdf")]
    pub sampler: super::sample::Sampler,
    /// Output .npy file (f64, one row per input row; columns listed in the JSON report).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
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
    let query = match a.query {
        QueryArg::Eval => Query::Eval,
        QueryArg::Sample => Query::Sample,
        QueryArg::Albedo => Query::Albedo,
    };
    let columns = query.columns().1;
    let loaded = filum_render::bcsdf_file::open(&a.file, a.sampler.kind())?;
    let n = batch::query_npy(loaded.bcsdf(), query, &a.input, &a.output)?;
    let r = Report {
        file: a.file.clone(),
        kind: loaded.kind().to_string(),
        input: a.input.clone(),
        output: a.output.clone(),
        query: query.name().into(),
        rows: n,
        columns: columns.iter().map(|c| c.to_string()).collect(),
    };
    if a.print.json {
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
