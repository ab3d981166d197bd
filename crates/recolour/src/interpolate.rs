//! New depths of shade between precomputed ones: piecewise-linear interpolation of tables and
//! exact blends of mixture models.
//!
//! The anchors are sorted by DoS; a query `x` uses the two that bracket it, with weight
//! `t = (x - x_a) / (x_b - x_a)` on the upper one (the paper's scheme, section 4). Three
//! interpolation spaces:
//! - `dos`: `f = (1 - t) f_a + t f_b`. Linear in the absorption coefficient is the same thing,
//!   since `sigma_a` is affine in DoS per channel.
//! - `log`: `f = f_a^(1 - t) f_b^t` per cell and channel (exact for a cell whose paths all
//!   have one length inside the material, `f = w exp(-sigma L)`); where either anchor is 0 the
//!   linear value is used. Tables only: a geometric blend of two mixtures is not a mixture.
//! - `transmittance`: per channel, `t_c` is linear in the transmittance `T_c = exp(-sigma_c l)`
//!   over the fiber's mean chord `l = pi D / 4` (D its reference diameter) instead of in DoS:
//!   `f = R + A exp(-sigma L)` is then exact when `L = l`. Channels whose absorption does not
//!   change between the anchors fall back to `dos` weights.
//!
//! Each anchor is returned exactly at its own DoS (t is 0 or 1 there), and between two anchors
//! every cell moves monotonically from one to the other. A blend of two mixtures
//! `(1 - t) sum_k a_k N_k + t sum_k b_k M_k` is exactly the mixture of the union of their
//! components with scaled weights: filum keeps the union (2K lobes, exact, no refit) rather
//! than refitting K lobes, which would add the fit's own error (docs/recolour.md measures it).

use crate::dos;
use filum_compress::model::{GmmModel, ModelMeta, StoredComponent};
use filum_core::{Error, Result, Source, Table, TableMeta};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The space in which a table is interpolated between two anchors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Space {
    /// Linear in DoS (and so in the absorption coefficient).
    Dos,
    /// Linear in log f.
    Log,
    /// Linear in the transmittance over the fiber's mean chord, per channel.
    Transmittance,
}

impl Space {
    /// Every space, in the order reports list them.
    pub const ALL: [Space; 3] = [Space::Dos, Space::Log, Space::Transmittance];

    /// The name used in reports and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Space::Dos => "dos",
            Space::Log => "log",
            Space::Transmittance => "transmittance",
        }
    }
}

/// What the anchors share (fiber, dye, grid), as their metadata tells it.
#[derive(Debug, Clone)]
pub struct AnchorSet {
    /// DoS of each anchor, in the order given.
    pub dos: Vec<f64>,
    /// Anchor indices sorted by DoS.
    order: Vec<usize>,
    /// The absorption law `(sigma_a_fiber, epsilon, mean chord l)` when the anchors record
    /// their fiber (needed by `transmittance`).
    law: Option<([f64; 3], [f64; 3], f64)>,
}

/// One interpolation: the two anchors (indices as given) and the weight of the upper one per
/// channel, `f = (1 - t_c) f_lo + t_c f_hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Lower anchor.
    pub lo: usize,
    /// Upper anchor.
    pub hi: usize,
    /// Weight of the upper anchor per channel.
    pub t: [f64; 3],
    /// The DoS weight `(x - x_lo) / (x_hi - x_lo)` (the `log` space uses it).
    pub t_dos: f64,
}

impl AnchorSet {
    /// Checks that the anchors (named by `names`, with metadata `metas`) can be interpolated:
    /// each records its DoS, the DoS values differ, and they share grid, channels, fiber and
    /// dye.
    pub fn new(names: &[String], metas: &[&TableMeta]) -> Result<AnchorSet> {
        if metas.len() < 2 {
            return Err(Error::input(format!(
                "{} anchor(s): interpolation needs at least two",
                metas.len()
            )));
        }
        let mut dos = Vec::with_capacity(metas.len());
        for (n, m) in names.iter().zip(metas) {
            match m.depth_of_shade {
                Some(d) if d.is_finite() && d >= 0.0 => dos.push(d),
                Some(d) => {
                    return Err(Error::input(format!(
                        "{n}: depth_of_shade = {d} in its metadata is not a DoS"
                    )))
                }
                None => {
                    return Err(Error::input(format!(
                        "{n}: its metadata records no depth_of_shade (not a simulated dyed \
                         fiber's table)"
                    )))
                }
            }
        }
        let (n0, m0) = (&names[0], metas[0]);
        let f0 = dos::fiber_of(m0);
        let e0 = dos::epsilon_of(m0);
        for (n, m) in names.iter().zip(metas).skip(1) {
            if (m.n_theta, m.n_phi, m.channels) != (m0.n_theta, m0.n_phi, m0.channels) {
                return Err(Error::input(format!(
                    "{n0} and {n}: different grids ({} and {} degrees, {} and {} channels)",
                    m0.res_deg, m.res_deg, m0.channels, m.channels
                )));
            }
            let f = dos::fiber_of(m);
            let same_fiber = match (&f0, &f) {
                (Some(a), Some(b)) => a == b,
                (None, None) => m.source.model == m0.source.model,
                _ => false,
            };
            if !same_fiber {
                return Err(Error::input(format!(
                    "{n0} and {n}: different fibers ({:?} and {:?}); interpolation is between \
                     depths of shade of one fiber and dye",
                    m0.source.model, m.source.model
                )));
            }
            if dos::epsilon_of(m) != e0 {
                return Err(Error::input(format!(
                    "{n0} and {n}: made with different dyes (epsilon {:?} and {:?})",
                    e0,
                    dos::epsilon_of(m)
                )));
            }
        }
        let mut order: Vec<usize> = (0..dos.len()).collect();
        order.sort_by(|a, b| dos[*a].total_cmp(&dos[*b]));
        for w in order.windows(2) {
            if dos[w[0]] == dos[w[1]] {
                return Err(Error::input(format!(
                    "{} and {}: both at DoS {}; anchors need distinct depths of shade",
                    names[w[0]], names[w[1]], dos[w[0]]
                )));
            }
        }
        let law = match &f0 {
            None => None,
            Some(f) => {
                let (cs, _) = f.build(0.0)?;
                let base = f.optics.sigma_a;
                let eps = e0.unwrap_or_else(|| f.dye.as_ref().map_or([0.0; 3], |d| d.epsilon));
                Some((
                    base,
                    eps,
                    std::f64::consts::FRAC_PI_4 * cs.reference_diameter(),
                ))
            }
        };
        Ok(AnchorSet { dos, order, law })
    }

    /// The lowest and highest anchor DoS.
    pub fn range(&self) -> (f64, f64) {
        (
            self.dos[self.order[0]],
            self.dos[*self.order.last().expect("two anchors")],
        )
    }

    /// The weights of DoS `x` in `space`. Outside the anchors' range it is refused unless
    /// `extrapolate` (then the outer segment is prolonged).
    pub fn weights(&self, x: f64, space: Space, extrapolate: bool) -> Result<Weights> {
        let (a, b) = self.range();
        if !(x.is_finite() && x >= 0.0) {
            return Err(Error::input(format!(
                "dos = {x}: a depth of shade is a concentration in % owf, >= 0"
            )));
        }
        if (x < a || x > b) && !extrapolate {
            return Err(Error::input(format!(
                "dos = {x}: outside the anchors' range {a}..{b} (extrapolation is only done when \
                 asked for)"
            )));
        }
        // The segment: the first whose upper end reaches x (the outer ones beyond the range).
        let seg = (1..self.order.len())
            .find(|&j| self.dos[self.order[j]] >= x)
            .unwrap_or(self.order.len() - 1);
        let (lo, hi) = (self.order[seg - 1], self.order[seg]);
        let (xa, xb) = (self.dos[lo], self.dos[hi]);
        let t_dos = (x - xa) / (xb - xa);
        let mut t = [t_dos; 3];
        if space == Space::Transmittance {
            let (base, eps, chord) = self.law.ok_or_else(|| {
                Error::input(
                    "transmittance interpolation needs the fiber description, which these \
                     anchors' metadata does not record",
                )
            })?;
            let tr = |d: f64| [0, 1, 2].map(|c| (-(base[c] + d * eps[c]) * chord).exp());
            let (ta, tb, tx) = (tr(xa), tr(xb), tr(x));
            for c in 0..3 {
                let d = tb[c] - ta[c];
                if d.abs() > 1e-12 {
                    t[c] = (tx[c] - ta[c]) / d;
                }
            }
        }
        // At an anchor, exactly that anchor.
        for tc in &mut t {
            if x == xa {
                *tc = 0.0;
            } else if x == xb {
                *tc = 1.0;
            }
        }
        Ok(Weights {
            lo,
            hi,
            t,
            t_dos: if x == xb { 1.0 } else { t_dos },
        })
    }
}

/// The table between `lo` and `hi` with weights `w` in `space` (values clamped at 0, which
/// only extrapolation can reach). `meta` becomes the result's metadata.
pub fn blend_tables(
    lo: &Table,
    hi: &Table,
    w: &Weights,
    space: Space,
    meta: TableMeta,
) -> Result<Table> {
    if lo.meta().shape() != hi.meta().shape() || meta.shape() != lo.meta().shape() {
        return Err(Error::input(format!(
            "tables of shapes {:?} and {:?} cannot be blended",
            lo.meta().shape(),
            hi.meta().shape()
        )));
    }
    let c = lo.channels();
    let n = lo.slice_len();
    let mut values = vec![0.0f32; lo.values().len()];
    values.par_chunks_mut(n).enumerate().for_each(|(k, out)| {
        let (a, b) = (lo.slice_flat(k), hi.slice_flat(k));
        for (i, o) in out.iter_mut().enumerate() {
            let (fa, fb) = (a[i] as f64, b[i] as f64);
            let t = w.t[if c == 3 { i % 3 } else { 0 }];
            let v = if space == Space::Log && fa > 0.0 && fb > 0.0 {
                (fa.ln() * (1.0 - w.t_dos) + fb.ln() * w.t_dos).exp()
            } else if t == 0.0 {
                fa
            } else if t == 1.0 {
                fb
            } else {
                (1.0 - t) * fa + t * fb
            };
            *o = v.max(0.0) as f32;
        }
    });
    Table::new(meta, values)
}

/// The metadata of a table interpolated at `x` from anchors described by `anchors`.
pub fn interpolated_meta(
    base: &TableMeta,
    x: f64,
    space: Space,
    anchors: &[(String, f64)],
) -> TableMeta {
    let mut meta = base.clone();
    let mut params = serde_json::json!({
        "dos": x,
        "space": space,
        "anchors": anchors.iter().map(|(n, d)| serde_json::json!({"file": n, "dos": d})).collect::<Vec<_>>(),
    });
    for key in ["fiber", "epsilon"] {
        if let Some(v) = base.source.params.get(key) {
            params[key] = v.clone();
        }
    }
    meta.source = Source {
        kind: "interpolated".into(),
        model: base.source.model.clone(),
        params,
    };
    meta.depth_of_shade = Some(x);
    meta.samples_per_cell = None;
    meta.seed = None;
    meta
}

/// Interpolates tables (named `names`) at DoS `x`.
pub fn interpolate_tables(
    names: &[String],
    tables: &[&Table],
    x: f64,
    space: Space,
    extrapolate: bool,
) -> Result<Table> {
    let metas: Vec<&TableMeta> = tables.iter().map(|t| t.meta()).collect();
    let set = AnchorSet::new(names, &metas)?;
    let w = set.weights(x, space, extrapolate)?;
    let anchors: Vec<(String, f64)> = [w.lo, w.hi]
        .iter()
        .map(|&i| (names[i].clone(), set.dos[i]))
        .collect();
    let meta = interpolated_meta(tables[w.lo].meta(), x, space, &anchors);
    blend_tables(tables[w.lo], tables[w.hi], &w, space, meta)
}

/// The metadata of the table a model was fitted to (`source` of its metadata).
pub fn model_source_meta(m: &ModelMeta) -> Result<TableMeta> {
    serde_json::from_value(m.source.clone()).map_err(|e| {
        Error::input(format!(
            "the model's source table metadata cannot be read ({e}); interpolation needs models \
             fitted by filum"
        ))
    })
}

/// Refuses two models whose incoming nodes differ: their lobes cannot be blended node by node.
pub fn check_same_nodes(a: &GmmModel, b: &GmmModel) -> Result<()> {
    let (ma, mb) = (a.meta(), b.meta());
    if ma.param != mb.param
        || ma.node_theta != mb.node_theta
        || ma.node_phi != mb.node_phi
        || ma.mirror != mb.mirror
        || ma.circular != mb.circular
    {
        return Err(Error::input(
            "the models' incoming nodes differ (fitted with other resolutions or symmetries): \
             a blend needs the same nodes",
        ));
    }
    Ok(())
}

/// The exact blend `(1 - t_c) lo + t_c hi` of two models with the same node layout, as the
/// model of the union of their components (per-channel weights scaled).
pub fn blend_models(lo: &GmmModel, hi: &GmmModel, t: [f64; 3]) -> Result<GmmModel> {
    check_same_nodes(lo, hi)?;
    let (ma, mb) = (lo.meta(), hi.meta());
    let (ka, kb) = (ma.components, mb.components);
    let nodes = ma.stored_nodes();
    let mut comps = Vec::with_capacity(nodes * (ka + kb));
    let scaled = |c: &StoredComponent, s: [f64; 3]| StoredComponent {
        a: [0, 1, 2].map(|i| (c.a[i] as f64 * s[i]) as f32),
        ..*c
    };
    for n in 0..nodes {
        for c in &lo.components()[n * ka..(n + 1) * ka] {
            comps.push(scaled(c, t.map(|t| 1.0 - t)));
        }
        for c in &hi.components()[n * kb..(n + 1) * kb] {
            comps.push(scaled(c, t));
        }
    }
    let mut meta = ma.clone();
    meta.components = ka + kb;
    meta.fit = serde_json::json!({
        "blend": { "t": t, "lower": ma.fit, "upper": mb.fit },
    });
    GmmModel::new(meta, comps).map_err(Error::input)
}

/// Interpolates models (named `names`) at DoS `x` (space `dos` or `transmittance`), as the
/// exact union of the two bracketing models.
pub fn interpolate_models(
    names: &[String],
    models: &[&GmmModel],
    x: f64,
    space: Space,
    extrapolate: bool,
) -> Result<GmmModel> {
    if space == Space::Log {
        return Err(Error::input(
            "space log: a geometric blend of two mixtures is not a mixture; use dos or \
             transmittance for models",
        ));
    }
    let metas = models
        .iter()
        .map(|m| model_source_meta(m.meta()))
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&TableMeta> = metas.iter().collect();
    let set = AnchorSet::new(names, &refs)?;
    let w = set.weights(x, space, extrapolate)?;
    if extrapolate && w.t.iter().any(|t| !(0.0..=1.0).contains(t)) {
        return Err(Error::input(format!(
            "dos = {x}: outside the anchors' range; a mixture cannot be extrapolated (negative \
             lobe weights)"
        )));
    }
    let mut m = blend_models(models[w.lo], models[w.hi], w.t)?;
    let mut src = interpolated_meta(&metas[w.lo], x, space, &[]);
    src.source.params["anchors"] = serde_json::json!([
        {"file": names[w.lo], "dos": set.dos[w.lo]},
        {"file": names[w.hi], "dos": set.dos[w.hi]},
    ]);
    let mut meta = m.meta().clone();
    meta.source = serde_json::to_value(&src).expect("metadata serialises");
    // Keep what the renderer reads from the source (projected width).
    if let Some(pw) = &src.projected_width {
        meta.source["projected_width"] = serde_json::json!(pw);
    }
    m = GmmModel::new(meta, m.components().to_vec()).map_err(Error::input)?;
    Ok(m)
}
