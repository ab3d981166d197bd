//! `filum eval`: a BCSDF evaluated, sampled or integrated at directions given in an `.npy`
//! array, for scripts and tools outside filum (the values are those of the Python package,
//! bit for bit: both go through `filum_core::batch`).

use filum_core::batch::Query;
use filum_core::Result;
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

/// Runs `filum eval`.
pub fn run(a: Args) -> Result<()> {
    let query = match a.query {
        QueryArg::Eval => Query::Eval,
        QueryArg::Sample => Query::Sample,
        QueryArg::Albedo => Query::Albedo,
    };
    let r =
        filum_render::queries::query_file(&a.file, a.sampler.kind(), query, &a.input, &a.output)
            .map_err(|e| super::flag_error(e, &["eval"]))?;
    super::emit(&r, a.print.json, |r| {
        println!(
            "wrote {} rows ({}) to {}",
            r.rows,
            r.columns.join(" "),
            r.output.display()
        );
    })
}
