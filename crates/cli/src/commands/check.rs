//! `filum check`: physical checks of any table (see `filum_core::check`).

use filum_core::{check, Result};

/// Arguments of `filum check`.
pub type Args = super::OneFile;

/// Runs `filum check`.
pub fn run(a: Args) -> Result<()> {
    super::emit(&check::check_file(&a.file)?, a.print.json, summary)
}

fn summary(r: &check::FileCheck) {
    let c = &r.check;
    println!("{}:", r.file.display());
    println!(
        "  albedo min {:.4} max {:.4} mean {:.4}",
        c.albedo.min, c.albedo.max, c.albedo.mean
    );
    println!(
        "  reciprocity_nrmse {:.4}   mirror_nrmse {:.4}",
        c.reciprocity_nrmse, c.mirror_nrmse
    );
    if c.reciprocal_estimates {
        println!(
            "  (simulated with reciprocal estimates: reciprocity_nrmse is lowered by \
             construction; `filum simulate --reciprocity off` makes a table to check it on)"
        );
    }
    println!(
        "  negative_cells {}   nan_cells {}",
        c.negative_cells, c.nan_cells
    );
    println!("  theta   albedo(theta_i)  furnace(theta_o)");
    for (i, t) in c.theta_deg.iter().enumerate() {
        println!(
            "  {t:5.1}   {:14.4}  {:16.4}",
            c.albedo_by_theta_i[i], c.furnace_by_theta_o[i]
        );
    }
}
