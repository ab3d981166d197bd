//! `filum demo`: the pipeline on the built-in fibers, into one folder (`filum_report::demo`),
//! then the HTML report of it (`filum_report::page`): `filum_report::demo::run_with_page`.

use filum_core::Result;
use filum_report::demo::{self, DemoOptions, DemoRun, Hooks};
use std::path::PathBuf;

/// Arguments of `filum demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder for every file the demo writes (created if missing).
    #[arg(long, default_value = "filum-demo")]
    pub out: PathBuf,
    /// Table resolution in degrees.
    #[arg(long, default_value_t = 5.0)]
    pub res: f64,
    #[command(flatten)]
    pub print: super::Print,
    /// Samples per pixel of the cloth render.
    #[arg(long, default_value_t = 16)]
    pub render_spp: u32,
    /// Size of the cloth render, WIDTHxHEIGHT.
    #[arg(long, default_value = "240x180")]
    pub render_size: String,
    /// The quickest run that still shows every step (what the test suite runs): 10-degree
    /// tables, a 40x30 render at 1 spp.
    #[arg(long, conflicts_with_all = ["res", "render_spp", "render_size"])]
    pub quick: bool,
    /// Everything at 2 degrees, for those who have the time and the disk (the presets'
    /// simulations with their symmetries, 3.1 GB a table, about 30 GB in all), and a 480x360
    /// render at 64 spp.
    #[arg(long, conflicts_with_all = ["quick", "res", "render_spp", "render_size"])]
    pub full: bool,
}

impl Args {
    fn options(&self) -> Result<DemoOptions> {
        let o = if self.quick {
            DemoOptions::quick(self.out.clone())
        } else if self.full {
            DemoOptions::full(self.out.clone())
        } else {
            DemoOptions {
                res: self.res,
                render_spp: self.render_spp,
                render_size: super::render::parse_size(&self.render_size)?,
                ..DemoOptions::new(self.out.clone())
            }
        };
        o.check().map_err(|e| super::flag_error(e, &["demo"]))?;
        Ok(o)
    }
}

/// Runs the demo and writes its page.
pub fn demo(a: &Args) -> Result<DemoRun> {
    let o = a.options()?;
    let pb = crate::progress::bar(o.render_spp as u64, "spp", a.print.hide_progress());
    let log = |line: &str| {
        if !a.print.json {
            println!("{line}");
        }
    };
    let hooks = Hooks {
        log: &log,
        render_progress: &|d, _| pb.set_position(d as u64),
        cancel: Some(filum_core::interrupt::flag()),
    };
    let r = demo::run_with_page(&o, &hooks)?;
    pb.finish_and_clear();
    Ok(r)
}

/// Runs `filum demo`.
pub fn run(a: Args) -> Result<()> {
    let r = demo(&a)?;
    super::emit(&r, a.print.json, |r| {
        println!(
            "demo finished in {:.1} s; everything is in {}; the report: {}",
            r.demo.seconds,
            r.demo.out.display(),
            r.report.index.display()
        );
    })
}
