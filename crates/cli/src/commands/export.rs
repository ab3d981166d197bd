//! `filum export`: a model file as readable JSON.

use super::print_report;
use filum_core::Result;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Arguments of `filum export`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A model file.
    pub model: PathBuf,
    /// Output JSON file.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
}

/// The `--json` report of `filum export`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// The JSON file written.
    pub output: PathBuf,
    /// Components exported.
    pub components: usize,
    /// Bytes written.
    pub bytes: u64,
}

/// Runs `filum export`.
pub fn run(a: Args) -> Result<()> {
    super::refuse_clobber(&[&a.model], &[("-o", &a.output)])?;
    let m = filum_compress::file::read_model(&a.model)?;
    filum_compress::file::export_json(&a.output, &m)?;
    let r = Report {
        output: a.output.clone(),
        components: m.components().len(),
        bytes: super::file_bytes(&a.output)?,
    };
    if a.print.json {
        print_report(&r);
    } else {
        println!(
            "wrote {} ({} components)",
            a.output.display(),
            m.components().len()
        );
    }
    Ok(())
}
