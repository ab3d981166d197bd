//! Dye over a cloth: the depth of shade of every shading point, from one recolourable model.
//!
//! A material whose BCSDF is a family of mixtures (`filum dos family`, see
//! `filum_recolour::family`) takes its DoS from the scene: one value for the yarn (`dos`),
//! stripes across the patch (`dos_stripes`), or a grey-level image over the patch
//! (`dos_texture` with `dos_range = [lightest, darkest]`, black the lightest). The integrator
//! asks [`DosSource::at`] at each shading point and shades with the family's blend at that DoS,
//! so a printed or yarn-dyed cloth needs one model, not one table per colour. The texture is
//! read with nearest-texel lookup over the cloth's extent in x and y (first row at the largest
//! y, as an image is seen from above).

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Stripes of DoS across the patch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stripes {
    /// Width of one stripe, micrometres.
    pub width_um: f64,
    /// The DoS of successive stripes, repeated.
    pub dos: Vec<f64>,
    /// The axis the stripes change along: `"x"` (stripes run along y) or `"y"`.
    #[serde(default = "default_axis")]
    pub axis: String,
}

fn default_axis() -> String {
    "x".into()
}

/// Where a material's DoS comes from.
#[derive(Debug, Clone)]
pub enum DosSource {
    /// One DoS.
    Constant(f64),
    /// Stripes: widths, values, and whether they change along y.
    Stripes {
        /// Stripe width, um.
        width: f64,
        /// Values.
        dos: Vec<f64>,
        /// Along y (else x).
        along_y: bool,
    },
    /// A grey-level image over the patch.
    Texture(std::sync::Arc<DosTexture>),
}

/// A grey-level image mapped to DoS over a rectangle of the xy-plane.
#[derive(Debug, Clone)]
pub struct DosTexture {
    width: usize,
    height: usize,
    /// DoS per texel, row-major, first row at the largest y.
    dos: Vec<f64>,
    /// `[x0, y0, x1, y1]`, um.
    extent: [f64; 4],
}

impl DosTexture {
    /// Reads an image (PNG), grey level `g` in [0, 1] to `range[0] + g (range[1] - range[0])`,
    /// spread over `extent` = `[x0, y0, x1, y1]`.
    pub fn open(path: &Path, range: [f64; 2], extent: [f64; 4]) -> Result<DosTexture, String> {
        let img = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let grey = img.to_luma32f();
        let (w, h) = (grey.width() as usize, grey.height() as usize);
        if w == 0 || h == 0 {
            return Err(format!("{}: an empty image", path.display()));
        }
        let dos = grey
            .pixels()
            .map(|p| range[0] + p.0[0].clamp(0.0, 1.0) as f64 * (range[1] - range[0]))
            .collect();
        Ok(DosTexture {
            width: w,
            height: h,
            dos,
            extent,
        })
    }

    fn at(&self, p: DVec3) -> f64 {
        let [x0, y0, x1, y1] = self.extent;
        let u = ((p.x - x0) / (x1 - x0)).clamp(0.0, 1.0);
        let v = ((y1 - p.y) / (y1 - y0)).clamp(0.0, 1.0);
        let i = ((u * self.width as f64) as usize).min(self.width - 1);
        let j = ((v * self.height as f64) as usize).min(self.height - 1);
        self.dos[j * self.width + i]
    }
}

impl DosSource {
    /// The DoS at point `p` (um).
    #[inline]
    pub fn at(&self, p: DVec3) -> f64 {
        match self {
            DosSource::Constant(d) => *d,
            DosSource::Stripes {
                width,
                dos,
                along_y,
            } => {
                let c = if *along_y { p.y } else { p.x };
                let k = (c / width).floor().rem_euclid(dos.len() as f64) as usize;
                dos[k.min(dos.len() - 1)]
            }
            DosSource::Texture(t) => t.at(p),
        }
    }

    /// The distinct DoS values it can give (what one table per colour would need).
    pub fn distinct(&self) -> Vec<f64> {
        let mut v: Vec<f64> = match self {
            DosSource::Constant(d) => vec![*d],
            DosSource::Stripes { dos, .. } => dos.clone(),
            DosSource::Texture(t) => t.dos.clone(),
        };
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }

    /// The lowest and highest DoS it gives.
    pub fn range(&self) -> (f64, f64) {
        let d = self.distinct();
        (d[0], *d.last().expect("at least one DoS"))
    }
}

/// Checks a material's dye fields (at most one source; values finite and >= 0); `name` leads
/// the message.
pub fn validate(
    name: &str,
    dos: Option<f64>,
    stripes: Option<&Stripes>,
    texture: Option<&str>,
    range: Option<[f64; 2]>,
) -> Result<(), String> {
    let n = [dos.is_some(), stripes.is_some(), texture.is_some()]
        .iter()
        .filter(|b| **b)
        .count();
    if n > 1 {
        return Err(format!(
            "material.{name}: give one of dos, dos_stripes and dos_texture"
        ));
    }
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    if let Some(d) = dos {
        if !ok(d) {
            return Err(format!(
                "material.{name}.dos = {d}: a DoS is finite and >= 0 (% owf)"
            ));
        }
    }
    if let Some(s) = stripes {
        if s.dos.is_empty() || s.dos.iter().any(|d| !ok(*d)) {
            return Err(format!(
                "material.{name}.dos_stripes.dos = {:?}: one or more DoS, finite and >= 0",
                s.dos
            ));
        }
        if !(s.width_um.is_finite() && s.width_um > 0.0) {
            return Err(format!(
                "material.{name}.dos_stripes.width_um = {}: must be > 0",
                s.width_um
            ));
        }
        if s.axis != "x" && s.axis != "y" {
            return Err(format!(
                "material.{name}.dos_stripes.axis = {:?}: \"x\" or \"y\"",
                s.axis
            ));
        }
    }
    match (texture, range) {
        (Some(_), None) => {
            return Err(format!(
                "material.{name}.dos_range: a dos_texture needs dos_range = [lightest, darkest]"
            ))
        }
        (None, Some(_)) => return Err(format!("material.{name}.dos_range: only with dos_texture")),
        (Some(_), Some(r)) if !(ok(r[0]) && ok(r[1])) => {
            return Err(format!(
                "material.{name}.dos_range = {r:?}: DoS values are finite and >= 0"
            ))
        }
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stripes_repeat_and_textures_map_grey_to_dos() {
        let s = DosSource::Stripes {
            width: 100.0,
            dos: vec![0.5, 2.0, 4.0],
            along_y: false,
        };
        let at = |x: f64| s.at(DVec3::new(x, 0.0, 0.0));
        assert_eq!(
            (at(10.0), at(150.0), at(250.0), at(350.0)),
            (0.5, 2.0, 4.0, 0.5)
        );
        assert_eq!(at(-10.0), 4.0);
        assert_eq!(s.distinct(), vec![0.5, 2.0, 4.0]);
        let t = DosTexture {
            width: 2,
            height: 1,
            dos: vec![0.1, 3.0],
            extent: [-1.0, -1.0, 1.0, 1.0],
        };
        assert_eq!(t.at(DVec3::new(-0.5, 0.0, 0.0)), 0.1);
        assert_eq!(t.at(DVec3::new(0.5, 0.0, 0.0)), 3.0);
        assert_eq!(t.at(DVec3::new(5.0, 0.0, 0.0)), 3.0);
    }

    #[test]
    fn dye_fields_are_checked() {
        let st = Stripes {
            width_um: 0.0,
            dos: vec![1.0],
            axis: "x".into(),
        };
        assert!(validate("warp", Some(1.0), None, Some("a.png"), None)
            .unwrap_err()
            .contains("one of"));
        assert!(validate("warp", Some(-1.0), None, None, None)
            .unwrap_err()
            .contains("warp.dos = -1"));
        assert!(validate("warp", None, Some(&st), None, None)
            .unwrap_err()
            .contains("width_um"));
        assert!(validate("warp", None, None, Some("a.png"), None)
            .unwrap_err()
            .contains("dos_range"));
        assert!(validate("warp", Some(1.0), None, None, None).is_ok());
    }
}
