"""A Mitsuba 3 BSDF plugin: ``import filum.mitsuba`` registers the BSDF type ``filum``, which
shades Mitsuba's curve shapes (``linearcurve``, ``bsplinecurve``) with any filum BCSDF file
(a table, a Gaussian-mixture model, an analytic fiber TOML, a family folder)::

    import mitsuba as mi
    mi.set_variant("scalar_rgb")          # or llvm_ad_rgb
    import filum.mitsuba
    fiber = {"type": "linearcurve", "filename": "fiber.txt",
             "bsdf": {"type": "filum", "filename": "cotton.gmm"}}

Parameters of the plugin:

- ``filename`` (string): the BCSDF file or folder.
- ``sampler`` (string, "cdf" or "alias"): how a table samples (default "cdf").
- ``up`` (3 floats, default 0 0 1): the world direction that fixes the fiber's azimuth: the
  fiber frame's +x, the cross-section's reference axis, is ``up`` made perpendicular to the
  tangent (another axis where the fiber runs along ``up``). It matters for fibers that are
  not round (silk, nylon, cotton); a round fiber looks the same whatever it is.

The fiber frame at a hit: +z is the curve's tangent (Mitsuba's shading frame ``s`` on
curves, pointing the way the control points run), +x as above, +y = z cross x.

Coupling (docs/render.md, "the coupling of a far-field BCSDF to a ray"): the radiance leaving
a fiber towards the viewer ``v`` is ``L(v) = integral f(v, l) L_i(l) dl`` with no cosine
(the projected widths cancel by reciprocity), so Mitsuba's ``eval(si.wi = v, wo = l)`` returns
filum's ``eval(v, l)`` and ``sample`` draws ``l`` with filum's ``sample(v, u)``. A lossless
fiber in a white furnace shows radiance 1. The far-field model has no position across the
width: where on the tube a ray lands does not change its value. The curve's radius is the
fiber's: a fiber whose cross-section is not round keeps its BCSDF but gets a round silhouette
(filum's own renderer covers a proxy stochastically instead). Only radiance transport
(path tracing from the camera) is supported.

Whole Dr.Jit arrays go to Rust in one call: in a JIT variant the plugin turns off symbolic
loops and calls (``dr.JitFlag.SymbolicLoops``, ``SymbolicCalls``) so that Mitsuba hands it
evaluated arrays, one wavefront at a time.
"""

import mitsuba as mi
import drjit as dr
import numpy as np

import filum

__all__ = ["bsdf_class", "register"]

_LAST_BELOW_ONE = np.nextafter(1.0, 0.0)


def _scalar() -> bool:
    return mi.variant().startswith("scalar")


def _rows(v) -> np.ndarray:
    """A Dr.Jit 3-vector (one lane or many) as (N, 3) float64 rows."""
    a = np.array(v, dtype=np.float64)
    return a.reshape(1, 3) if a.ndim == 1 else np.ascontiguousarray(a.T)


def _lanes(v) -> np.ndarray:
    return np.atleast_1d(np.array(v, dtype=np.float64))


def _unit_or_axis(a: np.ndarray):
    """Rows renormalised in double precision (Mitsuba works in single); rows that are not
    directions (inactive lanes hold anything) become +z and are reported as invalid."""
    n = np.linalg.norm(a, axis=1)
    ok = np.isfinite(n) & (n > 0.5)
    out = np.where(ok[:, None], a / np.where(ok, n, 1.0)[:, None], [0.0, 0.0, 1.0])
    return out, ok


def _vector(cls, a: np.ndarray):
    if _scalar():
        return cls(*(float(x) for x in a[0]))
    return cls(*(mi.Float(np.ascontiguousarray(a[:, k], dtype=np.float32)) for k in range(3)))


def _float(a: np.ndarray):
    return mi.Float(float(a[0])) if _scalar() else mi.Float(a.astype(np.float32))


class _FilumBSDFMethods:
    """A filum BCSDF as a Mitsuba BSDF on curves (see the module's documentation). Made a
    subclass of each variant's ``mi.BSDF`` by :func:`bsdf_class`: every Mitsuba variant has
    its own base class."""

    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        if not "filename" in props:
            raise filum.InputError("the filum BSDF needs a 'filename' (a BCSDF file or folder)")
        self.filename = str(props["filename"])
        sampler = str(props["sampler"]) if "sampler" in props else "cdf"
        self.bcsdf = filum.load(self.filename, sampler=sampler)
        if not self.bcsdf.can_sample:
            raise filum.InputError(
                f"{self.filename}: a {self.bcsdf.kind} cannot be sampled; give a table or a model")
        up = np.array(props["up"], dtype=np.float64) if "up" in props else np.array([0.0, 0.0, 1.0])
        if not (np.all(np.isfinite(up)) and np.linalg.norm(up) > 0):
            raise filum.InputError(f"up = {up.tolist()}: must be a non-zero direction")
        self.up = up / np.linalg.norm(up)
        self.m_flags = (mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.GlossyTransmission
                        | mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
                        | mi.BSDFFlags.NonSymmetric)
        self.m_components = [self.m_flags]

    # The fiber frame of each lane, as numpy rows: x, y, z (= the tangent) in world space.
    def _frames(self, si):
        t = _rows(si.sh_frame.s)
        t /= np.linalg.norm(t, axis=1, keepdims=True).clip(1e-30)
        x = self.up - (t @ self.up)[:, None] * t
        # Along `up` itself: the world axis least aligned with the tangent.
        bad = np.linalg.norm(x, axis=1) < 1e-3
        if np.any(bad):
            alt = np.eye(3)[np.argmin(np.abs(t[bad]), axis=1)]
            x[bad] = alt - np.sum(alt * t[bad], axis=1)[:, None] * t[bad]
        x /= np.linalg.norm(x, axis=1, keepdims=True).clip(1e-30)
        y = np.cross(t, x)
        return x, y, t

    def _to_fiber(self, si, local, frames):
        w = _rows(si.to_world(local))
        x, y, t = frames
        return np.stack([np.sum(w * x, 1), np.sum(w * y, 1), np.sum(w * t, 1)], axis=1)

    def _directions(self, si, wo, active):
        frames = self._frames(si)
        v, ok_v = _unit_or_axis(self._to_fiber(si, si.wi, frames))
        l, ok_l = _unit_or_axis(self._to_fiber(si, wo, frames))
        ok = ok_v & ok_l & (_lanes(active) > 0)
        return v, l, ok

    def eval(self, ctx, si, wo, active=True):
        v, l, ok = self._directions(si, wo, active)
        f = self.bcsdf.eval(v, l) * ok[:, None]
        return _vector(mi.Color3f, f)

    def pdf(self, ctx, si, wo, active=True):
        v, l, ok = self._directions(si, wo, active)
        return _float(self.bcsdf.pdf(v, l) * ok)

    def eval_pdf(self, ctx, si, wo, active=True):
        v, l, ok = self._directions(si, wo, active)
        f, p = self.bcsdf.eval_pdf(v, l)
        return _vector(mi.Color3f, f * ok[:, None]), _float(p * ok)

    def sample(self, ctx, si, sample1, sample2, active=True):
        frames = self._frames(si)
        v, ok = _unit_or_axis(self._to_fiber(si, si.wi, frames))
        ok &= _lanes(active) > 0
        s2 = _rows(mi.Vector3f(sample2.x, sample2.y, sample1))
        u = np.clip(np.nan_to_num(s2), 0.0, _LAST_BELOW_ONE)
        l, weight, pdf = self.bcsdf.sample(v, u)
        ok &= pdf > 0
        x, y, t = frames
        world = l[:, :1] * x + l[:, 1:2] * y + l[:, 2:3] * t
        world[~ok] = [0.0, 0.0, 1.0]
        bs = mi.BSDFSample3f()
        bs.wo = si.to_local(_vector(mi.Vector3f, world))
        bs.pdf = _float(pdf * ok)
        bs.eta = 1.0
        bs.sampled_component = mi.UInt32(0)
        bs.sampled_type = dr.select(mi.Frame3f.cos_theta(bs.wo) > 0,
                                    mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                    mi.UInt32(+mi.BSDFFlags.GlossyTransmission))
        return bs, _vector(mi.Color3f, weight * ok[:, None])

    def traverse(self, callback):
        pass

    def to_string(self):
        return f"FilumBSDF[filename={self.filename!r}, kind={self.bcsdf.kind!r}]"


_CLASSES = {}


def bsdf_class():
    """The plugin's class for the current Mitsuba variant."""
    v = mi.variant()
    if v not in _CLASSES:
        # nanobind's classes take a single base: copy the methods instead of mixing in.
        body = {k: a for k, a in vars(_FilumBSDFMethods).items()
                if k not in ("__dict__", "__weakref__")}
        _CLASSES[v] = type("FilumBSDF", (mi.BSDF,), body)
    return _CLASSES[v]


def register():
    """Registers the ``filum`` BSDF type with the current Mitsuba variant (done on import;
    call it again after ``mi.set_variant`` switches to another variant)."""
    if not _scalar():
        dr.set_flag(dr.JitFlag.SymbolicLoops, False)
        dr.set_flag(dr.JitFlag.SymbolicCalls, False)
    cls = bsdf_class()
    mi.register_bsdf("filum", lambda props: cls(props))


if mi.variant() is None:
    raise ImportError("filum.mitsuba: choose a Mitsuba variant first (mi.set_variant(\"scalar_rgb\"))")
register()
