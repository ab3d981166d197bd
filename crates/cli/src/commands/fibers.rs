//! `filum fibers`: the built-in fiber presets, one as TOML, or a check of a custom description.

use super::print_json;
use filum_core::Result;
use filum_simulate::fiber;

/// Arguments of `filum fibers`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A preset name or a description file: show (and check) that one.
    pub name: Option<String>,
    /// Print the description as TOML (a preset's file, with its comments and sources), a
    /// starting point for a custom fiber.
    #[arg(long)]
    pub toml: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

fn summary(f: &fiber::Fiber) -> Result<serde_json::Value> {
    let (cs, o) = f.build(0.0)?;
    Ok(serde_json::json!({
        "name": f.name,
        "description": f.description,
        "shape": f.cross_section.shape,
        "reference_diameter_um": cs.reference_diameter(),
        "area_um2": cs.area(),
        "lumens": f.lumen.len(),
        "eta": o.eta,
        "roughness": o.alpha,
        "cuticle_tilt_deg": f.optics.cuticle_tilt_deg,
        "sigma_a": o.sigma_a,
        "dye": f.dye,
        "medium": f.medium,
        "references": f.references,
        "fiber": f,
    }))
}

/// Runs `filum fibers`.
pub fn run(a: Args) -> Result<()> {
    match &a.name {
        Some(name) => {
            let f = fiber::load(name)?;
            if a.toml {
                match fiber::preset_source(name) {
                    Ok(src) => print!("{src}"),
                    Err(_) => print!("{}", f.to_toml()),
                }
            } else if a.json {
                print_json(&summary(&f)?);
            } else {
                let s = summary(&f)?;
                println!("{}: {}", f.name, f.description);
                println!(
                    "  {:?} section, reference diameter {:.2} um, {} lumen(s); eta {}, GGX alpha {}, \
                     cuticle tilt {} deg",
                    f.cross_section.shape,
                    s["reference_diameter_um"].as_f64().unwrap_or(0.0),
                    f.lumen.len(),
                    f.optics.eta.map_or_else(
                        || format!("{:?} (birefringent)", f.optics.birefringence.unwrap_or_default()),
                        |e| e.to_string()
                    ),
                    f.optics.roughness,
                    f.optics.cuticle_tilt_deg
                );
                for r in &f.references {
                    println!("  source: {r}");
                }
            }
        }
        None => {
            let all = fiber::presets();
            if a.json {
                let list = all.iter().map(summary).collect::<Result<Vec<_>>>()?;
                print_json(&serde_json::json!({ "fibers": list }));
            } else {
                for f in &all {
                    println!("{:22} {}", f.name, f.description);
                }
                println!(
                    "\n`filum fibers NAME --toml > my.toml` starts a custom fiber; \
                     `filum simulate --fiber my.toml ...` uses it."
                );
            }
        }
    }
    Ok(())
}
