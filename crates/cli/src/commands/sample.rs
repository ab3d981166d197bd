//! `filum sample`: importance-sampled outgoing directions, for checks outside filum.

use super::print_report;
use filum_core::{file, npy, Error, Result, SamplerKind};
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::io::Write;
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

/// The `--json` report of `filum sample`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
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

/// Runs `filum sample`.
pub fn run(a: Args) -> Result<()> {
    super::refuse_clobber(&[&a.file], &[("-o", &a.output)])?;
    let wi = a.incoming.dir()?;
    if a.n == 0 {
        return Err(Error::input("-n 0: ask for at least one sample"));
    }
    let loaded = filum_render::bcsdf_file::open(&a.file, a.sampler.kind())?;
    let b = loaded.bcsdf();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(a.seed);
    super::check_memory(
        (a.n as u128) * 16,
        &format!("-n {}", a.n),
        "ask for fewer samples with -n",
    )?;
    let mut data = Vec::with_capacity(4 * a.n);
    let mut sum_w = 0.0f64;
    for _ in 0..a.n {
        let u = [
            rng.random::<f64>(),
            rng.random::<f64>(),
            rng.random::<f64>(),
        ];
        let s = b
            .sample(wi, u)
            .map_err(|e| Error::input(format!("{}: {e}", a.file.display())))?;
        let w = s.weight.mean();
        sum_w += w as f64;
        data.extend_from_slice(&[s.wo.theta as f32, s.wo.phi as f32, s.pdf as f32, w]);
    }
    file::atomic_write(&a.output, |w| {
        npy::write_f32(w, &[a.n, 4], &data)?;
        w.flush()
    })?;
    let r = Report {
        output: a.output.clone(),
        n: a.n,
        incoming: [wi.theta.to_degrees(), wi.phi.to_degrees()],
        mean_weight: sum_w / a.n as f64,
        albedo: b.albedo(wi).mean() as f64,
        columns: ["theta", "phi", "pdf", "weight"].map(String::from).to_vec(),
    };
    if a.print.json {
        print_report(&r);
    } else {
        println!(
            "wrote {} samples to {} (mean weight {:.4}, albedo {:.4})",
            r.n,
            r.output.display(),
            r.mean_weight,
            r.albedo
        );
    }
    Ok(())
}
