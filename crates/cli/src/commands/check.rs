//! `filum check`: physical checks of any table (see `filum_core::check`).

use super::print_json;
use filum_core::{check, file, Result};
use std::path::PathBuf;

/// Arguments of `filum check`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A table file.
    pub file: PathBuf,
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The check report of one file as JSON (structure is checked; bad values are counted).
pub fn report(path: &std::path::Path) -> Result<serde_json::Value> {
    let t = file::open_table(path)?;
    let mut v = serde_json::to_value(check::check(&t)).expect("report serialises");
    v["file"] = serde_json::json!(path);
    Ok(v)
}

/// Runs `filum check`.
pub fn run(a: Args) -> Result<()> {
    let v = report(&a.file)?;
    if a.json {
        print_json(&v);
        return Ok(());
    }
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    println!("{}:", a.file.display());
    println!(
        "  albedo min {:.4} max {:.4} mean {:.4}",
        v["albedo"]["min"].as_f64().unwrap_or(f64::NAN),
        v["albedo"]["max"].as_f64().unwrap_or(f64::NAN),
        v["albedo"]["mean"].as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "  reciprocity_nrmse {:.4}   mirror_nrmse {:.4}",
        f("reciprocity_nrmse"),
        f("mirror_nrmse")
    );
    println!(
        "  negative_cells {}   nan_cells {}",
        v["negative_cells"], v["nan_cells"]
    );
    println!("  theta   albedo(theta_i)  furnace(theta_o)");
    let rows = v["theta_deg"].as_array().cloned().unwrap_or_default();
    for (i, t) in rows.iter().enumerate() {
        println!(
            "  {:5.1}   {:14.4}  {:16.4}",
            t.as_f64().unwrap_or(f64::NAN),
            v["albedo_by_theta_i"][i].as_f64().unwrap_or(f64::NAN),
            v["furnace_by_theta_o"][i].as_f64().unwrap_or(f64::NAN)
        );
    }
    Ok(())
}
