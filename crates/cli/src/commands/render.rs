//! `filum render`: a scene (built-in or TOML) path-traced with a table, a mixture model or the
//! analytic fiber, into a linear OpenEXR or a tone-mapped PNG (and the other one beside it).

use crate::progress;
use filum_core::{Error, Result};
use filum_render::job::{self, RenderJob};
use std::path::PathBuf;

/// Direction sampling at each scattering event.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampler {
    /// Uniform directions on the sphere, the BCSDF only evaluated (the paper's baseline).
    Uniform,
    /// The table's own importance sampling (needs a table).
    Table,
    /// The Gaussian-mixture model's sampling (needs a model).
    Gmm,
    /// Whatever representation is loaded samples itself (the analytic fiber too).
    Bcsdf,
}

/// On or off.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    /// On.
    On,
    /// Off.
    Off,
}

/// `filum render`, or one of its subcommands.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Cmd {
    /// A subcommand instead of a render.
    #[command(subcommand)]
    pub sub: Option<Sub>,
    /// The render's arguments.
    #[command(flatten)]
    pub args: Option<Args>,
}

/// Subcommands of `filum render`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Equal-quality comparison of uniform, table and mixture sampling (the paper's Figure 1).
    Compare(super::render_compare::Args),
}

/// Runs `filum render` or its subcommand.
pub fn run_cmd(c: Cmd) -> Result<()> {
    match c.sub {
        Some(Sub::Compare(a)) => super::render_compare::run(a),
        None => match c.args {
            Some(a) => run(a),
            None => Err(Error::input(
                "filum render: give --scene and -o (see --help)",
            )),
        },
    }
}

/// Arguments of `filum render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A built-in scene name (`filum scenes` lists them) or a scene file (TOML).
    #[arg(long)]
    pub scene: String,
    /// A table, mixture model or analytic-fiber file shading every yarn (instead of the
    /// scene's materials).
    #[arg(long)]
    pub bcsdf: Option<PathBuf>,
    /// How each bounce picks its next direction.
    #[arg(long, value_enum, default_value = "bcsdf")]
    pub sampler: Sampler,
    /// Light sampling combined with the direction sampling by MIS (off: direction sampling
    /// alone).
    #[arg(long, value_enum, default_value = "on")]
    pub mis: Switch,
    /// Samples per pixel.
    #[arg(long, required_unless_present = "seconds")]
    pub spp: Option<u32>,
    /// Time budget in seconds (with --spp: whichever comes first).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Most scattering events on a path.
    #[arg(long, default_value_t = 32)]
    pub max_depth: u32,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image size WIDTHxHEIGHT (default: the scene's).
    #[arg(long)]
    pub size: Option<String>,
    /// Exposure multiplier for the PNG.
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f64,
    /// Output image: NAME.exr (linear; a tone-mapped NAME.png is written beside it) or
    /// NAME.png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print one JSON object with every figure on stdout (progress still goes to stderr).
    #[arg(long)]
    pub json: bool,
    // Not flattened from `Print`: clap tells a present `Option<Args>` from an absent one only
    // by its own arguments.
    /// No progress on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Parses WIDTHxHEIGHT.
pub fn parse_size(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::input(format!("--size {s}: expected WIDTHxHEIGHT, e.g. 640x480"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (usize, usize) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    job::check_size((w, h)).map_err(|e| super::flag_error(e, &["render"]))?;
    Ok((w, h))
}

/// Runs `filum render`.
pub fn run(a: Args) -> Result<()> {
    let job = RenderJob {
        scene: a.scene.clone(),
        bcsdf: a.bcsdf.clone(),
        size: a.size.as_deref().map(parse_size).transpose()?,
        spp: a.spp,
        seconds: a.seconds,
        seed: a.seed,
        max_depth: a.max_depth,
        mis: a.mis == Switch::On,
        sampler: match a.sampler {
            Sampler::Uniform => job::Sampler::Uniform,
            Sampler::Table => job::Sampler::Table,
            Sampler::Gmm => job::Sampler::Gmm,
            Sampler::Bcsdf => job::Sampler::Bcsdf,
        },
        exposure: a.exposure,
        output: a.output.clone(),
    };
    job.check().map_err(|e| super::flag_error(e, &["render"]))?;
    let quiet = a.quiet;
    let pb = match a.spp {
        Some(n) if a.seconds.is_none() => progress::bar(n as u64, "spp", quiet),
        _ => progress::bar(a.seconds.unwrap_or(0.0).ceil() as u64, "seconds", quiet),
    };
    let t0 = std::time::Instant::now();
    let timed = a.seconds.is_some() && a.spp.is_none();
    // Ctrl-C or SIGTERM ends the render after the pass in progress; its image is kept.
    filum_core::interrupt::keep_writes_after_interrupt();
    let out = job
        .run(
            &|done| {
                pb.set_position(if timed {
                    t0.elapsed().as_secs()
                } else {
                    done as u64
                })
            },
            filum_core::interrupt::flag(),
        )
        .map_err(|e| super::flag_error(e, &["render"]))?;
    pb.finish_and_clear();
    if a.json {
        super::print_report(&out);
    } else {
        println!(
            "wrote {} ({}x{}, {} spp, {:.1} s, {:.2} Mrays/s, {} segments, BVH {:.2} s){}",
            out.outputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" and "),
            out.width,
            out.height,
            out.render.spp,
            out.render.seconds,
            out.render.mrays_per_s,
            out.scene.segments,
            out.scene.bvh_build_seconds,
            if out.render.interrupted {
                " - interrupted"
            } else {
                ""
            }
        );
    }
    if out.render.interrupted {
        return Err(Error::Interrupted(format!(
            "the image of the {} completed samples per pixel was written",
            out.render.spp
        )));
    }
    Ok(())
}
