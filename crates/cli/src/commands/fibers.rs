//! `filum fibers`: the built-in fiber presets, one as TOML, or a check of a custom description.

use super::print_report;
use filum_core::Result;
use filum_simulate::fiber;
use serde::{Deserialize, Serialize};

/// Arguments of `filum fibers`.
pub type Args = super::Show;

/// A fiber's figures (the `--json` report of `filum fibers NAME`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Its name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// Its cross-section's shape.
    pub shape: fiber::ShapeKind,
    /// Reference diameter, um.
    pub reference_diameter_um: f64,
    /// Cross-section area, um^2.
    pub area_um2: f64,
    /// Lumens.
    pub lumens: usize,
    /// Index of refraction (isotropic mean).
    pub eta: f64,
    /// GGX roughness alpha.
    pub roughness: f64,
    /// Cuticle tilt, degrees.
    pub cuticle_tilt_deg: f64,
    /// Absorption of the clear fiber, 1/um.
    pub sigma_a: [f64; 3],
    /// Its dye.
    pub dye: Option<fiber::Dye>,
    /// Its scattering medium.
    pub medium: Option<fiber::MediumSpec>,
    /// Sources of its figures.
    pub references: Vec<String>,
    /// The whole description.
    pub fiber: fiber::Fiber,
}

/// The `--json` report of `filum fibers`: every preset.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct List {
    /// The presets.
    pub fibers: Vec<Summary>,
}

fn summary(f: &fiber::Fiber) -> Result<Summary> {
    let (cs, o) = f.build(0.0)?;
    Ok(Summary {
        name: f.name.clone(),
        description: f.description.clone(),
        shape: f.cross_section.shape,
        reference_diameter_um: cs.reference_diameter(),
        area_um2: cs.area(),
        lumens: f.lumen.len(),
        eta: o.eta,
        roughness: o.alpha,
        cuticle_tilt_deg: f.optics.cuticle_tilt_deg,
        sigma_a: o.sigma_a,
        dye: f.dye.clone(),
        medium: f.medium.clone(),
        references: f.references.clone(),
        fiber: f.clone(),
    })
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
            } else if a.print.json {
                print_report(&summary(&f)?);
            } else {
                let s = summary(&f)?;
                println!("{}: {}", f.name, f.description);
                println!(
                    "  {:?} section, reference diameter {:.2} um, {} lumen(s); eta {}, GGX alpha {}, \
                     cuticle tilt {} deg",
                    f.cross_section.shape,
                    s.reference_diameter_um,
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
            if a.print.json {
                let fibers = all.iter().map(summary).collect::<Result<Vec<_>>>()?;
                print_report(&List { fibers });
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
