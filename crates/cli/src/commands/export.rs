//! `filum export`: a model file as readable JSON.

use super::print_json;
use filum_core::Result;
use std::path::PathBuf;

/// Arguments of `filum export`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A model file.
    pub model: PathBuf,
    /// Output JSON file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print one JSON object (what was written) on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `filum export`.
pub fn run(a: Args) -> Result<()> {
    super::refuse_clobber(&[&a.model], &[("-o", &a.output)])?;
    let m = filum_compress::file::read_model(&a.model)?;
    filum_compress::file::export_json(&a.output, &m)?;
    let v = serde_json::json!({ "output": a.output, "components": m.components().len(), "bytes": super::file_bytes(&a.output)? });
    if a.json {
        print_json(&v);
    } else {
        println!(
            "wrote {} ({} components)",
            a.output.display(),
            m.components().len()
        );
    }
    Ok(())
}
