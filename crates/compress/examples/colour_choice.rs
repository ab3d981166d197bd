//! Measures the colour representation: shared lobes with per-channel weights (filum's) against
//! one mixture scaled by a per-channel albedo, on a dyed fiber (the R lobe is white, TT and TRT
//! carry the dye).
//!
//! Run: `cargo run --release -p filum-compress --example colour_choice`

use filum_compress::model::GmmModel;
use filum_compress::{fit_table, FitOptions};
use filum_core::compare;
use filum_simulate::{ChiangFiber, ChiangParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let fiber = ChiangFiber::new(ChiangParams {
        beta_m: 0.25,
        beta_n: 0.35,
        alpha_deg: 2.0,
        sigma_a: [0.1, 0.6, 1.5],
        ..Default::default()
    })?;
    let table = fiber.table(6.0)?;
    for k in [4, 8, 16] {
        let (model, _) = fit_table(&table, &FitOptions::with_components(k), &|_| {})?;
        let per_channel = compare::compare(&table, &model, 10.0);
        // The same lobes, each channel a scaled copy of the mean: a[k][c] = pdf weight * albedo_c.
        let mut comps = model.components().to_vec();
        for node in comps.chunks_mut(k) {
            let albedo: [f32; 3] = [0, 1, 2].map(|c| node.iter().map(|x| x.a[c]).sum::<f32>());
            let mean: f32 = albedo.iter().sum::<f32>() / 3.0;
            for x in node.iter_mut() {
                let w = (x.a[0] + x.a[1] + x.a[2]) / 3.0 / mean.max(1e-30);
                x.a = [w * albedo[0], w * albedo[1], w * albedo[2]];
            }
        }
        let scaled = GmmModel::new(model.meta().clone(), comps)?;
        let single = compare::compare(&table, &scaled, 10.0);
        println!(
            "K {k}: per-channel weights nrmse {:.4}; one mixture x albedo nrmse {:.4}",
            per_channel.nrmse, single.nrmse
        );
    }
    Ok(())
}
