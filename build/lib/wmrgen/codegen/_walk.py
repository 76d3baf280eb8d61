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
