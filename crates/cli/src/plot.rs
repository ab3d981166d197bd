//! Pictures: a false-colour heat map of one outgoing slice with its colour bar (plotters).

use filum_core::{file, Result};
use plotters::prelude::*;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
use std::path::Path;

fn draw_err(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(format!("drawing failed: {e}"))
}

/// Draws `values` (row-major `n_theta x n_phi`, theta_o down, phi_o across) into a PNG at
/// `path` (atomically: a temporary `.png` beside it, then a rename). Returns the colour range.
pub fn heatmap(
    path: &Path,
    values: &[f64],
    n_theta: usize,
    n_phi: usize,
    title: &str,
    log: bool,
) -> Result<[f64; 2]> {
    let max = values.iter().cloned().fold(0.0, f64::max);
    let map = |v: f64| {
        if log {
            v.max(max * 1e-4).max(f64::MIN_POSITIVE).log10()
        } else {
            v
        }
    };
    let (lo, hi) = if log {
        let hi = map(max);
        (hi - 4.0, hi)
    } else {
        (0.0, if max > 0.0 { max } else { 1.0 })
    };
    file::atomic_write_with(path, ".png", |_, tmp| {
        draw(tmp, values, n_theta, n_phi, title, log, lo, hi, &map)
    })?;
    Ok([lo, hi])
}

#[allow(clippy::too_many_arguments)]
fn draw(
    tmp: &Path,
    values: &[f64],
    n_theta: usize,
    n_phi: usize,
    title: &str,
    log: bool,
    lo: f64,
    hi: f64,
    map: &dyn Fn(f64) -> f64,
) -> std::io::Result<()> {
    {
        let (w, h) = (1000u32, 560u32);
        let root = BitMapBackend::new(tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (left, right) = root.split_horizontally(w - 130);
        let mut chart = ChartBuilder::on(&left)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0f64..360f64, 180f64..0f64)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("phi_o (degrees)")
            .y_desc("theta_o (degrees)")
            .x_labels(9)
            .y_labels(7)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(draw_err)?;
        let (dt, dp) = (180.0 / n_theta as f64, 360.0 / n_phi as f64);
        let span = (hi - lo).max(1e-30);
        chart
            .draw_series((0..n_theta).flat_map(|i| {
                (0..n_phi).map(move |j| {
                    let t = ((map(values[i * n_phi + j]) - lo) / span).clamp(0.0, 1.0);
                    let c: RGBColor = ViridisRGB.get_color(t as f32);
                    Rectangle::new(
                        [
                            (j as f64 * dp, i as f64 * dt),
                            ((j + 1) as f64 * dp, (i + 1) as f64 * dt),
                        ],
                        c.filled(),
                    )
                })
            }))
            .map_err(draw_err)?;
        let mut bar = ChartBuilder::on(&right)
            .margin_top(42)
            .margin_bottom(52)
            .margin_right(10)
            .y_label_area_size(75)
            .build_cartesian_2d(0f64..1f64, lo..hi)
            .map_err(draw_err)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(8)
            .label_style(("sans-serif", 15))
            .y_label_formatter(&|v| {
                if log {
                    format!("1e{v:.1}")
                } else {
                    format!("{v:.3}")
                }
            })
            .draw()
            .map_err(draw_err)?;
        let steps = 200;
        bar.draw_series((0..steps).map(|k| {
            let a = lo + span * k as f64 / steps as f64;
            let b = lo + span * (k + 1) as f64 / steps as f64;
            let c: RGBColor = ViridisRGB.get_color((k as f32 + 0.5) / steps as f32);
            Rectangle::new([(0.0, a), (1.0, b)], c.filled())
        }))
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(())
}

/// One named curve of a line plot.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
}

/// A line plot of several curves with a logarithmic y axis and dashed horizontal reference
/// lines, written atomically as a PNG.
pub fn log_curves(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    hlines: &[f64],
) -> Result<()> {
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let ys = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| *y > 0.0);
    let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (y0, y1) = if y0.is_finite() {
        (
            (y0 * 0.5).min(hlines.iter().cloned().fold(1.0, f64::min) * 0.5),
            y1 * 2.0,
        )
    } else {
        (1e-3, 1.0)
    };
    file::atomic_write_with(path, ".png", |_, tmp| {
        let root = BitMapBackend::new(tmp, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1.max(x0 + 1.0), (y0..y1).log_scale())
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 15))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(draw_err)?;
        for &h in hlines {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, h), (x1, h)],
                    6,
                    4,
                    BLACK.mix(0.5).stroke_width(1),
                ))
                .map_err(draw_err)?
                .label(format!("nrmse {h}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        }
        for (k, s) in series.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied().filter(|p| p.1 > 0.0),
                    color.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)
    })
}
