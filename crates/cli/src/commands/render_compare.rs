//! `filum render compare`: the paper's Figure 1, equal-quality renders of one scene with
//! uniform sampling, the table's importance sampling and the mixture's, timed side by side.

use super::check_output;
use filum_core::{Error, Result, SamplerKind};
use filum_render::compare::{compare, CompareOptions, Comparison};
use filum_render::film::{srgb, Film};
use filum_render::{BuildOptions, Scene, SceneFile};
use filum_report::plot::{image_comparison, ImagePanel};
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
    /// No progress messages.
    #[arg(long)]
    pub quiet: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

fn tone(f: &Film) -> Vec<[u8; 3]> {
    f.mean()
        .iter()
        .map(|p| [p.x, p.y, p.z].map(|v| (srgb(v) * 255.0 + 0.5) as u8))
        .collect()
}

fn error_map(f: &Film, r: &Film) -> Vec<f64> {
    filum_render::film::rel_mse_per_pixel(&f.mean(), &r.mean())
}

fn kb(b: usize) -> String {
    if b >= 1 << 20 {
        format!("{:.1} MB", b as f64 / (1u64 << 20) as f64)
    } else {
        format!("{:.1} KB", b as f64 / 1024.0)
    }
}

/// The `--json` report of `filum render compare`.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// The comparison's figures.
    #[serde(flatten)]
    pub comparison: filum_render::compare::Comparison,
    /// The paper's Figure 1, as PNG.
    pub figure: std::path::PathBuf,
    /// Peak resident memory of the process, bytes (where the system says).
    pub peak_memory_bytes: Option<u64>,
}

/// Runs `filum render compare`.
pub fn run(a: Args) -> Result<()> {
    if a.output.exists() && !a.output.is_dir() {
        return Err(Error::input(format!(
            "-o {}: exists and is not a folder",
            a.output.display()
        )));
    }
    let size = a
        .size
        .as_deref()
        .map(super::render::parse_size)
        .transpose()?;
    let opts = CompareOptions {
        target_rel_mse: a.target_rel_mse,
        max_seconds: a.max_seconds,
        reference_seconds: a.reference_seconds,
        mis: a.mis == super::render::Switch::On,
        seed: a.seed,
    };
    for (name, v) in [
        ("--target-rel-mse", a.target_rel_mse),
        ("--max-seconds", a.max_seconds),
        ("--reference-seconds", a.reference_seconds),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::input(format!("{name} {v}: must be > 0")));
        }
    }
    let (file, src) = SceneFile::load(&a.scene)?;
    let build = |p: &PathBuf| {
        Scene::build(
            &file,
            &src,
            &BuildOptions {
                bcsdf: Some(p.clone()),
                sampler: SamplerKind::Cdf,
                size,
            },
        )
    };
    let (table, model) = (build(&a.table)?, build(&a.model)?);
    if table.materials[0].bcsdf.kind() != "table" {
        return Err(Error::input(format!(
            "--table {}: is a {} BCSDF, not a table",
            a.table.display(),
            table.materials[0].bcsdf.kind()
        )));
    }
    if model.materials[0].bcsdf.kind() != "gmm" {
        return Err(Error::input(format!(
            "--model {}: is a {} BCSDF, not a mixture model",
            a.model.display(),
            model.materials[0].bcsdf.kind()
        )));
    }
    std::fs::create_dir_all(&a.output).map_err(|e| Error::io(&a.output, e))?;
    let figure = a.output.join("figure1.png");
    check_output(&figure)?;
    let (tb, mb) = (
        super::file_bytes(&a.table)? as usize,
        super::file_bytes(&a.model)? as usize,
    );
    let quiet = a.quiet || a.json;
    let (cmp, images) = compare(
        &table,
        &model,
        tb,
        mb,
        &opts,
        filum_core::interrupt::flag(),
        &|what| {
            if !quiet {
                eprintln!("filum: rendering {what}");
            }
        },
    )?;
    if filum_core::interrupt::requested() {
        return Err(Error::Interrupted(
            "comparison stopped; nothing written".into(),
        ));
    }
    write_outputs(&a, &cmp, &images)?;
    if a.json {
        super::print_report(&Report {
            comparison: cmp,
            figure,
            peak_memory_bytes: filum_render::render::peak_memory_bytes(),
        });
    } else {
        for s in &cmp.strategies {
            println!(
                "{:>8}: {}{:.1} s, {} spp, relMSE {:.4}, {}",
                s.name,
                if s.reached { "" } else { ">= " },
                s.seconds,
                s.spp,
                s.rel_mse,
                kb(s.bcsdf_bytes)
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
            figure.display()
        );
    }
    Ok(())
}

fn write_outputs(
    a: &Args,
    cmp: &Comparison,
    images: &filum_render::compare::CompareImages,
) -> Result<()> {
    let refs = [&images.reference, &images.model_reference];
    let (w, h) = (images.reference.width, images.reference.height);
    let mut panels = vec![ImagePanel {
        title: "reference (table)".into(),
        caption: vec![
            format!(
                "{:.0} s, {} spp",
                cmp.references[0].seconds, cmp.references[0].spp
            ),
            format!("own relMSE {:.1e}", cmp.references[0].reference_rel_mse),
        ],
        size: (w, h),
        rgb: tone(&images.reference),
        error: None,
    }];
    for ((s, f), &r) in cmp
        .strategies
        .iter()
        .zip(&images.strategies)
        .zip(&images.reference_of)
    {
        panels.push(ImagePanel {
            title: s.name.clone(),
            caption: vec![
                format!(
                    "{}{:.1} s, {} spp",
                    if s.reached { "" } else { ">= " },
                    s.seconds,
                    s.spp
                ),
                format!("relMSE {:.4}", s.rel_mse),
                format!("BCSDF {}", kb(s.bcsdf_bytes)),
            ],
            size: (w, h),
            rgb: tone(f),
            error: Some(error_map(f, refs[r])),
        });
        f.write_exr(&a.output.join(format!("{}.exr", s.name)))?;
    }
    images
        .reference
        .write_exr(&a.output.join("reference_table.exr"))?;
    images
        .model_reference
        .write_exr(&a.output.join("reference_gmm.exr"))?;
    let fmt = |s: &Option<filum_render::compare::Speedup>| match s {
        Some(x) => format!("{}{:.1}x", if x.lower_bound { ">=" } else { "" }, x.value),
        None => "n/a".into(),
    };
    let title = format!(
        "equal quality (relMSE {}): gmm vs uniform {}, gmm vs table {}",
        cmp.target_rel_mse,
        fmt(&cmp.speedup_gmm_vs_uniform),
        fmt(&cmp.speedup_gmm_vs_table)
    );
    image_comparison(&a.output.join("figure1.png"), &title, &panels)
}
