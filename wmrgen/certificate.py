"""Sign certificate for V_dot <= 0 on a box, from the closed form's structure.

V_dot = sum of coefficient x factor (``identity.closed_form_terms``). It is
certified <= 0 on the box when every factor is non-negative (a square, or the
sector e n(e) >= 0 of the normaliser) and every coefficient is <= 0 on the
whole box, the latter by outward-rounded interval arithmetic (mpmath ``iv``)
with branch and bound. The sector certificate: n is odd (symbolically, on the
graph), n(0) = 0, n' > 0 on [0, SECTOR_SPLIT] and n > 0 on [SECTOR_SPLIT, R]
by intervals, so e n(e) >= 0 on [-R, R].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import mpmath
import sympy as sp

from .graph_algebra import to_interval, to_sympy
from .identity import FACTOR_SIGNS, closed_form_terms
from .normaliser import normalise

#: Boxes examined per interval proof before it gives up (undecided = not proved).
MAX_BOXES = 20000
#: A box side this small relative to its position is not split further: below
#: it, bisection only chases rounding of the interval evaluation itself.
MIN_RELATIVE_WIDTH = 1e-12
#: Below this |e_D| [m] the sector proof uses n' > 0 (n itself is 0 at 0, so an
#: interval of n cannot be bounded away from 0 there); above it, n > 0 directly.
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


def _scalar_function(name: str, expression_of, inputs: list[str]) -> ca.Function:
    sym = {n: ca.SX.sym(n) for n in inputs}
    return ca.Function(name, [sym[n] for n in inputs], [expression_of(sym)], inputs, ["value"])


def normaliser_is_odd() -> bool:
    """n(-e) + n(e) == 0 identically, on the sympy translation of the normaliser graph."""
    e, E, slope = sp.symbols("e E slope", positive=True)
    graph = _scalar_function("n", lambda s: normalise(s["e"], s["E"], s["slope"]), ["e", "E", "slope"])
    n_plus = to_sympy(graph, [[e], [E], [slope]])[0][0]
    n_minus = to_sympy(graph, [[-e], [E], [slope]])[0][0]
    total = sp.expand((n_plus + n_minus).rewrite(sp.exp))
    return sp.simplify(total) == 0


def prove_sector(box: Box) -> tuple[bool, str]:
    """e n(e) >= 0 for |e| <= R = max |e_D| of the box, for all E, slope in the box."""
    R = max(abs(box["e_D"][0]), abs(box["e_D"][1]))
    params = {"E": box["E"], "slope": box["slope"]}
    if not normaliser_is_odd():
        return False, "n is not odd"
    n = _scalar_function("n", lambda s: normalise(s["e"], s["E"], s["slope"]), ["e", "E", "slope"])
    dn = _scalar_function("dn", lambda s: ca.jacobian(normalise(s["e"], s["E"], s["slope"]), s["e"]),
                          ["e", "E", "slope"])
    at_zero = n(0, box["E"][0], box["slope"][0])
    if float(at_zero) != 0.0:
        return False, f"n(0) = {float(at_zero)}"
    split = min(SECTOR_SPLIT, R)
    slope_proof = prove_sign(dn, {"e": (0.0, split), **params}, ">0")
    if not slope_proof.proved:
        return False, f"n' > 0 on [0, {split}] not proved: {slope_proof.reason}"
    if R > split:
        value_proof = prove_sign(n, {"e": (split, R), **params}, ">0")
        if not value_proof.proved:
            return False, f"n > 0 on [{split}, {R}] not proved: {value_proof.reason}"
    return True, (f"n odd (symbolic), n(0) = 0, n' > 0 on [0, {split:g}] and n > 0 on "
                  f"[{split:g}, {R:g}] (intervals)")


@dataclass
class Certificate:
    proved: bool
    steps: list[str] = field(default_factory=list)


def certify(law: str, box: Box) -> Certificate:
    """Certify the closed form of ``law`` is <= 0 on ``box`` (see module docstring)."""
    steps, proved = [], True
    terms = closed_form_terms(law, {n: ca.SX.sym(n) for n in ("e_D", "e_L", "e_theta", "n")}
                              | {n: ca.SX.sym(n) for n in box}, ca)
    for index, (_, factor, _) in enumerate(terms):
        sign = FACTOR_SIGNS[factor]
        if sign == "indefinite":
            steps.append(f"factor {factor} is indefinite: no sign certificate")
            proved = False
            continue
        if sign == "sector":
            ok, why = prove_sector(box)
            steps.append(f"factor {factor} >= 0: {why}" if ok else f"factor {factor}: {why}")
            proved &= ok
        else:
            steps.append(f"factor {factor} >= 0: a square")
        coefficient = _coefficient_function(law, index, box)
        proof = prove_sign(coefficient, {n: box[n] for n in coefficient.name_in()}, "<=0")
        steps.append(f"coefficient of {factor} <= 0 on the box: "
                     + (f"proved ({proof.boxes} boxes)" if proof.proved else proof.reason))
        proved &= proof.proved
    return Certificate(proved, steps)


def _coefficient_function(law: str, index: int, box: Box) -> ca.Function:
    sym = {n: ca.SX.sym(n) for n in ("e_D", "e_L", "e_theta", "n") + tuple(box)}
    coefficient = closed_form_terms(law, sym, ca)[index][0]
    used = [n for n in box if ca.depends_on(coefficient, sym[n])]
    return ca.Function(f"coefficient_{index}", [sym[n] for n in used], [coefficient], used, ["c"])
