"""Helpers for wmrgen's tests and benchmarks, not for the product.

The product's batch library (:mod:`wmrgen.codegen._batch`) keeps only the
metrics of each run. To check it, the emitter and the scalar simulator
against each other, tests need every signal of a batch of runs:
:func:`load_signal_batch` builds a small library of its own,
``simulate_batch``, emitted by the same SIMD emitter from the same step graph,
with the same tanh and flags, through the same build cache (its own key).
"""

from __future__ import annotations

import ctypes
import hashlib
import inspect
import sys
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from ._locations import default_build_root
from .codegen._batch import BATCH_FLAGS, LANES, _emitter_digest, batch_functions, lane_loops, padded
from .codegen._build import Build, Generator, build_library
from .codegen._cache import built_and_loaded
from .codegen._compiled import load_compiled
from .codegen._generate import with_fast_tanh
from .codegen._library import about, source_digest
from .codegen._templates import render, text_of
from .model import Structure

SYMBOL = "simulate_batch"
SOURCE_NAME = "wmrgen_signals"


def emit_simulator(step: ca.Function, symbol: str = SYMBOL) -> str:
    """C of ``symbol(X0, p, k0, n_points, n_runs, y, X_end)`` for a step function
    ``(X[nx], k, p[np]) -> (X_next[nx], y[ny])`` (``templates/batch_simulator.c.in``).

    Layout: X0, X_end (n_runs x nx) and p (n_runs x np) run-major; y is
    (n_points x ny x n_runs), so each step writes every signal for LANES
    neighbouring runs contiguously. ``n_runs`` must be a multiple of LANES.
    """
    body = lane_loops(step, ("X", "K", "P"), ("Xn", "yk[{} * n_runs + b0 + i]"))
    return render("batch_simulator.c.in", symbol=symbol, step=step.name(), lanes=LANES,
                  nx=step.size1_in(0), n_p=step.size1_in(2), n_y=step.size1_out(1),
                  w_step=step.sz_w(), body=body)


def _write_source(functions, directory: Path, data) -> Path:
    (step,) = functions
    source = directory / (SOURCE_NAME + ".c")
    source.write_text(with_fast_tanh(emit_simulator(step)))
    return source


def _digest() -> str:
    """Hash of this module, the batch emitter and the template: what shapes the C."""
    text = (inspect.getsource(sys.modules[__name__]) + _emitter_digest()
            + text_of("batch_simulator.c.in"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


SIGNALS_GENERATOR = Generator(f"wmrgen-signals {_digest()} lanes={LANES}", _write_source,
                              "lib" + SOURCE_NAME + ".so", separate_link=True)


def load_signal_batch(structure: Structure, root: Path | None = None,
                      compiler: str | None = None) -> "SignalBatch":
    """Every signal of many runs of ``structure`` at once, built (or reused) under ``root``."""
    return _load(structure, Path(root) if root else None, compiler)


@lru_cache(maxsize=None)
def _load(structure: Structure, root: Path | None, compiler: str | None) -> "SignalBatch":
    make = lambda: build_library(lambda: batch_functions(structure)[:1],
                                 Path(root or default_build_root()), compiler, BATCH_FLAGS,
                                 SIGNALS_GENERATOR, about(structure, "signals"),
                                 source_digest(structure))
    a = structure.assemble()
    return built_and_loaded(make, lambda build: SignalBatch(build, a.n_states,
                                                            len(a.signal_names)))


class SignalBatch:
    """ctypes access to one structure's ``simulate_batch``."""

    def __init__(self, build: Build, n_states: int, n_signals: int):
        self.build, self.n_states, self.n_signals = build, n_states, n_signals
        self._function = getattr(load_compiled(build.library), SYMBOL)
        self._function.restype = ctypes.c_int
        self._function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong,
                                   ctypes.c_longlong, ctypes.c_longlong, ctypes.c_void_p,
                                   ctypes.c_void_p]

    def run(self, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
        """Signals (n_points, n_signals, n_runs) of runs from X0 (n_runs, n_states) with
        parameters p (n_runs, n_p)."""
        n_runs = len(X0)
        X0, p = padded(X0), padded(p)
        y = np.empty((n_points, self.n_signals, len(X0)))
        X_end = np.empty((len(X0), self.n_states))
        status = self._function(X0.ctypes.data, p.ctypes.data, 0, n_points, len(X0),
                                y.ctypes.data, X_end.ctypes.data)
        if status != 0:
            raise RuntimeError(f"batch simulator reported error {status}")
        return y[:, :, :n_runs]
