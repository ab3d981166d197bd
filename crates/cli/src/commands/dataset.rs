//! `filum dataset`: reference tables traced to a target noise with a manifest (`make`), and
//! their study: SH levels and mixture sizes against an independent table (`study`). Libraries:
//! `filum_simulate::dataset`, `filum_report::dataset`.

use crate::progress;
use filum_core::Result;
use filum_report::dataset::{DatasetStudy, StudyOptions};
use filum_simulate::dataset::{self, DatasetHooks, DatasetJob, DatasetManifest};
use filum_simulate::job::Hooks;
use std::path::PathBuf;

/// Subcommands of `filum dataset`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Simulate every fiber at every DoS and seed to a target noise, with a manifest (sha256);
    /// run again to resume.
    Make(MakeArgs),
    /// SH levels and mixture sizes of a dataset's tables, against an independent seed.
    Study(StudyArgs),
    /// Check a dataset's files against its manifest and, with --against, whether they are
    /// the same bytes as another manifest's (the one a project commits): exits 2 otherwise.
    Verify(VerifyArgs),
}

/// Arguments of `filum dataset verify`.
#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    /// A dataset's folder (`filum dataset make -o DIR`).
    pub dir: PathBuf,
    /// A reference manifest (another run's `manifest.json`, or a committed one such as
    /// docs/datasets/manifest_2deg_polyester.json): each table's sha256 is compared with its
    /// entry there.
    #[arg(long)]
    pub against: Option<PathBuf>,
    #[command(flatten)]
    pub print: super::Print,
}

/// Arguments of `filum dataset make`.
#[derive(clap::Args, Debug)]
pub struct MakeArgs {
    /// Fibers: preset names or description files, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "cotton,silk,polyester")]
    pub fibers: Vec<String>,
    /// Depths of shade, % owf, comma-separated (every fiber at each).
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    pub dos: Vec<f64>,
    /// Seeds, comma-separated: two seeds make independent tables of each fiber and DoS.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub seeds: Vec<u64>,
    /// Cell size in degrees (must divide 180).
    #[arg(long, default_value_t = 2.0)]
    pub res: f64,
    /// The split_half_nrmse every table is traced to.
    #[arg(long, default_value_t = 0.05)]
    pub target_noise: f64,
    /// Paths per incoming cell of each table's first round.
    #[arg(long, default_value_t = 1000)]
    pub samples: u64,
    /// Per table: a time cap; the round that would end after it is shortened to fit, or left
    /// out where under a quarter of the first round fits.
    #[arg(long)]
    pub max_seconds: Option<f64>,
    /// Exploit each fiber's exact symmetries.
    #[arg(long, value_enum, default_value = "auto")]
    pub symmetry: super::simulate::SymmetryArg,
    /// Output folder: the tables and manifest.json.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Print,
}

/// Arguments of `filum dataset study`.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// A dataset's folder (`filum dataset make -o DIR`); several folders made alike (one per
    /// cluster node) are studied as one dataset.
    #[arg(required = true, num_args = 1..)]
    pub dirs: Vec<PathBuf>,
    /// Mixture sizes (components per node), comma-separated.
    #[arg(long, short = 'k', value_delimiter = ',', default_value = "4,8,16,32")]
    pub components: Vec<usize>,
    /// SH levels of each spectrum, at most 180/res [default: the smaller of 180/res and 30].
    #[arg(long)]
    pub max_level: Option<usize>,
    /// Spacing of the mixtures' incoming nodes in degrees [default: the tables' cells]; a
    /// coarser spacing fits fewer slices (a 2-degree table without circular symmetry has
    /// 16,200 incoming cells), and its errors include the blending between nodes.
    #[arg(long)]
    pub incoming_res: Option<f64>,
    /// Study only these fibers, comma-separated [default: every fiber of the dataset].
    #[arg(long, value_delimiter = ',')]
    pub fibers: Vec<String>,
    /// Study only these DoS, comma-separated [default: every DoS of the dataset].
    #[arg(long, value_delimiter = ',')]
    pub dos: Vec<f64>,
    /// Keep the fitted mixtures in this folder, and reuse those an earlier study left there
    /// (fitted to the same table with the same options): an interrupted study resumes.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Write the two plots (SH error against levels, mixture error against bytes) here.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub print: super::Print,
}

/// Runs `filum dataset ...`.
pub fn run(c: Sub) -> Result<()> {
    match c {
        Sub::Make(a) => super::emit(&make(&a)?, a.print.json, |m| {
            for e in &m.tables {
                println!(
                    "{:>32}: split_half_nrmse {:.4}{}, {} paths/cell, {:.0} s, sha256 {}",
                    e.file,
                    e.split_half_nrmse,
                    if e.reached { "" } else { " (time cap)" },
                    e.samples_per_cell,
                    e.seconds,
                    &e.sha256[..16]
                );
            }
        }),
        Sub::Study(a) => super::emit(&study(&a)?, a.print.json, summary),
        Sub::Verify(a) => {
            let v = dataset::verify_against(&a.dir, a.against.as_deref())?;
            super::emit(&v, a.print.json, summary_verify)?;
            match v.problem() {
                None => Ok(()),
                Some(why) => Err(filum_core::Error::input(format!(
                    "{}: {why}",
                    a.dir.display()
                ))),
            }
        }
    }
}

fn summary_verify(v: &dataset::DatasetVerification) {
    for t in &v.tables {
        let against = match (t.identical, t.reference_split_half_nrmse) {
            (Some(true), _) => ", identical to the reference".to_string(),
            (Some(false), Some(e)) => format!(", differs from the reference (its noise {e:.4})"),
            _ if v.reference.is_some() => ", not in the reference".to_string(),
            _ => String::new(),
        };
        println!(
            "{:>32}: {}, split_half_nrmse {:.4}{against}",
            t.file,
            if t.intact {
                "intact"
            } else {
                "missing or damaged"
            },
            t.split_half_nrmse
        );
    }
    if v.same_settings == Some(false) {
        println!(
            "the reference was made with other settings (grid, target noise, symmetry or fibers)"
        );
    }
    for f in &v.not_made {
        println!("{f:>32}: in the reference, not made here");
    }
}

fn make(a: &MakeArgs) -> Result<DatasetManifest> {
    let job = DatasetJob {
        fibers: a
            .fibers
            .iter()
            .map(|f| filum_simulate::fiber::load(f))
            .collect::<Result<_>>()?,
        dos: a.dos.clone(),
        seeds: a.seeds.clone(),
        res_deg: a.res,
        target_noise: a.target_noise,
        samples: a.samples,
        max_seconds: a.max_seconds,
        symmetry: a.symmetry == super::simulate::SymmetryArg::Auto,
        output: a.output.clone(),
        made_by: format!("filum {}", crate::VERSION),
    };
    job.check()
        .map_err(|e| super::flag_error(e, &["dataset", "make"]))?;
    let quiet = a.print.hide_progress();
    let bar = progress::paths_bar(0, "", quiet);
    let mut start = |msg: &str, paths: u64| progress::restart(&bar, msg, paths, quiet);
    let mut entry = |i: usize, n: usize, name: &str, skipped: bool| {
        if !quiet {
            bar.suspend(|| {
                eprintln!(
                    "filum: [{}/{n}] {name}{}",
                    i + 1,
                    if skipped { ": on disk, skipped" } else { "" }
                )
            });
        }
    };
    let paths = |n| bar.inc(n);
    let m = job
        .run(DatasetHooks {
            entry: &mut entry,
            simulation: Hooks {
                start: &mut start,
                paths: &paths,
                cancel: Some(filum_core::interrupt::flag()),
            },
        })
        .map_err(|e| super::flag_error(e, &["dataset", "make"]))?;
    bar.finish_and_clear();
    Ok(m)
}

fn study(a: &StudyArgs) -> Result<DatasetStudy> {
    for p in a.plot.iter().chain(&a.models) {
        std::fs::create_dir_all(p).map_err(|e| filum_core::Error::io(p, e))?;
    }
    let quiet = a.print.hide_progress();
    let log = |line: &str| {
        if !quiet {
            eprintln!("filum: {line}");
        }
    };
    let opts = StudyOptions {
        components: a.components.clone(),
        max_level: a.max_level,
        incoming_res: a.incoming_res,
        fibers: a.fibers.clone(),
        dos: a.dos.clone(),
        models: a.models.clone(),
    };
    filum_report::dataset::study(&a.dirs, &opts, a.plot.as_deref(), &log)
        .map_err(|e| super::flag_error(e, &["dataset", "study"]))
}

fn summary(s: &DatasetStudy) {
    let show = |v: Option<f64>| v.map_or("n/a".into(), |e| format!("{e:.4}"));
    let lv = |v: Option<usize>, max: usize| v.map_or(format!("> {max}"), |l| l.to_string());
    for f in &s.fibers {
        println!(
            "{} DoS {} (noise {:.4}): SH levels {} for nrmse 0.1, {} for 0.05; between seeds {}",
            f.fiber,
            f.dos,
            f.split_half_nrmse,
            lv(f.sh_levels_for_0_1, f.max_level),
            lv(f.sh_levels_for_0_05, f.max_level),
            f.tables_nrmse
                .map_or("n/a (one seed)".into(), |e| format!("{e:.4}"))
        );
        for x in &f.fits {
            println!(
                "  K {:>2}: {:>8} bytes, nrmse {:.4} own, {} independent, {} noiseless (est.), \
                 {:.1} s",
                x.components,
                x.bytes,
                x.nrmse_own,
                show(x.nrmse_independent),
                show(x.nrmse_noiseless_estimate),
                x.seconds
            );
        }
    }
    if !s.plots.is_empty() {
        let p: Vec<String> = s.plots.iter().map(|p| p.display().to_string()).collect();
        println!("plots: {}", p.join(", "));
    }
}
