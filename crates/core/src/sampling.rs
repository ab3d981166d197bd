//! Discrete distributions for sampling tabulated slices: the paper's baseline (a marginal CDF
//! over theta rows, then a conditional CDF over the row's phi cells, each inverted by binary
//! search, as Aliaga et al.'s original model did) and Walker's alias method (O(1) per sample, at
//! three times the memory: 12 bytes a cell against the CDFs' 4). Both turn two uniforms into a cell plus a uniform point inside it.

/// A piecewise-constant 1D distribution over `n` bins, sampled by binary search on its CDF.
#[derive(Debug, Clone)]
pub struct Cdf1D {
    /// Inclusive cumulative sums normalised to end at 1 (`cdf[k]` = P(bin <= k)).
    cdf: Vec<f32>,
    total: f64,
}

impl Cdf1D {
    /// The distribution proportional to `weights` (non-negative).
    pub fn new(weights: impl IntoIterator<Item = f64>) -> Self {
        let mut acc = 0.0f64;
        let mut cdf: Vec<f32> = weights
            .into_iter()
            .map(|w| {
                acc += w.max(0.0);
                acc as f32
            })
            .collect();
        if acc > 0.0 {
            let inv = 1.0 / acc;
            // Renormalise from the f64 running sum so the last entry is exactly 1.
            for v in cdf.iter_mut() {
                *v = (*v as f64 * inv) as f32;
            }
            if let Some(l) = cdf.last_mut() {
                *l = 1.0;
            }
        }
        Cdf1D { cdf, total: acc }
    }

    /// Sum of the weights.
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.cdf.len()
    }

    /// True when there are no bins.
    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// Probability of bin `k`.
    pub fn prob(&self, k: usize) -> f64 {
        let lo = if k == 0 { 0.0 } else { self.cdf[k - 1] as f64 };
        self.cdf[k] as f64 - lo
    }

    /// The bin holding `u` and `u` remapped to [0, 1) inside it.
    pub fn sample(&self, u: f64) -> (usize, f64) {
        let uf = u as f32;
        // First k with cdf[k] > u.
        let k = self
            .cdf
            .partition_point(|&c| c <= uf)
            .min(self.cdf.len() - 1);
        // Skip zero-probability bins that equal ranges may land on.
        let lo = if k == 0 { 0.0 } else { self.cdf[k - 1] as f64 };
        let p = self.cdf[k] as f64 - lo;
        let r = if p > 0.0 {
            ((u - lo) / p).clamp(0.0, 1.0 - f64::EPSILON)
        } else {
            0.5
        };
        (k, r)
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        4 * self.cdf.len()
    }
}

/// A 2D piecewise-constant distribution over `rows x cols` cells: marginal over rows, then the
/// conditional over the chosen row's columns.
#[derive(Debug, Clone)]
pub struct Cdf2D {
    marginal: Cdf1D,
    conditional: Vec<f32>,
    cols: usize,
}

impl Cdf2D {
    /// From row-major cell weights.
    pub fn new(weights: &[f64], rows: usize, cols: usize) -> Self {
        assert_eq!(weights.len(), rows * cols);
        let mut conditional = Vec::with_capacity(rows * cols);
        let mut row_sums = Vec::with_capacity(rows);
        for r in 0..rows {
            let row = Cdf1D::new(weights[r * cols..(r + 1) * cols].iter().copied());
            row_sums.push(row.total());
            conditional.extend_from_slice(&row.cdf);
        }
        Cdf2D {
            marginal: Cdf1D::new(row_sums),
            conditional,
            cols,
        }
    }

    /// Sum of all weights.
    pub fn total(&self) -> f64 {
        self.marginal.total()
    }

    /// Samples a cell: returns `(row, col, [u_row, u_col])` with the remapped uniforms.
    pub fn sample(&self, u: [f64; 2]) -> (usize, usize, [f64; 2]) {
        let (r, ur) = self.marginal.sample(u[0]);
        let row = &self.conditional[r * self.cols..(r + 1) * self.cols];
        let uf = u[1] as f32;
        let c = row.partition_point(|&v| v <= uf).min(self.cols - 1);
        let lo = if c == 0 { 0.0 } else { row[c - 1] as f64 };
        let p = row[c] as f64 - lo;
        let uc = if p > 0.0 {
            ((u[1] - lo) / p).clamp(0.0, 1.0 - f64::EPSILON)
        } else {
            0.5
        };
        (r, c, [ur, uc])
    }

    /// Probability of cell `(r, c)`.
    pub fn prob(&self, r: usize, c: usize) -> f64 {
        let row = &self.conditional[r * self.cols..(r + 1) * self.cols];
        let lo = if c == 0 { 0.0 } else { row[c - 1] as f64 };
        self.marginal.prob(r) * (row[c] as f64 - lo)
    }

    /// Bytes held (marginal plus conditionals).
    pub fn bytes(&self) -> usize {
        self.marginal.bytes() + 4 * self.conditional.len()
    }
}

/// Walker's alias table over `n` bins (Vose's construction): O(1) sampling.
#[derive(Debug, Clone)]
pub struct AliasTable {
    /// Per bin: probability of keeping the bin (vs. taking its alias) and the alias.
    bins: Vec<(f32, u32)>,
    /// Normalised probability of each bin (for `prob`).
    p: Vec<f32>,
    total: f64,
}

impl AliasTable {
    /// The distribution proportional to `weights`.
    pub fn new(weights: &[f64]) -> Self {
        let n = weights.len();
        let total: f64 = weights.iter().map(|w| w.max(0.0)).sum();
        let mut bins = vec![(1.0f32, 0u32); n];
        let p: Vec<f32> = weights
            .iter()
            .map(|w| {
                if total > 0.0 {
                    (w.max(0.0) / total) as f32
                } else {
                    0.0
                }
            })
            .collect();
        if total > 0.0 {
            let mut scaled: Vec<f64> = weights
                .iter()
                .map(|w| w.max(0.0) / total * n as f64)
                .collect();
            let (mut small, mut large): (Vec<usize>, Vec<usize>) =
                (0..n).partition(|&i| scaled[i] < 1.0);
            while let (Some(s), Some(&l)) = (small.pop(), large.last()) {
                bins[s] = (scaled[s] as f32, l as u32);
                scaled[l] -= 1.0 - scaled[s];
                if scaled[l] < 1.0 {
                    large.pop();
                    small.push(l);
                }
            }
            for i in small.into_iter().chain(large) {
                bins[i] = (1.0, i as u32);
            }
        }
        AliasTable { bins, p, total }
    }

    /// Sum of the weights.
    pub fn total(&self) -> f64 {
        self.total
    }

    /// The bin for `u` and a fresh uniform in [0, 1) recovered from `u`'s unused bits.
    pub fn sample(&self, u: f64) -> (usize, f64) {
        let n = self.bins.len();
        let x = u * n as f64;
        let i = (x as usize).min(n - 1);
        let frac = x - i as f64;
        let (keep, alias) = self.bins[i];
        let keep = keep as f64;
        if frac < keep {
            (i, (frac / keep).min(1.0 - f64::EPSILON))
        } else {
            (
                alias as usize,
                ((frac - keep) / (1.0 - keep)).clamp(0.0, 1.0 - f64::EPSILON),
            )
        }
    }

    /// Probability of bin `k`.
    pub fn prob(&self, k: usize) -> f64 {
        self.p[k] as f64
    }

    /// Bytes held (bins and probabilities).
    pub fn bytes(&self) -> usize {
        12 * self.bins.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hist(n: usize, mut f: impl FnMut(f64) -> usize) -> Vec<f64> {
        let m = 200_000;
        let mut h = vec![0.0; n];
        for k in 0..m {
            h[f((k as f64 + 0.5) / m as f64)] += 1.0 / m as f64;
        }
        h
    }

    #[test]
    fn cdf_and_alias_reproduce_weights() {
        let w = [0.0, 1.0, 3.0, 0.0, 0.5, 2.5];
        let total: f64 = w.iter().sum();
        let c = Cdf1D::new(w.iter().copied());
        let a = AliasTable::new(&w);
        let hc = hist(w.len(), |u| c.sample(u).0);
        let ha = hist(w.len(), |u| a.sample(u).0);
        for k in 0..w.len() {
            assert!((hc[k] - w[k] / total).abs() < 1e-4, "cdf bin {k}");
            assert!((ha[k] - w[k] / total).abs() < 1e-4, "alias bin {k}");
            assert!((c.prob(k) - w[k] / total).abs() < 1e-6);
            assert!((a.prob(k) - w[k] / total).abs() < 1e-6);
        }
    }

    #[test]
    fn remapped_uniform_is_uniform() {
        let a = AliasTable::new(&[1.0, 2.0, 7.0]);
        let c = Cdf2D::new(&[1.0, 2.0, 0.0, 4.0], 2, 2);
        let (mut ma, mut mc) = (0.0, 0.0);
        let m = 100_000;
        for k in 0..m {
            let u = (k as f64 + 0.5) / m as f64;
            ma += a.sample(u).1 / m as f64;
            mc += c.sample([u, (k * 7919 % m) as f64 / m as f64]).2[1] / m as f64;
        }
        assert!(
            (ma - 0.5).abs() < 1e-3 && (mc - 0.5).abs() < 1e-2,
            "{ma} {mc}"
        );
        assert!((c.prob(1, 1) - 4.0 / 7.0).abs() < 1e-6);
    }
}
