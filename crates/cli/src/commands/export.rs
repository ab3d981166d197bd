//! `filum export`: a model file as readable JSON.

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
    #[command(flatten)]
    pub print: super::Json,
}

/// Runs `filum export`.
pub fn run(a: Args) -> Result<()> {
    let r = filum_compress::file::export_file(&a.model, &a.output)
        .map_err(|e| super::flag_error(e, &["export"]))?;
    super::emit(&r, a.print.json, |r| {
        println!("wrote {} ({} components)", r.output.display(), r.components);
    })
}
