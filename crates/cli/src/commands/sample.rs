//! `filum sample`: importance-sampled outgoing directions, for checks outside filum.

use filum_core::{Result, SamplerKind};
use std::path::PathBuf;

/// Which sampler draws the table's outgoing cells.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Sampler {
    /// Marginal and conditional CDFs with binary search (the paper's baseline).
    Cdf,
    /// Walker alias table.
    Alias,
}

impl Sampler {
    /// The library's name for it.
    pub fn kind(self) -> SamplerKind {
        match self {
            Sampler::Cdf => SamplerKind::Cdf,
            Sampler::Alias => SamplerKind::Alias,
        }
    }
}

/// Arguments of `filum sample`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A table or model file.
    pub file: PathBuf,
    #[command(flatten)]
    pub incoming: super::Incoming,
    /// Number of samples.
    #[arg(short, default_value_t = 10000)]
    pub n: usize,
    /// Seed of the random numbers.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Table sampler.
    #[arg(long, value_enum, default_value = "cdf")]
    pub sampler: Sampler,
    /// Output .npy file: N x 4 f32 columns theta, phi (radians), pdf (1/sr), weight (mean of channels).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
}

/// Runs `filum sample`.
pub fn run(a: Args) -> Result<()> {
    let r = filum_render::queries::sample_file(
        &a.file,
        a.sampler.kind(),
        a.incoming.dir()?,
        a.n,
        a.seed,
        &a.output,
    )
    .map_err(|e| super::flag_error(e, &["sample"]))?;
    super::emit(&r, a.print.json, |r| {
        println!(
            "wrote {} samples to {} (mean weight {:.4}, albedo {:.4})",
            r.n,
            r.output.display(),
            r.mean_weight,
            r.albedo
        );
    })
}
