"""Calling the generated functions from Python.

:class:`CompiledFunction` calls a function of the compiled library directly
through ctypes (no CasADi runtime on the call path; ctypes releases the GIL,
so threads each holding their own instance run in parallel).
:class:`VirtualFunction` runs the same graph on CasADi's virtual machine, the
fallback when no C compiler is available. Both take and return float64 numpy
arrays shaped like the function's dense inputs and outputs.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import casadi as ca
import numpy as np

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


class CompiledFunction:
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
        sparsity_in.argtypes = sparsity_out.argtypes = [_int]
        self.shapes_in = [self._dense_shape(sparsity_in(i), "input", i) for i in range(n_in)]
        self.shapes_out = [self._dense_shape(sparsity_out(i), "output", i) for i in range(n_out)]
        sizes = [_int() for _ in range(4)]
        lookup("work", ctypes.c_int)(*(ctypes.byref(s) for s in sizes))
        sz_arg, sz_res, sz_iw, sz_w = (s.value for s in sizes)
        self._arg = (ctypes.c_void_p * sz_arg)()
        self._res = (ctypes.c_void_p * sz_res)()
        self._iw = np.zeros(max(sz_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(sz_w, 1))
        lookup("incref", None)()
        self._mem = lookup("checkout", ctypes.c_int)()
        self._release = lookup("release", None)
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
        """Evaluate into preallocated buffers; an output of None is not computed."""
        if len(inputs) != len(self.shapes_in):
            raise TypeError(f"{self.name} takes {len(self.shapes_in)} inputs, got {len(inputs)}")
        keep = []
        for i, (value, shape) in enumerate(zip(inputs, self.shapes_in)):
            array = np.asarray(value, dtype=np.float64)
            if array.size != shape[0] * shape[1]:
                raise ValueError(f"{self.name}: input {i} needs {shape[0]}x{shape[1]} values, "
                                 f"got shape {array.shape}")
            array = np.asfortranarray(array)
            keep.append(array)
            self._arg[i] = array.ctypes.data
        for i, (array, shape) in enumerate(zip(outputs, self.shapes_out)):
            if array is not None and (array.size != shape[0] * shape[1]
                                      or not (array.flags.c_contiguous or array.flags.f_contiguous)):
                raise ValueError(f"{self.name}: output {i} needs a contiguous buffer of "
                                 f"{shape[0]}x{shape[1]} values")
            self._res[i] = None if array is None else array.ctypes.data
        if self._fn(*self._call_args) != 0:
            raise RuntimeError(f"generated function {self.name} reported an error")

    def __del__(self):
        release = getattr(self, "_release", None)
        if release is not None:
            release(self._mem)


class VirtualFunction:
    """The same interface over a CasADi Function evaluated by CasADi's VM."""

    def __init__(self, function: ca.Function):
        self.name = function.name()
        self._function = function
        self.shapes_in = [function.size_in(i) for i in range(function.n_in())]
        self.shapes_out = [function.size_out(i) for i in range(function.n_out())]

    def __call__(self, *inputs) -> list[np.ndarray]:
        if len(inputs) != len(self.shapes_in):
            raise TypeError(f"{self.name} takes {len(self.shapes_in)} inputs, got {len(inputs)}")
        args = [np.reshape(np.asarray(v, dtype=np.float64), s, order="F")
                for v, s in zip(inputs, self.shapes_in)]
        result = self._function.call(args)
        return [np.asarray(ca.densify(r), dtype=np.float64).reshape(s, order="F")
                for r, s in zip(result, self.shapes_out)]

    def call_into(self, inputs, outputs) -> None:
        for target, value in zip(outputs, self(*inputs)):
            if target is not None:  # same memory layout as the C call: column-major
                np.ravel(target, order="K")[:] = value.ravel(order="F")


def load_compiled(path: Path) -> ctypes.CDLL:
    """Open a compiled library (RTLD_LOCAL: its symbols stay private)."""
    return ctypes.CDLL(str(path))
