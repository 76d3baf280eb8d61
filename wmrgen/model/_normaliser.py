"""Fuzzy error normaliser e_Dnorm = n(e_D) of eq (6), built as reading R5 reads it.

A zero-order Takagi-Sugeno system on e_D with three smooth rules,
Negative / Zero / Positive, consequents -E, 0, +E and weighted-average
defuzzification. Memberships are logistic functions sigma(x) = (1 + tanh(x/2))/2
of slope ``a`` [1/m] centred at -c and +c::

    N(e) = sigma(-a (e + c)),  P(e) = sigma(a (e - c)),  Z(e) = 1 - N(e) - P(e)

so the three form a partition of unity (Z is the bump
sigma(a (e + c)) - sigma(a (e - c)) > 0). The centre c is chosen so that
n'(0) = 1, i.e. 2 E a sigma'(a c) = 1:

    c = (2 / a) artanh(sqrt(1 - 2 / (E a))),   which needs E a >= 2.

Then n(e) = E (P(e) - N(e)) is odd, strictly increasing, |n| < E and C-infinity;
with tanh in place of exp it has no overflow for any e.
"""

from __future__ import annotations

import contextvars
from contextlib import contextmanager

import casadi as ca

from ..spec import POSITIVE, Constraint, Parameter

BOUND = Parameter("normaliser.E", 1.0, "m", "bound of the normalised error, |n| < E",
                  "reading R5", POSITIVE)
SLOPE = Parameter("normaliser.slope", 4.0, "1/m", "slope of the logistic memberships",
                  "reading R5", POSITIVE)
#: n'(0) = 1 needs E slope >= 2 (the membership centre below is real only then).
REACHABLE = Constraint((BOUND.key, SLOPE.key), lambda E, slope: E * slope >= 2,
                       lambda E, slope: f"must be >= 2 / E = {2 / E:g} so that n'(0) = 1 is "
                                        f"reachable, got {slope!r}", "E * slope >= 2")
PARAMETERS = (BOUND, SLOPE)


def logistic(x):
    """sigma(x) = 1 / (1 + exp(-x)), written with tanh so no branch overflows."""
    return 0.5 * (1 + ca.tanh(0.5 * x))


def membership_centre(E, slope):
    """Centre c [m] of the N and P memberships that makes n'(0) = 1 (needs E slope >= 2)."""
    return 2 / slope * ca.atanh(ca.sqrt(1 - 2 / (E * slope)))


def memberships(e, E, slope):
    """Degrees (N, Z, P) of the three rules at error e [m]; they sum to 1."""
    c = membership_centre(E, slope)
    negative = logistic(-slope * (e + c))
    positive = logistic(slope * (e - c))
    zero = logistic(slope * (e + c)) - positive
    return negative, zero, positive


def weighted_average(e, E, slope):
    """Defuzzification written out: (-E N + 0 Z + E P) / (N + Z + P)."""
    negative, zero, positive = memberships(e, E, slope)
    return (-E * negative + 0 * zero + E * positive) / (negative + zero + positive)


def normalise(e, E, slope):
    """Normalised error n(e) [m] = E (P - N): the weighted average, whose
    denominator N + Z + P is 1 identically (sigma(x) + sigma(-x) = 1), so the
    generated code spends no third tanh and no division on it.

    (The tanh addition theorem would give a one-tanh closed form,
    (2/a) tanh(a e/2) / (1 - (1 - 2/(E a)) tanh^2(a e/2)), but it can round to
    1 ulp beyond E in saturation; P, N in [0, 1] keep |n| <= E exactly.)"""
    negative, _, positive = memberships(e, E, slope)
    return E * (positive - negative)


def normalise_one_exp(e, E, slope):
    """n(e) [m] from one exp, eq (N1) (docs/ARCHITECTURE.md): with q = exp(-a |e|) in
    (0, 1] and K = exp(a c) (a parameter only, hoisted),

        n(e) = sign(e) E K (1 - q^2) / ((1 + K q)(q + K)),

    which is E (P - N) written with P = q' / (q' + K), N = 1 / (1 + K q'), q' = exp(a e),
    and q' replaced by 1/q for e > 0 (n is odd). q <= 1, so nothing overflows for any
    e; NaN stays NaN; e = +-inf gives +-E. The form codegen builds (one exp in place of
    two tanh); tests/test_normaliser_rewrite.py proves it equal to :func:`normalise`
    (sympy) and measures the two against each other and an exact n in ulp."""
    c = membership_centre(E, slope)
    K = ca.exp(slope * c)
    q = ca.exp(-slope * ca.fabs(e))
    return ca.copysign(E * K * (1 - q * q) / ((1 + K * q) * (q + K)), e)


#: Which form :func:`normalised` builds: the model's (eq 6 as written, what verify reads)
#: or, inside :func:`codegen_forms`, the one-exp rewrite that the generated C computes.
_FORM = contextvars.ContextVar("wmrgen_normaliser_form", default="model")


@contextmanager
def codegen_forms():
    """Graphs built inside use the rewrites proved equal to the model for code
    generation (:func:`normalise_one_exp`); verify builds its own outside."""
    token = _FORM.set("one_exp")
    try:
        yield
    finally:
        _FORM.reset(token)


def normalised(e, p):
    """n(e) [m] with E and slope read from the graph's parameter values ``p``: the model's
    form, or inside :func:`codegen_forms` the one-exp rewrite."""
    form = normalise_one_exp if _FORM.get() == "one_exp" else normalise
    return form(e, p[BOUND], p[SLOPE])


def normaliser_function() -> ca.Function:
    """``normaliser(e, E, slope) -> n``, reading R5."""
    e, E, slope = ca.SX.sym("e"), ca.SX.sym("E"), ca.SX.sym("slope")
    return ca.Function("normaliser", [e, E, slope], [normalise(e, E, slope)],
                       ["e", "E", "slope"], ["n"])
