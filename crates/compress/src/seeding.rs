//! Weighted k-means++ seeding (Arthur and Vassilvitskii 2007), shared by the per-node EM
//! (`em.rs`, 2D points) and the joint mixture (`joint.rs`, 3D points).

use rand::RngExt;

/// `k` centres among `n` weighted points: the first drawn with probability proportional to
/// its weight `w(i)`, each next one to `w(i)` times the distance `dist` to the nearest centre
/// already chosen. When every remaining weight sits on chosen centres the heaviest point is
/// reused. Deterministic for the state of `rng`.
pub(crate) fn kmeans_pp<X: Copy>(
    n: usize,
    x: impl Fn(usize) -> X,
    w: impl Fn(usize) -> f64,
    k: usize,
    dist: impl Fn(&X, &X) -> f64,
    rng: &mut rand_pcg::Pcg64Mcg,
) -> Vec<X> {
    let mut centres: Vec<X> = Vec::with_capacity(k);
    let mut d2: Vec<f64> = vec![f64::INFINITY; n];
    for _ in 0..k {
        let score = |i: usize| {
            if centres.is_empty() {
                w(i)
            } else {
                w(i) * d2[i]
            }
        };
        let total: f64 = (0..n).map(score).sum();
        let pick = if total > 0.0 {
            let mut t = rng.random::<f64>() * total;
            let mut chosen = n.saturating_sub(1);
            for i in 0..n {
                t -= score(i);
                if t <= 0.0 {
                    chosen = i;
                    break;
                }
            }
            chosen
        } else {
            (0..n).max_by(|&a, &b| w(a).total_cmp(&w(b))).unwrap_or(0)
        };
        let c = x(pick);
        centres.push(c);
        for (i, d) in d2.iter_mut().enumerate() {
            *d = d.min(dist(&x(i), &c));
        }
    }
    centres
}
