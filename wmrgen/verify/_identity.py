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
from functools import lru_cache

import casadi as ca
import sympy as sp

from ..spec import NONNEGATIVE, POSITIVE
from ._algebra import to_sympy
from ._error_dynamics import Configuration, Setting, own_candidate
from ._stored import stored

#: Proofs a process keeps (a configuration and candidate each): sympy takes seconds
#: per proof, and verify, the report and a notebook ask for the same ones again.
PROOFS_KEPT = 256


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
    for name in setting.variables:
        assumptions = {"v_r": {"positive": True}, "t": {"nonnegative": True}}.get(name, {})
        table.append(sp.Symbol(name, real=True, **assumptions))
    symbols = [e.symbol for e in setting.entries]
    for entry in setting.entries:
        rule = entry.parameter.rule
        assumptions = ({"positive": True} if rule is POSITIVE else
                       {"nonnegative": True} if rule is NONNEGATIVE else {})
        unique = entry.symbol not in setting.variables and symbols.count(entry.symbol) == 1
        table.append(sp.Symbol(entry.symbol if unique else entry.c_name, real=True, **assumptions))
    return table


def reduce_trig(expr: sp.Expr, angles, relations=(), roots: bool = False
                ) -> tuple[sp.Expr, sp.Expr, dict]:
    """(numerator, denominator, back-substitution) of ``expr`` reduced modulo
    sin^2 + cos^2 = 1 for each angle in ``angles``, and modulo ``relations`` (each an
    expression that is zero); ``roots``: also modulo B^2 = x for each sqrt(x) = B."""
    def trig(e):
        return e.replace(lambda a: isinstance(a, (sp.sin, sp.cos)), lambda a: sp.expand_trig(a))
    exprs = [trig(e) for e in (expr, *relations)]
    gens, ideal, back = [], [], {}
    for angle in angles:
        sin_a, cos_a = sp.Symbol(f"sin_{angle}"), sp.Symbol(f"cos_{angle}")
        exprs = [e.subs({sp.sin(angle): sin_a, sp.cos(angle): cos_a}) for e in exprs]
        gens += [sin_a, cos_a]
        ideal.append(sin_a**2 + cos_a**2 - 1)
        back.update({sin_a: sp.sin(angle), cos_a: sp.cos(angle)})
    opaque, square_roots = {}, {}
    atoms = set().union(*(e.atoms(sp.Function, sp.Pow) for e in exprs))
    for atom in sorted(atoms, key=sp.default_sort_key):
        if isinstance(atom, sp.Pow) and atom.exp.is_Integer:
            continue
        if isinstance(atom, sp.Pow) and atom.exp.is_Rational and atom.exp.q == 2:
            # x^(k/2) = B^k with B = sqrt(x): 1/sqrt(x) and sqrt(x) share one symbol
            root = square_roots.setdefault(atom.base, sp.Dummy("root"))
            opaque[atom] = root ** atom.exp.p
            continue
        opaque[atom] = sp.Dummy("opaque")
    expr, *relations = [e.xreplace(opaque) for e in exprs]
    if roots:
        relations += [b**2 - base.xreplace(opaque) for base, b in square_roots.items()]
    ideal += [sp.fraction(sp.together(sp.expand(r)))[0] for r in relations]
    back.update({dummy: atom for atom, dummy in opaque.items() if isinstance(dummy, sp.Dummy)})
    back.update({b: sp.sqrt(base) for base, b in square_roots.items()})
    numerator, denominator = sp.fraction(sp.together(sp.expand(expr)))
    symbols = set().union(expr.free_symbols, *(r.free_symbols for r in relations))
    others = sorted(symbols - set(gens), key=sp.default_sort_key)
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


def _is_guard(atom) -> bool:
    """An indicator 1 where a == b (or a != b), else 0: a guard of a branch-free graph."""
    return (isinstance(atom, sp.Piecewise) and len(atom.args) == 2
            and atom.args[0].expr == 1 and atom.args[1] == (0, True)
            and isinstance(atom.args[0].cond, (sp.Eq, sp.Ne)))


def guarded_cases(expr: sp.Expr) -> list[tuple[sp.Expr, list]]:
    """``expr`` with each guard replaced by 0 and by 1, innermost first: (expression,
    relations that are zero in that case). A guard 1 where a == b brings a - b = 0;
    its 0 case brings nothing, so each case covers more points than it holds at (a
    proof on every case is a proof). Guards that become decided fold away."""
    guards = [a for a in expr.atoms(sp.Piecewise) if _is_guard(a)]
    inner = [g for g in guards if not any(o != g and o.has(g) for o in guards)]
    if not inner:
        return [(expr, [])]
    guard = inner[0]
    relation = guard.args[0].cond.lhs - guard.args[0].cond.rhs
    holds_at_one = isinstance(guard.args[0].cond, sp.Eq)
    cases = []
    for value in (0, 1):
        for case, relations in guarded_cases(expr.xreplace({guard: sp.Integer(value)})):
            extra = [relation] if (value == 1) == holds_at_one else []
            cases.append((case, [*extra, *(r.xreplace({guard: value}) for r in relations)]))
    return cases


def check_identity(config: Configuration, candidate=None) -> IdentityResult:
    """Prove V_dot(config) == the candidate's closed form, or return the exact remainder.

    A graph with guards (the branch-free ``x == 0`` of a safe division) is proved case
    by case, each guard 0 or 1 with the equation it implies, and with B^2 = x for each
    sqrt(x) = B: exact algebra on every point, the guarded ones included. Once per
    configuration, law object and candidate in a process (the result is immutable),
    and once per residual in the store (:mod:`._stored`)."""
    return _proof(config, config.component, candidate)


@lru_cache(maxsize=PROOFS_KEPT)
def _proof(config: Configuration, law, candidate) -> IdentityResult:
    found = residual(config, candidate)
    if found is None:
        return IdentityResult(False, False, None, None)
    difference, closed, symbols = found
    proved, remainder = stored("identity", _prove, difference, tuple(symbols))
    return IdentityResult(True, proved, remainder, closed)


def _prove(difference: sp.Expr, symbols: tuple) -> tuple[bool, sp.Expr]:
    """(proved, remainder) of the residual V_dot - closed form over ``symbols``."""
    by_name = {s.name: s for s in symbols}
    angles = [by_name["theta_d"], by_name["e_theta"]]
    num, den, back = reduce_trig(difference, angles)
    if sp.expand(num) == 0:
        return True, sp.Integer(0)
    cases = guarded_cases(difference)
    if all(sp.expand(reduce_trig(case, angles, relations, roots=True)[0]) == 0
           for case, relations in cases):
        return True, sp.Integer(0)
    # back-substitute twice: opaque atoms may contain the sin/cos symbols
    return False, sp.factor_terms(sp.expand((num / den).xreplace(back).xreplace(back)))


def check_zero(setting: Setting, expression) -> bool:
    """``expression`` (an SX of the setting's inputs) is identically zero: exact, guards
    and square roots handled as in :func:`check_identity`."""
    graph = setting.function("zero", [expression], ["value"])
    symbols = sympy_symbols(setting)
    (value,) = to_sympy(graph, [[s] for s in symbols])[0]
    if value == 0:
        return True
    by_name = {s.name: s for s in symbols}
    angles = [by_name["theta_d"], by_name["e_theta"]]
    return all(sp.expand(reduce_trig(case, angles, relations, roots=True)[0]) == 0
               for case, relations in guarded_cases(value))
