"""Calling the generated functions from Python, strictly.

:class:`CompiledFunction` calls a function of the compiled library directly
through ctypes (no CasADi runtime on the call path; ctypes releases the GIL,
so threads each holding their own instance run in parallel).
:class:`VirtualFunction` runs the same graph on CasADi's virtual machine, the
fallback when no C compiler is available. Both take and return float64 numpy
arrays shaped like the function's dense inputs and outputs, and both check a
call before it runs: the numbers of inputs and outputs (TypeError), inputs
that are not numbers (TypeError) or of the wrong size (ValueError), and output
buffers, which C fills with 8-byte doubles in column-major order: each must be
a float64 ndarray (TypeError), writable, aligned, C- or F-contiguous, of the
output's size and sharing no memory with another argument (ValueError). An
output of None is not computed. Non-finite inputs are allowed (they compute).
"""

from __future__ import annotations

import ctypes
import numbers
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import BuildError
from ._cache import verify_build

_int = ctypes.c_longlong  # casadi_int, the CodeGenerator default
_real_p = ctypes.POINTER(ctypes.c_double)


def _shape_of(sparsity_pointer) -> tuple[int, int, int]:
    """(rows, cols, nnz) of a sparsity pattern as generated C stores it.

    Compressed column storage [rows, cols, colind[cols + 1], row[nnz]], or the
    compact form [rows, cols, 1] for a dense pattern (colind[0] is otherwise 0).
    """
    rows, cols = sparsity_pointer[0], sparsity_pointer[1]
    if sparsity_pointer[2] == 1:
        return rows, cols, rows * cols
    return rows, cols, sparsity_pointer[2 + cols]


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


class _Checked:
    """The argument checks both backends share; subclasses set ``name``, ``names_in``,
    ``names_out``, ``shapes_in`` and ``shapes_out``."""

    name: str
    names_in: list[str]
    names_out: list[str]
    shapes_in: list[tuple[int, int]]
    shapes_out: list[tuple[int, int]]

    def _inputs(self, inputs) -> list[np.ndarray]:
        """Each input as a column-major float64 array of its function input's size."""
        if isinstance(inputs, (str, bytes)) or not hasattr(inputs, "__len__"):
            raise TypeError(f"{self.name}: the inputs must be a sequence, got "
                            f"{type(inputs).__name__}")
        if len(inputs) != len(self.shapes_in):
            raise TypeError(f"{self.name} takes {_plural(len(self.shapes_in), 'input')} "
                            f"({', '.join(self.names_in)}), got {len(inputs)}")
        return [self._input(i, value) for i, value in enumerate(inputs)]

    def _input(self, i: int, value) -> np.ndarray:
        name, (rows, cols) = self.names_in[i], self.shapes_in[i]
        where = f"{self.name}: input {name!r}"
        if value is None:
            raise TypeError(f"{where} is None; it needs {rows}x{cols} numbers")
        try:
            array = np.asarray(value)
        except (TypeError, ValueError) as exc:  # ragged nesting, a failing __array__
            raise TypeError(f"{where} is not an array of numbers ({exc})") from None
        if array.dtype.kind == "O" and all(isinstance(x, numbers.Real) for x in array.flat):
            array = array.astype(np.float64)  # e.g. a list mixing Fractions and floats
        if array.dtype.kind not in "biuf":
            raise TypeError(f"{where} must be real numbers, got {_described(value, array)}")
        if array.size != rows * cols:
            raise ValueError(f"{where} needs {rows}x{cols} values, got shape {array.shape}")
        return np.asfortranarray(array, dtype=np.float64)

    def _outputs(self, outputs, inputs: list[np.ndarray]) -> None:
        """Refuse buffers C must not write into (checked before any C runs)."""
        if isinstance(outputs, (str, bytes)) or not hasattr(outputs, "__len__"):
            raise TypeError(f"{self.name}: the outputs must be a sequence of arrays or None, "
                            f"got {type(outputs).__name__}")
        if len(outputs) != len(self.shapes_out):
            raise TypeError(f"{self.name} has {_plural(len(self.shapes_out), 'output')} "
                            f"({', '.join(self.names_out)}), got {len(outputs)} buffers")
        for i, array in enumerate(outputs):
            if array is not None:
                self._output(i, array, [a for a in (*inputs, *outputs[:i]) if a is not None])

    def _output(self, i: int, array, others) -> None:
        name, (rows, cols) = self.names_out[i], self.shapes_out[i]
        where = f"{self.name}: output {name!r}"
        if not isinstance(array, np.ndarray):
            raise TypeError(f"{where} must be a float64 numpy array or None, got "
                            f"{type(array).__name__}")
        if array.dtype != np.float64:
            raise TypeError(f"{where} must be float64 (C writes 8-byte doubles), got "
                            f"{array.dtype}")
        if array.size != rows * cols:
            raise ValueError(f"{where} needs a buffer of {rows}x{cols} values, got shape "
                             f"{array.shape}")
        if not array.flags.writeable:
            raise ValueError(f"{where} is read-only")
        if not (array.flags.c_contiguous or array.flags.f_contiguous):
            raise ValueError(f"{where} is not contiguous (a strided view); pass a C- or "
                             "F-contiguous array")
        if not array.flags.aligned:
            raise ValueError(f"{where} is not aligned for doubles")
        if any(np.may_share_memory(array, other) for other in others):
            raise ValueError(f"{where} shares memory with another input or output")


#: What an input of a dtype that is not a real number holds, for the error message.
_KINDS = {"U": "strings", "S": "bytes", "c": "complex numbers", "M": "datetimes",
          "m": "time differences", "V": "raw records"}


def _described(value, array: np.ndarray) -> str:
    if isinstance(value, (str, bytes)):
        return f"the string {value!r}"
    if array.dtype.kind in _KINDS:
        return _KINDS[array.dtype.kind]
    if array.ndim == 0:
        return f"an object of type {type(value).__name__}"
    return "a sequence holding non-numbers (None, strings or objects)"


class CompiledFunction(_Checked):
    """One function of the compiled library, with its own work arrays."""

    def __init__(self, library: ctypes.CDLL, name: str):
        self.name = name
        try:
            self._fn = getattr(library, name)
        except AttributeError:
            raise KeyError(f"function {name!r} is not in the compiled library") from None
        lookup = lambda suffix, restype: self._typed(library, f"{name}_{suffix}", restype)
        n_in, n_out = lookup("n_in", _int)(), lookup("n_out", _int)()
        sparsity_in = lookup("sparsity_in", ctypes.POINTER(_int))
        sparsity_out = lookup("sparsity_out", ctypes.POINTER(_int))
        name_in, name_out = lookup("name_in", ctypes.c_char_p), lookup("name_out", ctypes.c_char_p)
        sparsity_in.argtypes = sparsity_out.argtypes = name_in.argtypes = name_out.argtypes = [_int]
        self.names_in = [name_in(i).decode() for i in range(n_in)]
        self.names_out = [name_out(i).decode() for i in range(n_out)]
        self.shapes_in = [self._dense_shape(sparsity_in(i), "input", i) for i in range(n_in)]
        self.shapes_out = [self._dense_shape(sparsity_out(i), "output", i) for i in range(n_out)]
        sizes = [_int() for _ in range(4)]
        lookup("work", ctypes.c_int)(*(ctypes.byref(s) for s in sizes))
        sz_arg, sz_res, sz_iw, sz_w = (s.value for s in sizes)
        self._arg = (ctypes.c_void_p * max(sz_arg, n_in, 1))()
        self._res = (ctypes.c_void_p * max(sz_res, n_out, 1))()
        self._iw = np.zeros(max(sz_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(sz_w, 1))
        lookup("incref", None)()
        self._mem = lookup("checkout", ctypes.c_int)()
        self._release = lookup("release", None)
        self._release.argtypes = [ctypes.c_int]
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                             ctypes.c_void_p, ctypes.c_int]
        self._call_args = (self._arg, self._res, self._iw.ctypes.data, self._w.ctypes.data,
                           self._mem)

    @staticmethod
    def _typed(library, symbol, restype):
        fn = getattr(library, symbol)
        fn.restype = restype
        return fn

    def _dense_shape(self, pointer, kind, index) -> tuple[int, int]:
        rows, cols, nnz = _shape_of(pointer)
        if nnz != rows * cols:
            raise ValueError(f"{self.name}: {kind} {index} is sparse; wmrgen generates dense functions")
        return rows, cols

    def __call__(self, *inputs) -> list[np.ndarray]:
        """Evaluate; returns one array per output, shaped (rows, cols) like CasADi's DM."""
        outputs = [np.empty(shape, order="F") for shape in self.shapes_out]
        self.call_into(inputs, outputs)
        return outputs

    def call_into(self, inputs, outputs) -> None:
        """Evaluate into preallocated buffers (column-major, see the module docstring);
        an output of None is not computed."""
        arrays = self._inputs(inputs)  # referenced until the call returns: no stale pointer
        self._outputs(outputs, arrays)
        self.call_checked(arrays, outputs)

    def call_checked(self, arrays, outputs) -> None:
        """:meth:`call_into` without the checks, for callers whose buffers are
        float64, contiguous, of the right sizes and distinct by construction (the
        simulators' own loop); anything else is undefined behaviour in C."""
        try:
            for i, array in enumerate(arrays):
                self._arg[i] = array.ctypes.data
            for i, array in enumerate(outputs):
                self._res[i] = None if array is None else array.ctypes.data
            status = self._fn(*self._call_args)
        finally:  # no address outlives the arrays it points into
            for i in range(len(arrays)):
                self._arg[i] = None
            for i in range(len(outputs)):
                self._res[i] = None
        if status != 0:
            raise RuntimeError(f"generated function {self.name} reported an error")

    def bound(self, arrays, outputs):
        """A call with no arguments that evaluates from ``arrays`` into ``outputs``, whose
        addresses are set once: for a loop that calls one function on the same buffers
        at every step (float64, contiguous, right sizes; they must outlive the call, and
        only this thread may use the function meanwhile)."""
        for i, array in enumerate(arrays):
            self._arg[i] = array.ctypes.data
        for i, array in enumerate(outputs):
            self._res[i] = None if array is None else array.ctypes.data
        fn, args, name = self._fn, self._call_args, self.name

        def call():
            if fn(*args) != 0:
                raise RuntimeError(f"generated function {name} reported an error")
        return call

    def __del__(self):
        release = getattr(self, "_release", None)
        if release is not None:
            release(self._mem)


class VirtualFunction(_Checked):
    """The same interface, with the same checks, over a CasADi Function evaluated by CasADi's VM."""

    def __init__(self, function: ca.Function):
        self.name = function.name()
        self._function = function
        self.names_in = list(function.name_in())
        self.names_out = list(function.name_out())
        self.shapes_in = [function.size_in(i) for i in range(function.n_in())]
        self.shapes_out = [function.size_out(i) for i in range(function.n_out())]

    def __call__(self, *inputs) -> list[np.ndarray]:
        return self._evaluate(self._inputs(inputs))

    def _evaluate(self, arrays: list[np.ndarray]) -> list[np.ndarray]:
        args = [np.reshape(a, s, order="F") for a, s in zip(arrays, self.shapes_in)]
        result = self._function.call(args)
        return [np.asarray(ca.densify(r), dtype=np.float64).reshape(s, order="F")
                for r, s in zip(result, self.shapes_out)]

    def call_into(self, inputs, outputs) -> None:
        arrays = self._inputs(inputs)
        self._outputs(outputs, arrays)
        self.call_checked(arrays, outputs)

    def bound(self, arrays, outputs):
        """As :meth:`CompiledFunction.bound`."""
        return lambda: self.call_checked(arrays, outputs)

    def call_checked(self, arrays, outputs) -> None:
        for target, value in zip(outputs, self._evaluate(arrays)):
            if target is not None:  # same memory layout as the C call: column-major
                np.ravel(target, order="K")[:] = value.ravel(order="F")


def load_compiled(path: Path) -> ctypes.CDLL:
    """Open a library of the build cache (RTLD_LOCAL: its symbols stay private), after
    checking it against its manifest (DamagedBuild if it does not match): ctypes never
    maps a truncated or replaced file."""
    path = Path(path)
    verify_build(path.parent, path.name)
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        raise BuildError(f"cannot load {path}: {exc}") from exc
