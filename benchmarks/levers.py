"""The levers of the generated code, measured one by one (``make bench``).

Each variant is built into a temporary folder from the same graphs of the
benchmark's structure, with one lever switched at a time:

* scalar simulator: CasADi's C as it comes (``-O3``), then the build flags
  (``-fno-math-errno``, hidden visibility), then the hoisting of parameter-only
  subexpressions, then ``wmrgen_tanh`` -- the last is what ``wmrgen codegen`` builds;
* batch: the signals kernel judged by the Tracker in numpy (what a sweep did
  before), the metrics kernel with libmvec's tanh and 256-bit vectors, then with
  ``wmrgen_tanh``, then with 512-bit vectors -- the last is what sweeps use.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
import time
from pathlib import Path

import numpy as np

from wmrgen.codegen._batch import (BATCH_FLAGS, METRICS_SYMBOL, REDUCTIONS, batch_data,
                                   batch_functions, batch_source)
from wmrgen.codegen._build import DEFAULT_FLAGS
from wmrgen.codegen._compiler import find_compiler
from wmrgen.codegen._compiled import CompiledFunction
from wmrgen.codegen._generate import generate_sources
from wmrgen.model import CHUNK_LENGTHS, library_functions, simulator_name
from wmrgen.model._closed_loop import hoisted, simulator_functions

#: The flags of CasADi's C as a user would compile it first.
PLAIN_FLAGS = ("-O3", "-fPIC", "-shared")
BATCH_256 = tuple(f for f in BATCH_FLAGS if not f.startswith("-mprefer-vector-width"))
#: libm calls counted per step in the generated C.
CALLS = ("sin", "cos", "tanh", "wmrgen_tanh", "exp", "atan2", "atanh", "sqrt")


def _step(structure):
    return next(f for f in library_functions(structure) if f.name() == "step")


def scalar_library(structure, directory: Path, hoist: bool, fast_tanh: bool, flags) -> dict:
    """The horizon simulators of ``structure`` built with one set of levers."""
    directory.mkdir(parents=True, exist_ok=True)
    source, _ = generate_sources(simulator_functions(_step(structure), hoist), directory,
                                 "variant", fast_tanh=fast_tanh)
    library = directory / "libvariant.so"
    subprocess.run([find_compiler(), *flags, "-o", str(library), str(source), "-lm"], check=True)
    loaded = ctypes.CDLL(str(library))
    return {n: CompiledFunction(loaded, simulator_name(n)) for n in CHUNK_LENGTHS}


def run_scalar(simulators: dict, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
    """Signals (n_points, n_signals) of one run through the chunk simulators."""
    n_signals = simulators[1].shapes_out[1][0]
    y = np.empty((n_points, n_signals))
    X, offset = X0, 0
    for length in CHUNK_LENGTHS:
        while n_points - offset >= length:
            states = np.empty((length, len(X0)))
            simulators[length].call_checked([X, np.array([float(offset)]), p],
                                            [states, y[offset:offset + length]])
            X, offset = states[-1].copy(), offset + length
    return y


def scalar_variants(structure, root: Path) -> dict:
    """name -> simulators, each adding one lever to the one before."""
    return {
        "CasADi C, -O3": scalar_library(structure, root / "a", False, False, PLAIN_FLAGS),
        "+ -fno-math-errno, hidden visibility": scalar_library(structure, root / "b", False,
                                                               False, DEFAULT_FLAGS),
        "+ parameter-only subexpressions hoisted": scalar_library(structure, root / "c", True,
                                                                  False, DEFAULT_FLAGS),
        "+ wmrgen_tanh (what codegen builds)": scalar_library(structure, root / "d", True, True,
                                                              DEFAULT_FLAGS),
    }


def calls_per_step(structure, directory: Path, fast_tanh: bool) -> dict[str, int]:
    """libm calls in the generated C of the simulators' step (the step with its
    parameter-only parts hoisted out; wmrgen_tanh's own exp apart)."""
    directory.mkdir(parents=True, exist_ok=True)
    _, core = hoisted(_step(structure))
    source, _ = generate_sources([core], directory, "step", fast_tanh=fast_tanh)
    text = source.read_text()
    if fast_tanh:  # the template's own exp is one per wmrgen_tanh call
        text = text[text.index("static inline double wmrgen_tanh"):]
        text = text[text.index("\n}\n") + 3:]
    counts = {name: len(re.findall(rf"(?<![A-Za-z0-9_]){name}\(", text)) for name in CALLS}
    return {name: count for name, count in counts.items() if count}


class MetricsKernel:
    """One compiled variant of the batch metrics kernel."""

    def __init__(self, structure, directory: Path, fast_tanh: bool, flags):
        directory.mkdir(parents=True, exist_ok=True)
        source = directory / "kernel.c"
        source.write_text(batch_source(batch_functions(structure), batch_data(structure),
                                       fast_tanh))
        compiler = find_compiler()
        subprocess.run([compiler, *flags, "-c", "-o", str(directory / "kernel.o"), str(source)],
                       check=True)
        subprocess.run([compiler, "-shared", "-o", str(directory / "kernel.so"),
                        str(directory / "kernel.o"), "-lm"], check=True)
        self._fn = getattr(ctypes.CDLL(str(directory / "kernel.so")), METRICS_SYMBOL)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 2 + [ctypes.c_longlong] * 5 + [ctypes.c_void_p]

    def __call__(self, poses: np.ndarray, P: np.ndarray, n_points: int, windows) -> np.ndarray:
        poses, P = np.ascontiguousarray(poses), np.ascontiguousarray(P)
        out = np.empty((len(poses), len(REDUCTIONS)))
        if self._fn(poses.ctypes.data, P.ctypes.data, n_points, *windows, len(poses),
                    out.ctypes.data):
            raise RuntimeError("metrics kernel failed")
        return out


def batch_variants(structure, root: Path) -> dict:
    return {
        "metrics in the kernel, libmvec tanh, 256-bit": MetricsKernel(structure, root / "k1",
                                                                      False, BATCH_256),
        "+ wmrgen_tanh": MetricsKernel(structure, root / "k2", True, BATCH_256),
        "+ 512-bit vectors (what sweeps use)": MetricsKernel(structure, root / "k3", True,
                                                             BATCH_FLAGS),
    }


def best_of(function, rounds: int) -> float:
    """Minimum wall time [s] of ``rounds`` calls."""
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
