"""Fixtures shared by the tests of the Python package: a small dyed table and its mixture,
made once per session with the package itself."""

import os
import pathlib

import pytest

import filum

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("filum")
    table = d / "dyed.filum"
    filum.tabulate(model="chiang", res=10, eta=1.55, beta_m=0.3, beta_n=0.3,
                   sigma_a=(0.2, 0.5, 1.0), output=table)
    model = d / "dyed.gmm"
    filum.fit(table, components=4, incoming_res=30, output=model)
    return {"dir": d, "table": table, "model": model}


@pytest.fixture(scope="session")
def binary():
    """The filum binary built by `cargo build --release` (None when it has not been)."""
    exe = REPO / "target" / "release" / "filum"
    return exe if exe.is_file() and os.access(exe, os.X_OK) else None
