"""One walk over the instructions of a CasADi SX Function, for every consumer.

The sympy translation and the interval evaluation of :mod:`wmrgen.verify`
and the SIMD C emitter of :mod:`wmrgen.codegen` all read a graph through
:func:`instructions`, so the proofs, the certificates and the batch simulator
see exactly the instructions CasADi's own code generator compiles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import casadi as ca
import numpy as np

#: Opcode -> its name in CasADi (``OP_SIN`` ...), for messages.
OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


@dataclass(frozen=True)
class Instruction:
    """One SX instruction: ``op`` on work slots ``args`` into ``res``.

    For ``OP_INPUT``, ``args`` = (input index, nonzero), ``res`` = (slot,);
    for ``OP_OUTPUT``, ``args`` = (slot,), ``res`` = (output index, nonzero);
    for ``OP_CONST``, ``constant`` holds the value.
    """

    op: int
    args: tuple[int, ...]
    res: tuple[int, ...]
    constant: float | None = None

    @property
    def op_name(self) -> str:
        return OP_NAMES.get(self.op, str(self.op))


def instructions(function: ca.Function) -> Iterator[Instruction]:
    """The instructions of SX ``function`` in execution order."""
    if not function.is_a("SXFunction"):
        raise TypeError(f"{function.name()} is not an SX function; call .expand() first")
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        constant = float(function.instruction_constant(k)) if op == ca.OP_CONST else None
        yield Instruction(op, tuple(function.instruction_input(k)),
                          tuple(function.instruction_output(k)), constant)


def evaluate(function: ca.Function, inputs, ops: dict[int, Callable], constant: Callable):
    """Outputs (lists of nonzeros) of SX ``function`` on ``inputs`` (lists of nonzeros)
    in another algebra: ``ops`` maps opcodes to callables, ``constant`` turns a
    float constant of the graph into the algebra's value."""
    work = [None] * function.sz_w()
    outputs = [[None] * function.nnz_out(i) for i in range(function.n_out())]
    for ins in instructions(function):
        if ins.op == ca.OP_INPUT:
            work[ins.res[0]] = inputs[ins.args[0]][ins.args[1]]
        elif ins.op == ca.OP_OUTPUT:
            outputs[ins.res[0]][ins.res[1]] = work[ins.args[0]]
        elif ins.op == ca.OP_CONST:
            work[ins.res[0]] = constant(ins.constant)
        else:
            try:
                f = ops[ins.op]
            except KeyError:
                raise NotImplementedError(f"{function.name()}: opcode {ins.op_name} has no "
                                          "translation") from None
            work[ins.res[0]] = f(*(work[a] for a in ins.args))
    return outputs


def _if_else_zero(condition, value):
    return np.where(condition != 0, value, 0.0)


#: Opcodes as numpy ufuncs: a graph evaluated on arrays, every point at once.
NUMPY_OPS = {
    ca.OP_ADD: np.add, ca.OP_SUB: np.subtract, ca.OP_MUL: np.multiply, ca.OP_DIV: np.divide,
    ca.OP_NEG: np.negative, ca.OP_SQ: np.square, ca.OP_TWICE: lambda a: 2.0 * a,
    ca.OP_INV: lambda a: 1.0 / a, ca.OP_ASSIGN: lambda a: a,
    ca.OP_SIN: np.sin, ca.OP_COS: np.cos, ca.OP_TAN: np.tan, ca.OP_ASIN: np.arcsin,
    ca.OP_ACOS: np.arccos, ca.OP_ATAN: np.arctan, ca.OP_ATAN2: np.arctan2,
    ca.OP_SINH: np.sinh, ca.OP_COSH: np.cosh, ca.OP_TANH: np.tanh, ca.OP_ASINH: np.arcsinh,
    ca.OP_ACOSH: np.arccosh, ca.OP_ATANH: np.arctanh, ca.OP_EXP: np.exp, ca.OP_LOG: np.log,
    ca.OP_SQRT: np.sqrt, ca.OP_POW: np.power, ca.OP_CONSTPOW: np.power, ca.OP_FABS: np.abs,
    ca.OP_FMIN: np.fmin, ca.OP_FMAX: np.fmax, ca.OP_SIGN: np.sign,
    ca.OP_COPYSIGN: np.copysign, ca.OP_FLOOR: np.floor, ca.OP_CEIL: np.ceil,
    ca.OP_FMOD: np.fmod,
    ca.OP_LT: lambda a, b: np.less(a, b) * 1.0, ca.OP_LE: lambda a, b: np.less_equal(a, b) * 1.0,
    ca.OP_EQ: lambda a, b: np.equal(a, b) * 1.0, ca.OP_NE: lambda a, b: np.not_equal(a, b) * 1.0,
    ca.OP_NOT: lambda a: np.equal(a, 0) * 1.0,
    ca.OP_AND: lambda a, b: np.logical_and(a != 0, b != 0) * 1.0,
    ca.OP_OR: lambda a, b: np.logical_or(a != 0, b != 0) * 1.0,
    ca.OP_IF_ELSE_ZERO: _if_else_zero,
}


def evaluate_arrays(function: ca.Function, inputs, n: int) -> list[np.ndarray]:
    """Outputs of SX ``function`` at n points at once: ``inputs`` holds one array per input,
    shaped (nonzeros, n) (or (nonzeros,) for one value shared by all points); each output
    comes back (nonzeros, n). The same instructions as the C, in numpy's float64."""
    columns = [list(np.asarray(x, dtype=float)) for x in inputs]  # rows, or shared values
    with np.errstate(all="ignore"):  # a bad point gives NaN or inf, which the caller reads
        outputs = evaluate(function, columns, NUMPY_OPS, float)
    return [np.array([np.broadcast_to(v, (n,)) for v in out]).reshape(len(out), n)
            for out in outputs]
