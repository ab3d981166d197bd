//! The virtual goniometer as a library: a preset fiber at two depths of shade, simulated in
//! two halves (as two array-job shards would be) and joined, then checked.
//!
//! Run: `cargo run --release -p filum-simulate --example simulate_preset`

use filum_core::{check, Grid, Source};
use filum_simulate::fiber;
use filum_simulate::goniometer::{assemble, simulate_cells, Setup};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cotton = fiber::preset("cotton")?;
    let grid = Grid::from_res_deg(10.0)?;
    for dos in [0.0, 2.0] {
        // The description, with the dye dosed: sigma_a = sigma_a_fiber + DoS * epsilon.
        let (cs, optics) = cotton.build(dos)?;
        let setup = Setup {
            record: filum_simulate::goniometer::Record::Rgb,
            estimator: filum_simulate::goniometer::Estimator::Bin,
            ..Setup::plain(&cs, &optics, grid, 4000, 1)
        };
        let source = Source {
            kind: "simulated".into(),
            model: cotton.name.clone(),
            params: serde_json::json!({ "fiber": cotton, "dos": dos }),
        };
        let mut meta = setup.table_meta(source);
        meta.depth_of_shade = Some(dos);
        // Two ranges of incoming cells, in any order: the joined table is the whole run's.
        let half = grid.cells() / 2;
        let parts = vec![
            simulate_cells(&setup, half..grid.cells(), &|_| {}, None)?,
            simulate_cells(&setup, 0..half, &|_| {}, None)?,
        ];
        let (table, report) = assemble(meta, parts)?;
        let c = check::check(&table);
        println!(
            "cotton, DoS {dos}: {} paths at {:.2} M/s; albedo mean {:.4} (min {:.4}), \
             microfacet_loss {:.1e}, split_half_nrmse {:.4}, reciprocity {:.4}, mirror {:.4}",
            report.paths,
            report.paths_per_s / 1e6,
            c.albedo.mean,
            c.albedo.min,
            report.microfacet_loss,
            report.split_half_nrmse,
            c.reciprocity_nrmse,
            c.mirror_nrmse
        );
    }
    Ok(())
}
