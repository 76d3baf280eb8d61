"""Many runs at once: a SIMD-vectorised metrics kernel emitted from a structure's graphs.

CasADi's CodeGenerator writes scalar C, one run at a time; its libm calls do
not vectorise. For sweeps this module walks the SX instructions of the
structure's ``step`` function (the graph the scalar simulator is generated
from) and emits C in which every instruction is a loop over :data:`LANES`
runs, compiled with ``-ffast-math -fopenmp-simd`` so that GCC calls glibc's
vector math library. The kernel (``templates/batch_metrics.c.in``) runs whole
runs and keeps only the reductions of :class:`~wmrgen._metrics.Tracker`, with
the divergence rule of :mod:`wmrgen._metrics` emitted into it; the signal
layout and that rule are the build's data, so they key its cache. Results
agree with the scalar simulator to rounding (libmvec is within 4 ulp;
fast-math may reassociate), not bit for bit: the tests bound the difference.
(:mod:`wmrgen.testing` emits every signal of such runs, for tests.)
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
from ..model._functions import table_functions
from ..model._closed_loop import hoisted
from . import _walk
from ._build import Build, Generator, build_library
from ._cache import built_and_loaded
from ._compiled import load_compiled
from ._generate import with_fast_tanh
from ._templates import c_double, render, text_of
from ._library import about, source_digest
from ._simulate_loop import rule_data

#: Runs per SIMD block: 8 doubles fill an AVX-512 register (two AVX2 ones).
LANES = 8
#: -ffast-math lets GCC use libmvec for sin, cos, exp, atan2 (glibc >= 2.35); 512-bit
#: vectors hold the 8 lanes in one register where the CPU has AVX-512 (-march=native
#: keys the build by CPU; elsewhere GCC ignores the preference). -O1 with the vectoriser,
#: not -O2 or -O3: the lane loops are vectorised by their `omp simd` pragmas either way,
#: and the other passes tripled the compile of the circle's kernel (2.8 s at -O2, 2.9 s
#: at -O3, 0.9 s here) for the same speed (0.332 and 0.329 ms per run at -O2 and here,
#: 4000 runs of the circle, best of 20 taken in turn on one thread).
BATCH_FLAGS = ("-O1", "-ftree-vectorize", "-march=native", "-mprefer-vector-width=512",
               "-ffast-math", "-fopenmp-simd", "-fPIC")
SOURCE_NAME = "wmrgen_batch"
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
    ca.OP_SIGN: "(double)(({0} > 0) - ({0} < 0))", ca.OP_COPYSIGN: "copysign({0}, {1})",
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


def lane_loops(function: ca.Function, inputs, outputs, work: str = "w", indent: int = 6) -> str:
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


#: What the metrics kernel keeps per run, in its output's column order: the
#: reductions a :class:`~wmrgen._metrics.Tracker` keeps (see there).
REDUCTIONS = ("v0", "w0", "e0", "peak_v", "peak_w", "sum_sq", "judged_sq", "dhat",
              "last_e_D", "last_e_L", "last_e_theta", "diverged")
#: The signals the reductions read.
REDUCED_SIGNALS = ("v", "w", "v_r", "w_r", "e_D", "e_L", "e_theta", "d_x", "d_y",
                   "d_hat_x", "d_hat_y")


def batch_data(structure: Structure) -> dict:
    """What the kernel of ``structure`` is emitted from besides its graphs (JSON; it keys
    the build): the signal names in the step's output order and the divergence rule
    of :mod:`wmrgen._metrics`."""
    return rule_data(structure.assemble().signal_names)


def emit_metrics_kernel(initial: ca.Function, derived: ca.Function, core: ca.Function,
                        data: dict, symbol: str = METRICS_SYMBOL, tables=None) -> str:
    """C of ``symbol(poses, p, n_points, k_final, k_judged, k_settled, n_runs, out)``:
    whole runs from their initial poses, reduced to :data:`REDUCTIONS` inside the
    loop (out: n_runs x len(REDUCTIONS), run-major), so no signal reaches memory.

    ``initial(pose0, p) -> X0``, ``derived(p) -> q`` (once per run) and
    ``core(X, k, p, q) -> (X_next, y)`` are the structure's graphs, ``data`` its
    :func:`batch_data`; the windows start at grid points k_final (RMS), k_judged
    (status) and k_settled (observer). A run diverges, as in the Tracker, at the
    first point where a signal is not finite (tested on the bits: -ffast-math
    assumes finite values) or |v|, |w| or the position error leave
    DIVERGENCE_FACTOR x their scales.

    The reference is tabulated once per call where every run shares the parameters
    it reads: ``tables`` = ``(tables(k, p) -> (R_grid, R_half), derived_given(p) -> q,
    given_core(X, R_t, R_h, R_n, k, p, q) -> (X_next, y))``
    (:func:`~wmrgen.model._closed_loop.table_step_functions`, hoisted), or None
    (zoh: the reference is read once per sample anyway).
    """
    signals = data["signals"]
    ny = core.size1_out(1)
    if len(signals) != ny:
        raise ValueError(f"{core.name()} records {ny} signals, the data names {len(signals)}")
    return render(
        "batch_metrics.c.in", symbol=symbol, core=core.name(), lanes=LANES,
        nx=core.size1_in(0), n_p=core.size1_in(2), n_q=max(core.size1_in(3), 1), n_y=ny,
        n_reductions=len(REDUCTIONS), divergence_factor=c_double(data["divergence_factor"]),
        scale_floor=c_double(data["scale_floor"]),
        v_asked=signals.index(data["demanded"]["v"]), w_asked=signals.index(data["demanded"]["w"]),
        reductions=[{"name": name, "index": i} for i, name in enumerate(REDUCTIONS)],
        reduced=[{"name": name, "index": signals.index(name)} for name in REDUCED_SIGNALS],
        w_initial=max(initial.sz_w(), 1), w_derived=max(derived.sz_w(), 1), w_core=core.sz_w(),
        signals=[{"name": name, "index": j} for j, name in enumerate(signals)],
        initial=lane_loops(initial, ("POSE", "P"), ("X",), "wi", 4),
        derived=lane_loops(derived, ("P",), ("Q",), "wd", 4),
        step=lane_loops(core, ("X", "K", "P", "Q"), ("Xn", "Y"), indent=8),
        **_table_context(tables))


def _table_context(tables) -> dict:
    """The kernel's placeholders of the tabulated reference (``tables`` or None)."""
    if tables is None:
        return {"has_tables": 0, "shared_columns": [], "n_tables": 1, "w_tables": 1,
                "tables": "", "n_qg": 1, "w_given": 1, "derived_given": "", "step_given": ""}
    table, derived, given = tables
    k, p = table.sx_in()
    grid, half = table.call([k, p])
    columns = [i for i in range(p.numel()) if ca.depends_on(ca.vertcat(grid, half), p[i])]
    row = ("TG[k * NT + {}]", "TH[k * NT + {}]", "TG[(k + 1) * NT + {}]")
    return {"has_tables": 1, "shared_columns": [{"column": c} for c in columns],
            "n_tables": max(table.size1_out(0), 1), "w_tables": max(table.sz_w(), 1),
            "tables": lane_loops(table, ("KT", "p[{}]"),
                                 ("TG[(kb + i) * NT + {}]", "TH[(kb + i) * NT + {}]"), "wt", 6),
            "n_qg": max(given.size1_in(6), 1), "w_given": max(given.sz_w(), 1),
            "derived_given": lane_loops(derived, ("P",), ("QG",), "wd", 4),
            "step_given": lane_loops(given, ("X", *row, "K", "P", "QG"), ("Xn", "Y"), "wg", 8)}


def batch_source(functions, data: dict, fast_tanh: bool = True) -> str:
    """The C of the metrics kernel for :func:`batch_functions`' ``functions`` and
    :func:`batch_data`'s ``data``, its tanh calls going to wmrgen_tanh (see
    :func:`~._generate.with_fast_tanh`) unless ``fast_tanh`` is False."""
    step, initial, *given = functions
    derived, core = hoisted(step)
    tables = (given[0], *hoisted(given[1])) if given else None
    text = emit_metrics_kernel(initial, derived, core, data, tables=tables)
    return with_fast_tanh(text) if fast_tanh else text


def _write_source(functions, directory: Path, data: dict) -> Path:
    source = directory / (SOURCE_NAME + ".c")
    source.write_text(batch_source(functions, data))
    return source


def _emitter_digest() -> str:
    """Hash of this module, the walker, the hoisting of parameter-only
    subexpressions, the tanh and the kernel's template: everything besides the
    graphs and the data that shapes the C."""
    text = (inspect.getsource(sys.modules[__name__]) + inspect.getsource(_walk)
            + inspect.getsource(hoisted) + inspect.getsource(with_fast_tanh)
            + text_of("tanh.c.in") + text_of("batch_metrics.c.in"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


BATCH_GENERATOR = Generator(f"wmrgen-batch {_emitter_digest()} lanes={LANES}", _write_source,
                            "lib" + SOURCE_NAME + ".so", separate_link=True)


def _named(structure: Structure, name: str) -> ca.Function:
    return next(f for f in library_functions(structure) if f.name() == name)


def batch_functions(structure: Structure) -> list[ca.Function]:
    """What the batch kernel is emitted from: the step and the initial state, and in
    continuous mode the tables of the reference and the step that reads them."""
    functions = [_named(structure, "step"), _named(structure, "initial_state")]
    if structure.control == "continuous" and not structure.assemble().plant.external:
        functions += table_functions(structure)
    return functions


def build_batch(structure: Structure, root: Path | None = None,
                compiler: str | None = None) -> Build:
    """The batch library of ``structure`` built (or reused) under ``root``, not loaded."""
    return build_library(lambda: batch_functions(structure), Path(root or default_build_root()),
                         compiler, BATCH_FLAGS, BATCH_GENERATOR, about(structure, "batch"),
                         source_digest(structure), batch_data(structure))


def load_batch(structure: Structure, root: Path | None = None,
               compiler: str | None = None) -> "BatchSimulator":
    """The batch simulator of ``structure``, built (or reused) under ``root``."""
    return _load(structure, Path(root) if root else None, compiler)


@lru_cache(maxsize=None)
def _load(structure: Structure, root: Path | None, compiler: str | None) -> "BatchSimulator":
    # checked against its manifest before it is mapped
    return built_and_loaded(lambda: build_batch(structure, root, compiler), BatchSimulator)


class BatchSimulator:
    """ctypes access to one structure's batch metrics kernel."""

    def __init__(self, build: Build):
        self.build = build
        # checked against the manifest first: a damaged file is never mapped
        library = load_compiled(build.library)
        self._metrics = getattr(library, METRICS_SYMBOL)
        self._metrics.restype = ctypes.c_int
        self._metrics.argtypes = [ctypes.c_void_p, ctypes.c_void_p, *[ctypes.c_longlong] * 5,
                                  ctypes.c_void_p]

    def reductions(self, poses: np.ndarray, p: np.ndarray, n_points: int,
                   windows: tuple[int, int, int]) -> dict[str, np.ndarray]:
        """:data:`REDUCTIONS` (each (n_runs,)) of whole runs from their initial poses
        (n_runs, 3) with parameters p (n_runs, n_p); ``windows`` = the first grid
        points of the final, judged and settled windows."""
        n_runs = len(poses)
        poses, p = padded(poses), padded(p)
        out = np.empty((len(poses), len(REDUCTIONS)))
        status = self._metrics(poses.ctypes.data, p.ctypes.data, n_points, *windows,
                               len(poses), out.ctypes.data)
        if status != 0:
            raise RuntimeError(f"batch metrics kernel reported error {status}")
        return {name: out[:n_runs, j] for j, name in enumerate(REDUCTIONS)}


def padded(rows: np.ndarray) -> np.ndarray:
    """``rows`` (n, m) as float64 C order, its last row repeated up to a multiple of LANES."""
    rows = np.asarray(rows, dtype=np.float64)
    extra = -len(rows) % LANES
    if extra:
        rows = np.concatenate([rows, np.repeat(rows[-1:], extra, 0)])
    return np.ascontiguousarray(rows)
