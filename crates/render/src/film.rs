//! The image being rendered: per pixel the sum of its samples and of their squares (so that
//! the noise of every pixel is known), and writing it as linear OpenEXR or tone-mapped PNG.

use filum_core::{file, Error, Result};
use glam::DVec3;
use std::path::Path;

/// Accumulated samples.
#[derive(Debug, Clone)]
pub struct Film {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    sum: Vec<DVec3>,
    sum2: Vec<DVec3>,
    /// Samples per pixel accumulated.
    pub spp: u32,
}

impl Film {
    /// An empty film.
    pub fn new(width: usize, height: usize) -> Film {
        Film {
            width,
            height,
            sum: vec![DVec3::ZERO; width * height],
            sum2: vec![DVec3::ZERO; width * height],
            spp: 0,
        }
    }

    /// Adds a pass of `spp` samples per pixel (sums, squares, row-major).
    pub fn add_pass(&mut self, sum: &[DVec3], sum2: &[DVec3], spp: u32) {
        for (a, b) in self.sum.iter_mut().zip(sum) {
            *a += *b;
        }
        for (a, b) in self.sum2.iter_mut().zip(sum2) {
            *a += *b;
        }
        self.spp += spp;
    }

    /// The mean radiance of every pixel, row-major.
    pub fn mean(&self) -> Vec<DVec3> {
        let n = self.spp.max(1) as f64;
        self.sum.iter().map(|s| *s / n).collect()
    }

    /// The variance of each pixel's mean (per channel), from the spread of its samples.
    pub fn variance_of_mean(&self) -> Vec<DVec3> {
        let n = self.spp.max(1) as f64;
        self.sum
            .iter()
            .zip(&self.sum2)
            .map(|(s, s2)| {
                let m = *s / n;
                ((*s2 / n - m * m).max(DVec3::ZERO)) / (n - 1.0).max(1.0)
            })
            .collect()
    }

    /// Writes the mean as a linear RGB OpenEXR image (f32), atomically.
    pub fn write_exr(&self, path: &Path) -> Result<()> {
        let px = self.mean();
        let w = self.width;
        file::atomic_write_with(path, ".exr", |_, tmp| {
            exr::prelude::write_rgb_file(tmp, self.width, self.height, |x, y| {
                let p = px[y * w + x];
                (p.x as f32, p.y as f32, p.z as f32)
            })
            .map_err(|e| std::io::Error::other(format!("writing OpenEXR: {e}")))
        })
    }

    /// Writes the mean as an 8-bit sRGB PNG after multiplying by `exposure` (clipped).
    pub fn write_png(&self, path: &Path, exposure: f64) -> Result<()> {
        let px = self.mean();
        let mut buf = Vec::with_capacity(px.len() * 3);
        for p in &px {
            for v in [p.x, p.y, p.z] {
                buf.push((srgb(v * exposure) * 255.0 + 0.5) as u8);
            }
        }
        let (w, h) = (self.width as u32, self.height as u32);
        file::atomic_write_with(path, ".png", |_, tmp| {
            image::save_buffer_with_format(
                tmp,
                &buf,
                w,
                h,
                image::ColorType::Rgb8,
                image::ImageFormat::Png,
            )
            .map_err(|e| std::io::Error::other(format!("writing PNG: {e}")))
        })
    }

    /// Writes by the extension: `.exr` linear, `.png` tone-mapped; anything else is refused.
    pub fn write(&self, path: &Path, exposure: f64) -> Result<()> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("exr") => self.write_exr(path),
            Some("png") => self.write_png(path, exposure),
            _ => Err(Error::input(format!(
                "{}: the image name must end in .exr (linear) or .png (tone-mapped)",
                path.display()
            ))),
        }
    }
}

/// The sRGB transfer curve of a linear value, clipped to [0, 1].
pub fn srgb(v: f64) -> f64 {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The conventions' image metric's weight of a squared error at reference value `r`:
/// `1 / (r^2 + 1e-2)` (relative where the image is bright, absolute where it is dark).
#[inline]
pub fn rel_weight(r: f64) -> f64 {
    1.0 / (r * r + 1e-2)
}

/// relMSE of each pixel against a reference: the mean over channels of
/// `(x - r)^2 / (r^2 + 1e-2)`.
pub fn rel_mse_per_pixel(x: &[DVec3], r: &[DVec3]) -> Vec<f64> {
    x.iter()
        .zip(r)
        .map(|(a, b)| {
            (0..3)
                .map(|c| (a[c] - b[c]).powi(2) * rel_weight(b[c]))
                .sum::<f64>()
                / 3.0
        })
        .collect()
}

/// relMSE of an image against a reference: mean over pixels and channels of
/// `(x - r)^2 / (r^2 + 1e-2)` (the conventions' image metric).
pub fn rel_mse(x: &[DVec3], r: &[DVec3]) -> f64 {
    let per = rel_mse_per_pixel(x, r);
    per.iter().sum::<f64>() / per.len().max(1) as f64
}
