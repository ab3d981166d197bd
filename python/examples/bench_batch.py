"""Batched BCSDF queries from Python: nanoseconds per row for a million random direction
pairs (eval, pdf, sample, albedo), for a table and its mixture, against one row per call.

    OPENBLAS_NUM_THREADS=1 python python/examples/bench_batch.py [WORK_DIR]

(NumPy's BLAS threads spin on the same cores after np.linalg calls: keep them to one.)
"""

import pathlib
import sys
import time

import numpy as np

import filum


def best_of(f, repeats=3):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    work = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    table, model = work / "bench_t.filum", work / "bench_t.gmm"
    if not table.exists():
        filum.tabulate(model="chiang", res=10, sigma_a=(0.2, 0.5, 1.0), output=table)
    if not model.exists():
        filum.fit(table, components=8, output=model)
    rng = np.random.default_rng(0)
    n = 1_000_000

    def unit(n):
        v = rng.normal(size=(n, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    wi, wo, u = unit(n), unit(n), rng.random((n, 3))
    for path in [table, model]:
        b = filum.load(path)
        b.eval(wi[:1000], wo[:1000])
        b.sample(wi[:1000], u[:1000])
        for name, f, rows in [
            ("eval", lambda: b.eval(wi, wo), n),
            ("pdf", lambda: b.pdf(wi, wo), n),
            ("sample", lambda: b.sample(wi, u), n),
            ("albedo", lambda: b.albedo(wi[:100_000]), 100_000),
        ]:
            print(f"{b.kind:6s} {name:7s} {best_of(f) * 1e9 / rows:8.1f} ns per row")
        k = 2000
        t = time.perf_counter()
        for i in range(k):
            b.eval(wi[i:i + 1], wo[i:i + 1])
        print(f"{b.kind:6s} eval, one row per call: {(time.perf_counter() - t) / k * 1e9:8.0f} ns per call")


if __name__ == "__main__":
    main()
