"""The generated library of one structure as Python callables: build (or reuse), load, call.

``load_library(scenario)`` compiles the generated C of the scenario's
structure on first use and reuses it after; without a C compiler it falls
back to CasADi's virtual machine with a one-line warning.
``library.plant(s, u, r, scale)`` and friends then run the compiled code; a
damaged cached build is detected (SHA-256 against its manifest) before it is
loaded, and rebuilt.
"""

from __future__ import annotations

import ctypes
import hashlib
import inspect
import keyword
import threading
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._locations import default_build_root
from ..model import Structure, library_functions, simulator_name
from ..model._closed_loop import chunk_plan, simulator_functions
from ..errors import ArgumentError, ArgumentTypeError, CompilerNotFound, UnknownFunction
from ._build import Build, build_library
from ._cache import built_and_loaded
from ._compiled import CompiledFunction, VirtualFunction, load_compiled
from ._simulate_loop import LOOP_FUNCTIONS, REDUCE_SYMBOL, RUN_STATE, SIMULATE_SYMBOL, rule_data

BACKENDS = ("compiled", "casadi-vm")


class Library:
    """Named access to every generated function of one structure, on one backend.

    Each thread gets its own function instances (own work arrays), so threads
    can call the compiled code concurrently without sharing state.
    """

    def __init__(self, structure: Structure, backend: str, build: Build | None = None):
        if backend not in BACKENDS:
            reason = f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}"
            raise ArgumentError(f"Library: {reason}", reason, "backend")
        self.structure = structure
        self.backend = backend
        self.build = build
        self._symbolic = {f.name(): f for f in library_functions(structure)}
        self._cdll = load_compiled(build.library) if backend == "compiled" else None
        self._local = threading.local()
        has_loop = self._cdll is not None and all(n in self._symbolic for n in LOOP_FUNCTIONS)
        self._loop, self._reduce = _run_symbols(self._cdll) if has_loop else (None, None)

    @property
    def names(self) -> list[str]:
        return list(self._symbolic)

    def function(self, name: str):
        """The callable for generated function ``name`` (this thread's instance)."""
        cache = self._local.__dict__.setdefault("functions", {})
        if name not in cache:
            if name not in self._symbolic:
                raise UnknownFunction(f"no generated function named {name!r}; "
                                      f"available: {', '.join(self.names)}")
            cache[name] = (CompiledFunction(self._cdll, name) if self._cdll is not None
                           else VirtualFunction(self._symbolic[name]))
        return cache[name]

    def symbolic(self, name: str):
        """The CasADi Function the C of ``name`` was generated from."""
        return self._symbolic[name]

    def run_block(self, X0: np.ndarray, k0: int, n: int, p: np.ndarray,
                  y: np.ndarray) -> np.ndarray:
        """Simulate n steps from state X0 at grid point k0 with parameters p, the signals
        at grid points k0 ... k0 + n - 1 into ``y`` ((n, n_signals), float64, C order);
        the state at k0 + n. Compiled: one call of the C loop over step_core
        (wmrgen_simulate); VM: the horizon simulators of the same functions."""
        X0, p = np.ascontiguousarray(X0, dtype=np.float64), np.ascontiguousarray(p, dtype=np.float64)
        if y.shape != (n, len(self.structure.assemble().signals)) or not y.flags.c_contiguous \
                or y.dtype != np.float64:
            raise ArgumentError(f"run_block: y must be a C-ordered float64 array of shape "
                                f"({n}, n_signals), got {y.dtype} {y.shape}", "y")
        if self._loop is None:
            return _vm_block(self, X0, k0, n, p, y)
        X_end = np.empty_like(X0)
        if self._loop(X0.ctypes.data, float(k0), int(n), p.ctypes.data, X_end.ctypes.data,
                      y.ctypes.data) != 0:
            raise RuntimeError(f"{SIMULATE_SYMBOL} of {self.structure.label} reported an error")
        return X_end

    def reduce_block(self, y: np.ndarray, k0: int, windows: tuple[int, int, int],
                     state: np.ndarray) -> None:
        """Fold the signals ``y`` (rows k0 ... of a run, as :meth:`run_block` wrote them)
        into ``state`` (:data:`RUN_STATE`, float64) in the compiled reducer
        (wmrgen_reduce): the Tracker's rule in C. ``windows``: the first grid points of
        the final, judged and settled windows."""
        if state.shape != (len(RUN_STATE),) or state.dtype != np.float64 \
                or not y.flags.c_contiguous:
            raise ArgumentError("reduce_block: y must be C-ordered and state a float64 "
                                f"vector of {len(RUN_STATE)}", "state")
        self._reduce(y.ctypes.data, len(y), int(k0), *(int(k) for k in windows),
                     state.ctypes.data)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            function = self.function(name)
        except KeyError as exc:
            raise AttributeError(str(exc)) from None
        caller = _caller(self, name, function.names_in, function.names_out)
        self.__dict__[name] = caller  # found directly from now on; it serves every thread
        return caller


def _run_symbols(cdll: ctypes.CDLL):
    """The library's run loop (wmrgen_simulate) and reducer (wmrgen_reduce), typed."""
    loop, reduce = getattr(cdll, SIMULATE_SYMBOL), getattr(cdll, REDUCE_SYMBOL)
    loop.restype, reduce.restype = ctypes.c_int, None
    loop.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_longlong, ctypes.c_void_p,
                     ctypes.c_void_p, ctypes.c_void_p]
    reduce.argtypes = [ctypes.c_void_p, *[ctypes.c_longlong] * 5, ctypes.c_void_p]
    return loop, reduce


def _vm_block(library: Library, X, k0: int, n: int, p, y) -> np.ndarray:
    """:meth:`Library.run_block` on CasADi's VM: the horizon simulators, longest first."""
    cache = library._local.__dict__.setdefault("horizons", {})
    if not cache:
        functions = tuple(library.symbolic(name) for name in LOOP_FUNCTIONS)
        cache.update({f.name(): VirtualFunction(f) for f in simulator_functions(functions)})
    offset = 0
    for length in chunk_plan(n):
        states = np.empty((length, len(X)))
        cache[simulator_name(length)].call_checked(
            [X, np.array([float(k0 + offset)]), p], [states, y[offset:offset + length]])
        X, offset = states[-1].copy(), offset + length
    return X


def _caller(library: Library, name: str, names_in: list[str], names_out: list[str]):
    """``library.<name>(*inputs)``: inputs by position or by their names, checked; 1x1
    outputs as floats, columns as 1-D arrays, several outputs as a tuple. Each call
    runs the calling thread's instance of the function."""
    signature = inspect.Signature([
        inspect.Parameter(n if n.isidentifier() and not keyword.iskeyword(n) else f"input_{i}",
                          inspect.Parameter.POSITIONAL_OR_KEYWORD)
        for i, n in enumerate(names_in)])

    def call(*args, **kwargs):
        if kwargs:  # (all positional: the function checks the count itself, quicker)
            try:
                args = signature.bind(*args, **kwargs).args
            except TypeError as exc:
                raise ArgumentTypeError(f"{name} takes {len(names_in)} inputs "
                                        f"({', '.join(names_in)}), got "
                                        f"{len(args) + len(kwargs)}: {exc}") from None
        return _unwrap(library.function(name)(*args))

    call.__name__ = call.__qualname__ = name
    call.__signature__ = signature
    call.__doc__ = (f"Generated function {name}({', '.join(names_in)}) -> "
                    f"{', '.join(names_out)} ({library.backend}).")
    return call


def _friendly(array):
    """1x1 -> float, column -> 1-D array, matrix unchanged."""
    if array.shape == (1, 1):
        return float(array[0, 0])
    return array[:, 0] if array.shape[1] == 1 else array


def _unwrap(outputs):
    values = [_friendly(a) for a in outputs]
    return values[0] if len(values) == 1 else tuple(values)


def structure_of(what) -> Structure:
    """The structure of a Scenario, a Structure itself, or the paper's default for None."""
    if what is None:
        return Structure()
    if isinstance(what, Structure):
        return what
    structure = getattr(what, "structure", None)
    if not isinstance(structure, Structure):
        raise ArgumentTypeError(f"expected a Scenario or a Structure, got {type(what).__name__}")
    return structure


def about(structure: Structure, kind: str = "library") -> dict:
    """What a build's manifest says of the structure it was built for."""
    return {"kind": kind, "label": structure.label, "structure": structure.as_dict()}


def ensure_build(structure: Structure, root: Path | None = None,
                 compiler: str | None = None) -> Build:
    """Generate and compile ``structure``'s library unless an identical build exists."""
    data = None if structure.assemble().plant.external else rule_data(
        structure.assemble().signal_names)  # the run's reducer is emitted with the rule
    return build_library(lambda: library_functions(structure),
                         root=Path(root or default_build_root()), compiler=compiler,
                         about=about(structure), source=source_digest(structure), data=data)


def source_digest(structure: Structure) -> str | None:
    """A digest of what makes ``structure``'s graphs: its choices and every module of
    wmrgen; None when a component comes from a plug-in, whose code is not all
    known here (its builds always hash the graphs)."""
    from ..model._registry import LAWS, PATHS

    components = (LAWS.get(structure.law), PATHS.get(structure.path))
    if not all(type(c).__module__.startswith("wmrgen.") for c in components):
        return None
    return hashlib.sha256((repr(structure) + _package_digest()).encode()).hexdigest()


@lru_cache(maxsize=None)
def _package_digest() -> str:
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parents[1]
    for path in sorted([*package.rglob("*.py"), *package.rglob("*.in")]):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def load_library(scenario=None, backend: str = "compiled", root: Path | None = None,
                 compiler: str | None = None) -> Library:
    """The generated library of ``scenario``'s structure (default: the paper's circle,
    proposed controller), compiled on first use; ``backend="casadi-vm"`` skips C."""
    return _load(structure_of(scenario), backend, Path(root) if root else None, compiler)


@lru_cache(maxsize=None)
def _load(structure: Structure, backend: str, root: Path | None, compiler: str | None) -> Library:
    if backend == "casadi-vm":
        return Library(structure, "casadi-vm")
    try:  # the library is checked against its manifest before ctypes maps it
        return built_and_loaded(lambda: ensure_build(structure, root, compiler),
                                lambda build: Library(structure, "compiled", build))
    except CompilerNotFound as exc:
        warnings.warn(f"{exc}; running the generated functions on CasADi's virtual machine "
                      f"(slower, same results)", RuntimeWarning, stacklevel=3)
        return Library(structure, "casadi-vm")
