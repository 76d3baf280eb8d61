"""Many runs at once: a SIMD-vectorised C simulator emitted from a structure's step graph.

CasADi's CodeGenerator writes scalar C, one run at a time; its libm calls do
not vectorise. For sweeps this module walks the SX instructions of the
structure's ``step`` function (the graph the scalar simulator is generated
from) and emits C in which every instruction is a loop over :data:`LANES`
runs, compiled with ``-ffast-math -fopenmp-simd`` so that GCC calls glibc's
vector math library. Results agree with the scalar simulator to rounding
(libmvec is within 4 ulp; fast-math may reassociate), not bit for bit: the
tests bound the difference.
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

from .._locations import default_build_root
from ..model import Structure, library_functions
from . import _walk
from ._build import Build, Generator, build_library, built_and_loaded
from ._compiled import load_compiled
from ._library import about

#: Runs per SIMD block: 8 doubles fill an AVX-512 register (two AVX2 ones).
LANES = 8
#: -ffast-math lets GCC use libmvec for sin, cos, exp, tanh, atan2 (glibc >= 2.35).
BATCH_FLAGS = ("-O3", "-march=native", "-ffast-math", "-fopenmp-simd", "-fPIC")
SOURCE_NAME = "wmrgen_batch"
SYMBOL = "simulate_batch"

C_OPS = {
    ca.OP_ADD: "({0} + {1})", ca.OP_SUB: "({0} - {1})", ca.OP_MUL: "({0} * {1})",
    ca.OP_DIV: "({0} / {1})", ca.OP_NEG: "(-{0})", ca.OP_SQ: "({0} * {0})",
    ca.OP_TWICE: "(2.0 * {0})", ca.OP_INV: "(1.0 / {0})", ca.OP_ASSIGN: "{0}",
    ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})",
    ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})", ca.OP_ATAN: "atan({0})",
    ca.OP_ATAN2: "atan2({0}, {1})", ca.OP_SINH: "sinh({0})", ca.OP_COSH: "cosh({0})",
    ca.OP_TANH: "tanh({0})", ca.OP_ASINH: "asinh({0})", ca.OP_ATANH: "atanh({0})",
    ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})", ca.OP_SQRT: "sqrt({0})",
    ca.OP_POW: "pow({0}, {1})", ca.OP_CONSTPOW: "pow({0}, {1})", ca.OP_FABS: "fabs({0})",
    ca.OP_FMIN: "fmin({0}, {1})", ca.OP_FMAX: "fmax({0}, {1})",
    ca.OP_LT: "(double)({0} < {1})", ca.OP_LE: "(double)({0} <= {1})",
    ca.OP_EQ: "(double)({0} == {1})", ca.OP_NE: "(double)({0} != {1})",
    ca.OP_NOT: "(double)(!{0})", ca.OP_AND: "(double)({0} && {1})",
    ca.OP_OR: "(double)({0} || {1})", ca.OP_IF_ELSE_ZERO: "({0} ? {1} : 0.0)",
    ca.OP_FLOOR: "floor({0})", ca.OP_CEIL: "ceil({0})", ca.OP_FMOD: "fmod({0}, {1})",
    ca.OP_SIGN: "(double)(({0} > 0) - ({0} < 0))",
}


def _statement(function: ca.Function, ins: _walk.Instruction) -> str:
    if ins.op == ca.OP_INPUT:
        source = ("X", "K", "P")[ins.args[0]]
        index = "" if source == "K" else f"[{ins.args[1]}]"
        return f"w[{ins.res[0]}][i] = {source}{index}[i];"
    if ins.op == ca.OP_OUTPUT:
        if ins.res[0] == 0:
            return f"Xn[{ins.res[1]}][i] = w[{ins.args[0]}][i];"
        return f"yk[{ins.res[1]} * n_runs + b0 + i] = w[{ins.args[0]}][i];"
    if ins.op == ca.OP_CONST:
        return f"w[{ins.res[0]}][i] = {ins.constant!r};"
    try:
        template = C_OPS[ins.op]
    except KeyError:
        raise NotImplementedError(f"{function.name()}: opcode {ins.op_name} has no C "
                                  "template") from None
    return f"w[{ins.res[0]}][i] = " + template.format(*(f"w[{a}][i]" for a in ins.args)) + ";"


def emit_simulator(step: ca.Function, symbol: str = SYMBOL) -> str:
    """C of ``symbol(X0, p, k0, n_points, n_runs, y, X_end)`` for a step function
    ``(X[nx], k, p[np]) -> (X_next[nx], y[ny])``.

    Layout: X0, X_end (n_runs x nx) and p (n_runs x np) run-major; y is
    (n_points x ny x n_runs), so each step writes every signal for LANES
    neighbouring runs contiguously. ``n_runs`` must be a multiple of LANES.
    """
    nx, n_p, ny = step.size1_in(0), step.size1_in(2), step.size1_out(1)
    lanes = "\n".join(f'      _Pragma("omp simd") for (int i = 0; i < LANES; ++i) '
                      f"{_statement(step, ins)}" for ins in _walk.instructions(step))
    return f"""/* {symbol}: {step.name()} for many runs, LANES at a time (emitted by wmrgen). */
#include <math.h>
#define LANES {LANES}
#define NX {nx}
#define NP {n_p}

int {symbol}(const double* X0, const double* p, long long k0, long long n_points,
             long long n_runs, double* y, double* X_end) {{
  if (n_runs % LANES != 0) return 1;
  for (long long b0 = 0; b0 < n_runs; b0 += LANES) {{
    double X[NX][LANES], Xn[NX][LANES], P[NP][LANES], K[LANES], w[{step.sz_w()}][LANES];
    for (int i = 0; i < LANES; ++i) {{
      for (int j = 0; j < NX; ++j) X[j][i] = X0[(b0 + i) * NX + j];
      for (int j = 0; j < NP; ++j) P[j][i] = p[(b0 + i) * NP + j];
    }}
    for (long long k = 0; k < n_points; ++k) {{
      double* yk = y + k * {ny} * n_runs;
      for (int i = 0; i < LANES; ++i) K[i] = (double)(k0 + k);
{lanes}
      for (int j = 0; j < NX; ++j) for (int i = 0; i < LANES; ++i) X[j][i] = Xn[j][i];
    }}
    for (int i = 0; i < LANES; ++i)
      for (int j = 0; j < NX; ++j) X_end[(b0 + i) * NX + j] = X[j][i];
  }}
  return 0;
}}
"""


def _write_source(functions, directory: Path) -> Path:
    (step,) = functions
    source = directory / (SOURCE_NAME + ".c")
    source.write_text(emit_simulator(step))
    return source


def _emitter_digest() -> str:
    """Hash of this module and the walker: everything that shapes the emitted C."""
    text = inspect.getsource(sys.modules[__name__]) + inspect.getsource(_walk)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


BATCH_GENERATOR = Generator(f"wmrgen-batch {_emitter_digest()} lanes={LANES}", _write_source,
                            "lib" + SOURCE_NAME + ".so", separate_link=True)


def step_of(structure: Structure) -> ca.Function:
    return next(f for f in library_functions(structure) if f.name() == "step")


def load_batch(structure: Structure, root: Path | None = None,
               compiler: str | None = None) -> "BatchSimulator":
    """The batch simulator of ``structure``, built (or reused) under ``root``."""
    return _load(structure, Path(root) if root else None, compiler)


@lru_cache(maxsize=None)
def _load(structure: Structure, root: Path | None, compiler: str | None) -> "BatchSimulator":
    step = step_of(structure)
    make = lambda: build_library([step], Path(root or default_build_root()), compiler,
                                 BATCH_FLAGS, BATCH_GENERATOR, about(structure, "batch"))
    load = lambda build: BatchSimulator(build, step.size1_in(0), step.size1_out(1))
    return built_and_loaded(make, load)  # checked against its manifest before it is mapped


class BatchSimulator:
    """ctypes access to one structure's emitted batch simulator."""

    def __init__(self, build: Build, n_states: int, n_signals: int):
        self.build, self.n_states, self.n_signals = build, n_states, n_signals
        # checked against the manifest first: a damaged file is never mapped
        self._function = getattr(load_compiled(build.library), SYMBOL)
        self._function.restype = ctypes.c_int
        self._function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong,
                                   ctypes.c_longlong, ctypes.c_longlong, ctypes.c_void_p,
                                   ctypes.c_void_p]

    def run(self, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
        """Signals (n_points, n_signals, n_runs) of runs from X0 (n_runs, n_states) with
        parameters p (n_runs, n_p)."""
        n_runs = len(X0)
        padded = -(-n_runs // LANES) * LANES
        X0 = np.ascontiguousarray(np.concatenate([X0, np.repeat(X0[-1:], padded - n_runs, 0)]))
        p = np.ascontiguousarray(np.concatenate([p, np.repeat(p[-1:], padded - n_runs, 0)]))
        y = np.empty((n_points, self.n_signals, padded))
        X_end = np.empty((padded, self.n_states))
        status = self._function(X0.ctypes.data, p.ctypes.data, 0, n_points, padded,
                                y.ctypes.data, X_end.ctypes.data)
        if status != 0:
            raise RuntimeError(f"batch simulator reported error {status}")
        return y[:, :, :n_runs]
