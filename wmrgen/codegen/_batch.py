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
from ..model._closed_loop import hoisted
from . import _walk
from ._build import Build, Generator, build_library, built_and_loaded
from ._compiled import load_compiled
from ._generate import with_fast_tanh
from ._templates import render
from ._library import about, source_digest

#: Runs per SIMD block: 8 doubles fill an AVX-512 register (two AVX2 ones).
LANES = 8
#: -ffast-math lets GCC use libmvec for sin, cos, exp, atan2 (glibc >= 2.35); 512-bit
#: vectors hold the 8 lanes in one register where the CPU has AVX-512 (-march=native
#: keys the build by CPU; elsewhere GCC ignores the preference).
BATCH_FLAGS = ("-O3", "-march=native", "-mprefer-vector-width=512", "-ffast-math",
               "-fopenmp-simd", "-fPIC")
SOURCE_NAME = "wmrgen_batch"
SYMBOL = "simulate_batch"
METRICS_SYMBOL = "sweep_batch"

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


def _statement(function: ca.Function, ins: _walk.Instruction, inputs, outputs,
               work: str = "w") -> str:
    """One instruction as C for lane ``i``: ``inputs[n]`` / ``outputs[n]`` name the C
    array of input / output n (indexed ``[nonzero][i]``), or a format string taking
    the nonzero; work slot n is ``work[n][i]``."""
    slot = lambda n: f"{work}[{n}][i]"
    if ins.op == ca.OP_INPUT:
        source = inputs[ins.args[0]]
        return f"{slot(ins.res[0])} = {_element(source, ins.args[1])};"
    if ins.op == ca.OP_OUTPUT:
        target = outputs[ins.res[0]]
        return "" if target is None else f"{_element(target, ins.res[1])} = {slot(ins.args[0])};"
    if ins.op == ca.OP_CONST:
        return f"{slot(ins.res[0])} = {ins.constant!r};"
    try:
        template = C_OPS[ins.op]
    except KeyError:
        raise NotImplementedError(f"{function.name()}: opcode {ins.op_name} has no C "
                                  "template") from None
    return f"{slot(ins.res[0])} = " + template.format(*(slot(a) for a in ins.args)) + ";"


def _element(array: str, nonzero: int) -> str:
    return array.format(nonzero) if "{" in array else f"{array}[{nonzero}][i]"


#: Opcodes that become calls of the vector math library: each gets a loop of its own
#: (a loop holding sin and cos of one argument is merged into a sincos that GCC
#: does not vectorise; a call clobbers every vector register anyway).
CALLS = frozenset({ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_ASIN, ca.OP_ACOS, ca.OP_ATAN,
                   ca.OP_ATAN2, ca.OP_SINH, ca.OP_COSH, ca.OP_TANH, ca.OP_ASINH,
                   ca.OP_ATANH, ca.OP_EXP, ca.OP_LOG, ca.OP_POW, ca.OP_CONSTPOW, ca.OP_FMOD})


def _lanes(function: ca.Function, inputs, outputs, work: str = "w", indent: int = 6) -> str:
    """The instructions of ``function`` as SIMD loops over the lanes: each run of
    arithmetic between two library calls in one loop (its values pass from one
    statement to the next in registers), each call in a loop of its own."""
    pad = " " * indent
    loops, run = [], []

    def close():
        if run:
            body = "\n".join(f"{pad}  {line}" for line in run)
            loops.append(f'{pad}_Pragma("omp simd") for (int i = 0; i < LANES; ++i) {{\n'
                         f"{body}\n{pad}}}")
            run.clear()

    for ins in _walk.instructions(function):
        line = _statement(function, ins, inputs, outputs, work)
        if not line:
            continue
        if ins.op in CALLS:
            close()
            loops.append(f'{pad}_Pragma("omp simd") for (int i = 0; i < LANES; ++i) {line}')
        else:
            run.append(line)
    close()
    return "\n".join(loops)


def emit_simulator(step: ca.Function, symbol: str = SYMBOL) -> str:
    """C of ``symbol(X0, p, k0, n_points, n_runs, y, X_end)`` for a step function
    ``(X[nx], k, p[np]) -> (X_next[nx], y[ny])``.

    Layout: X0, X_end (n_runs x nx) and p (n_runs x np) run-major; y is
    (n_points x ny x n_runs), so each step writes every signal for LANES
    neighbouring runs contiguously. ``n_runs`` must be a multiple of LANES.
    """
    nx, n_p, ny = step.size1_in(0), step.size1_in(2), step.size1_out(1)
    lanes = _lanes(step, ("X", "K", "P"), ("Xn", "yk[{} * n_runs + b0 + i]"))
    return f"""/* {symbol}: {step.name()} for many runs, LANES at a time (emitted by wmrgen). */
#include <math.h>
#define LANES {LANES}
#define NX {nx}
#define NP {n_p}

int {symbol}(const double* X0, const double* p, long long k0, long long n_points,
             long long n_runs, double* y, double* X_end) {{
  if (n_runs % LANES != 0) return 1;
  for (long long b0 = 0; b0 < n_runs; b0 += LANES) {{
    double X[NX][LANES], Xn[NX][LANES], P[NP][LANES], K[1][LANES], w[{step.sz_w()}][LANES];
    for (int i = 0; i < LANES; ++i) {{
      for (int j = 0; j < NX; ++j) X[j][i] = X0[(b0 + i) * NX + j];
      for (int j = 0; j < NP; ++j) P[j][i] = p[(b0 + i) * NP + j];
    }}
    for (long long k = 0; k < n_points; ++k) {{
      double* yk = y + k * {ny} * n_runs;
      for (int i = 0; i < LANES; ++i) K[0][i] = (double)(k0 + k);
{lanes}
      for (int j = 0; j < NX; ++j) for (int i = 0; i < LANES; ++i) X[j][i] = Xn[j][i];
    }}
    for (int i = 0; i < LANES; ++i)
      for (int j = 0; j < NX; ++j) X_end[(b0 + i) * NX + j] = X[j][i];
  }}
  return 0;
}}
"""


#: What the metrics kernel keeps per run, in its output's column order: the
#: reductions a :class:`~wmrgen._metrics.Tracker` keeps (see there).
REDUCTIONS = ("v0", "w0", "e0", "peak_v", "peak_w", "sum_sq", "judged_sq", "dhat",
              "last_e_D", "last_e_L", "last_e_theta", "diverged")
#: The signals the reductions read.
REDUCED_SIGNALS = ("v", "w", "v_r", "w_r", "e_D", "e_L", "e_theta", "d_x", "d_y",
                   "d_hat_x", "d_hat_y")


def emit_metrics_kernel(initial: ca.Function, derived: ca.Function, core: ca.Function,
                        signal_names, symbol: str = METRICS_SYMBOL) -> str:
    """C of ``symbol(poses, p, n_points, k_final, k_judged, k_settled, n_runs, out)``:
    whole runs from their initial poses, reduced to :data:`REDUCTIONS` inside the
    loop (out: n_runs x len(REDUCTIONS), run-major), so no signal reaches memory.

    ``initial(pose0, p) -> X0``, ``derived(p) -> q`` (once per run) and
    ``core(X, k, p, q) -> (X_next, y)`` are the structure's graphs; the windows
    start at grid points k_final (RMS), k_judged (status) and k_settled (observer).
    A run diverges, as in the Tracker, at the first point where a signal is not
    finite (tested on the bits: -ffast-math assumes finite values) or |v|, |w| or
    the position error leave 10 x their scales.
    """
    nx, n_p, nq, ny = core.size1_in(0), core.size1_in(2), core.size1_in(3), core.size1_out(1)
    at = {name: signal_names.index(name) for name in REDUCED_SIGNALS}
    a = {name: i for i, name in enumerate(REDUCTIONS)}
    A = lambda name: f"A[{a[name]}][i]"
    Y = lambda name: f"Y[{at[name]}][i]"
    not_finite = " | ".join(f"not_finite(Y[{j}][i])" for j in range(ny))
    init = _lanes(initial, ("POSE", "P"), ("X",), "wi", 4)
    hoisted = _lanes(derived, ("P",), ("Q",), "wd", 4)
    step = _lanes(core, ("X", "K", "P", "Q"), ("Xn", "Y"))
    fields = len(REDUCTIONS)
    return f"""/* {symbol}: whole runs of {core.name()}, LANES at a time, reduced to their
 * metrics inside the loop (emitted by wmrgen). */
#include <math.h>
#include <stdint.h>
#include <string.h>
#define LANES {LANES}
#define NX {nx}
#define NP {n_p}
#define NA {fields}

static inline int not_finite(double x) {{
  uint64_t bits;
  memcpy(&bits, &x, sizeof bits);
  return (bits & 0x7ff0000000000000ULL) == 0x7ff0000000000000ULL;
}}

int {symbol}(const double* poses, const double* p, long long n_points, long long k_final,
             long long k_judged, long long k_settled, long long n_runs, double* out) {{
  if (n_runs % LANES != 0 || n_points < 1) return 1;
  for (long long b0 = 0; b0 < n_runs; b0 += LANES) {{
    double POSE[3][LANES], P[NP][LANES], Q[{max(nq, 1)}][LANES], X[NX][LANES], Xn[NX][LANES];
    double K[1][LANES], Y[{ny}][LANES], A[NA][LANES];
    double e_scale[LANES], v_scale[LANES], w_scale[LANES];  /* the divergence bounds / 10 */
    double wi[{max(initial.sz_w(), 1)}][LANES], wd[{max(derived.sz_w(), 1)}][LANES], w[{core.sz_w()}][LANES];
    for (int i = 0; i < LANES; ++i) {{
      for (int j = 0; j < 3; ++j) POSE[j][i] = poses[(b0 + i) * 3 + j];
      for (int j = 0; j < NP; ++j) P[j][i] = p[(b0 + i) * NP + j];
    }}
{init}
{hoisted}
    for (long long k = 0; k < n_points; ++k) {{
      for (int i = 0; i < LANES; ++i) K[0][i] = (double)k;
{step}
      if (k == 0) {{
        for (int i = 0; i < LANES; ++i) {{
          {A("v0")} = {Y("v")}; {A("w0")} = {Y("w")};
          {A("e0")} = sqrt({Y("e_D")} * {Y("e_D")} + {Y("e_L")} * {Y("e_L")});
          e_scale[i] = fmax({A("e0")}, 1.0);
          {A("peak_v")} = 0.0; {A("peak_w")} = 0.0; {A("sum_sq")} = 0.0; {A("judged_sq")} = 0.0;
          {A("dhat")} = -INFINITY; {A("diverged")} = 0.0;
          /* the scales of |v| and |w|: v(0), w(0) and 1, then the reference so far */
          v_scale[i] = fmax(fabs({Y("v")}), 1.0); w_scale[i] = fmax(fabs({Y("w")}), 1.0);
        }}
      }}
      _Pragma("omp simd") for (int i = 0; i < LANES; ++i) {{
        double v = fabs({Y("v")}), w_ = fabs({Y("w")});
        double squared = {Y("e_D")} * {Y("e_D")} + {Y("e_L")} * {Y("e_L")};
        v_scale[i] = fmax(v_scale[i], fabs({Y("v_r")}));
        w_scale[i] = fmax(w_scale[i], fabs({Y("w_r")}));
        {A("peak_v")} = fmax({A("peak_v")}, v); {A("peak_w")} = fmax({A("peak_w")}, w_);
        int event = {not_finite} | (v > 10.0 * v_scale[i]) | (w_ > 10.0 * w_scale[i])
                    | (sqrt(squared) > 10.0 * e_scale[i]);
        {A("diverged")} = event ? 1.0 : {A("diverged")};
        {A("sum_sq")} += k >= k_final ? squared : 0.0;
        {A("judged_sq")} += k >= k_judged ? squared : 0.0;
        double dx = {Y("d_hat_x")} - {Y("d_x")}, dy = {Y("d_hat_y")} - {Y("d_y")};
        {A("dhat")} = k >= k_settled ? fmax({A("dhat")}, sqrt(dx * dx + dy * dy)) : {A("dhat")};
      }}
      for (int j = 0; j < NX; ++j) for (int i = 0; i < LANES; ++i) X[j][i] = Xn[j][i];
    }}
    for (int i = 0; i < LANES; ++i) {{  /* the last point's errors (Y holds it) */
      {A("last_e_D")} = fabs({Y("e_D")}); {A("last_e_L")} = fabs({Y("e_L")});
      {A("last_e_theta")} = fabs({Y("e_theta")});
      for (int j = 0; j < NA; ++j) out[(b0 + i) * NA + j] = A[j][i];
    }}
  }}
  return 0;
}}
"""


def batch_source(functions, fast_tanh: bool = True) -> str:
    """The C of both batch kernels for :func:`batch_functions`' ``functions``, its
    tanh calls going to wmrgen_tanh (see :func:`~._generate.with_fast_tanh`)
    unless ``fast_tanh`` is False."""
    step, initial = functions
    derived, core = hoisted(step)
    text = (emit_simulator(step) + "\n"
            + emit_metrics_kernel(initial, derived, core, _signal_names(step)))
    return with_fast_tanh(text) if fast_tanh else text


def _write_source(functions, directory: Path) -> Path:
    source = directory / (SOURCE_NAME + ".c")
    source.write_text(batch_source(functions))
    return source


def _signal_names(step: ca.Function) -> list[str]:
    """The signal names the step function records, in its output order (carried in
    the step's y output name, ``y:t,x,...``)."""
    return step.name_out(1).partition(":")[2].split(",")


def _emitter_digest() -> str:
    """Hash of this module, the walker, the hoisting of parameter-only
    subexpressions and the tanh: everything besides the graphs that shapes the C."""
    text = (inspect.getsource(sys.modules[__name__]) + inspect.getsource(_walk)
            + inspect.getsource(hoisted) + inspect.getsource(with_fast_tanh)
            + render("tanh.c.in"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


BATCH_GENERATOR = Generator(f"wmrgen-batch {_emitter_digest()} lanes={LANES}", _write_source,
                            "lib" + SOURCE_NAME + ".so", separate_link=True)


def step_of(structure: Structure) -> ca.Function:
    return _named(structure, "step")


def _named(structure: Structure, name: str) -> ca.Function:
    return next(f for f in library_functions(structure) if f.name() == name)


def batch_functions(structure: Structure) -> list[ca.Function]:
    """What the batch library is emitted from: the step, its signal names on its y
    output, and the initial state."""
    step = step_of(structure)
    names = ",".join(structure.assemble().signal_names)
    named = ca.Function(step.name(), step.sx_in(), step.call(step.sx_in()), step.name_in(),
                        [step.name_out(0), f"{step.name_out(1)}:{names}"])
    return [named, _named(structure, "initial_state")]


def load_batch(structure: Structure, root: Path | None = None,
               compiler: str | None = None) -> "BatchSimulator":
    """The batch simulator of ``structure``, built (or reused) under ``root``."""
    return _load(structure, Path(root) if root else None, compiler)


@lru_cache(maxsize=None)
def _load(structure: Structure, root: Path | None, compiler: str | None) -> "BatchSimulator":
    make = lambda: build_library(lambda: batch_functions(structure),
                                 Path(root or default_build_root()), compiler, BATCH_FLAGS,
                                 BATCH_GENERATOR, about(structure, "batch"),
                                 source_digest(structure))
    a = structure.assemble()
    load = lambda build: BatchSimulator(build, a.n_states, len(a.signal_names))
    return built_and_loaded(make, load)  # checked against its manifest before it is mapped


class BatchSimulator:
    """ctypes access to one structure's emitted batch simulators."""

    def __init__(self, build: Build, n_states: int, n_signals: int):
        self.build, self.n_states, self.n_signals = build, n_states, n_signals
        # checked against the manifest first: a damaged file is never mapped
        library = load_compiled(build.library)
        self._function = getattr(library, SYMBOL)
        self._function.restype = ctypes.c_int
        self._function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong,
                                   ctypes.c_longlong, ctypes.c_longlong, ctypes.c_void_p,
                                   ctypes.c_void_p]
        self._metrics = getattr(library, METRICS_SYMBOL)
        self._metrics.restype = ctypes.c_int
        self._metrics.argtypes = [ctypes.c_void_p, ctypes.c_void_p, *[ctypes.c_longlong] * 5,
                                  ctypes.c_void_p]

    def run(self, X0: np.ndarray, p: np.ndarray, n_points: int) -> np.ndarray:
        """Signals (n_points, n_signals, n_runs) of runs from X0 (n_runs, n_states) with
        parameters p (n_runs, n_p)."""
        n_runs = len(X0)
        X0, p = _padded(X0), _padded(p)
        y = np.empty((n_points, self.n_signals, len(X0)))
        X_end = np.empty((len(X0), self.n_states))
        status = self._function(X0.ctypes.data, p.ctypes.data, 0, n_points, len(X0),
                                y.ctypes.data, X_end.ctypes.data)
        if status != 0:
            raise RuntimeError(f"batch simulator reported error {status}")
        return y[:, :, :n_runs]

    def reductions(self, poses: np.ndarray, p: np.ndarray, n_points: int,
                   windows: tuple[int, int, int]) -> dict[str, np.ndarray]:
        """:data:`REDUCTIONS` (each (n_runs,)) of whole runs from their initial poses
        (n_runs, 3) with parameters p (n_runs, n_p); ``windows`` = the first grid
        points of the final, judged and settled windows."""
        n_runs = len(poses)
        poses, p = _padded(poses), _padded(p)
        out = np.empty((len(poses), len(REDUCTIONS)))
        status = self._metrics(poses.ctypes.data, p.ctypes.data, n_points, *windows,
                               len(poses), out.ctypes.data)
        if status != 0:
            raise RuntimeError(f"batch metrics kernel reported error {status}")
        return {name: out[:n_runs, j] for j, name in enumerate(REDUCTIONS)}


def _padded(rows: np.ndarray) -> np.ndarray:
    """``rows`` (n, m) as float64 C order, its last row repeated up to a multiple of LANES."""
    rows = np.asarray(rows, dtype=np.float64)
    extra = -len(rows) % LANES
    if extra:
        rows = np.concatenate([rows, np.repeat(rows[-1:], extra, 0)])
    return np.ascontiguousarray(rows)
