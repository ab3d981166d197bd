//! What the pictures show: a table's outgoing slice, a table against an approximation, the SH
//! error curves of tables, the depth-of-shade study. Each takes the library's own values (a
//! [`Table`], a [`Bcsdf`], an [`ShAnalysis`], a [`Study`]) and writes one PNG atomically.

use crate::plot;
use filum_analyse::ShAnalysis;
use filum_core::{Bcsdf, Dir, Error, Result, Table};
use filum_recolour::study::Study;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a slice picture shows (the `--json` report of `filum slice`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SliceFigure {
    /// The picture.
    pub output: PathBuf,
    /// The incoming cell `[t_i, p_i]`.
    pub cell: [usize; 2],
    /// What each pixel is: the channel's name, or "mean of the channels".
    pub channel: String,
    /// Largest value shown, 1/sr.
    pub max: f64,
    /// The table's channels.
    pub channel_names: Vec<String>,
    /// Largest stored value of each channel in the slice, 1/sr.
    pub max_per_channel: Vec<f64>,
    /// The colour bar's range `[low, high]` (log10 with `log`).
    pub colour_range: [f64; 2],
}

/// Draws the outgoing slice of `table` for incoming direction `wi` into `output`: channel
/// `channel` (an index) or the mean of the channels, linear or `log` (four decades below the
/// maximum). `name` titles the picture and names the table in errors.
pub fn slice(
    table: &Table,
    wi: Dir,
    channel: Option<usize>,
    log: bool,
    name: &Path,
    output: &Path,
) -> Result<SliceFigure> {
    let g = table.grid();
    let (ti, pi) = g.cell_of(wi);
    let s = table.slice(ti, pi);
    let c = table.channels();
    if let Some(k) = channel {
        if k >= c {
            return Err(Error::input(format!(
                "channel = {k}: the table has {c} channel(s)"
            )));
        }
    }
    let values: Vec<f64> = s
        .chunks_exact(c)
        .map(|cell| match channel {
            Some(k) => cell[k] as f64,
            None => cell.iter().map(|&v| v as f64).sum::<f64>() / c as f64,
        })
        .collect();
    if let Some(bad) = values.iter().position(|v| !v.is_finite() || *v < 0.0) {
        return Err(Error::bad_file(
            name,
            format!(
                "slice ({ti}, {pi}) holds an invalid value {} at outgoing cell {bad}",
                values[bad]
            ),
        ));
    }
    let (ta, tb) = g.theta_bounds(ti);
    let (pa, pb) = g.phi_bounds(pi);
    let title = format!(
        "{}: theta_i {:.0}-{:.0}, phi_i {:.0}-{:.0} deg ({})",
        file_name(name),
        ta.to_degrees(),
        tb.to_degrees(),
        pa.to_degrees(),
        pb.to_degrees(),
        if log { "log10 f, 1/sr" } else { "f, 1/sr" }
    );
    let range = plot::heatmap(output, &values, g.n_theta, g.n_phi, &title, log)?;
    let max_per_channel = (0..c)
        .map(|k| {
            s.iter()
                .skip(k)
                .step_by(c)
                .map(|&v| v as f64)
                .fold(0.0, f64::max)
        })
        .collect();
    let names = &table.meta().channel_names;
    Ok(SliceFigure {
        output: output.to_path_buf(),
        cell: [ti, pi],
        channel: channel.map_or_else(
            || "mean of the channels".to_string(),
            |k| names.get(k).cloned().unwrap_or_else(|| k.to_string()),
        ),
        max: values.iter().cloned().fold(0.0, f64::max),
        channel_names: names.clone(),
        max_per_channel,
        colour_range: range,
    })
}

/// The reference table's outgoing slice for `wi`, the approximation evaluated at the cell
/// centres, and their absolute difference, side by side on the reference's scale.
pub fn table_vs_approx(
    reference: &Table,
    approx: &dyn Bcsdf,
    wi: Dir,
    path: &Path,
    title: &str,
) -> Result<()> {
    let g = reference.grid();
    let (ti, pi) = g.cell_of(wi);
    let centre = g.cell_center(ti, pi);
    let c = reference.channels();
    let r: Vec<f64> = reference
        .slice(ti, pi)
        .chunks_exact(c)
        .map(|cell| cell.iter().map(|&v| v as f64).sum::<f64>() / c as f64)
        .collect();
    let m: Vec<f64> = (0..g.cells())
        .map(|k| {
            approx
                .eval(centre, g.cell_center(k / g.n_phi, k % g.n_phi))
                .mean() as f64
        })
        .collect();
    let err: Vec<f64> = r.iter().zip(&m).map(|(x, y)| (x - y).abs()).collect();
    plot::panels(
        path,
        title,
        &[
            ("reference", &r),
            ("approximation", &m),
            ("absolute error", &err),
        ],
        g.n_theta,
        g.n_phi,
        false,
    )
}

/// SH truncation error against levels, one curve per `(name, analysis)`, with the 0.1 and 0.05
/// thresholds marked.
pub fn sh_levels(curves: &[(String, &ShAnalysis)], path: &Path) -> Result<()> {
    let series: Vec<plot::Series> = curves
        .iter()
        .map(|(name, a)| plot::Series {
            name: name.clone(),
            points: a
                .levels
                .iter()
                .zip(&a.nrmse)
                .map(|(&l, &e)| (l as f64, e))
                .collect(),
        })
        .collect();
    plot::log_curves(
        path,
        "SH truncation error of fiber tables",
        "SH levels L (L^2 coefficients)",
        "nrmse",
        &series,
        &[0.1, 0.05],
        false,
    )
}

/// The depth-of-shade study's two panels (the paper's Figure 3) into `dir`: nrmse at every DoS
/// for each middle anchor (with the reference's noise and the recolourable record's error as
/// yardsticks), and the mean over the non-anchor DoS by middle anchor in each space.
pub fn dos_study(dir: &Path, fiber: &str, s: &Study) -> Result<Vec<PathBuf>> {
    let first = &s.spaces[0];
    let along = |errs: &[f64]| s.dos.iter().copied().zip(errs.iter().copied()).collect();
    let mut curves: Vec<plot::Series> = first
        .nrmse
        .iter()
        .map(|(k, errs)| plot::Series {
            name: format!("middle anchor {:.3}", k.parse::<f64>().unwrap_or(f64::NAN)),
            points: along(errs),
        })
        .collect();
    curves.sort_by(|a, b| a.name.cmp(&b.name));
    // The yardsticks first, so that they take the palette's two strongest colours.
    let mut lead = vec![plot::Series {
        name: "noise of the reference tables".into(),
        points: along(&s.noise_nrmse),
    }];
    if let Some(r) = &s.recolourable {
        lead.push(plot::Series {
            name: "recoloured (one simulation)".into(),
            points: along(&r.nrmse),
        });
    }
    lead.append(&mut curves);
    let left = dir.join("dos_study_nrmse.png");
    plot::log_curves(
        &left,
        &format!("{fiber}: three-anchor interpolation (linear in DoS), nrmse at each DoS"),
        "depth of shade (% owf)",
        "nrmse against the brute-force table",
        &lead,
        &[],
        true,
    )?;
    let mut means: Vec<plot::Series> = s
        .spaces
        .iter()
        .map(|sp| plot::Series {
            name: format!("interpolation in {}", sp.space.name()),
            points: sp.mean_nrmse_by_middle_anchor.clone(),
        })
        .collect();
    if let Some(r) = &s.recolourable {
        means.push(plot::Series {
            name: format!(
                "recoloured, {} floats/cell (mean at non-anchor DoS)",
                r.floats_per_cell
            ),
            points: first
                .mean_nrmse_by_middle_anchor
                .iter()
                .map(|(x, _)| (*x, r.mean_nrmse_non_anchor))
                .collect(),
        });
    }
    let right = dir.join("dos_study_mean.png");
    plot::log_curves(
        &right,
        &format!("{fiber}: mean nrmse over the non-anchor DoS, by middle anchor"),
        "middle anchor DoS (% owf)",
        "mean nrmse",
        &means,
        &[],
        true,
    )?;
    Ok(vec![left, right])
}

/// A named curve of (x, y) points.
pub type Curve = plot::Series;

/// The rate-distortion curves of Gaussian-mixture fits: nrmse against model bytes, log-log,
/// with the 0.1 threshold marked.
pub fn rate_distortion(path: &Path, curves: &[Curve]) -> Result<()> {
    plot::log_curves(
        path,
        "Rate-distortion of Gaussian-mixture fits",
        "model bytes",
        "nrmse",
        curves,
        &[0.1],
        true,
    )
}

/// The last component of a path, for titles and legends.
pub fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// A byte count as the figures print it, in decimal units (`89.0 KB`, `4.8 MB`, `3.15 GB`).
pub fn size_label(b: usize) -> String {
    let b = b as f64;
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} KB", b / 1e3)
    }
}

/// The paper's Figure 1 at `path`: the table's reference, then every strategy at equal
/// quality with its relMSE map against its reference, time, samples and BCSDF size under each.
pub fn figure1(
    path: &Path,
    cmp: &filum_render::compare::Comparison,
    images: &filum_render::compare::CompareImages,
) -> Result<()> {
    use filum_render::film::{rel_mse_per_pixel, srgb, Film};
    let tone = |f: &Film| -> Vec<[u8; 3]> {
        f.mean()
            .iter()
            .map(|p| [p.x, p.y, p.z].map(|v| (srgb(v) * 255.0 + 0.5) as u8))
            .collect()
    };
    let refs = [&images.reference, &images.model_reference];
    let (w, h) = (images.reference.width, images.reference.height);
    let mut panels = vec![plot::ImagePanel {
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
        panels.push(plot::ImagePanel {
            title: s.name.clone(),
            caption: vec![
                format!(
                    "{}{:.1} s, {} spp",
                    if s.reached { "" } else { ">= " },
                    s.seconds,
                    s.spp
                ),
                format!("relMSE {:.4}", s.rel_mse),
                format!("BCSDF {}", size_label(s.bcsdf_bytes)),
            ],
            size: (w, h),
            rgb: tone(f),
            error: Some(rel_mse_per_pixel(&f.mean(), &refs[r].mean())),
        });
    }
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
    plot::image_comparison(path, &title, &panels)
}

#[cfg(test)]
mod tests {
    #[test]
    fn sizes_are_labelled_in_decimal_units() {
        assert_eq!(super::size_label(89_037), "89.0 KB");
        assert_eq!(super::size_label(4_800_000), "4.8 MB");
        assert_eq!(super::size_label(3_149_284_597), "3.15 GB");
    }
}
