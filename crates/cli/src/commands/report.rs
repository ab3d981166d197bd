//! `filum report`: one static HTML page from what `filum demo` wrote into a folder
//! (`filum_report::page`).

use filum_core::Result;
use filum_report::demo::DEMO_JSON;
use filum_report::page;
pub use filum_report::page::PageReport;
use std::path::PathBuf;

/// Arguments of `filum report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The folder `filum demo --out` wrote (its `demo.json` and pictures).
    #[arg(long)]
    pub from: PathBuf,
    /// The report folder (created if missing): index.html, img/, data.json.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Json,
}

/// Writes the page.
pub fn report(a: &Args) -> Result<PageReport> {
    page::write(&a.from, &a.output).map_err(|e| super::flag_error(e, &["report"]))
}

/// Runs `filum report`.
pub fn run(a: Args) -> Result<()> {
    let r = report(&a)?;
    super::emit(&r, a.print.json, |r| {
        println!(
            "wrote {} ({} pictures){}",
            r.index.display(),
            r.images.len(),
            if r.demo_found {
                String::new()
            } else {
                format!(
                    "; {} has no {DEMO_JSON}: run `filum demo --out {}` first",
                    a.from.display(),
                    a.from.display()
                )
            }
        );
    })
}
