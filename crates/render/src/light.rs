//! Emitters: an environment (constant, or an equirectangular OpenEXR map) and area lights
//! (spheres and one-sided quads), each with `sample` (a direction from a point, for next-event
//! estimation) and `pdf` (the density that `sample` would give a direction, for MIS), both per
//! unit solid angle.
//!
//! Environment maps: pixel `(x, y)` of a `W x H` map covers azimuth `phi = 2 pi (x + 0.5) / W`
//! about +z from +x and polar angle `theta = pi (y + 0.5) / H` from +z (up); sampled by a 2D
//! CDF over pixels weighted by luminance times the texel's solid angle `Omega`, then uniformly
//! in solid angle inside the texel, so `pdf(w) = P(texel) / Omega(texel)` exactly.

use filum_core::sampling::Cdf2D;
use filum_core::{Error, Result, Rgb};
use glam::DVec3;
use std::f64::consts::{PI, TAU};
use std::path::Path;

/// A sampled light direction.
#[derive(Debug, Clone, Copy)]
pub struct LightSample {
    /// Unit direction from the shading point towards the light.
    pub wi: DVec3,
    /// Emitted radiance along `-wi`.
    pub radiance: Rgb,
    /// Solid-angle density.
    pub pdf: f64,
    /// Distance to the light (infinite for the environment).
    pub dist: f64,
}

/// An environment map.
#[derive(Debug, Clone)]
pub struct EnvMap {
    width: usize,
    height: usize,
    texels: Vec<Rgb>,
    cdf: Cdf2D,
}

impl EnvMap {
    /// Reads an equirectangular OpenEXR file (its first RGB(A) layer), scaled by `scale`.
    pub fn open(path: &Path, scale: f64) -> Result<EnvMap> {
        use exr::prelude::{read_first_rgba_layer_from_file, Vec2};
        let image = read_first_rgba_layer_from_file(
            path,
            |res: Vec2<usize>, _| (res.width(), res.height(), vec![Rgb::splat(0.0); res.area()]),
            |(w, _, px): &mut (usize, usize, Vec<Rgb>),
             pos: Vec2<usize>,
             (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = Rgb([r, g, b]);
            },
        )
        .map_err(|e| Error::bad_file(path, format!("not a readable OpenEXR image: {e}")))?;
        let (w, h, px) = image.layer_data.channel_data.pixels;
        EnvMap::from_texels(w, h, px, scale).map_err(|e| Error::bad_file(path, e))
    }

    /// From row-major texels (row 0 at the zenith).
    pub fn from_texels(
        width: usize,
        height: usize,
        texels: Vec<Rgb>,
        scale: f64,
    ) -> std::result::Result<EnvMap, String> {
        if width == 0 || height == 0 || texels.len() != width * height {
            return Err(format!(
                "{width} x {height} map with {} texels",
                texels.len()
            ));
        }
        if let Some((k, t)) = texels
            .iter()
            .enumerate()
            .find(|(_, t)| t.0.iter().any(|v| !(v.is_finite() && *v >= 0.0)))
        {
            return Err(format!(
                "texel ({}, {}) = {:?}: radiance must be finite and >= 0",
                k % width,
                k / width,
                t.0
            ));
        }
        let texels: Vec<Rgb> = texels.into_iter().map(|t| t * scale as f32).collect();
        let weights: Vec<f64> = texels
            .iter()
            .enumerate()
            .map(|(k, t)| t.mean() as f64 * texel_solid_angle(width, height, k / width))
            .collect();
        Ok(EnvMap {
            width,
            height,
            cdf: Cdf2D::new(&weights, height, width),
            texels,
        })
    }

    fn texel_of(&self, w: DVec3) -> (usize, usize) {
        let theta = w.z.clamp(-1.0, 1.0).acos();
        let phi = w.y.atan2(w.x).rem_euclid(TAU);
        let x = ((phi / TAU * self.width as f64) as usize).min(self.width - 1);
        let y = ((theta / PI * self.height as f64) as usize).min(self.height - 1);
        (x, y)
    }

    fn eval(&self, w: DVec3) -> Rgb {
        let (x, y) = self.texel_of(w);
        self.texels[y * self.width + x]
    }

    fn pdf(&self, w: DVec3) -> f64 {
        if self.cdf.total() <= 0.0 {
            return 0.0;
        }
        let (x, y) = self.texel_of(w);
        self.cdf.prob(y, x) / texel_solid_angle(self.width, self.height, y)
    }

    fn sample(&self, u: [f64; 2]) -> Option<(DVec3, Rgb, f64)> {
        if self.cdf.total() <= 0.0 {
            return None;
        }
        let (y, x, uu) = self.cdf.sample(u);
        let (ca, cb) = (
            (PI * y as f64 / self.height as f64).cos(),
            (PI * (y + 1) as f64 / self.height as f64).cos(),
        );
        // Keep clear of the texel's edges so that `texel_of` finds it again.
        let uu = uu.map(|v| v.clamp(1e-6, 1.0 - 1e-6));
        let ct = ca + (cb - ca) * uu[0];
        let st = (1.0 - ct * ct).max(0.0).sqrt();
        let phi = TAU * (x as f64 + uu[1]) / self.width as f64;
        let w = DVec3::new(st * phi.cos(), st * phi.sin(), ct);
        let pdf = self.cdf.prob(y, x) / texel_solid_angle(self.width, self.height, y);
        Some((w, self.texels[y * self.width + x], pdf))
    }
}

/// Solid angle of a texel in row `y` of a `w x h` equirectangular map.
fn texel_solid_angle(w: usize, h: usize, y: usize) -> f64 {
    let (a, b) = (PI * y as f64 / h as f64, PI * (y + 1) as f64 / h as f64);
    TAU / w as f64 * (a.cos() - b.cos())
}

/// One emitter.
#[derive(Debug, Clone)]
pub enum Light {
    /// Radiance arriving from every direction that escapes the scene.
    Environment {
        /// Constant radiance, or
        radiance: Rgb,
        /// a map (which then replaces `radiance`).
        map: Option<Box<EnvMap>>,
    },
    /// A sphere emitting `radiance` outwards from its surface.
    Sphere {
        /// Centre.
        center: DVec3,
        /// Radius.
        radius: f64,
        /// Emitted radiance.
        radiance: Rgb,
    },
    /// A parallelogram emitting on the side of `edge_u x edge_v`.
    Quad {
        /// One corner.
        corner: DVec3,
        /// First edge.
        edge_u: DVec3,
        /// Second edge.
        edge_v: DVec3,
        /// Emitted radiance.
        radiance: Rgb,
    },
}

impl Light {
    /// Radiance of the environment along an escaping ray `d` (zero for area lights).
    pub fn environment(&self, d: DVec3) -> Rgb {
        match self {
            Light::Environment { radiance, map } => match map {
                Some(m) => m.eval(d),
                None => *radiance,
            },
            _ => Rgb::splat(0.0),
        }
    }

    /// Whether this is the environment.
    pub fn is_environment(&self) -> bool {
        matches!(self, Light::Environment { .. })
    }

    /// The nearest distance at which the unit ray `o + t d` hits this area light from its
    /// emitting side, with the radiance it sees.
    pub fn intersect(&self, o: DVec3, d: DVec3) -> Option<(f64, Rgb)> {
        match *self {
            Light::Environment { .. } => None,
            Light::Sphere {
                center,
                radius,
                radiance,
            } => {
                let oc = o - center;
                let b = oc.dot(d);
                let c = oc.length_squared() - radius * radius;
                let h = b * b - c;
                if c <= 0.0 || h < 0.0 {
                    return None;
                }
                let t = -b - h.sqrt();
                (t > 0.0).then_some((t, radiance))
            }
            Light::Quad {
                corner,
                edge_u,
                edge_v,
                radiance,
            } => {
                let n = edge_u.cross(edge_v);
                let dn = d.dot(n);
                if dn >= 0.0 {
                    return None; // parallel, or arriving at the back
                }
                let t = (corner - o).dot(n) / dn;
                if t <= 0.0 {
                    return None;
                }
                let p = o + d * t - corner;
                let (uu, vv) = (edge_u.length_squared(), edge_v.length_squared());
                let (a, b) = (p.dot(edge_u) / uu, p.dot(edge_v) / vv);
                ((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)).then_some((t, radiance))
            }
        }
    }

    /// Samples a direction towards the light from `p`.
    pub fn sample(&self, p: DVec3, u: [f64; 2]) -> Option<LightSample> {
        match self {
            Light::Environment { radiance, map } => match map {
                Some(m) => m.sample(u).map(|(wi, radiance, pdf)| LightSample {
                    wi,
                    radiance,
                    pdf,
                    dist: f64::INFINITY,
                }),
                None => Some(LightSample {
                    wi: uniform_sphere(u),
                    radiance: *radiance,
                    pdf: 1.0 / (4.0 * PI),
                    dist: f64::INFINITY,
                }),
            },
            &Light::Sphere {
                center,
                radius,
                radiance,
            } => {
                // Uniform in the cone the sphere subtends (pbrt's sphere sampling).
                let dc = center - p;
                let d2 = dc.length_squared();
                if d2 <= radius * radius {
                    return None;
                }
                let sin2 = radius * radius / d2;
                let cos_max = (1.0 - sin2).max(0.0).sqrt();
                let cos_t = 1.0 - u[0] * (1.0 - cos_max);
                let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
                let phi = TAU * u[1];
                let axis = dc / d2.sqrt();
                let (a, b) = axis.any_orthonormal_pair();
                let wi =
                    (a * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + axis * cos_t).normalize();
                let (dist, _) = self.intersect(p, wi)?;
                Some(LightSample {
                    wi,
                    radiance,
                    pdf: 1.0 / (TAU * (1.0 - cos_max)),
                    dist,
                })
            }
            &Light::Quad {
                corner,
                edge_u,
                edge_v,
                radiance,
            } => {
                let q = corner + edge_u * u[0] + edge_v * u[1];
                let d = q - p;
                let dist2 = d.length_squared();
                let dist = dist2.sqrt();
                let wi = d / dist;
                let n = edge_u.cross(edge_v);
                let area = n.length();
                let cos_l = -wi.dot(n) / area;
                if cos_l <= 0.0 {
                    return None;
                }
                Some(LightSample {
                    wi,
                    radiance,
                    pdf: dist2 / (area * cos_l),
                    dist,
                })
            }
        }
    }

    /// The density with which [`Light::sample`] from `p` gives direction `wi`.
    pub fn pdf(&self, p: DVec3, wi: DVec3) -> f64 {
        match self {
            Light::Environment { map, .. } => match map {
                Some(m) => m.pdf(wi),
                None => 1.0 / (4.0 * PI),
            },
            &Light::Sphere { center, radius, .. } => {
                if self.intersect(p, wi).is_none() {
                    return 0.0;
                }
                let d2 = (center - p).length_squared();
                let cos_max = (1.0 - radius * radius / d2).max(0.0).sqrt();
                1.0 / (TAU * (1.0 - cos_max))
            }
            &Light::Quad { edge_u, edge_v, .. } => match self.intersect(p, wi) {
                Some((t, _)) => {
                    let n = edge_u.cross(edge_v);
                    let area = n.length();
                    let cos_l = -wi.dot(n) / area;
                    t * t / (area * cos_l)
                }
                None => 0.0,
            },
        }
    }
}

/// A uniform direction on the unit sphere.
pub fn uniform_sphere(u: [f64; 2]) -> DVec3 {
    let z = 1.0 - 2.0 * u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u[1];
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates a light's pdf over the sphere of directions from `p` (midpoint rule).
    fn pdf_integral(l: &Light, p: DVec3, n: usize) -> f64 {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..2 * n {
                let w = uniform_sphere([
                    (i as f64 + 0.5) / n as f64,
                    (j as f64 + 0.5) / (2 * n) as f64,
                ]);
                s += l.pdf(p, w);
            }
        }
        s * 4.0 * PI / (2 * n * n) as f64
    }

    #[test]
    fn pdfs_integrate_to_one_and_match_samples() {
        let texels: Vec<Rgb> = (0..32 * 16)
            .map(|k| Rgb::splat(1.0 + ((k * 7919) % 13) as f32))
            .collect();
        let lights = [
            Light::Environment {
                radiance: Rgb::splat(1.0),
                map: None,
            },
            Light::Environment {
                radiance: Rgb::splat(0.0),
                map: Some(Box::new(EnvMap::from_texels(32, 16, texels, 1.0).unwrap())),
            },
            Light::Sphere {
                center: DVec3::new(0.0, 0.0, 5.0),
                radius: 2.0,
                radiance: Rgb::splat(3.0),
            },
            Light::Quad {
                corner: DVec3::new(-1.0, -1.0, 3.0),
                edge_u: DVec3::new(0.0, 2.0, 0.0),
                edge_v: DVec3::new(2.0, 0.0, 0.0),
                radiance: Rgb::splat(3.0),
            },
        ];
        for (k, l) in lights.iter().enumerate() {
            let p = DVec3::new(0.1, -0.2, 0.0);
            let total = pdf_integral(l, p, 400);
            assert!(
                (total - 1.0).abs() < 0.02,
                "light {k}: pdf integrates to {total}"
            );
            for s in 0..50 {
                let u = [
                    (s as f64 + 0.3) / 50.0,
                    ((s * 37) % 50) as f64 / 50.0 + 0.01,
                ];
                if let Some(ls) = l.sample(p, u) {
                    let q = l.pdf(p, ls.wi);
                    assert!(
                        (q - ls.pdf).abs() <= 1e-6 * q,
                        "light {k}: {q} vs {}",
                        ls.pdf
                    );
                }
            }
        }
    }
}
