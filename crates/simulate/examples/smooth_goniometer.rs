//! The smooth-fiber goniometer used as a library: tabulate a round and a kidney-shaped fiber,
//! print paths per second, the table's own noise and its physical checks.
//!
//! Run: `cargo run --release -p filum-simulate --example smooth_goniometer`

use filum_core::{check, Grid, Source};
use filum_simulate::cross_section::{shapes, CrossSection};
use filum_simulate::goniometer::simulate;
use filum_simulate::transport::Optics;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let grid = Grid::from_res_deg(10.0)?;
    for (name, outline, edges) in [
        ("round, 64 edges", shapes::circle(20.0, 64), 64),
        ("round, 512 edges", shapes::circle(20.0, 512), 512),
        (
            "kidney, 256 edges",
            shapes::kidney(24.0, 14.0, 0.3, 256),
            256,
        ),
    ] {
        let cs = CrossSection::new(outline, vec![])?;
        let optics = Optics::smooth(1.55, [0.0, 0.01, 0.03]);
        let source = Source {
            kind: "simulated".into(),
            model: name.into(),
            params: serde_json::json!({ "edges": edges }),
        };
        let (table, r) = simulate(&cs, &optics, grid, 4000, 1, source, &|_| {})?;
        let c = check::check(&table);
        println!(
            "{name}: {:.2} Mpaths/s ({} threads), split_half_nrmse {:.4}, energy_lost {:.1e}, albedo R {:.4}, mirror {:.4}, reciprocity {:.4}",
            r.paths_per_s / 1e6,
            rayon::current_num_threads(),
            r.split_half_nrmse,
            r.energy_lost,
            c.albedo.mean,
            c.mirror_nrmse,
            c.reciprocity_nrmse
        );
    }
    Ok(())
}
