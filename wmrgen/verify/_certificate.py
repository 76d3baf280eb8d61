"""Sign certificate for V_dot <= 0 on a box, from the claimed closed form's structure.

V_dot = sum of coefficient x factor (the law's :class:`~wmrgen.model.Term`s).
It is certified <= 0 on the box when every factor is non-negative (a square,
or a sector x f(x) >= 0) and every coefficient is <= 0 on the whole box, the
latter by outward-rounded interval arithmetic (mpmath ``iv``) with branch
and bound. The sector certificate: f is odd (symbolically, on the graph),
f(0) = 0, f' > 0 on [0, SECTOR_SPLIT] and f > 0 on [SECTOR_SPLIT, R] by
intervals, so x f(x) >= 0 on [-R, R].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import mpmath
import sympy as sp

from ..model import INDEFINITE, SQUARE, Candidate, EstimationError, Sector, Term
from ._algebra import to_interval, to_sympy
from ._error_dynamics import Configuration, Setting, own_candidate
from ._identity import check_zero

#: Boxes examined per interval proof before it gives up (undecided = not proved).
MAX_BOXES = 20000
#: A box side this small relative to its position is not split further: below
#: it, bisection only chases rounding of the interval evaluation itself.
MIN_RELATIVE_WIDTH = 1e-12
#: Below this |x| the sector proof uses f' > 0 (f itself is 0 at 0, so an
#: interval of f cannot be bounded away from 0 there); above it, f > 0 directly.
SECTOR_SPLIT = 0.5

Box = dict[str, tuple[float, float]]


@dataclass
class IntervalProof:
    proved: bool
    boxes: int
    reason: str = ""


def _interval(lo, hi):
    return mpmath.iv.mpf([lo, hi])


def prove_sign(function: ca.Function, box: Box, sign: str) -> IntervalProof:
    """Prove output 0 of ``function`` (scalar inputs named as in ``box``) is
    ``"<=0"``, ``">0"`` or ``">=0"`` on the box, by bisection on the widest side.

    A box that is violated everywhere ends the search; boxes too small to split
    are set aside, and the search goes on in case another box is violated.
    """
    names = function.name_in()
    stack, examined, undecided = [dict(box)], 0, None
    while stack:
        current = stack.pop()
        examined += 1
        if examined > MAX_BOXES:
            return IntervalProof(False, examined, f"undecided after {MAX_BOXES} boxes")
        (value,) = to_interval(function, [[_interval(*current[n])] for n in names])[0]
        lo, hi = value.a, value.b
        if {"<=0": hi <= 0, ">0": lo > 0, ">=0": lo >= 0}[sign]:
            continue
        if {"<=0": lo > 0, ">0": hi <= 0, ">=0": hi < 0}[sign]:
            return IntervalProof(False, examined, f"violated on {current}")
        widest = max(names, key=lambda n: current[n][1] - current[n][0])
        a, b = current[widest]
        if b - a <= MIN_RELATIVE_WIDTH * max(1.0, abs(a)):
            undecided = undecided or current
            continue
        middle = 0.5 * (a + b)
        stack += [{**current, widest: (a, middle)}, {**current, widest: (middle, b)}]
    if undecided is not None:
        return IntervalProof(False, examined, f"cannot decide at {undecided}")
    return IntervalProof(True, examined)


def _restricted(setting: Setting, expression: ca.SX, name: str, extra=()) -> ca.Function:
    """``expression`` as a function of ``extra`` symbols and the inputs it depends on."""
    pairs = [*extra, *zip(setting.names, setting.inputs)]
    used = [(n, s) for n, s in pairs if ca.depends_on(expression, s)]
    return ca.Function(name, [s for _, s in used], [expression], [n for n, _ in used], ["value"])


def is_odd(function: ca.Function) -> bool:
    """f(-x) + f(x) == 0 identically (input 0 is x), on the sympy translation of the graph."""
    symbols = [[sp.Symbol(n, positive=True)] for n in function.name_in()]
    plus = to_sympy(function, symbols)[0][0]
    minus = to_sympy(function, [[-symbols[0][0]], *symbols[1:]])[0][0]
    return sp.simplify(sp.expand((plus + minus).rewrite(sp.exp))) == 0


def argument_range(setting: Setting, sector: Sector, box: Box) -> float:
    """R = max |x| over the box: the variable's bounds, or an interval enclosure of the
    sector's argument expression."""
    if sector.argument is None:
        return max(abs(box[sector.variable][0]), abs(box[sector.variable][1]))
    argument = _restricted(setting, sector.argument(setting.context()), "argument")
    (value,) = to_interval(argument, [[_interval(*box[n])] for n in argument.name_in()])[0]
    return float(max(abs(value.a), abs(value.b)))


def sector_argument(setting: Setting, sector: Sector) -> ca.SX:
    """x of the sector: its variable, or its argument expression."""
    if sector.argument is None:
        return setting.variables[sector.variable]
    return sector.argument(setting.context())


def prove_sector(setting: Setting, sector: Sector, box: Box) -> tuple[bool, str]:
    """x f(x) >= 0 for |x| <= R = max |x| of the box, for every parameter value in the box."""
    x = ca.SX.sym(sector.variable)
    f = _restricted(setting, sector.function(x), "f", [(sector.variable, x)])
    dfdx = _restricted(setting, ca.jacobian(sector.function(x), x), "df", [(sector.variable, x)])
    if not is_odd(f):
        return False, "f is not odd"
    R = argument_range(setting, sector, box)
    params = {n: box[n] for n in f.name_in()[1:]}
    at_zero = float(f(0.0, *(lo for lo, _ in params.values())))
    if at_zero != 0.0:
        return False, f"f(0) = {at_zero}"
    split = min(SECTOR_SPLIT, R)
    slope = prove_sign(dfdx, {sector.variable: (0.0, split),
                              **{n: box[n] for n in dfdx.name_in() if n != sector.variable}}, ">0")
    if not slope.proved:
        return False, f"f' > 0 on [0, {split}] not proved: {slope.reason}"
    if R > split:
        value = prove_sign(f, {sector.variable: (split, R), **params}, ">0")
        if not value.proved:
            return False, f"f > 0 on [{split}, {R}] not proved: {value.reason}"
    return True, (f"f odd (symbolic), f(0) = 0, f' > 0 on [0, {split:g}] and f > 0 on "
                  f"[{split:g}, {R:g}] (intervals)")


@dataclass
class Certificate:
    proved: bool
    steps: list[str] = field(default_factory=list)
    #: "where d_hat = d" when the proof needs the estimate exact (a disturbed loop whose
    #: V_dot holds the observer's error); "" for a proof on the whole box.
    condition: str = ""


def _is_sector_product(setting: Setting, term: Term) -> bool:
    """The term's factor equals x f(x) identically (sympy, on the graphs)."""
    x = sector_argument(setting, term.sign)
    return check_zero(setting, term.factor - x * term.sign.function(x))


def _estimation_step(setting: Setting, term: Term) -> tuple[bool, str]:
    """The factor is w . (d_hat - d) for the verifier's own d (exact), so it is zero where
    the estimate is exact; without disturbance d = 0 and the loop keeps d_hat = 0."""
    sign, c = term.sign, setting.context()
    d_hat = c.d_hat if sign.uses_estimate else ca.SX.zeros(2)
    expected = ca.dot(sign.weight(c), d_hat - setting.disturbance())
    if not check_zero(setting, term.factor - expected):
        return False, f"factor {term.name} is not w . (d_hat - d) for the configuration's d"
    if not setting.config.disturbance:
        return True, (f"factor {term.name} = w . (d_hat - d) is 0: no disturbance (d = 0) and "
                      "the observer keeps d_hat = 0")
    if not sign.uses_estimate:
        return False, f"factor {term.name} = -w . d: the law does not use the estimate"
    return True, f"factor {term.name} = w . (d_hat - d) is 0 where d_hat = d"


def _factor_step(setting: Setting, term: Term, box: Box) -> tuple[bool, str]:
    """Why the factor of ``term`` is >= 0 on the box, or why that is not proved."""
    if isinstance(term.sign, EstimationError):
        return _estimation_step(setting, term)
    if term.sign == INDEFINITE:
        return False, f"factor {term.name} is indefinite: no sign certificate"
    if isinstance(term.sign, Sector):
        if term.sign.argument is None and term.sign.variable not in setting.variables:
            return False, f"factor {term.name}: unknown sector variable {term.sign.variable!r}"
        if not _is_sector_product(setting, term):
            return False, (f"factor {term.name} is not {term.sign.variable} f("
                           f"{term.sign.variable}) for the sector's f")
        ok, why = prove_sector(setting, term.sign, box)
        return ok, f"factor {term.name} >= 0: {why}" if ok else f"factor {term.name}: {why}"
    if term.sign == SQUARE:
        factor = _restricted(setting, term.factor, "factor")
        proof = prove_sign(factor, {n: box[n] for n in factor.name_in()}, ">=0")
        return proof.proved, (f"factor {term.name} >= 0: a square ({proof.boxes} boxes)"
                              if proof.proved else f"factor {term.name} >= 0 not proved: "
                              f"{proof.reason}")
    raise ValueError(f"term {term.name}: unknown sign {term.sign!r}")


def certify(config: Configuration, box: Box, candidate: Candidate | None = None) -> Certificate:
    """Certify the candidate's claimed closed form is <= 0 on ``box``."""
    setting = Setting(config)
    candidate = candidate or own_candidate(config)
    if candidate.claim is None:
        return Certificate(False, ["the candidate claims no closed form"])
    steps, proved, condition = [], True, ""
    for index, term in enumerate(candidate.claim(setting.context())):
        ok, step = _factor_step(setting, term, box)
        steps.append(step)
        proved &= ok
        if isinstance(term.sign, EstimationError):
            condition = "where d_hat = d" if ok and setting.config.disturbance else condition
            continue
        if term.sign == INDEFINITE:
            continue
        coefficient = _restricted(setting, term.coefficient, f"coefficient_{index}")
        proof = prove_sign(coefficient, {n: box[n] for n in coefficient.name_in()}, "<=0")
        steps.append(f"coefficient of {term.name} <= 0 on the box: "
                     + (f"proved ({proof.boxes} boxes)" if proof.proved else proof.reason))
        proved &= proof.proved
    return Certificate(proved, steps, condition if proved else "")
