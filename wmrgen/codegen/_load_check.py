"""The load test of a new library, run as a script in a fresh interpreter (``python -I
_load_check.py LIBRARY``), so a broken library cannot crash the building process.

It loads the library, then evaluates the functions named on stdin (JSON: a list of
``[name, [input nonzeros, ...]]``) through CasADi's C API and prints their outputs'
nonzeros as JSON; the builder compares them with the symbolic functions. Only the
standard library: no numpy, no CasADi, no wmrgen (fast to start, nothing shared).
"""

import ctypes
import json
import sys

INT = ctypes.c_longlong  # casadi_int, CasADi's default
REAL = ctypes.c_double  # casadi_real as the builder generates it


def _sized(library, name: str, suffix: str):
    symbol = getattr(library, f"{name}_{suffix}")
    symbol.restype = INT
    return symbol


def evaluate(library, name: str, inputs: list) -> list:
    """The outputs (lists of nonzeros) of function ``name`` at ``inputs``."""
    function = getattr(library, name)
    n_in, n_out = _sized(library, name, "n_in")(), _sized(library, name, "n_out")()
    sparsity_out = getattr(library, f"{name}_sparsity_out")
    sparsity_out.restype, sparsity_out.argtypes = ctypes.POINTER(INT), [INT]
    sizes = [INT() for _ in range(4)]
    work = getattr(library, f"{name}_work")
    work.restype = ctypes.c_int
    if work(*(ctypes.byref(s) for s in sizes)) != 0:
        raise RuntimeError(f"its function {name}_work reported an error")
    sz_arg, sz_res, sz_iw, sz_w = (s.value for s in sizes)
    arg = (ctypes.c_void_p * max(sz_arg, n_in, 1))()
    res = (ctypes.c_void_p * max(sz_res, n_out, 1))()
    values = [(REAL * max(len(v), 1))(*v) for v in inputs]
    for i, array in enumerate(values):
        arg[i] = ctypes.cast(array, ctypes.c_void_p)
    outputs, counts = [], []
    for i in range(n_out):
        pattern = sparsity_out(i)
        rows, cols = pattern[0], pattern[1]
        counts.append(rows * cols if pattern[2] == 1 else pattern[2 + cols])
        outputs.append((REAL * max(counts[-1], 1))())
        res[i] = ctypes.cast(outputs[-1], ctypes.c_void_p)
    iw, w = (INT * max(sz_iw, 1))(), (REAL * max(sz_w, 1))()
    function.restype = ctypes.c_int
    function.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
    if function(arg, res, iw, w, 0) != 0:
        raise RuntimeError(f"its function {name} reported an error")
    return [list(out)[:n] for out, n in zip(outputs, counts)]


def main() -> None:
    library = ctypes.CDLL(sys.argv[1])
    requests = json.loads(sys.stdin.read() or "[]")
    try:
        # NaN and infinity tokens on purpose: an output may be either, and the builder
        # (Python's json too, never written to a file) compares them as values
        print(json.dumps([evaluate(library, name, inputs) for name, inputs in requests]))
    except RuntimeError as exc:  # the reason alone, as the builder shows it
        sys.exit(str(exc))


if __name__ == "__main__":
    main()
