//! `filum fibers`: the built-in fiber presets, one as TOML, or a check of a custom description.

use super::print_report;
use filum_core::Result;
use filum_simulate::fiber::{self, Fiber, FiberList};

/// Arguments of `filum fibers`.
pub type Args = super::Show;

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
                print_report(&f.summary()?);
            } else {
                let s = f.summary()?;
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
                let fibers = all.iter().map(Fiber::summary).collect::<Result<Vec<_>>>()?;
                print_report(&FiberList { fibers });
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
