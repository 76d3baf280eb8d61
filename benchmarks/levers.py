"""The levers of the generated code, measured one by one (``make bench``).

Each variant is built into a temporary folder from the same graphs of the
benchmark's structure, with one lever switched at a time:

* scalar simulator: CasADi's C as it comes (``-O3``, nested horizon simulators of the
  step), then the build flags (``-fno-math-errno``, hidden visibility), then the
  hoisting of parameter-only subexpressions, then ``wmrgen_tanh``, then the reference
  carried between steps (once per distinct time), then one C loop over the step in
  place of the nested horizons, then the normaliser from one exp -- the last is what
  ``wmrgen codegen`` builds;
* batch: the signals kernel judged by the Tracker in numpy (what a sweep did
  before), the metrics kernel with libmvec's tanh and 256-bit vectors, then with
  ``wmrgen_tanh``, then with 512-bit vectors, then with the reference tabulated
  once per call for runs that share the path -- the last is what sweeps use.
"""

from __future__ import annotations

import contextlib
import ctypes
import re
import subprocess
import time
from pathlib import Path

import casadi as ca
import numpy as np

from wmrgen.codegen._batch import (BATCH_FLAGS, METRICS_SYMBOL, REDUCTIONS, batch_data,
                                   batch_functions, batch_source)
from wmrgen.codegen._build import DEFAULT_FLAGS, _library_source
from wmrgen.codegen._simulate_loop import SIMULATE_SYMBOL, rule_data
from wmrgen.codegen._compiler import find_compiler
from wmrgen.codegen._compiled import CompiledFunction
from wmrgen.codegen._generate import generate_sources
from wmrgen.model import CHUNK_LENGTHS, simulator_name
from wmrgen.model._closed_loop import (hoisted, simulation_functions, simulator_functions,
                                      step_function)
from wmrgen.model._normaliser import codegen_forms

#: The flags of CasADi's C as a user would compile it first.
PLAIN_FLAGS = ("-O3", "-fPIC", "-shared")
BATCH_256 = tuple(f for f in BATCH_FLAGS if not f.startswith("-mprefer-vector-width"))
#: libm calls counted per step in the generated C.
CALLS = ("sin", "cos", "tanh", "wmrgen_tanh", "exp", "atan2", "atanh", "sqrt")


def _plain_functions(structure, hoist: bool) -> tuple:
    """(timed_at, derived, step_core) of the plain step, which evaluates the reference
    at all three RK4 stage times (nothing carried): the lever before
    :func:`~wmrgen.model._closed_loop.carried_step_functions`."""
    step = step_function(structure.assemble())  # the model's forms (no codegen rewrite)
    X, k, p = step.sx_in()
    R = ca.SX.sym("R", 0)
    X_next, y = step.call([X, k, p])
    carried = ca.Function("carried_step", [X, R, k, p], [X_next, ca.SX(0, 1), y],
                          ["X", "R", "k", "p"], ["X_next", "R_next", "y"])
    at_grid = ca.Function("timed_at", [k, p], [ca.SX(0, 1)], ["k", "p"], ["R"])
    if hoist:
        derived, core = hoisted(carried)
    else:
        derived = ca.Function("derived", [p], [ca.SX(0, 1)], ["p"], ["q"])
        core = ca.Function("step_core", [X, R, k, p, ca.SX.sym("q", 0)], carried.call([X, R, k, p]),
                           ["X", "R", "k", "p", "q"], ["X_next", "R_next", "y"])
    return at_grid, derived, core


class Horizons:
    """A variant built as the horizon simulators (simulate_1000 ... simulate_1, nested
    CasADi functions) of ``functions``, run chunk by chunk from Python."""

    def __init__(self, functions, directory: Path, fast_tanh: bool, flags):
        directory.mkdir(parents=True, exist_ok=True)
        source, _ = generate_sources(simulator_functions(functions), directory, "variant",
                                     fast_tanh=fast_tanh)
        library = directory / "libvariant.so"
        subprocess.run([find_compiler(), *flags, "-o", str(library), str(source), "-lm"],
                       check=True)
        loaded = ctypes.CDLL(str(library))
        self.simulators = {n: CompiledFunction(loaded, simulator_name(n)) for n in CHUNK_LENGTHS}

    def __call__(self, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
        """Signals (n_points, n_signals) of one run."""
        n_signals = self.simulators[1].shapes_out[1][0]
        y = np.empty((n_points, n_signals))
        X, offset = X0, 0
        for length in CHUNK_LENGTHS:
            while n_points - offset >= length:
                states = np.empty((length, len(X0)))
                self.simulators[length].call_checked([X, np.array([float(offset)]), p],
                                                     [states, y[offset:offset + length]])
                X, offset = states[-1].copy(), offset + length
        return y


class Loop:
    """A variant built as codegen builds it: the C loop over step_core (wmrgen_simulate)."""

    def __init__(self, structure, directory: Path, rewrites: bool):
        directory.mkdir(parents=True, exist_ok=True)
        with codegen_forms() if rewrites else contextlib.nullcontext():
            functions = simulation_functions(structure.assemble())
        library = directory / "libloop.so"
        source = _library_source(functions, directory,
                                 rule_data(structure.assemble().signal_names))
        subprocess.run([find_compiler(), *DEFAULT_FLAGS, "-o", str(library), str(source), "-lm"],
                       check=True)
        self._run = getattr(ctypes.CDLL(str(library)), SIMULATE_SYMBOL)
        self._run.restype = ctypes.c_int
        self._run.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_longlong,
                              ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._n_signals = functions[2].size1_out(2)

    def __call__(self, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
        X0, p = np.ascontiguousarray(X0, dtype=float).ravel(), np.ascontiguousarray(p, dtype=float)
        y, X_end = np.empty((n_points, self._n_signals)), np.empty_like(X0)
        if self._run(X0.ctypes.data, 0.0, n_points, p.ctypes.data, X_end.ctypes.data,
                     y.ctypes.data):
            raise RuntimeError("wmrgen_simulate failed")
        return y


def scalar_variants(structure, root: Path) -> dict:
    """name -> a run of one scenario, each variant adding one lever to the one before."""
    carried = simulation_functions(structure.assemble())
    return {
        "CasADi C, -O3, nested horizon simulators": Horizons(
            _plain_functions(structure, False), root / "a", False, PLAIN_FLAGS),
        "+ -fno-math-errno, hidden visibility": Horizons(
            _plain_functions(structure, False), root / "b", False, DEFAULT_FLAGS),
        "+ parameter-only subexpressions hoisted": Horizons(
            _plain_functions(structure, True), root / "c", False, DEFAULT_FLAGS),
        "+ wmrgen_tanh": Horizons(_plain_functions(structure, True), root / "d", True,
                                  DEFAULT_FLAGS),
        "+ the reference once per distinct time (carried)": Horizons(carried, root / "e", True,
                                                                     DEFAULT_FLAGS),
        "+ one C loop over the step": Loop(structure, root / "f", False),
        "+ the normaliser from one exp (what codegen builds)": Loop(structure, root / "g", True),
    }


def calls_per_step(structure, directory: Path, fast_tanh: bool) -> dict[str, int]:
    """libm calls in the generated C of the simulators' step (step_core: the parameter-
    only parts hoisted, the reference carried; wmrgen_tanh's own exp apart)."""
    directory.mkdir(parents=True, exist_ok=True)
    with codegen_forms():
        core = simulation_functions(structure.assemble())[2]
    source, _ = generate_sources([core], directory, "step", fast_tanh=fast_tanh)
    text = source.read_text()
    if fast_tanh:  # the template's own exp is one per wmrgen_tanh call
        text = text[text.index("static inline double wmrgen_tanh"):]
        text = text[text.index("\n}\n") + 3:]
    counts = {name: len(re.findall(rf"(?<![A-Za-z0-9_]){name}\(", text)) for name in CALLS}
    return {name: count for name, count in counts.items() if count}


class MetricsKernel:
    """One compiled variant of the batch metrics kernel."""

    def __init__(self, structure, directory: Path, fast_tanh: bool, flags, tables: bool = True):
        directory.mkdir(parents=True, exist_ok=True)
        source = directory / "kernel.c"
        functions = batch_functions(structure)  # step, initial state, then the tables'
        source.write_text(batch_source(functions if tables else functions[:2],
                                       batch_data(structure), fast_tanh))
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
        "metrics in the kernel, libmvec tanh, 256-bit": MetricsKernel(
            structure, root / "k1", False, BATCH_256, tables=False),
        "+ wmrgen_tanh": MetricsKernel(structure, root / "k2", True, BATCH_256, tables=False),
        "+ 512-bit vectors": MetricsKernel(structure, root / "k3", True, BATCH_FLAGS,
                                           tables=False),
        "+ the reference tabulated once per call (what sweeps use)": MetricsKernel(
            structure, root / "k4", True, BATCH_FLAGS),
    }


def best_of(function, rounds: int) -> float:
    """Minimum wall time [s] of ``rounds`` calls."""
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
