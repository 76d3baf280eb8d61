"""Exact identity V_dot == closed form, on the sympy translation of the V_dot graph.

The closed forms are those of the unicycle (r = 0) without disturbance, with
symbolic gains and a free normalised error n = n(e_D)::

    BFLBC, eq (6):  V' = -kD (1 - exp(-t/T)) e_D n - (ktheta/kL) sin^2 e_theta
    BC, eq (5):     V' = -k1 e_D^2 + (1 - k2/kL) v_r e_L sin e_theta - (k3/kL) v_r sin^2 e_theta

(the paper's eq (19) writes e_D^2 for e_D n; for eq (5) the cross term vanishes
only when k2 = kL). The difference is brought to a rational function in the
sines and cosines of theta_d and e_theta, every other transcendental kept as
an opaque symbol, and its numerator reduced modulo sin^2 + cos^2 - 1 for both
angles: a zero remainder proves the identity for all values of the symbols.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .error_dynamics import GAINS, VARIABLES, Configuration, vdot_function
from .graph_algebra import to_sympy


@dataclass(frozen=True)
class IdentityResult:
    proved: bool
    remainder: sp.Expr  # V_dot - closed form, simplified; 0 when proved
    closed_form: sp.Expr


def symbols() -> dict[str, sp.Symbol]:
    """sympy symbols of the V_dot inputs; gains positive, t non-negative."""
    positive = set(GAINS) | {"v_r"}
    table = {name: sp.Symbol(name, real=True, positive=name in positive) for name in VARIABLES + GAINS}
    table["t"] = sp.Symbol("t", real=True, nonnegative=True)
    table["n"] = sp.Symbol("n", real=True)
    return table


#: Sign of each factor the closed forms are built from: ``square`` and ``sector``
#: (e n(e) >= 0, proved for the normaliser) are non-negative; ``indefinite`` is not.
FACTOR_SIGNS = {"e_D^2": "square", "sin^2(e_theta)": "square", "e_D n(e_D)": "sector",
                "v_r e_L sin(e_theta)": "indefinite"}


def closed_form_terms(law: str, s: dict, m) -> list[tuple[object, str, object]]:
    """(coefficient, factor name, factor) triples whose sum is the closed form.

    ``m`` is the algebra (``sympy`` or ``casadi``): the same formula serves the
    exact identity and the interval certificate of the coefficients' signs.
    """
    sin_e = m.sin(s["e_theta"])
    if law == "bflbc":
        return [(-s["kD"] * (1 - m.exp(-s["t"] / s["T"])), "e_D n(e_D)", s["e_D"] * s["n"]),
                (-s["ktheta"] / s["kL"], "sin^2(e_theta)", sin_e**2)]
    if law == "bc":
        return [(-s["k1"], "e_D^2", s["e_D"] ** 2),
                ((1 - s["k2"] / s["kL"]) * s["v_r"], "v_r e_L sin(e_theta)", s["e_L"] * sin_e),
                (-s["k3"] / s["kL"] * s["v_r"], "sin^2(e_theta)", sin_e**2)]
    raise ValueError(f"unknown law {law!r}")


def closed_form(law: str, s: dict) -> sp.Expr:
    """The nominal r = 0 closed form of V_dot for a law (see module docstring)."""
    return sum(c * f for c, _, f in closed_form_terms(law, s, sp))


def vdot_sympy(config: Configuration, s: dict) -> sp.Expr:
    """V_dot of ``config`` as sympy, from the graph, with n a free symbol."""
    f = vdot_function(config, free_normaliser=True)
    inputs = [[s[name]] for name in VARIABLES + GAINS] + [[s["n"]]]
    return to_sympy(f, inputs)[0][0]


def reduce_trig(expr: sp.Expr, angles) -> tuple[sp.Expr, sp.Expr, dict]:
    """(numerator, denominator, back-substitution) of ``expr`` reduced modulo
    sin^2 + cos^2 = 1 for each angle in ``angles``."""
    expr = expr.replace(lambda a: isinstance(a, (sp.sin, sp.cos)), lambda a: sp.expand_trig(a))
    gens, ideal, back = [], [], {}
    for angle in angles:
        sin_a, cos_a = sp.Symbol(f"sin_{angle}"), sp.Symbol(f"cos_{angle}")
        expr = expr.subs({sp.sin(angle): sin_a, sp.cos(angle): cos_a})
        gens += [sin_a, cos_a]
        ideal.append(sin_a**2 + cos_a**2 - 1)
        back.update({sin_a: sp.sin(angle), cos_a: sp.cos(angle)})
    opaque = {}
    for atom in sorted(expr.atoms(sp.Function, sp.Pow), key=sp.default_sort_key):
        if isinstance(atom, sp.Pow) and atom.exp.is_Integer:
            continue
        opaque[atom] = sp.Dummy("opaque")
    expr = expr.xreplace(opaque)
    back.update({dummy: atom for atom, dummy in opaque.items()})
    numerator, denominator = sp.fraction(sp.together(sp.expand(expr)))
    others = sorted(expr.free_symbols - set(gens), key=sp.default_sort_key)
    basis = sp.groebner(ideal, *gens, *others, order="lex")
    _, num = sp.reduced(sp.expand(numerator), list(basis), *gens, *others, order="lex")
    _, den = sp.reduced(sp.expand(denominator), list(basis), *gens, *others, order="lex")
    return num, den, back


def check_identity(config: Configuration) -> IdentityResult:
    """Prove V_dot(config) == closed form of its law, or return the exact remainder."""
    s = symbols()
    closed = closed_form(config.law, s)
    difference = vdot_sympy(config, s) - closed
    num, den, back = reduce_trig(difference, [s["theta_d"], s["e_theta"]])
    if sp.expand(num) == 0:
        return IdentityResult(True, sp.Integer(0), closed)
    # back-substitute twice: opaque atoms may contain the sin/cos symbols
    remainder = sp.factor_terms(sp.expand((num / den).xreplace(back).xreplace(back)))
    return IdentityResult(False, remainder, closed)
