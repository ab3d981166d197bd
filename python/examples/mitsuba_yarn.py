"""A small yarn rendered in Mitsuba 3 with the filum BSDF plugin: 19 fibers twisted around
an axis, drawn as Mitsuba curves, under a dim sky and a sun-like sphere light.

    python python/examples/mitsuba_yarn.py                      # a dyed tabulated fiber
    python python/examples/mitsuba_yarn.py --bcsdf cotton.gmm   # any filum BCSDF file
    python python/examples/mitsuba_yarn.py --variant llvm_ad_rgb --spp 256 -o yarn.png

Without --bcsdf it tabulates the analytic Chiang fiber with a red dye at 10 degrees (a few
seconds) into the output's folder.
"""

import argparse
import importlib
import math
import pathlib
import time

import numpy as np

import filum


def yarn_fibers(length=600.0, fiber_radius=9.0, twist_per_um=1 / 500, points=80):
    """Centre lines of 19 fibers in a hexagonal bundle twisted along x: rows of x y z r."""
    rings = [(0.0, 1), (2.1 * fiber_radius, 6), (4.1 * fiber_radius, 12)]
    fibers = []
    for rho, count in rings:
        for k in range(count):
            phase = 2 * math.pi * k / count
            x = np.linspace(-length / 2, length / 2, points)
            a = phase + 2 * math.pi * twist_per_um * x
            fibers.append(np.stack(
                [x, rho * np.cos(a), rho * np.sin(a), np.full_like(x, fiber_radius)], axis=1))
    return fibers


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bcsdf", help="a filum table, model, fiber TOML or family folder")
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--size", default="480x240", help="WIDTHxHEIGHT")
    ap.add_argument("-o", "--output", default="mitsuba_yarn.png")
    a = ap.parse_args()
    out = pathlib.Path(a.output).resolve()
    work = out.parent
    bcsdf = a.bcsdf
    if bcsdf is None:
        bcsdf = work / "red_fiber.filum"
        if not bcsdf.exists():
            filum.tabulate(model="chiang", res=10, eta=1.55, beta_m=0.25, beta_n=0.3,
                           sigma_a=(0.15, 1.2, 1.6), output=bcsdf)

    import mitsuba as mi

    mi.set_variant(a.variant)
    importlib.import_module("filum.mitsuba")  # registers the "filum" BSDF type

    width, height = (int(v) for v in a.size.split("x"))
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 12},
        "sensor": {
            "type": "perspective", "fov": 24, "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=[0, -900, 260], target=[0, 0, 0], up=[0, 0, 1]),
            "film": {"type": "hdrfilm", "width": width, "height": height},
            "sampler": {"type": "independent", "sample_count": a.spp},
        },
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 0.15}},
        "sun": {"type": "sphere", "center": [400, -1200, 1500], "radius": 200,
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 40.0}}},
    }
    bsdf = {"type": "filum", "filename": str(bcsdf)}
    for i, f in enumerate(yarn_fibers()):
        path = work / f"yarn_fiber_{i:02d}.txt"
        np.savetxt(path, f, fmt="%.4f")
        scene[f"fiber_{i:02d}"] = {"type": "linearcurve", "filename": str(path), "bsdf": bsdf}
    t0 = time.time()
    img = mi.render(mi.load_dict(scene))
    seconds = time.time() - t0
    mi.util.write_bitmap(str(out), img)
    print(f"{out}: {width}x{height}, {a.spp} spp, {a.variant}, {seconds:.1f} s, BCSDF {bcsdf}")


if __name__ == "__main__":
    main()
