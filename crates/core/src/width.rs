//! The projected width of a fiber's cross-section against the azimuth it is seen from,
//! relative to its reference diameter: `w(p) = D_proj(p) / D` (1 for a circle). Tables store
//! it per phi cell (metadata `projected_width`); models inherit it from their source table.
//! Reciprocity and the renderer's coupling both need it (docs/conventions.md, docs/render.md).

use std::f64::consts::TAU;

/// `D_proj(p) / D`, piecewise constant over equal phi cells.
#[derive(Debug, Clone, PartialEq)]
pub struct WidthProfile {
    cells: Vec<f64>,
    max: f64,
}

impl WidthProfile {
    /// A circular fiber: width 1 from every side.
    pub fn circular() -> Self {
        WidthProfile {
            cells: vec![1.0],
            max: 1.0,
        }
    }

    /// From per-cell values over [0, 2 pi) (`None` or an empty list: circular). Values must be
    /// finite and positive; the message names the first that is not.
    pub fn from_cells(cells: Option<Vec<f64>>) -> Result<Self, String> {
        let Some(cells) = cells.filter(|c| !c.is_empty()) else {
            return Ok(WidthProfile::circular());
        };
        if let Some((j, v)) = cells
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(format!(
                "projected_width[{j}] = {v}: a relative width must be finite and > 0"
            ));
        }
        let max = cells.iter().cloned().fold(0.0, f64::max);
        Ok(WidthProfile { cells, max })
    }

    /// The width seen along azimuth `phi` (radians, any range).
    pub fn at(&self, phi: f64) -> f64 {
        let n = self.cells.len();
        if n == 1 {
            return self.cells[0];
        }
        let j = ((crate::frame::wrap_phi(phi) / TAU) * n as f64) as usize;
        self.cells[j.min(n - 1)]
    }

    /// The largest width over all azimuths.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// True for a circular fiber (one constant width).
    pub fn is_circular(&self) -> bool {
        self.cells.len() == 1 && self.cells[0] == 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup_by_cell() {
        let w = WidthProfile::from_cells(Some(vec![1.0, 2.0, 0.5, 1.5])).unwrap();
        assert_eq!(w.at(0.1), 1.0);
        assert_eq!(w.at(TAU * 0.3), 2.0);
        assert_eq!(w.at(-0.1), 1.5);
        assert_eq!(w.max(), 2.0);
        assert!(WidthProfile::from_cells(None).unwrap().is_circular());
        assert!(WidthProfile::from_cells(Some(vec![1.0, f64::NAN])).is_err());
        assert!(WidthProfile::from_cells(Some(vec![0.0])).is_err());
    }
}
