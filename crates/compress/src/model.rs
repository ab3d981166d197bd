//! The compact BCSDF: one Gaussian mixture over outgoing directions per incoming node,
//! interpolated between nodes, behind the common `Bcsdf` interface.
//!
//! **Colour.** The components (means, covariances) are shared by the three channels, and each
//! channel has its own component weights `a[k][c]` (the channel's cell masses distributed by
//! the fitted responsibilities), so a white R lobe and a dyed TT lobe keep their own colours.
//! `f_c(wo) = sum_k a[k][c] N_k(wo)`; the sampling pdf uses the channel means of `a`, so it is
//! exactly proportional to the channel mean of f. The weights of a node sum to its table
//! cell's albedo, per channel.
//!
//! **Interpolation.** Nodes sit at the incoming cells they were fitted on; `wi` blends the two
//! nearest theta rows (and the two nearest phi columns) with linear weights `b_n`. A fiber's
//! lobes ride on the specular cone `t_o = pi - t_i` and turn with `p_i`, so each node is first
//! *moved* to the query: rotated in phi by `p_n - p_i`, and warped in theta by the
//! piecewise-linear bijection `w` of [0, pi] that maps the query's cone onto the node's, with
//! its Jacobian (`f_q(t_o) = f_n(w(t_o)) sin w(t_o) w'(t_o) / sin t_o`: an exact change of
//! variables, so each moved node still integrates to its albedo). Then `f = sum_n b_n f_n`,
//! `pdf = sum_n beta_n pdf_n` with `beta_n ∝ b_n albedo_n`, and sampling picks a node with
//! probability `beta_n`, a component, a point, and maps it back through `w^-1`: `eval`, `pdf`
//! and `sample` are continuous in `wi` and the pdf is exact. Blending unmoved nodes instead
//! would show two ghost lobes between nodes (measured in docs/compress.md).
//!
//! **Symmetries.** With the z-mirror symmetry only theta_i <= 90 degrees is stored (the other
//! half reads its mirror node at `u -> -u`); for a circular fiber one phi column is stored and
//! `wo` is rotated by `phi_ref - phi_i`.

use crate::gaussian::{Gauss2, Param, Prepared};
use filum_core::frame::wrap_phi;
use filum_core::{Bcsdf, BcsdfSample, Dir, Rgb, SampleError};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// One stored component: per-channel weights, mean and covariance in domain coordinates.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StoredComponent {
    /// Weight per channel (these sum, over a node's components, to the node's albedo).
    pub a: [f32; 3],
    /// Mean `(u or t, phi)`.
    pub mean: [f32; 2],
    /// Covariance `[xx, xy, yy]`.
    pub cov: [f32; 3],
}

// SAFETY: `repr(C)` and eight f32 in arrays, so no padding (size 32 = 8 * 4, checked below)
// and every bit pattern is a valid value: what `#[derive(Pod, Zeroable)]` would check. Written
// by hand to keep bytemuck's derive macro (and its syn) out of the build.
unsafe impl bytemuck::Zeroable for StoredComponent {}
unsafe impl bytemuck::Pod for StoredComponent {}
const _: () = assert!(std::mem::size_of::<StoredComponent>() == 8 * 4);

/// Metadata of a model (stored as JSON in the model file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelMeta {
    /// Version of the model format.
    pub format_version: u32,
    /// Version of filum that wrote it.
    pub filum_version: String,
    /// Components per node K.
    pub components: usize,
    /// Parameter domain.
    pub param: Param,
    /// Nominal spacing of the incoming nodes, degrees.
    pub incoming_res_deg: f64,
    /// Theta of each logical node row over [0, pi] (radians), ascending.
    pub node_theta: Vec<f64>,
    /// Phi of each node column (radians), ascending; one entry for a circular fiber.
    pub node_phi: Vec<f64>,
    /// Whether the z-mirror symmetry is used (only the rows with theta <= 90 are stored).
    pub mirror: bool,
    /// Whether the fiber is circular (one stored column, `wo` rotated).
    pub circular: bool,
    /// How colour is represented.
    pub colour: String,
    /// The source table's metadata.
    pub source: serde_json::Value,
    /// Fit settings and figures.
    pub fit: serde_json::Value,
}

/// Current model format version.
pub const MODEL_FORMAT_VERSION: u32 = 1;

impl ModelMeta {
    /// Stored theta rows (half the logical rows, rounded up, with the mirror symmetry).
    pub fn stored_rows(&self) -> usize {
        let n = self.node_theta.len();
        if self.mirror {
            n.div_ceil(2)
        } else {
            n
        }
    }

    /// Stored nodes.
    pub fn stored_nodes(&self) -> usize {
        self.stored_rows() * self.node_phi.len()
    }
}

/// Ascending node positions, and the linear interpolation between them: in O(1) where they
/// are evenly spaced (as every fit lays them out), by binary search otherwise.
#[derive(Debug, Clone)]
struct NodeAxis {
    values: Vec<f64>,
    start: f64,
    /// `1 / spacing`, or 0 where the nodes are not evenly spaced.
    inv_step: f64,
    /// Whether the spacing also holds across 2 pi (periodic azimuth nodes).
    even_turn: bool,
}

impl NodeAxis {
    fn new(values: &[f64]) -> NodeAxis {
        let n = values.len();
        let step = if n > 1 {
            (values[n - 1] - values[0]) / (n - 1) as f64
        } else {
            0.0
        };
        let even = step > 0.0
            && values
                .iter()
                .enumerate()
                .all(|(i, v)| (v - (values[0] + i as f64 * step)).abs() <= 1e-9);
        NodeAxis {
            values: values.to_vec(),
            start: values[0],
            inv_step: if even { 1.0 / step } else { 0.0 },
            even_turn: even && (step * n as f64 - 2.0 * PI).abs() <= 1e-9,
        }
    }

    /// The two nodes around `x` and the weight of the second, clamped to the end nodes.
    #[inline]
    fn bracket(&self, x: f64) -> ([usize; 2], f64) {
        let v = &self.values;
        let last = v.len() - 1;
        if x <= v[0] {
            return ([0, 0], 0.0);
        }
        if x >= v[last] {
            return ([last, last], 0.0);
        }
        let i = if self.inv_step > 0.0 {
            (((x - self.start) * self.inv_step) as usize).min(last - 1)
        } else {
            v.partition_point(|&n| n <= x) - 1
        };
        let f = ((x - v[i]) / (v[i + 1] - v[i])).clamp(0.0, 1.0);
        ([i, i + 1], f)
    }

    /// The two nodes around the azimuth `p` in [0, 2 pi) (periodic: past the last node comes
    /// the first) and the weight of the second.
    #[inline]
    fn bracket_periodic(&self, p: f64) -> ([usize; 2], f64) {
        let v = &self.values;
        let n = v.len();
        if self.even_turn {
            let x = (p - self.start) * self.inv_step;
            let x = if x < 0.0 { x + n as f64 } else { x };
            let j = (x as usize).min(n - 1);
            return ([j, (j + 1) % n], (x - j as f64).clamp(0.0, 1.0));
        }
        // The last node at or below p (or the last node, wrapping).
        let j = v.partition_point(|&x| x <= p);
        let (j0, j1) = if j == 0 || j == n {
            (n - 1, 0)
        } else {
            (j - 1, j)
        };
        let span = wrap_phi(v[j1] - v[j0]);
        let off = wrap_phi(p - v[j0]);
        ([j0, j1], if span > 0.0 { off / span } else { 0.0 })
    }
}

/// One node's share of an incoming direction: which stored node, whether it is read through
/// the z-mirror, the rotation to its azimuth, the two specular-cone positions of the theta
/// warp (query and node), and its blend weight.
#[derive(Debug, Clone, Copy)]
struct Tap {
    node: usize,
    flip: bool,
    rot: f64,
    cone_q: f64,
    cone_n: f64,
    b: f64,
}

const NO_TAP: Tap = Tap {
    node: 0,
    flip: false,
    rot: 0.0,
    cone_q: PI / 2.0,
    cone_n: PI / 2.0,
    b: 0.0,
};

/// The theta warp of a tap: the piecewise-linear bijection of [0, pi] onto itself that moves
/// the query's specular cone `pi - t_i` onto the node's. Returns `(w(t), w'(t))`.
#[inline]
fn warp(t: f64, cq: f64, cn: f64) -> (f64, f64) {
    if t <= cq && cq > 0.0 {
        let s = cn / cq;
        (t * s, s)
    } else if cq < PI {
        let s = (PI - cn) / (PI - cq);
        (cn + (t - cq) * s, s)
    } else {
        (t, 1.0)
    }
}

/// The inverse of [`warp`].
#[inline]
fn unwarp(w: f64, cq: f64, cn: f64) -> f64 {
    if w <= cn && cn > 0.0 {
        w * cq / cn
    } else if cn < PI {
        cq + (w - cn) * (PI - cq) / (PI - cn)
    } else {
        w
    }
}

/// Lanes of the structure-of-arrays evaluation: each node's components are padded to a
/// multiple of this, so the compiler vectorises the loop over components.
const LANES: usize = 8;

/// Adding then subtracting 1.5 * 2^23 rounds an f32 of magnitude below 2^22 to the nearest
/// integer with plain float arithmetic (the sum's mantissa has no fraction bits left), and the
/// sum's low mantissa bits hold that integer. Float-to-int casts would not do: Rust's are
/// saturating, and their range checks keep the loop from vectorising.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// Below this `fast_exp` returns 0: e^-60 = 9e-27 of a lobe's peak is far below f32's
/// resolution of any sum it joins, and the flush keeps every product normal. Without it the
/// lanes far from their lobe (most of them) produce subnormal floats, and each arithmetic
/// operation on a subnormal takes a microcode assist of about 100 cycles on x86.
const EXP_FLUSH: f32 = -60.0;

/// `e^x` in f32 for x <= 0 (to 2e-7 relative, 0 below [`EXP_FLUSH`]): `x log2(e) = n + r`
/// with n the nearest integer, `2^n` assembled in the exponent bits, `e^(r ln 2)` by a
/// degree-6 polynomial. Written out because `f32::exp` is a library call per lane;
/// branch-free (the flush is a select) so that the loop vectorises.
#[inline(always)]
fn fast_exp<const FMA: bool>(x: f32) -> f32 {
    let keep = x >= EXP_FLUSH;
    let t = x.max(EXP_FLUSH) * std::f32::consts::LOG2_E;
    let y = t + ROUND_MAGIC;
    let n = y - ROUND_MAGIC;
    let r = (t - n) * std::f32::consts::LN_2;
    // Horner from the top: 1/720, 1/120, ..., 1.
    let mut p = 1.0 / 720.0;
    for c in [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = madd::<FMA>(p, r, c);
    }
    // The integer n sits in y's low mantissa bits (offset by the magic's own bits).
    let bits = (y
        .to_bits()
        .wrapping_sub(ROUND_MAGIC.to_bits())
        .wrapping_add(127))
        << 23;
    if keep {
        p * f32::from_bits(bits)
    } else {
        0.0
    }
}

/// `a b + c`: fused (one instruction, one rounding) in the pass compiled for FMA, two
/// operations elsewhere, where `mul_add` would be a library call.
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Whether the processor has AVX2 and FMA (detected once).
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    use std::sync::OnceLock;
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
}

/// One block of [`LANES`] components of a node, as f32 fields.
#[derive(Clone, Copy, Default)]
struct Block {
    mu_u: [f32; LANES],
    mu_p: [f32; LANES],
    /// `-inv_var_u / 2`.
    hu: [f32; LANES],
    /// `-slope`.
    nslope: [f32; LANES],
    /// `-inv_var_phi / 2`.
    hp: [f32; LANES],
    norm: [f32; LANES],
    a: [[f32; LANES]; 3],
    pw: [f32; LANES],
}

/// The components of every stored node in blocks of [`LANES`] (padding has zero weight):
/// the fast path of `eval` and `pdf` for wrapped domains. Fixed-size blocks let the compiler
/// vectorise the loop over components without bounds checks.
struct Soa {
    blocks_per_node: usize,
    blocks: Vec<Block>,
}

impl Soa {
    fn new(prepared: &[Prepared], comps: &[StoredComponent], pdf_w: &[f64], k: usize) -> Soa {
        let nodes = comps.len() / k;
        let bpn = k.div_ceil(LANES);
        let mut blocks = vec![
            Block {
                hu: [-0.5; LANES],
                hp: [-0.5; LANES],
                ..Default::default()
            };
            nodes * bpn
        ];
        for node in 0..nodes {
            for j in 0..k {
                let src = node * k + j;
                let b = &mut blocks[node * bpn + j / LANES];
                let l = j % LANES;
                let (mean, ivu, slope, ivp, norm) = prepared[src].fast_params();
                b.mu_u[l] = mean[0] as f32;
                b.mu_p[l] = mean[1] as f32;
                b.hu[l] = (-0.5 * ivu) as f32;
                b.nslope[l] = -slope as f32;
                b.hp[l] = (-0.5 * ivp) as f32;
                b.norm[l] = norm as f32;
                for c in 0..3 {
                    b.a[c][l] = comps[src].a[c];
                }
                b.pw[l] = pdf_w[src] as f32;
            }
        }
        Soa {
            blocks_per_node: bpn,
            blocks,
        }
    }

    /// `sum over items of sf * sum_j a_c[j] d_j` per channel and `sum of sp * sum_j pw[j] d_j`,
    /// with `d_j` the wrapped density of the item node's component j at the item's point, from
    /// its two nearest images (the third lies at least 2 pi away: below e^-13.7 = 1e-6 of the
    /// peak for sd <= 1.2). Uses AVX2 and FMA where the processor has them (checked once at
    /// run time), SSE2 otherwise.
    #[inline]
    fn eval(&self, items: &[Item]) -> ([f32; 3], f32) {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2() {
                // SAFETY: the processor supports AVX2 and FMA (checked above).
                return unsafe { self.eval_avx2(items) };
            }
        }
        self.eval_generic::<{ cfg!(target_feature = "fma") }>(items)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn eval_avx2(&self, items: &[Item]) -> ([f32; 3], f32) {
        self.eval_generic::<true>(items)
    }

    #[inline(always)]
    fn eval_generic<const FMA: bool>(&self, items: &[Item]) -> ([f32; 3], f32) {
        const TAU: f32 = std::f32::consts::TAU;
        let mut acc = [[0.0f32; LANES]; 4];
        for it in items {
            let [u, p] = it.x;
            let blocks =
                &self.blocks[it.node * self.blocks_per_node..(it.node + 1) * self.blocks_per_node];
            for b in blocks {
                for l in 0..LANES {
                    let du = u - b.mu_u[l];
                    let eu = b.hu[l] * du * du;
                    let d = madd::<FMA>(b.nslope[l], du, p - b.mu_p[l]);
                    // Wrap to about [-pi, pi]: subtract the nearest multiple of 2 pi.
                    let k = madd::<FMA>(d, 1.0 / TAU, ROUND_MAGIC) - ROUND_MAGIC;
                    let d = madd::<FMA>(-TAU, k, d);
                    // The second-nearest image, on the other side.
                    let d2 = d - TAU.copysign(d);
                    let e1 = madd::<FMA>(b.hp[l] * d, d, eu);
                    let e2 = madd::<FMA>(b.hp[l] * d2, d2, eu);
                    let dens = b.norm[l] * (fast_exp::<FMA>(e1) + fast_exp::<FMA>(e2));
                    let df = dens * it.sf;
                    acc[0][l] = madd::<FMA>(b.a[0][l], df, acc[0][l]);
                    acc[1][l] = madd::<FMA>(b.a[1][l], df, acc[1][l]);
                    acc[2][l] = madd::<FMA>(b.a[2][l], df, acc[2][l]);
                    acc[3][l] = madd::<FMA>(b.pw[l], dens * it.sp, acc[3][l]);
                }
            }
        }
        let sum = |v: &[f32; LANES]| v.iter().sum::<f32>();
        ([sum(&acc[0]), sum(&acc[1]), sum(&acc[2])], sum(&acc[3]))
    }
}

/// One tap of a fast evaluation: node, domain point, and the scales of its f and pdf parts.
#[derive(Clone, Copy)]
struct Item {
    node: usize,
    x: [f32; 2],
    sf: f32,
    sp: f32,
}

/// A Gaussian-mixture BCSDF.
pub struct GmmModel {
    meta: ModelMeta,
    comps: Vec<StoredComponent>,
    prepared: Vec<Prepared>,
    /// Per component: its share of the node's channel-mean weight (pdf mixture weight).
    pdf_w: Vec<f64>,
    /// Per stored node: albedo per channel and its channel mean.
    node_albedo: Vec<[f64; 3]>,
    node_mean: Vec<f64>,
    soa: Option<Soa>,
    width: filum_core::WidthProfile,
    /// Node rows and columns, for the taps of an incoming direction.
    theta_axis: NodeAxis,
    phi_axis: NodeAxis,
}

impl std::fmt::Debug for GmmModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GmmModel")
            .field("meta", &self.meta)
            .field("components", &self.comps.len())
            .finish_non_exhaustive()
    }
}

impl GmmModel {
    /// A model from its metadata and components (`stored_nodes * components` of them).
    pub fn new(meta: ModelMeta, comps: Vec<StoredComponent>) -> Result<Self, String> {
        let k = meta.components;
        if k == 0 {
            return Err("components must be at least 1".into());
        }
        if meta.node_theta.is_empty() || meta.node_phi.is_empty() {
            return Err("node_theta and node_phi must not be empty".into());
        }
        if meta.node_theta.windows(2).any(|w| w[1] <= w[0])
            || meta.node_phi.windows(2).any(|w| w[1] <= w[0])
        {
            return Err("node_theta and node_phi must ascend".into());
        }
        if meta.circular != (meta.node_phi.len() == 1) {
            return Err("a circular model has exactly one phi node".into());
        }
        let want = meta.stored_nodes() * k;
        if comps.len() != want {
            return Err(format!(
                "{} components stored, the metadata needs {want}",
                comps.len()
            ));
        }
        let mut prepared = Vec::with_capacity(comps.len());
        let mut pdf_w = Vec::with_capacity(comps.len());
        let mut node_albedo = Vec::with_capacity(meta.stored_nodes());
        let mut node_mean = Vec::with_capacity(meta.stored_nodes());
        for (n, node) in comps.chunks(k).enumerate() {
            let mut alb = [0.0f64; 3];
            for (i, c) in node.iter().enumerate() {
                let g = Gauss2 {
                    mean: [c.mean[0] as f64, c.mean[1] as f64],
                    cov: [c.cov[0] as f64, c.cov[1] as f64, c.cov[2] as f64],
                };
                if !g.is_valid() || c.a.iter().any(|a| !(a.is_finite() && *a >= 0.0)) {
                    return Err(format!("node {n}, component {i}: invalid values {c:?}"));
                }
                let p = Prepared::new(&g, meta.param);
                // A lobe with no mass in the domain cannot come from a fit, and its truncation
                // normaliser would make every value infinite.
                if p.domain_mass() < 1e-12 {
                    return Err(format!(
                        "node {n}, component {i}: its mean {:?} lies outside the domain (mass                          {:.1e} inside it)",
                        c.mean,
                        p.domain_mass()
                    ));
                }
                prepared.push(p);
                for ch in 0..3 {
                    alb[ch] += c.a[ch] as f64;
                }
            }
            let mean = (alb[0] + alb[1] + alb[2]) / 3.0;
            for c in node {
                let m = (c.a[0] + c.a[1] + c.a[2]) as f64 / 3.0;
                pdf_w.push(if mean > 0.0 { m / mean } else { 0.0 });
            }
            node_albedo.push(alb);
            node_mean.push(mean);
        }
        let soa = meta
            .param
            .wraps()
            .then(|| Soa::new(&prepared, &comps, &pdf_w, k));
        // The source table's projected width, if it recorded one (absent: circular).
        let cells = match meta.source.get("projected_width") {
            None | Some(serde_json::Value::Null) => None,
            Some(v) => Some(
                serde_json::from_value::<Vec<f64>>(v.clone())
                    .map_err(|e| format!("source.projected_width: {e}"))?,
            ),
        };
        let width =
            filum_core::WidthProfile::from_cells(cells).map_err(|e| format!("source.{e}"))?;
        Ok(GmmModel {
            width,
            theta_axis: NodeAxis::new(&meta.node_theta),
            phi_axis: NodeAxis::new(&meta.node_phi),
            meta,
            comps,
            prepared,
            pdf_w,
            node_albedo,
            node_mean,
            soa,
        })
    }

    /// Metadata.
    pub fn meta(&self) -> &ModelMeta {
        &self.meta
    }

    /// Stored components, node-major.
    pub fn components(&self) -> &[StoredComponent] {
        &self.comps
    }

    /// Bytes the model holds in memory (components, prepared forms, per-node sums).
    pub fn memory_bytes(&self) -> usize {
        self.comps.len()
            * (std::mem::size_of::<StoredComponent>() + std::mem::size_of::<Prepared>() + 8)
            + self.node_albedo.len() * 32
    }

    fn logical_row(&self, i: usize) -> (usize, bool) {
        let n = self.meta.node_theta.len();
        if self.meta.mirror && i >= n.div_ceil(2) {
            (n - 1 - i, true)
        } else {
            (i, false)
        }
    }

    fn taps(&self, wi: Dir, out: &mut [Tap; 4]) -> usize {
        let (rows, fr) = self.theta_axis.bracket(wi.theta);
        let (cols, fc) = if self.meta.circular {
            ([0, 0], 0.0)
        } else {
            self.phi_axis.bracket_periodic(wi.phi)
        };
        let (nt, np) = (&self.meta.node_theta, &self.meta.node_phi);
        let mut count = 0;
        let mut push = |a: usize, c: usize, b: f64| {
            let (row, flip) = self.logical_row(rows[a]);
            out[count] = Tap {
                node: row * np.len() + cols[c],
                flip,
                rot: np[cols[c]] - wi.phi,
                cone_q: PI - wi.theta,
                cone_n: PI - nt[rows[a]],
                b,
            };
            count += 1;
        };
        // Bilinear weights; a weight of 0 (an end node, or exactly on a node) is no tap.
        for (a, wa) in [(0, 1.0 - fr), (1, fr)] {
            if wa > 0.0 {
                if 1.0 - fc > 0.0 {
                    push(a, 0, wa * (1.0 - fc));
                }
                if fc > 0.0 {
                    push(a, 1, wa * fc);
                }
            }
        }
        count
    }

    /// Domain coordinates of `wo` in a tap's stored node, and the factor turning the stored
    /// density per unit domain area into the moved node's density per steradian at `wo`.
    #[inline]
    fn coords(&self, tap: &Tap, wo: Dir, inv_sin_o: f64) -> ([f64; 2], f64) {
        let (tw, dw) = warp(wo.theta, tap.cone_q, tap.cone_n);
        let theta = if tap.flip { PI - tw } else { tw };
        let phi = wo.phi + tap.rot;
        let phi = if phi < 0.0 {
            phi + 2.0 * PI
        } else if phi >= 2.0 * PI {
            phi - 2.0 * PI
        } else {
            phi
        };
        // Per steradian at the node: 1 / jacobian(theta); moved to wo: * sin(tw) w' / sin(t_o).
        // In (t, phi) the node's jacobian is sin(tw) itself, which cancels.
        let factor = match self.meta.param {
            Param::CosTheta => tw.sin() * dw * inv_sin_o,
            Param::ThetaPhi | Param::ThetaPhiWrapped => dw * inv_sin_o,
        };
        (self.meta.param.coords(theta, phi), factor)
    }

    /// `(f per channel, pdf)` at `wo` for the taps of `wi`.
    fn eval_pdf_taps(&self, taps: &[Tap], wo: Dir) -> (Rgb, f64) {
        let k = self.meta.components;
        let beta_sum: f64 = taps.iter().map(|t| t.b * self.node_mean[t.node]).sum();
        let inv_beta = if beta_sum > 0.0 { 1.0 / beta_sum } else { 0.0 };
        if let Some(soa) = &self.soa {
            // The pass is in f32: so is the sine (the f64 one is a slower library call).
            let inv_sin_o = 1.0 / (wo.theta as f32).sin().max(1e-12) as f64;
            // All taps in one vectorised pass: per tap, its node, the point, and the scales of
            // its f and pdf contributions.
            let mut items = [Item {
                node: 0,
                x: [0.0; 2],
                sf: 0.0,
                sp: 0.0,
            }; 4];
            for (it, t) in items.iter_mut().zip(taps) {
                let (x, factor) = self.coords(t, wo, inv_sin_o);
                *it = Item {
                    node: t.node,
                    x: [x[0] as f32, x[1] as f32],
                    sf: (t.b * factor) as f32,
                    sp: (t.b * self.node_mean[t.node] * factor * inv_beta) as f32,
                };
            }
            let (f, p) = soa.eval(&items[..taps.len()]);
            return (Rgb(f), p as f64);
        }
        let inv_sin_o = 1.0 / wo.theta.sin().max(1e-12);
        let mut f = [0.0f64; 3];
        let mut pdf = 0.0;
        for t in taps {
            let (x, factor) = self.coords(t, wo, inv_sin_o);
            let base = t.node * k;
            let (mut nf, mut np) = ([0.0f64; 3], 0.0);
            for i in 0..k {
                let d = self.prepared[base + i].density(x);
                let a = &self.comps[base + i].a;
                for c in 0..3 {
                    nf[c] += a[c] as f64 * d;
                }
                np += self.pdf_w[base + i] * d;
            }
            for c in 0..3 {
                f[c] += t.b * nf[c] * factor;
            }
            pdf += t.b * self.node_mean[t.node] * np * factor * inv_beta;
        }
        (Rgb([f[0] as f32, f[1] as f32, f[2] as f32]), pdf)
    }
}

/// Picks the bin of `weights` holding `v` (in units of the weights) and returns it with `v`
/// remapped to [0, 1) inside it; rounding past the end picks the last bin of positive weight.
pub(crate) fn pick(weights: impl Iterator<Item = f64> + Clone, mut v: f64) -> (usize, f64) {
    let mut last = (0usize, 1.0f64);
    for (i, w) in weights.enumerate() {
        if w <= 0.0 {
            continue;
        }
        if v < w {
            return (i, (v / w).clamp(0.0, 1.0 - f64::EPSILON));
        }
        v -= w;
        last = (i, w);
    }
    (last.0, 1.0 - f64::EPSILON)
}

impl Bcsdf for GmmModel {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        let mut taps = [NO_TAP; 4];
        let n = self.taps(wi, &mut taps);
        self.eval_pdf_taps(&taps[..n], wo).0
    }

    fn sample(&self, wi: Dir, u: [f64; 3]) -> Result<BcsdfSample, SampleError> {
        if !self.meta.param.wraps() {
            return Err(SampleError::Unsupported(
                "the paper's plain (theta, phi) mixtures are not normalised on the sphere; fit the table again with a wrapped `param` (theta-phi-wrapped or cos-theta)",
            ));
        }
        let mut taps = [NO_TAP; 4];
        let n = self.taps(wi, &mut taps);
        let taps = &taps[..n];
        let total: f64 = taps.iter().map(|t| t.b * self.node_mean[t.node]).sum();
        if total <= 0.0 {
            return Err(SampleError::NoEnergy);
        }
        // Node, then component, from u[2] (remapped between the two choices); the point
        // inside the component from u[0] and u[1], which no choice has touched.
        let betas = taps.iter().map(|t| t.b * self.node_mean[t.node]);
        let (ti, v) = pick(betas, u[2] * total);
        let tap = &taps[ti];
        let k = self.meta.components;
        let base = tap.node * k;
        let (ci, _) = pick(self.pdf_w[base..base + k].iter().copied(), v);
        let chosen = base + ci;
        let x = self.prepared[chosen].sample([u[0], u[1]]);
        let theta = self.meta.param.theta(x[0]);
        let tw = if tap.flip { PI - theta } else { theta };
        let wo = Dir::new(unwarp(tw, tap.cone_q, tap.cone_n), x[1] - tap.rot);
        let (f, pdf) = self.eval_pdf_taps(taps, wo);
        BcsdfSample::from_eval(wo, f, pdf)
    }

    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        let mut taps = [NO_TAP; 4];
        let n = self.taps(wi, &mut taps);
        self.eval_pdf_taps(&taps[..n], wo).1
    }

    fn eval_pdf(&self, wi: Dir, wo: Dir) -> (Rgb, f64) {
        let mut taps = [NO_TAP; 4];
        let n = self.taps(wi, &mut taps);
        self.eval_pdf_taps(&taps[..n], wo)
    }

    fn flags(&self) -> filum_core::BcsdfFlags {
        filum_core::BcsdfFlags {
            sampling: self.meta.param.wraps(),
            non_negative: true,
        }
    }

    fn projected_width(&self, phi: f64) -> f64 {
        self.width.at(phi)
    }

    fn max_projected_width(&self) -> f64 {
        self.width.max()
    }

    fn albedo(&self, wi: Dir) -> Rgb {
        let mut taps = [NO_TAP; 4];
        let n = self.taps(wi, &mut taps);
        let mut a = [0.0f64; 3];
        for t in &taps[..n] {
            for c in 0..3 {
                a[c] += t.b * self.node_albedo[t.node][c];
            }
        }
        Rgb([a[0] as f32, a[1] as f32, a[2] as f32])
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn even_node_lookup_agrees_with_the_search() {
        use super::NodeAxis;
        use std::f64::consts::PI;
        // Cell centres of 2-degree rows, and of 60 azimuth columns over the whole turn.
        let rows: Vec<f64> = (0..90).map(|i| (i as f64 + 0.5) * PI / 90.0).collect();
        let cols: Vec<f64> = (0..60).map(|i| (i as f64 + 0.5) * PI / 30.0).collect();
        for (nodes, periodic) in [(rows, false), (cols, true)] {
            let even = NodeAxis::new(&nodes);
            assert!(even.inv_step > 0.0 && even.even_turn == periodic);
            let mut search = even.clone();
            search.inv_step = 0.0;
            search.even_turn = false;
            for i in 0..=20_000 {
                let x = i as f64 * 2.0 * PI / 20_000.0 * if periodic { 1.0 } else { 0.5 };
                let x = x.min(2.0 * PI - 1e-12);
                let (a, b) = if periodic {
                    (even.bracket_periodic(x), search.bracket_periodic(x))
                } else {
                    (even.bracket(x), search.bracket(x))
                };
                // Same interpolation (on a node either neighbour may take it, weight 0 or 1).
                let value = |((n, f), v): (([usize; 2], f64), &[f64])| {
                    let d = (v[n[1]] - v[n[0]]).rem_euclid(2.0 * PI);
                    v[n[0]] + f * if n[0] == n[1] { 0.0 } else { d }
                };
                let (va, vb) = (value((a, &nodes)), value((b, &nodes)));
                let gap = (va - vb).rem_euclid(2.0 * PI);
                assert!(gap.min(2.0 * PI - gap) < 1e-9, "x = {x}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn fast_exp_is_accurate() {
        check_fast_exp(super::fast_exp::<true>);
        check_fast_exp(super::fast_exp::<false>);
    }

    fn check_fast_exp(fast_exp: fn(f32) -> f32) {
        let mut x = super::EXP_FLUSH;
        while x <= 0.0 {
            let (got, want) = (fast_exp(x) as f64, (x as f64).exp());
            // The f32 product x log2(e) carries a relative error of |x| eps.
            assert!(
                (got - want).abs() <= 3e-7 * want * (x.abs() as f64).max(1.0),
                "exp({x}) = {got}, want {want}"
            );
            x += 0.013;
        }
        assert_eq!(fast_exp(super::EXP_FLUSH - 1e-3), 0.0);
        assert_eq!(fast_exp(-1e9), 0.0);
        // Never subnormal: the smallest value it returns is e^EXP_FLUSH.
        assert!(fast_exp(super::EXP_FLUSH) >= f32::MIN_POSITIVE * 1e10);
    }
}
