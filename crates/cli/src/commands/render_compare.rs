//! `filum render compare`: the paper's Figure 1, equal-quality renders of one scene with
//! uniform sampling, the table's importance sampling and the mixture's, timed side by side.

use filum_core::Result;
use filum_render::compare::CompareOptions;
use filum_render::job::CompareJob;
use filum_report::figures;
use std::path::PathBuf;

/// Arguments of `filum render compare`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A built-in scene name or a scene file.
    #[arg(long)]
    pub scene: String,
    /// The table (rendered with uniform and with the table's own sampling).
    #[arg(long)]
    pub table: PathBuf,
    /// Its mixture model (rendered with the mixture's sampling).
    #[arg(long)]
    pub model: PathBuf,
    /// relMSE every strategy must reach against its reference.
    #[arg(long, default_value_t = 0.05)]
    pub target_rel_mse: f64,
    /// Time cap per strategy, seconds (a strategy that misses the target reports a lower
    /// bound).
    #[arg(long, default_value_t = 300.0)]
    pub max_seconds: f64,
    /// Time for each converged reference, seconds.
    #[arg(long, default_value_t = 600.0)]
    pub reference_seconds: f64,
    /// Light sampling with MIS for every strategy.
    #[arg(long, value_enum, default_value = "on")]
    pub mis: super::render::Switch,
    /// Image size WIDTHxHEIGHT (default: the scene's).
    #[arg(long)]
    pub size: Option<String>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for the figure (`figure1.png`) and the images (EXR).
    #[arg(short, long, default_value = "render-compare")]
    pub output: PathBuf,
    #[command(flatten)]
    pub print: super::Print,
}

/// Runs `filum render compare`.
pub fn run(a: Args) -> Result<()> {
    let job = CompareJob {
        scene: a.scene.clone(),
        table: a.table.clone(),
        model: a.model.clone(),
        size: a
            .size
            .as_deref()
            .map(super::render::parse_size)
            .transpose()?,
        options: CompareOptions {
            target_rel_mse: a.target_rel_mse,
            max_seconds: a.max_seconds,
            reference_seconds: a.reference_seconds,
            mis: a.mis == super::render::Switch::On,
            seed: a.seed,
        },
        output: a.output.clone(),
    };
    let quiet = a.print.hide_progress();
    let log = |what: &str| {
        if !quiet {
            eprintln!("filum: rendering {what}");
        }
    };
    let (r, images) = job
        .run(&log, filum_core::interrupt::flag())
        .map_err(|e| super::flag_error(e, &["render", "compare"]))?;
    figures::figure1(&r.figure, &r.comparison, &images)?;
    if a.print.json {
        super::print_report(&r);
        return Ok(());
    }
    let cmp = &r.comparison;
    for s in &cmp.strategies {
        println!(
            "{:>8}: {}{:.1} s, {} spp, relMSE {:.4}, {}, {:.0} ns per bounce ({:.1} per path)",
            s.name,
            if s.reached { "" } else { ">= " },
            s.seconds,
            s.spp,
            s.rel_mse,
            figures::size_label(s.bcsdf_bytes),
            s.ns_per_bounce,
            s.bounces_per_path
        );
    }
    let show = |name: &str, s: &Option<filum_render::compare::Speedup>| match s {
        Some(x) => println!(
            "{name}: {}{:.1}x",
            if x.lower_bound { ">= " } else { "" },
            x.value
        ),
        None => println!("{name}: not measured (the mixture missed the target)"),
    };
    show("speedup_gmm_vs_uniform", &cmp.speedup_gmm_vs_uniform);
    show("speedup_gmm_vs_table", &cmp.speedup_gmm_vs_table);
    println!(
        "model_rel_mse (mixture's image against the table's): {:.4}; figure {}",
        cmp.model_rel_mse,
        r.figure.display()
    );
    Ok(())
}
