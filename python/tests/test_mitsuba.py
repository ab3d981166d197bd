"""The Mitsuba 3 plugin: Mitsuba loads it and renders a fiber drawn as a curve; a lossless
fiber in a white furnace shows radiance 1 within the noise; and Mitsuba and filum's own
renderer give the same mean radiance for the same one-fiber scene."""

import math

import numpy as np
import pytest

import filum

mi = pytest.importorskip("mitsuba")


def use_variant(variant):
    try:
        mi.set_variant(variant)
    except (ImportError, AttributeError) as e:
        pytest.skip(f"Mitsuba variant {variant} unavailable here: {e}")
    import filum.mitsuba as fm

    fm.register()


VARIANTS = ["scalar_rgb", "llvm_ad_rgb"]


@pytest.fixture(scope="module")
def lossless(tmp_path_factory):
    """Bright polyester without dye: round and clear, so every path leaves with all its
    energy, and a forward-only table (no reciprocal estimates, which are exact only in
    expectation) has albedo 1 in every incoming cell."""
    d = tmp_path_factory.mktemp("mitsuba")
    t = d / "polyester.filum"
    filum.simulate(fiber="polyester", res=30, samples=4000, reciprocity="off", output=t)
    assert abs(filum.check(t)["albedo"]["min"] - 1) < 1e-3
    return t


def one_fiber_scene(tmp_path, bsdf, env, sphere_light, width, height, spp, shape="linearcurve"):
    """filum's built-in `one-fiber` scene in Mitsuba: the same camera, lights and fiber (a
    400 um long, 40 um thick straight fiber along x). `bsdf` is a filum file or a Mitsuba
    BSDF dict."""
    if not isinstance(bsdf, dict):
        bsdf = {"type": "filum", "filename": str(bsdf)}
    curve = tmp_path / f"{shape}.txt"
    if shape == "linearcurve":
        curve.write_text("-200 0 0 20\n200 0 0 20\n")
    else:
        # A gently bent fiber: five B-spline control points.
        curve.write_text("".join(f"{-200 + 100 * k} 0 {30 * math.sin(k)} 20\n" for k in range(5)))
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "sensor": {
            "type": "perspective", "fov": 30, "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=[0, -700, 180], target=[0, 0, 0], up=[0, 0, 1]),
            "film": {"type": "hdrfilm", "width": width, "height": height,
                     "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "env": {"type": "constant", "radiance": {"type": "rgb", "value": env}},
        "fiber": {"type": shape, "filename": str(curve),
                  "bsdf": bsdf},
    }
    if sphere_light:
        scene["light"] = {"type": "sphere", "center": [300, -900, 1200], "radius": 150,
                          "emitter": {"type": "area",
                                      "radiance": {"type": "rgb", "value": 60.0}}}
    return mi.load_dict(scene)


@pytest.mark.parametrize("shape", ["linearcurve", "bsplinecurve"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_a_lossless_fiber_in_a_white_furnace_shows_radiance_one(variant, shape, lossless, tmp_path):
    use_variant(variant)
    scene = one_fiber_scene(tmp_path, lossless, 1.0, False, 64, 32, 32, shape)
    img = np.array(mi.render(scene, seed=1))
    # The pixels the fiber covers: those a black fiber turns black.
    black = one_fiber_scene(
        tmp_path, {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}},
        1.0, False, 64, 32, 4, shape)
    covered = np.array(mi.render(black, seed=2))[..., 0] < 1e-6
    assert covered.sum() > 30, "the fiber fills pixels"
    on = img[covered].mean(axis=1)
    se = on.std() / math.sqrt(on.size)
    assert on.std() > 0, "the fiber's pixels are noisy: light is scattered, not passed"
    assert abs(on.mean() - 1) < 5 * se + 1e-3, (on.mean(), se)
    assert np.all(np.abs(on - 1) < 8 * on.std() + 1e-3)
    # Pixels beside the fiber see the furnace directly.
    np.testing.assert_allclose(img[~covered & (np.abs(img[..., 0] - 1) > 0)].mean(), 1, atol=0.05)


@pytest.mark.parametrize("variant", VARIANTS)
def test_mitsuba_and_filums_renderer_agree_on_the_one_fiber_scene(variant, files, tmp_path):
    use_variant(variant)
    w, h, spp, seeds = 64, 32, 8, 6
    scene = one_fiber_scene(tmp_path, files["table"], 0.1, True, w, h, spp)
    m = np.array([np.array(mi.render(scene, seed=s)).mean(axis=(0, 1)) for s in range(seeds)])
    f = np.array([
        filum.render(scene="one-fiber", bcsdf=files["table"], size=f"{w}x{h}", spp=spp,
                     seed=s, quiet=True, output=tmp_path / f"r{s}.exr")["mean_radiance"]
        for s in range(seeds)
    ])
    se = np.sqrt(m.var(axis=0, ddof=1) / seeds + f.var(axis=0, ddof=1) / seeds)
    z = (m.mean(axis=0) - f.mean(axis=0)) / se
    # Six renders each: Student's t with about 10 degrees of freedom; 4.5 is p < 0.002.
    assert np.all(np.abs(z) < 4.5), (m.mean(axis=0), f.mean(axis=0), se)
    # The fiber's own signal (what it adds to the dim background, 0.1) is far above the
    # noise, so agreement is not the background agreeing with itself.
    assert np.all(np.abs(m.mean(axis=0) - 0.1) > 10 * se)
    # The figures, for the log (pytest -s).
    print("mitsuba", m.mean(axis=0), "filum", f.mean(axis=0), "se", se)


def test_bad_plugin_parameters_raise_with_the_file_named(tmp_path):
    use_variant("scalar_rgb")
    with pytest.raises(Exception, match="missing.filum"):
        mi.load_dict({"type": "filum", "filename": str(tmp_path / "missing.filum")})
