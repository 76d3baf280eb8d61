"""Exact identity V_dot == the law's claimed closed form, on the sympy translation.

A law's Lyapunov candidate may claim a closed form of V_dot for the unicycle
(r = 0) without slip (:class:`~wmrgen.model.Candidate`): BFLBC, eq (6)::

    V' = -kD (1 - exp(-t/T)) e_D n(e_D) - (ktheta/kL) sin^2 e_theta

(the paper's eq (19) writes e_D^2 for e_D n(e_D)). The residual V_dot - closed
form is built as one CasADi graph, translated to sympy, brought to a rational
function in the sines and cosines of theta_d and e_theta (every other
transcendental kept as an opaque symbol), and its numerator reduced modulo
sin^2 + cos^2 - 1 for both angles: a zero remainder proves the identity for
all values of the symbols.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy as sp

from ..spec import NONNEGATIVE, POSITIVE
from ._algebra import to_sympy
from ._error_dynamics import VARIABLES, Configuration, Setting, own_candidate


@dataclass(frozen=True)
class IdentityResult:
    claimed: bool  # False when the candidate claims no closed form
    proved: bool
    remainder: sp.Expr | None  # V_dot - closed form, simplified; 0 when proved
    closed_form: sp.Expr | None


def sympy_symbols(setting: Setting) -> list[sp.Symbol]:
    """sympy symbols of the V-dot inputs, with the signs their declarations give.

    A parameter is printed by its symbol (``kD``) unless that name is taken by a
    variable or another parameter: then by its C name (``gains_kD``), so two
    inputs never become one sympy symbol.
    """
    table = []
    for name in VARIABLES:
        assumptions = {"v_r": {"positive": True}, "t": {"nonnegative": True}}.get(name, {})
        table.append(sp.Symbol(name, real=True, **assumptions))
    symbols = [e.symbol for e in setting.entries]
    for entry in setting.entries:
        rule = entry.parameter.rule
        assumptions = ({"positive": True} if rule is POSITIVE else
                       {"nonnegative": True} if rule is NONNEGATIVE else {})
        unique = entry.symbol not in VARIABLES and symbols.count(entry.symbol) == 1
        table.append(sp.Symbol(entry.symbol if unique else entry.c_name, real=True, **assumptions))
    return table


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


def residual(config: Configuration, candidate=None) -> tuple[sp.Expr, sp.Expr, list] | None:
    """(V_dot - closed form, closed form, symbols) in sympy, or None without a claim."""
    setting = Setting(config)
    candidate = candidate or own_candidate(config)
    if candidate.claim is None:
        return None
    terms = candidate.claim(setting.context())
    vdot = ca.sum1(setting.vdot_terms(candidate))
    closed = sum((t.coefficient * t.factor for t in terms), ca.SX(0))
    graph = setting.function("residual", [vdot - closed, closed], ["residual", "closed_form"])
    symbols = sympy_symbols(setting)
    difference, closed_form = to_sympy(graph, [[s] for s in symbols])
    return difference[0], closed_form[0], symbols


def check_identity(config: Configuration, candidate=None) -> IdentityResult:
    """Prove V_dot(config) == the candidate's closed form, or return the exact remainder."""
    found = residual(config, candidate)
    if found is None:
        return IdentityResult(False, False, None, None)
    difference, closed, symbols = found
    by_name = {s.name: s for s in symbols}
    num, den, back = reduce_trig(difference, [by_name["theta_d"], by_name["e_theta"]])
    if sp.expand(num) == 0:
        return IdentityResult(True, True, sp.Integer(0), closed)
    # back-substitute twice: opaque atoms may contain the sin/cos symbols
    remainder = sp.factor_terms(sp.expand((num / den).xreplace(back).xreplace(back)))
    return IdentityResult(True, False, remainder, closed)
