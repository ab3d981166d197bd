"""The BCSDF interface from Python: the values are Rust's bit for bit, sampling follows the
pdf (chi-square), the albedo is the mean weight, and bad input raises the documented
exception with the command line's message."""

import math
import subprocess

import numpy as np
import pytest

import filum


def unit_rows(rng, n, dtype=np.float64):
    v = rng.normal(size=(n, 3))
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(dtype)


def cli_eval(path, rows, query, tmp_path):
    """The same query through `filum eval` (an .npy file in, an .npy file out)."""
    inp, out = tmp_path / f"in_{query}.npy", tmp_path / f"out_{query}.npy"
    np.save(inp, rows)
    report = filum.eval(path, inp, query=query, output=out)
    assert report["rows"] == len(rows)
    return np.load(out), report["columns"]


@pytest.mark.parametrize("which", ["table", "model"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_batches_equal_the_rust_values_bit_for_bit(files, which, dtype, tmp_path):
    b = filum.load(files[which])
    rng = np.random.default_rng(7)
    n = 5000
    wi, wo = unit_rows(rng, n, dtype), unit_rows(rng, n, dtype)
    u = rng.random((n, 3)).astype(dtype)
    u = np.minimum(u, np.nextafter(dtype(1), dtype(0)))
    # A strided view: the binding must read rows, not assume contiguous memory.
    ref, cols = cli_eval(files[which], np.hstack([wi, wo]).astype(np.float64), "eval", tmp_path)
    assert cols == ["f_r", "f_g", "f_b", "pdf"]
    f, p = b.eval(wi, wo), b.pdf(wi, wo)
    assert f.shape == (n, 3) and p.shape == (n,) and f.dtype == np.float64
    np.testing.assert_array_equal(f, ref[:, :3])
    np.testing.assert_array_equal(p, ref[:, 3])
    f2, p2 = b.eval_pdf(wi, wo)
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_array_equal(p2, p)

    ref, _ = cli_eval(files[which], np.hstack([wi, u]).astype(np.float64), "sample", tmp_path)
    swo, sw, sp = b.sample(wi, u)
    np.testing.assert_array_equal(swo, ref[:, 0:3])
    np.testing.assert_array_equal(sw, ref[:, 3:6])
    np.testing.assert_array_equal(sp, ref[:, 6])

    ref, _ = cli_eval(files[which], wi.astype(np.float64), "albedo", tmp_path)
    np.testing.assert_array_equal(b.albedo(wi), ref)


def test_strided_and_list_inputs_read_the_same_rows(files):
    b = filum.load(files["table"])
    rng = np.random.default_rng(3)
    wi, wo = unit_rows(rng, 100), unit_rows(rng, 100)
    wide = np.zeros((100, 6))
    wide[:, ::2] = wi
    np.testing.assert_array_equal(b.eval(wide[:, ::2], wo), b.eval(wi, wo))
    np.testing.assert_array_equal(b.eval(np.asfortranarray(wi), wo), b.eval(wi, wo))
    np.testing.assert_array_equal(b.eval(wi.tolist(), wo.tolist()), b.eval(wi, wo))


def bin_of(wo, n_t, n_p):
    """The (theta, phi) bin of each direction, bins equal in angle."""
    t = np.arccos(np.clip(wo[:, 2], -1, 1))
    i = np.minimum((t / math.pi * n_t).astype(int), n_t - 1)
    ph = np.mod(np.arctan2(wo[:, 1], wo[:, 0]), 2 * math.pi)
    j = np.minimum((ph / (2 * math.pi) * n_p).astype(int), n_p - 1)
    return i * n_p + j


def expected_mass(b, wi, n_t, n_p, sub=6):
    """The pdf integrated over each bin: sub x sub sub-cells, each its pdf at the centre times
    its exact solid angle (exact for a table whose cells the bins align with, and accurate
    for a smooth pdf)."""
    edges = np.linspace(0, math.pi, n_t * sub + 1)
    t = 0.5 * (edges[1:] + edges[:-1])
    dphi = 2 * math.pi / (n_p * sub)
    ph = dphi * (np.arange(n_p * sub) + 0.5)
    T, P = np.meshgrid(t, ph, indexing="ij")
    wo = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    p = b.pdf(np.repeat(wi[None], len(wo), axis=0), wo).reshape(n_t * sub, n_p * sub)
    solid = (np.cos(edges[:-1]) - np.cos(edges[1:]))[:, None] * dphi
    return (p * solid).reshape(n_t, sub, n_p, sub).sum(axis=(1, 3)).ravel()


@pytest.mark.parametrize("which", ["table", "model"])
def test_sampling_passes_a_chi_square_test_against_pdf(files, which):
    b = filum.load(files[which])
    rng = np.random.default_rng(11)
    n = 200_000
    # 10-degree bins, the table's cells.
    n_t, n_p = 18, 36
    for theta_i, phi_i in [(60, 20), (25, 200)]:
        t, p = math.radians(theta_i), math.radians(phi_i)
        wi = np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
        wo, w, pdf = b.sample(np.repeat(wi[None], n, axis=0), rng.random((n, 3)))
        assert np.all(pdf > 0)
        counts = np.bincount(bin_of(wo, n_t, n_p), minlength=n_t * n_p)
        expected = expected_mass(b, wi, n_t, n_p) * n
        assert abs(expected.sum() / n - 1) < 0.01, "the pdf integrates to 1"
        keep = expected >= 5
        chi2 = float(((counts[keep] - expected[keep]) ** 2 / expected[keep]).sum())
        dof = int(keep.sum()) - 1
        # Beyond 5 standard deviations of chi-square, or missing mass in the pooled bins.
        assert chi2 < dof + 5 * math.sqrt(2 * dof), f"{which} at {theta_i}: chi2 {chi2} dof {dof}"
        pooled = counts[~keep].sum()
        assert abs(pooled - expected[~keep].sum()) < 5 * math.sqrt(expected[~keep].sum() + 25)
        # The mean weight estimates the albedo.
        a = b.albedo(wi[None])[0]
        se = w.std(axis=0) / math.sqrt(n)
        assert np.all(np.abs(w.mean(axis=0) - a) < 5 * se + 1e-3 * a), (w.mean(axis=0), a)


def test_a_table_reads_back_as_an_array_with_its_metadata(files):
    values, meta = filum.read_table(files["table"])
    assert values.shape == (18, 36, 18, 36, 3) and values.dtype == np.float32
    np.testing.assert_array_equal(values, np.load(files["table"]))
    assert meta["res_deg"] == 10
    b = filum.load(files["model"])
    assert b.kind == "gmm" and b.meta is not None and b.can_sample
    with pytest.raises(TypeError, match="only tables have values"):
        b.values()


def stderr_message(binary, args):
    r = subprocess.run([str(binary), *args], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    return r.stderr.strip().removeprefix("filum: error: ")


def test_bad_input_raises_the_documented_exception_with_the_cli_message(files, tmp_path, binary):
    missing = tmp_path / "missing.filum"
    with pytest.raises(filum.FileError) as e:
        filum.load(missing)
    assert isinstance(e.value, OSError) and "missing.filum" in str(e.value)
    not_a_table = tmp_path / "notes.txt"
    not_a_table.write_text("hello")
    with pytest.raises(filum.InputError) as e:
        filum.check(not_a_table)
    assert isinstance(e.value, ValueError) and isinstance(e.value, filum.Error)
    with pytest.raises(filum.InputError) as bad_res:
        filum.tabulate(res=7, output=tmp_path / "x.filum")
    assert not (tmp_path / "x.filum").exists()
    if binary is not None:
        assert str(e.value) == stderr_message(binary, ["check", str(not_a_table)])
        assert str(bad_res.value) == stderr_message(
            binary, ["tabulate", "--res", "7", "-o", str(tmp_path / "x.filum")])
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        filum.check(files["table"], bogus=1)
    with pytest.raises(TypeError, match="takes 1 positional"):
        filum.check(files["table"], files["model"])
    b = filum.load(files["table"])
    with pytest.raises(filum.InputError, match=r"wi\[1\] = \(1, 1, 0\): not a unit vector"):
        b.eval([[0, 0, 1], [1, 1, 0]], [[0, 0, 1], [0, 0, 1]])
    with pytest.raises(TypeError, match="give N x 3 rows"):
        b.albedo(np.zeros((4, 2)))
    with pytest.raises(filum.InputError, match=r"u\[0\].*\[0, 1\)"):
        b.sample([[0, 0, 1]], [[0.5, 1.0, 0.2]])
    with pytest.raises(filum.InputError, match="1 rows against 2"):
        b.pdf([[0, 0, 1]], [[0, 0, 1], [0, 0, 1]])
    with pytest.raises(filum.InputError, match="sampler"):
        filum.load(files["table"], sampler="fast")


def test_ctrl_c_stops_a_command_and_leaves_no_file(tmp_path):
    import _thread
    import signal
    import threading
    import time

    # A process started in the background by a non-interactive shell (`cmd &`, as CI scripts
    # and nohup do) inherits SIGINT ignored; Python then installs no handler, and
    # interrupt_main() does nothing, so the command would run to its end. Ctrl-C's handler is
    # put back for the test, as an interactive session has it.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    out = tmp_path / "long.filum"
    try:
        timer = threading.Timer(1.0, _thread.interrupt_main)
        timer.start()
        t0 = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            filum.simulate(fiber="cotton", res=10, samples=10_000_000, output=out)
        assert time.monotonic() - t0 < 30
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [], "no temporary file is left behind"
    # The next command runs normally.
    assert filum.fibers()["fibers"]
