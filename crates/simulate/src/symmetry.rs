//! Exact symmetries of a simulated fiber, used to trace only one incoming cell of each orbit.
//!
//! A symmetry `g` of the fiber (a map of directions that leaves the fiber unchanged) gives
//! `f(g wi, g wo) = f(wi, wo)`, so the slice of incoming cell `g r` is the slice of `r` with
//! its outgoing cells moved: `f(g r, o) = f(r, g^-1 o)`. On filum's uniform grid the maps act
//! on whole cells:
//!
//! - z-mirror (`t -> pi - t`, row `i -> n_t - 1 - i`): every extruded fiber without tilted
//!   scales (docs/conventions.md);
//! - mirror of the outline in the x-axis (`y -> -y`, `p -> -p`, column `j -> n_p - 1 - j`);
//! - mirror in the y-axis (`x -> -x`, `p -> pi - p`, `j -> n_p / 2 - 1 - j`);
//! - rotations (`j -> j + m`): an exact circle without lumens.
//!
//! Which of these a cross-section has is tested on its vertices (every boundary must map onto
//! itself). Used only when asked (`filum simulate --symmetry auto`): the tables are then exactly
//! symmetric, so `filum check`'s mirror figure says nothing about the simulation; the tests of
//! the transport check the symmetries without it.

use crate::cross_section::{CrossSection, Outline};
use crate::transport::Optics;
use filum_core::Grid;
use serde::{Deserialize, Serialize};

/// The symmetries a simulation may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FiberSymmetry {
    /// `t -> pi - t`.
    pub z_mirror: bool,
    /// `y -> -y` of the outline (`p -> -p`).
    pub mirror_x: bool,
    /// `x -> -x` of the outline (`p -> pi - p`).
    pub mirror_y: bool,
    /// Every rotation about the axis.
    pub circular: bool,
}

/// One symmetry acting on grid cells: row flip, and column `j -> sigma j + c (mod n_p)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellMap {
    zflip: bool,
    sigma: i64,
    c: i64,
}

impl CellMap {
    const IDENTITY: CellMap = CellMap {
        zflip: false,
        sigma: 1,
        c: 0,
    };

    /// The image of flat cell `k`.
    pub fn apply(&self, grid: Grid, k: usize) -> usize {
        let (t, p) = (k / grid.n_phi, (k % grid.n_phi) as i64);
        let t = if self.zflip { grid.n_theta - 1 - t } else { t };
        let p = (self.sigma * p + self.c).rem_euclid(grid.n_phi as i64) as usize;
        t * grid.n_phi + p
    }

    /// The inverse map.
    pub fn inverse(&self) -> CellMap {
        // j' = s j + c  =>  j = s (j' - c) = s j' - s c  (s = +-1).
        CellMap {
            zflip: self.zflip,
            sigma: self.sigma,
            c: -self.sigma * self.c,
        }
    }
}

fn mirrored_set_matches(o: &Outline, f: impl Fn([f64; 2]) -> [f64; 2], tol: f64) -> bool {
    // Every mirrored vertex must coincide with a vertex (O(n^2) once per simulation).
    o.points.iter().all(|p| {
        let q = f(*p);
        o.points
            .iter()
            .any(|r| (r[0] - q[0]).abs() < tol && (r[1] - q[1]).abs() < tol)
    })
}

impl FiberSymmetry {
    /// No symmetry used.
    pub fn none() -> Self {
        FiberSymmetry::default()
    }

    /// Every symmetry the cross-section and optics have.
    pub fn detect(cs: &CrossSection, optics: &Optics) -> Self {
        let tol = 1e-9 * cs.reference_diameter().max(1.0);
        let all = |f: &dyn Fn([f64; 2]) -> [f64; 2]| {
            std::iter::once(&cs.outer)
                .chain(&cs.inner)
                .all(|o| mirrored_set_matches(o, f, tol))
        };
        FiberSymmetry {
            z_mirror: optics.tilt == 0.0,
            mirror_x: all(&|p| [p[0], -p[1]]),
            mirror_y: all(&|p| [-p[0], p[1]]),
            circular: cs.is_exact_circle(),
        }
    }

    /// The group of cell maps these symmetries generate on `grid`.
    pub fn group(&self, grid: Grid) -> Vec<CellMap> {
        let np = grid.n_phi as i64;
        let mut phi: Vec<(i64, i64)> = vec![(1, 0)];
        if self.circular {
            phi = (0..np).flat_map(|c| [(1, c), (-1, c - 1)]).collect();
        } else {
            if self.mirror_x {
                phi.push((-1, -1));
            }
            if self.mirror_y {
                phi.push((-1, np / 2 - 1));
            }
            if self.mirror_x && self.mirror_y {
                phi.push((1, np / 2));
            }
        }
        let z: &[bool] = if self.z_mirror {
            &[false, true]
        } else {
            &[false]
        };
        let mut g: Vec<CellMap> = z
            .iter()
            .flat_map(|&zflip| {
                phi.iter()
                    .map(move |&(sigma, c)| CellMap { zflip, sigma, c })
            })
            .collect();
        g.dedup();
        g
    }

    /// For each cell of `cells`: the representative of its orbit (the smallest cell index in
    /// it) and a map `g` with `g(rep) = cell`.
    pub fn representatives(
        &self,
        grid: Grid,
        cells: std::ops::Range<usize>,
    ) -> Vec<(usize, CellMap)> {
        if self.circular {
            return cells
                .map(|k| {
                    let g = self.circle_map_to_representative(grid, k);
                    (g.apply(grid, k), g.inverse())
                })
                .collect();
        }
        self.representatives_by_search(grid, cells)
    }

    /// [`Self::representatives`] by trying every map of the group on every cell: `O(cells x
    /// group)`, which for a circle's `4 n_phi` maps is 20 s at 0.5 degrees.
    fn representatives_by_search(
        &self,
        grid: Grid,
        cells: std::ops::Range<usize>,
    ) -> Vec<(usize, CellMap)> {
        let group = self.group(grid);
        cells
            .map(|k| {
                // g(k) over the group; the representative r = min; then h with h(r) = k is
                // the inverse of the g that took k to r.
                let (r, g) = group
                    .iter()
                    .map(|g| (g.apply(grid, k), *g))
                    .min_by_key(|x| x.0)
                    .unwrap_or((k, CellMap::IDENTITY));
                (r, g.inverse())
            })
            .collect()
    }

    /// For an exact circle, in O(1): the map the search over [`Self::group`] picks for cell
    /// `(t, p)`, the first in the group's order that takes it to the smallest cell of its orbit
    /// (row `min(t, n_t - 1 - t)` with the z-mirror, column 0). The group lists every map
    /// without the row flip first, then with it; within each, for `c = 0, 1, ...`, the
    /// rotation `j -> j + c` and then the mirror `j -> c - 1 - j`, which take `p` to 0 at
    /// `c = n_p - p` and at `c = p + 1` (mod `n_p`): the smaller `c` comes first, the rotation
    /// on a tie. The same choice keeps the tables bit-identical to the search's.
    fn circle_map_to_representative(&self, grid: Grid, k: usize) -> CellMap {
        let (t, p) = (k / grid.n_phi, (k % grid.n_phi) as i64);
        let np = grid.n_phi as i64;
        let zflip = self.z_mirror && grid.n_theta - 1 - t < t;
        let (c_rot, c_mirror) = ((np - p) % np, (p + 1) % np);
        if c_rot <= c_mirror {
            CellMap {
                zflip,
                sigma: 1,
                c: c_rot,
            }
        } else {
            CellMap {
                zflip,
                sigma: -1,
                c: c_mirror - 1,
            }
        }
    }

    /// The distinct representatives of `maps` (from [`Self::representatives`]), sorted: the
    /// cells actually traced.
    pub fn traced(maps: &[(usize, CellMap)]) -> Vec<usize> {
        let mut reps: Vec<usize> = maps.iter().map(|m| m.0).collect();
        reps.sort_unstable();
        reps.dedup();
        reps
    }

    /// Whether any symmetry is used.
    pub fn any(&self) -> bool {
        self.z_mirror || self.mirror_x || self.mirror_y || self.circular
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cross_section::shapes;

    #[test]
    fn detected_symmetries_of_the_generated_shapes() {
        let o = Optics::smooth(1.5, [0.0; 3]);
        let d = |outline| FiberSymmetry::detect(&CrossSection::new(outline, vec![]).unwrap(), &o);
        let k = d(shapes::kidney(20.0, 10.0, 0.3, 256));
        assert!(
            k.z_mirror && !k.mirror_x && k.mirror_y && !k.circular,
            "{k:?}"
        );
        let t = d(shapes::trilobal(16.0, 0.25, 256));
        assert!(t.mirror_x && !t.mirror_y, "{t:?}");
        let e = d(shapes::ellipse(20.0, 18.0, 256));
        assert!(e.mirror_x && e.mirror_y && !e.circular, "{e:?}");
        let c = FiberSymmetry::detect(&CrossSection::circle(15.0).unwrap(), &o);
        assert!(c.circular && c.z_mirror);
        let tilted = Optics { tilt: 0.05, ..o };
        assert!(!FiberSymmetry::detect(&CrossSection::circle(15.0).unwrap(), &tilted).z_mirror);
        // A shape moved off-centre is not mirror-symmetric about the axes.
        let moved = shapes::kidney(20.0, 10.0, 0.3, 256);
        let moved = Outline::new(moved.points.iter().map(|p| [p[0] + 1.0, p[1]]).collect());
        assert!(!d(moved).mirror_y);
    }

    #[test]
    fn a_circles_representatives_equal_the_search_over_its_group() {
        for res in [2.0, 7.5, 30.0] {
            let grid = Grid::from_res_deg(res).unwrap();
            for z_mirror in [false, true] {
                let s = FiberSymmetry {
                    z_mirror,
                    mirror_x: true,
                    mirror_y: true,
                    circular: true,
                };
                let all = 0..grid.cells();
                assert_eq!(
                    s.representatives(grid, all.clone()),
                    s.representatives_by_search(grid, all),
                    "res {res}, z-mirror {z_mirror}"
                );
            }
        }
    }

    #[test]
    fn maps_are_a_group_and_representatives_map_back() {
        let grid = Grid::from_res_deg(30.0).unwrap();
        for s in [
            FiberSymmetry {
                z_mirror: true,
                mirror_x: true,
                mirror_y: true,
                circular: false,
            },
            FiberSymmetry {
                z_mirror: true,
                mirror_x: false,
                mirror_y: true,
                circular: false,
            },
            FiberSymmetry {
                z_mirror: true,
                mirror_x: false,
                mirror_y: false,
                circular: true,
            },
        ] {
            let g = s.group(grid);
            for a in &g {
                for k in 0..grid.cells() {
                    assert_eq!(a.inverse().apply(grid, a.apply(grid, k)), k);
                }
            }
            let reps = s.representatives(grid, 0..grid.cells());
            for (k, (r, h)) in reps.iter().enumerate() {
                assert!(*r <= k);
                assert_eq!(h.apply(grid, *r), k);
            }
            let mut distinct: Vec<usize> = reps.iter().map(|x| x.0).collect();
            distinct.sort();
            distinct.dedup();
            let expect = grid.cells() / g.len().min(grid.cells());
            assert!(distinct.len() >= expect, "{s:?}: {} reps", distinct.len());
        }
    }
}
