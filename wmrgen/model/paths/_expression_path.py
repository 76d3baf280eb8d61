"""A path written as two expressions of t: ``path.x = "15 - 2*cos(t + pi/2)"``.

The texts are structure: parsed by the whitelist grammar of
:mod:`._expression` (never evaluated as Python) and built into the graph, so a
new pair of expressions builds once. A bad expression is refused with the key
and the column of the fault.
"""

from __future__ import annotations

import casadi as ca

from ...errors import ExpressionError, InvalidValue
from ...spec import Parameter
from .._component import Path, Values
from ._expression import FUNCTIONS, parse

_GRAMMAR = ("an expression of t with numbers, pi, + - * / **, parentheses and "
            + ", ".join(sorted(FUNCTIONS)))
X = Parameter("path.x", "15 - 2*cos(t + pi/2)", "m", f"x_d(t): {_GRAMMAR}", role="structural")
Y = Parameter("path.y", "15 - 2*sin(t + pi/2)", "m", "y_d(t), the same grammar",
              role="structural")


class ExpressionPath(Path):
    """x_d(t) and y_d(t) as expressions (the defaults are the paper's circle, eq (21))."""

    name = "expression"
    description = "x_d(t) and y_d(t) written as expressions of t"
    parameters = (X, Y)

    def __init__(self, shape: tuple = ()):
        self._shape = shape

    def validate(self, value_of) -> None:
        for parameter in (X, Y):
            try:
                parse(value_of(parameter.key), parameter.key)
            except ExpressionError as exc:
                raise InvalidValue(parameter.key, str(exc)) from None

    def shape(self, value_of) -> tuple:
        return (value_of(X.key), value_of(Y.key))

    def configured(self, shape: tuple) -> "ExpressionPath":
        return ExpressionPath(shape)

    def position(self, t, p: Values):
        x, y = self._shape or (X.default, Y.default)
        return ca.vertcat(parse(x, X.key).build(t), parse(y, Y.key).build(t))
