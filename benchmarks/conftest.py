"""Fixtures of the benchmark suite (``make bench``) and the writer of out/bench.json.

Each benchmark test stores its per-simulation time in ``RESULTS``; the last
test turns them into ratios against the generated simulator, all measured in
this one run, and writes ``out/bench.json`` and ``docs/BENCHMARKS.md``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the independent numpy model lives with the tests

RESULTS: dict = {"per_sim_s": {}, "batch": {}, "codegen_s": {}, "levers": {}, "dask": {},
                 "plants": {}, "side_by_side": {}}


@pytest.fixture(scope="session")
def results():
    return RESULTS


@pytest.fixture(scope="session")
def hand_c(tmp_path_factory):
    """benchmarks/hand_written.c compiled at -O3 into a temporary shared library."""
    import ctypes

    out = tmp_path_factory.mktemp("hand") / "libhand.so"
    subprocess.run(["cc", "-O3", "-fPIC", "-shared", "-o", str(out),
                    str(ROOT / "benchmarks" / "hand_written.c"), "-lm"], check=True)
    library = ctypes.CDLL(str(out))
    library.hand_simulate.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p]
    library.hand_simulate.restype = None
    return library
