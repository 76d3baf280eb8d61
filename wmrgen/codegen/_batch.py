"""Many runs at once: a SIMD-vectorised C simulator emitted from the same step graph.

CasADi's CodeGenerator writes scalar C, one run at a time; its libm calls do
not vectorise. For sweeps this module walks the SX instructions of
``step_<mode>`` (the graph the scalar simulator is generated from) and emits
C in which every instruction is a loop over :data:`LANES` runs, compiled with
``-ffast-math -fopenmp-simd`` so that GCC calls glibc's vector math library.
Results agree with the scalar simulator to rounding (libmvec is within 4 ulp;
fast-math may reassociate), not bit for bit: the tests bound the difference.

``map_chunks`` runs a batch in chunks on ``threads`` threads; each call owns its
buffers and the C is pure, so nothing is shared between threads.
"""

from __future__ import annotations

import ctypes
import hashlib
import inspect
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from .build import DEFAULT_BUILD_ROOT, Build, Generator, build_library
from .closed_loop import N_SIGNALS, N_STATES, step_function
from .parameters import CONTROL_MODES, N_PARAMETERS

#: Runs per SIMD block: 8 doubles fill an AVX-512 register (two AVX2 ones).
LANES = 8
#: -ffast-math lets GCC use libmvec for sin, cos, exp, tanh, atan2 (glibc >= 2.35).
BATCH_FLAGS = ("-O3", "-march=native", "-ffast-math", "-fopenmp-simd", "-fPIC")
SOURCE_NAME = "wmrgen_batch"

_C_OPS = {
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
}


_OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


def simulator_symbol(mode: str) -> str:
    return f"simulate_batch_{mode}"


def emit_simulator(step: ca.Function, symbol: str) -> str:
    """C of ``symbol(X0, p, k0, n_points, n_runs, y, X_end)`` for a step function
    ``(X[5], k, p) -> (X_next, y[19])``.

    Layout: X0, X_end (n_runs x 5) and p (n_runs x N_PARAMETERS) run-major; y is
    (n_points x 19 x n_runs), so each step writes every signal for LANES
    neighbouring runs contiguously. ``n_runs`` must be a multiple of LANES.
    """
    body = []
    for k in range(step.n_instructions()):
        op, args, res = step.instruction_id(k), step.instruction_input(k), step.instruction_output(k)
        if op == ca.OP_INPUT:
            source = ("X", "K", "P")[args[0]]
            index = "" if source == "K" else f"[{args[1]}]"
            statement = f"w[{res[0]}][i] = {source}{index}[i];"
        elif op == ca.OP_OUTPUT:
            if res[0] == 0:
                statement = f"Xn[{res[1]}][i] = w[{args[0]}][i];"
            else:
                statement = f"yk[{res[1]} * n_runs + b0 + i] = w[{args[0]}][i];"
        elif op == ca.OP_CONST:
            statement = f"w[{res[0]}][i] = {float(step.instruction_constant(k))!r};"
        else:
            try:
                template = _C_OPS[op]
            except KeyError:
                raise NotImplementedError(f"{step.name()}: opcode {op} ({_OP_NAMES.get(op, '?')}) "
                                          "has no C template") from None
            statement = f"w[{res[0]}][i] = " + template.format(*(f"w[{a}][i]" for a in args)) + ";"
        body.append(f"      _Pragma(\"omp simd\") for (int i = 0; i < LANES; ++i) {statement}")
    lanes = "\n".join(body)
    return f"""/* {symbol}: {step.name()} for many runs, LANES at a time (emitted by wmrgen.batch). */
#include <math.h>
#define LANES {LANES}
#define NX {N_STATES}
#define NP {N_PARAMETERS}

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
      double* yk = y + k * {N_SIGNALS} * n_runs;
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


def _write_sources(functions, directory: Path) -> Path:
    source = directory / (SOURCE_NAME + ".c")
    source.write_text("\n".join(emit_simulator(f, simulator_symbol(f.name().removeprefix("step_")))
                                for f in functions))
    return source


#: The emitter's own source shapes the C, so it is part of the cache key.
BATCH_GENERATOR = Generator(
    "wmrgen-batch " + hashlib.sha256(inspect.getsource(emit_simulator).encode()).hexdigest()[:16]
    + f" lanes={LANES}", _write_sources, "lib" + SOURCE_NAME + ".so", separate_link=True)


@lru_cache(maxsize=None)
def load_batch(root: Path = DEFAULT_BUILD_ROOT, compiler: str | None = None) -> "BatchSimulator":
    """The batch simulators of both modes, built (or reused) under ``root``."""
    steps = tuple(step_function(mode) for mode in CONTROL_MODES)
    return BatchSimulator(build_library(steps, Path(root), compiler, BATCH_FLAGS, BATCH_GENERATOR))


class BatchSimulator:
    """ctypes access to the emitted batch simulators."""

    def __init__(self, build: Build):
        self.build = build
        library = ctypes.CDLL(str(build.library))
        self._functions = {}
        for mode in CONTROL_MODES:
            fn = getattr(library, simulator_symbol(mode))
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong, ctypes.c_longlong,
                           ctypes.c_longlong, ctypes.c_void_p, ctypes.c_void_p]
            self._functions[mode] = fn

    def run(self, mode: str, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
        """Signals (n_points, 19, n_runs) of runs from X0 (n_runs, 5) with parameters p (n_runs, 24)."""
        n_runs = len(X0)
        padded = -(-n_runs // LANES) * LANES
        X0 = np.ascontiguousarray(np.concatenate([X0, np.repeat(X0[-1:], padded - n_runs, 0)]))
        p = np.ascontiguousarray(np.concatenate([p, np.repeat(p[-1:], padded - n_runs, 0)]))
        y = np.empty((n_points, N_SIGNALS, padded))
        X_end = np.empty((padded, N_STATES))
        status = self._functions[mode](X0.ctypes.data, p.ctypes.data, 0, n_points, padded,
                                       y.ctypes.data, X_end.ctypes.data)
        if status != 0:
            raise RuntimeError(f"batch simulator {mode} reported error {status}")
        return y[:, :, :n_runs]


def map_chunks(simulator: BatchSimulator, mode: str, X0: np.ndarray, p: np.ndarray,
               n_points: int, reduce, threads: int = 1, chunk: int = 64):
    """Yield ``((a, b), reduce(signals))`` for consecutive chunks of runs a:b, in order.

    ``signals`` has shape (n_points, 19, b - a). The chunks run on ``threads``
    threads; each call allocates its own buffers.
    """
    if chunk % LANES:
        raise ValueError(f"chunk must be a multiple of {LANES}, got {chunk}")
    bounds = [(a, min(a + chunk, len(X0))) for a in range(0, len(X0), chunk)]
    work = lambda ab: reduce(simulator.run(mode, X0[ab[0]:ab[1]], p[ab[0]:ab[1]], n_points))
    with ThreadPoolExecutor(max(1, threads)) as pool:
        yield from zip(bounds, pool.map(work, bounds))
