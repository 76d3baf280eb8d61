"""A CasADi SX graph in two other algebras: sympy (exact) and intervals.

Through the one instruction walker of :mod:`wmrgen.codegen` a graph becomes a
sympy expression (exact: constants become rationals where they are) or is
evaluated in interval arithmetic (mpmath ``iv``, outward rounded), so the
proofs and certificates work on exactly the graphs that are compiled.
"""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import mpmath
import sympy as sp

from ..codegen import evaluate

#: Largest denominator tried when recognising a float constant as a rational.
MAX_DENOMINATOR = 10**6


def exact_constant(value: float):
    """A float as sympy Rational when a small rational equals it exactly, else Float.

    0.5 -> 1/2; 0.2 (not exactly representable) -> 1/5 when float(1/5) == 0.2.
    """
    if math.isinf(value) or math.isnan(value):
        raise ValueError(f"graph constant {value} has no exact form")
    fraction = Fraction(value).limit_denominator(MAX_DENOMINATOR)
    if float(fraction) == value:
        return sp.Rational(fraction.numerator, fraction.denominator)
    return sp.Float(value, 17)


def _indicator(relation):
    """A relation as the number the graph uses it as: 1 where it holds, else 0."""
    if relation is sp.true:
        return sp.Integer(1)
    if relation is sp.false:
        return sp.Integer(0)
    return sp.Piecewise((1, relation), (0, True))


def _truth(value):
    return value if isinstance(value, sp.logic.boolalg.Boolean) else sp.Ne(value, 0)


def _if_else_zero_sympy(c, x):
    condition = c if isinstance(c, sp.logic.boolalg.Boolean) else sp.Ne(c, 0)
    if condition is sp.true:
        return x
    if condition is sp.false:
        return sp.Integer(0)
    return sp.Piecewise((x, condition), (0, True))


SYMPY_OPS = {
    ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b, ca.OP_DIV: lambda a, b: a / b,
    ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a**2, ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a, ca.OP_ASSIGN: lambda a: a,
    ca.OP_POW: lambda a, b: a**b, ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_SQRT: sp.sqrt, ca.OP_EXP: sp.exp, ca.OP_LOG: sp.log,
    ca.OP_SIN: sp.sin, ca.OP_COS: sp.cos, ca.OP_TAN: sp.tan,
    ca.OP_ASIN: sp.asin, ca.OP_ACOS: sp.acos, ca.OP_ATAN: sp.atan, ca.OP_ATAN2: sp.atan2,
    ca.OP_SINH: sp.sinh, ca.OP_COSH: sp.cosh, ca.OP_TANH: sp.tanh,
    ca.OP_ASINH: sp.asinh, ca.OP_ACOSH: sp.acosh, ca.OP_ATANH: sp.atanh,
    ca.OP_FABS: sp.Abs, ca.OP_SIGN: sp.sign,
    ca.OP_COPYSIGN: lambda a, b: sp.Piecewise((sp.Abs(a), b >= 0), (-sp.Abs(a), True)),
    ca.OP_FMIN: sp.Min, ca.OP_FMAX: sp.Max,
    ca.OP_LT: lambda a, b: _indicator(sp.Lt(a, b)), ca.OP_LE: lambda a, b: _indicator(sp.Le(a, b)),
    ca.OP_EQ: lambda a, b: _indicator(sp.Eq(a, b)), ca.OP_NE: lambda a, b: _indicator(sp.Ne(a, b)),
    ca.OP_NOT: lambda a: _indicator(sp.Not(_truth(a))),
    ca.OP_AND: lambda a, b: _indicator(sp.And(_truth(a), _truth(b))),
    ca.OP_OR: lambda a, b: _indicator(sp.Or(_truth(a), _truth(b))),
    ca.OP_IF_ELSE_ZERO: _if_else_zero_sympy,
}


def _monotone(f):
    """Interval extension of an increasing function, rounded outward."""
    def extension(x):
        lo, hi = mpmath.mpf(x.a), mpmath.mpf(x.b)
        with mpmath.workprec(mpmath.iv.prec + 20):
            a, b = f(lo), f(hi)
        pad = mpmath.mpf(2) ** (-(mpmath.iv.prec - 4))
        return mpmath.iv.mpf([a - abs(a) * pad - mpmath.mpf(2) ** -1000,
                              b + abs(b) * pad + mpmath.mpf(2) ** -1000])
    return extension


def _iv_square(a):
    lo, hi = a.a, a.b
    if lo >= 0:
        return a * a
    if hi <= 0:
        return a * a
    top = max(-lo, hi)
    return mpmath.iv.mpf([0, (top * top).b])


def _iv_truth(always: bool, never: bool):
    """An indicator over intervals: 1 where the relation holds for every point, 0 where
    for none, [0, 1] where it depends on the point."""
    return mpmath.iv.mpf(1 if always else 0 if never else [0, 1])


def _iv_eq(a, b):
    return _iv_truth(a.a == a.b == b.a == b.b, a.b < b.a or b.b < a.a)


def _iv_ne(a, b):
    equal = _iv_eq(a, b)
    return mpmath.iv.mpf([1 - equal.b, 1 - equal.a])


INTERVAL_OPS = {
    ca.OP_EQ: _iv_eq, ca.OP_NE: _iv_ne,
    ca.OP_LT: lambda a, b: _iv_truth(a.b < b.a, a.a >= b.b),
    ca.OP_LE: lambda a, b: _iv_truth(a.b <= b.a, a.a > b.b),
    ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b, ca.OP_DIV: lambda a, b: a / b,
    ca.OP_NEG: lambda a: -a, ca.OP_SQ: _iv_square, ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a, ca.OP_ASSIGN: lambda a: a,
    ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_SQRT: mpmath.iv.sqrt, ca.OP_EXP: mpmath.iv.exp, ca.OP_LOG: mpmath.iv.log,
    ca.OP_SIN: mpmath.iv.sin, ca.OP_COS: mpmath.iv.cos,
    ca.OP_ATAN: _monotone(mpmath.atan),
    ca.OP_TANH: _monotone(mpmath.tanh), ca.OP_ATANH: _monotone(mpmath.atanh),
    ca.OP_SINH: _monotone(mpmath.sinh), ca.OP_ASINH: _monotone(mpmath.asinh),
}


def to_sympy(function: ca.Function, symbols) -> list[list]:
    """Exact sympy translation; ``symbols[i]`` lists the sympy symbols of input i."""
    return evaluate(function, symbols, SYMPY_OPS, exact_constant)


def interval_constant(value: float):
    return mpmath.iv.mpf(value)


def to_interval(function: ca.Function, boxes) -> list[list]:
    """Outward-rounded interval enclosure of the outputs over the input ``boxes``."""
    return evaluate(function, boxes, INTERVAL_OPS, interval_constant)
