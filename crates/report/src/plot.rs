//! Pictures (plotters): false-colour heat maps of outgoing slices with a colour bar, side-by-side
//! panels with one colour scale (the paper's Figure 2), and line plots with log axes. Every
//! picture is written atomically (a temporary `.png` beside it, then a rename).

use filum_core::{file, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
use std::path::Path;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`), compiled into the
/// binary: plotters then draws text in pure Rust (its `ab_glyph` feature) instead of asking
/// the system's fontconfig and freetype, so filum builds on a machine with only Rust.
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Registers [`FONT`] as "sans-serif" once per process, before the first picture.
fn bitmap<'a>(path: &'a Path, size: (u32, u32)) -> BitMapBackend<'a> {
    static REGISTERED: std::sync::Once = std::sync::Once::new();
    REGISTERED.call_once(|| {
        // The font is a fixed, valid TTF: failing to parse it is a build defect.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("the bundled DejaVu Sans font does not parse");
        }
    });
    BitMapBackend::new(path, size)
}

fn draw_err(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(format!("drawing failed: {e}"))
}

/// A colour scale: linear from 0, or log10 over four decades below the maximum.
#[derive(Clone, Copy)]
struct Scale {
    lo: f64,
    hi: f64,
    log: bool,
    max: f64,
}

impl Scale {
    fn new(max: f64, log: bool) -> Scale {
        let max = if max > 0.0 { max } else { 1.0 };
        if log {
            let hi = max.log10();
            Scale {
                lo: hi - 4.0,
                hi,
                log,
                max,
            }
        } else {
            Scale {
                lo: 0.0,
                hi: max,
                log,
                max,
            }
        }
    }

    fn map(&self, v: f64) -> f64 {
        if self.log {
            v.max(self.max * 1e-4).max(f64::MIN_POSITIVE).log10()
        } else {
            v
        }
    }

    fn colour(&self, v: f64) -> RGBColor {
        let t = ((self.map(v) - self.lo) / (self.hi - self.lo).max(1e-30)).clamp(0.0, 1.0);
        ViridisRGB.get_color(t as f32)
    }
}

fn panel(
    area: &Area,
    values: &[f64],
    n_theta: usize,
    n_phi: usize,
    title: &str,
    scale: Scale,
) -> std::io::Result<()> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 17))
        .margin(10)
        .x_label_area_size(38)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..360f64, 180f64..0f64)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("phi_o (degrees)")
        .y_desc("theta_o (degrees)")
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(draw_err)?;
    let (dt, dp) = (180.0 / n_theta as f64, 360.0 / n_phi as f64);
    chart
        .draw_series((0..n_theta).flat_map(|i| {
            (0..n_phi).map(move |j| {
                let c = scale.colour(values[i * n_phi + j]);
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
    Ok(())
}

fn colour_bar(area: &Area, scale: Scale) -> std::io::Result<()> {
    let mut bar = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(50)
        .margin_right(10)
        .y_label_area_size(75)
        .build_cartesian_2d(0f64..1f64, scale.lo..scale.hi)
        .map_err(draw_err)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(8)
        .label_style(("sans-serif", 14))
        .y_label_formatter(&|v| {
            if scale.log {
                format!("1e{v:.1}")
            } else {
                format!("{v:.3}")
            }
        })
        .draw()
        .map_err(draw_err)?;
    let steps = 200;
    let span = scale.hi - scale.lo;
    bar.draw_series((0..steps).map(|k| {
        let a = scale.lo + span * k as f64 / steps as f64;
        let b = scale.lo + span * (k + 1) as f64 / steps as f64;
        let c: RGBColor = ViridisRGB.get_color((k as f32 + 0.5) / steps as f32);
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    }))
    .map_err(draw_err)?;
    Ok(())
}

/// One slice (`n_theta x n_phi`, theta_o down, phi_o across) with its colour bar. Returns the
/// colour range.
pub fn heatmap(
    path: &Path,
    values: &[f64],
    n_theta: usize,
    n_phi: usize,
    title: &str,
    log: bool,
) -> Result<[f64; 2]> {
    let scale = Scale::new(values.iter().cloned().fold(0.0, f64::max), log);
    file::atomic_write_with(path, ".png", |_, tmp| {
        let root = bitmap(tmp, (1000, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (left, right) = root.split_horizontally(870);
        panel(&left, values, n_theta, n_phi, title, scale)?;
        colour_bar(&right, scale)?;
        root.present().map_err(draw_err)
    })?;
    Ok([scale.lo, scale.hi])
}

/// Several slices side by side on one colour scale (the scale of the first), with a title.
pub fn panels(
    path: &Path,
    title: &str,
    slices: &[(&str, &[f64])],
    n_theta: usize,
    n_phi: usize,
    log: bool,
) -> Result<()> {
    let max = slices
        .first()
        .map_or(1.0, |s| s.1.iter().cloned().fold(0.0, f64::max));
    let scale = Scale::new(max, log);
    let w = 560 * slices.len() as u32 + 130;
    file::atomic_write_with(path, ".png", |_, tmp| {
        let root = bitmap(tmp, (w, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(draw_err)?;
        let (left, right) = root.split_horizontally(w - 130);
        for (area, (name, v)) in left.split_evenly((1, slices.len())).iter().zip(slices) {
            panel(area, v, n_theta, n_phi, name, scale)?;
        }
        colour_bar(&right, scale)?;
        root.present().map_err(draw_err)
    })
}

/// One named curve of a line plot.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
}

/// Okabe & Ito's palette ("Color Universal Design", 2008): eight colours told apart with every
/// common colour-vision deficiency; black is kept for reference lines.
const OKABE_ITO: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(230, 159, 0),   // orange
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(240, 228, 66),  // yellow
];

/// The colour of curve `k`.
fn series_colour(k: usize) -> RGBAColor {
    OKABE_ITO[k % OKABE_ITO.len()].to_rgba()
}

/// A line plot of several curves, log y (and optionally log x), with dashed horizontal lines.
///
/// Log axes are drawn as linear axes over `log10` of the values, labelled with the values
/// themselves: plotters' own log axes leave whole decades without a tick on small ranges.
pub fn log_curves(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    hlines: &[f64],
    log_x: bool,
) -> Result<()> {
    let fx = |x: f64| if log_x { x.log10() } else { x };
    let keep = |p: &(f64, f64)| p.1 > 0.0 && (!log_x || p.0 > 0.0) && p.0.is_finite();
    let pts: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .filter(|p| keep(p))
                .map(|p| (fx(p.0), p.1.log10()))
                .collect()
        })
        .collect();
    let hl: Vec<f64> = hlines
        .iter()
        .filter(|h| **h > 0.0)
        .map(|h| h.log10())
        .collect();
    let ((x0, x1), (y0, y1)) = plot_bounds(&pts, &hl, log_x);
    let label = |log: bool| {
        move |v: &f64| {
            if log {
                value_label(10f64.powf(*v))
            } else {
                format!("{v}")
            }
        }
    };
    file::atomic_write_with(path, ".png", |_, tmp| {
        let root = bitmap(tmp, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err)?;
        let (xl, yl) = (label(log_x), label(true));
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 15))
            .x_labels(10)
            .y_labels(10)
            .x_label_formatter(&xl)
            .y_label_formatter(&yl)
            .draw()
            .map_err(draw_err)?;
        for (&h, &orig) in hl.iter().zip(hlines.iter().filter(|h| **h > 0.0)) {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, h), (x1, h)],
                    6,
                    4,
                    BLACK.mix(0.5).stroke_width(1),
                ))
                .map_err(draw_err)?
                .label(format!("nrmse {orig}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        }
        for (k, (s, p)) in series.iter().zip(&pts).enumerate() {
            let color = series_colour(k);
            chart
                .draw_series(LineSeries::new(p.clone(), color.stroke_width(2)))
                .map_err(draw_err)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            // The marker's shape changes with the series too, for readers who cannot tell
            // the colours apart and for prints in grey.
            match (k / OKABE_ITO.len() + k) % 3 {
                0 => chart
                    .draw_series(p.iter().map(|&q| Circle::new(q, 3, color.filled())))
                    .map_err(draw_err)?,
                1 => chart
                    .draw_series(p.iter().map(|&q| TriangleMarker::new(q, 4, color.filled())))
                    .map_err(draw_err)?,
                _ => chart
                    .draw_series(p.iter().map(|&q| Cross::new(q, 4, color.stroke_width(2))))
                    .map_err(draw_err)?,
            };
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)
    })
}

/// The axes' ranges of a log plot: the points' (already in axis units) padded by 5% in x, and
/// in y the points and the horizontal lines with room above for the legend.
fn plot_bounds(pts: &[Vec<(f64, f64)>], hl: &[f64], log_x: bool) -> ((f64, f64), (f64, f64)) {
    let range = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
    };
    let (x0, x1) = range(&mut pts.iter().flatten().map(|p| p.0));
    let x = if !x0.is_finite() {
        (0.0, 1.0)
    } else {
        let pad = ((x1 - x0) * 0.05).max(if log_x { 0.05 } else { 1e-9 + x0.abs() * 0.01 });
        (x0 - pad, x1 + pad)
    };
    let (y0, y1) = range(&mut pts.iter().flatten().map(|p| p.1).chain(hl.iter().copied()));
    let y = if y0.is_finite() {
        (y0 - 0.3, y1 + 0.3 + 0.45 * (y1 - y0).max(0.5))
    } else {
        (-3.0, 0.0)
    };
    (x, y)
}

/// A value for an axis label with two significant digits (`0.016`, `2.5`, `1.2e5`).
fn value_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor();
    if !(-4.0..5.0).contains(&e) {
        return format!("{v:.1e}");
    }
    let digits = (1.0 - e).max(0.0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// One column of an image comparison: a tone-mapped image (RGB8, row-major), an optional
/// per-pixel error map below it, and caption lines.
pub struct ImagePanel {
    /// Title above the image.
    pub title: String,
    /// Lines under the error map (time, samples, error, memory).
    pub caption: Vec<String>,
    /// Width and height in pixels.
    pub size: (usize, usize),
    /// RGB8 pixels.
    pub rgb: Vec<[u8; 3]>,
    /// Per-pixel relMSE (drawn on a log scale from 1e-4 to 1), if any.
    pub error: Option<Vec<f64>>,
}

/// Images side by side with their error maps and captions (the paper's Figure 1), and a
/// colour bar for the error maps.
pub fn image_comparison(path: &Path, title: &str, panels: &[ImagePanel]) -> Result<()> {
    let (w, h) = panels.first().map_or((1, 1), |p| p.size);
    let (pw, ph) = (w as u32, h as u32);
    // Wide enough for the captions even when the images are small.
    let col = (pw + 20).max(190);
    let width = (col * panels.len() as u32 + 120).max(9 * title.len() as u32 + 20);
    let height = 40 + 24 + ph + 10 + ph + 16 * 5 + 20;
    let scale = Scale {
        lo: -4.0,
        hi: 0.0,
        log: true,
        max: 1.0,
    };
    file::atomic_write_with(path, ".png", |_, tmp| {
        let root = bitmap(tmp, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        root.draw_text(
            title,
            &("sans-serif", 20).into_font().color(&BLACK),
            (10, 8),
        )
        .map_err(draw_err)?;
        for (k, p) in panels.iter().enumerate() {
            let x0 = 10 + k as i32 * col as i32;
            let y0 = 40i32;
            root.draw_text(
                &p.title,
                &("sans-serif", 16).into_font().color(&BLACK),
                (x0, y0),
            )
            .map_err(draw_err)?;
            let yi = y0 + 24;
            for y in 0..h {
                for x in 0..w {
                    let c = p.rgb[y * w + x];
                    root.draw_pixel((x0 + x as i32, yi + y as i32), &RGBColor(c[0], c[1], c[2]))
                        .map_err(draw_err)?;
                }
            }
            let ye = yi + ph as i32 + 10;
            if let Some(e) = &p.error {
                for y in 0..h {
                    for x in 0..w {
                        let c = scale.colour(e[y * w + x]);
                        root.draw_pixel((x0 + x as i32, ye + y as i32), &c)
                            .map_err(draw_err)?;
                    }
                }
            }
            for (j, line) in p.caption.iter().enumerate() {
                root.draw_text(
                    line,
                    &("sans-serif", 13).into_font().color(&BLACK),
                    (x0, ye + ph as i32 + 6 + 16 * j as i32),
                )
                .map_err(draw_err)?;
            }
        }
        // Colour bar of the error maps.
        let bx = 10 + panels.len() as i32 * col as i32 + 10;
        let by = 64 + ph as i32 + 10;
        for y in 0..ph as i32 {
            let t = 1.0 - y as f64 / ph.max(1) as f64;
            let c: RGBColor = ViridisRGB.get_color(t as f32);
            root.draw(&Rectangle::new(
                [(bx, by + y), (bx + 18, by + y + 1)],
                c.filled(),
            ))
            .map_err(draw_err)?;
        }
        let font = ("sans-serif", 12).into_font().color(&BLACK);
        root.draw_text("relMSE", &font, (bx, by - 16))
            .map_err(draw_err)?;
        root.draw_text("1", &font, (bx + 22, by))
            .map_err(draw_err)?;
        root.draw_text("1e-2", &font, (bx + 22, by + ph as i32 / 2 - 6))
            .map_err(draw_err)?;
        root.draw_text("1e-4", &font, (bx + 22, by + ph as i32 - 12))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)
    })
}
