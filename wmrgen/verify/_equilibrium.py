"""Can any input hold the posture errors at zero? Decided exactly, whatever the law.

At e = 0 the robot sits on the reference pose; e' there is a function of the
input u = (v, w) alone (and of v_r, w_r, r and the slip), taken from the same
AD error dynamics as V_dot. The errors can stay at zero only if some u makes
e' = 0. The equations are eliminated one input at a time, in sympy:

- an equation linear in one input gives that input (w = w_r from e_theta');
- an equation strictly monotone in one input and unbounded both ways has a
  root for every value of the others (v + tanh v = v_r, eq (2)-(4));
- an equation left without inputs is the condition: the equilibrium exists
  exactly where it holds (r w_r = 0 without slip).

The condition is then decided on the configuration's box by intervals (no
root in the box: no law can hold e = 0 there).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import mpmath
import sympy as sp

from ._algebra import _monotone, to_sympy
from ._error_dynamics import Configuration, error_rate
from ._stored import stored

ERRORS = ("e_D", "e_L", "e_theta")


@dataclass
class Equilibrium:
    """Whether some input holds e = 0: ``exists`` is "always", "never" or "where".

    ``condition`` is the equation (as text, "... = 0") that must hold for it,
    ``on_box`` the verdict on the configuration's box ("everywhere", "nowhere"
    or "somewhere"), ``derivation`` the steps.
    """

    exists: str
    condition: str | None
    on_box: str
    derivation: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"exists": self.exists, "condition": self.condition, "on_box": self.on_box,
                "derivation": self.derivation}


def _rates(config: Configuration):
    """e' at e = 0 as sympy expressions of (v, w, v_r, w_r, theta_d) and r: the
    configuration's number, or a positive symbol for a law checked on a box of r."""
    names = ("v", "w", "v_r", "w_r", "theta_d", "r")
    sx = {n: ca.SX.sym(n) for n in names}
    r = sx["r"] if config.offset_varies else config.r
    pose = ca.vertcat(0, 0, sx["theta_d"])
    rate = error_rate(pose, ca.vertcat(sx["v"], sx["w"]), r, 1.0, config.disturbance,
                      sx["v_r"], sx["w_r"], sx["theta_d"])
    graph = ca.Function("rate", list(sx.values()), [rate[i] for i in range(3)])
    assumptions = {"v_r": {"positive": True}, "r": {"positive": True}}
    symbols = {n: sp.Symbol(n, real=True, **assumptions.get(n, {})) for n in names}
    raw = tuple(r[0] for r in to_sympy(graph, [[symbols[n]] for n in names]))
    return list(stored("equilibrium-rates", _simplified, raw)), symbols


def _simplified(rates: tuple) -> tuple:
    return tuple(sp.simplify(sp.trigsimp(r)) for r in rates)


def _slope_sign(slope) -> int:
    """+1 or -1 when ``slope`` keeps that sign for every real value, else 0. sympy decides
    it, or intervals do once each tanh is replaced by its range [-1, 1]."""
    if slope.is_positive:
        return 1
    if slope.is_negative:
        return -1
    bounded = {a: sp.Dummy() for a in slope.atoms(sp.tanh)}
    replaced = slope.xreplace(bounded)
    if not bounded or replaced.free_symbols - set(bounded.values()):
        return 0
    f = sp.lambdify(list(bounded.values()), replaced, modules=[mpmath.iv])
    value = f(*(mpmath.iv.mpf([-1, 1]) for _ in bounded))
    return 1 if value.a > 0 else -1 if value.b < 0 else 0


def _monotone_onto(expression, x) -> bool:
    """``expression`` strictly monotone in x and unbounded both ways (a root exists for
    every value of the other symbols)."""
    if _slope_sign(sp.simplify(sp.diff(expression, x))) == 0:
        return False
    ends = [sp.limit(expression, x, sp.oo), sp.limit(expression, x, -sp.oo)]
    return {ends[0], ends[1]} == {sp.oo, -sp.oo}


def analyse(config: Configuration) -> tuple[str, sp.Expr | None, tuple[str, ...], dict]:
    """(exists, condition, derivation, symbols) from the error dynamics at e = 0
    (once per configuration and law object in a process)."""
    return _analysis(config, config.component)


@lru_cache(maxsize=64)
def _analysis(config: Configuration, law):
    exists, condition, steps, symbols = _analyse(config)
    return exists, condition, tuple(steps), symbols


def _analyse(config: Configuration):
    rates, symbols = _rates(config)
    exists, condition, steps = stored("equilibrium-analysis", _eliminate, tuple(rates),
                                      (symbols["v"], symbols["w"]))
    return exists, condition, list(steps), symbols


def _eliminate(rates: tuple, inputs: tuple) -> tuple:
    """(exists, condition, steps): the inputs eliminated from e' = 0 one equation at a
    time (a linear one solved, or one whose only input it is and onto), and what is left."""
    steps = [f"at e = 0: {n}' = {sp.sstr(r)}" for n, r in zip(ERRORS, rates)]
    pending = dict(zip(ERRORS, rates))
    free = list(inputs)

    def single_input(equation):
        present = [u for u in free if equation.has(u)]
        return present[0] if len(present) == 1 else None

    while True:
        linear = [(n, e, single_input(e)) for n, e in pending.items() if single_input(e)
                  and e.is_polynomial(single_input(e))
                  and sp.Poly(e, single_input(e)).degree() == 1]
        if linear:  # solve it and substitute everywhere
            name, equation, u = linear[0]
            value = sp.simplify(sp.solve(equation, u)[0])
            steps.append(f"{name}' = 0 gives {u} = {sp.sstr(value)}")
            pending = {k: sp.simplify(e.subs(u, value)) for k, e in pending.items() if k != name}
            free.remove(u)
            continue
        alone = [(n, e, single_input(e)) for n, e in pending.items() if single_input(e)
                 and not any(o.has(single_input(e)) for k, o in pending.items() if k != n)]
        onto = [(n, e, u) for n, e, u in alone if _monotone_onto(e, u)]
        if not onto:
            break
        name, _, u = onto[0]  # the input's only equation: it has a root, whatever the rest
        steps.append(f"{name}' = 0 has one root {u} for every value of the others "
                     f"({name}' is strictly monotone in {u} and unbounded both ways)")
        pending.pop(name)
        free.remove(u)
    conditions = [e for e in pending.values() if not any(e.has(u) for u in free)]
    undecided = [n for n, e in pending.items() if any(e.has(u) for u in free)]
    if undecided:
        steps.append(f"undecided: {', '.join(undecided)} could not be eliminated")
        return "undecided", None, tuple(steps)
    condition = sp.simplify(sum(c**2 for c in conditions)) if conditions else sp.Integer(0)
    if condition == 0:
        steps.append("every equation is met: an input holds e = 0")
        return "always", None, tuple(steps)
    (single,) = conditions if len(conditions) == 1 else (condition,)
    steps.append(f"left without an input: {sp.sstr(single)} = 0, which no input can change")
    if single.is_number:
        return "never", single, tuple(steps)
    return "where", single, tuple(steps)


def _interval_of(expression, symbols: dict, ranges: dict):
    names = [n for n in symbols if expression.has(symbols[n])]
    f = sp.lambdify([symbols[n] for n in names], expression,
                    modules=[{"tanh": lambda x: _monotone(mpmath.tanh)(mpmath.iv.mpf(x)),
                               "sin": mpmath.iv.sin,
                              "cos": mpmath.iv.cos, "exp": mpmath.iv.exp}, mpmath.iv])
    return f(*(mpmath.iv.mpf(list(ranges[n])) for n in names))


def equilibrium(config: Configuration, box: dict) -> Equilibrium:
    """Whether some input holds e = 0 in ``config``, and where on its box."""
    exists, condition, steps, symbols = analyse(config)
    steps = list(steps)
    if exists in ("always", "never", "undecided"):
        on_box = {"always": "everywhere", "never": "nowhere", "undecided": "undecided"}[exists]
        return Equilibrium(exists, None if condition is None else f"{sp.sstr(condition)} = 0",
                           on_box, steps)
    ranges = {"v_r": box["v_r"], "w_r": box["w_r"], "theta_d": box["theta_d"],
              "r": box.get("robot.r", (config.r, config.r))}
    used = [n for n in ranges if condition.has(symbols[n])]
    exact = {n: sp.nsimplify(ranges[n][0]) for n in used if ranges[n][0] == ranges[n][1]}
    value = sp.simplify(condition.subs({symbols[n]: v for n, v in exact.items()}))
    at = ", ".join(f"{n} = {sp.sstr(v)}" for n, v in exact.items())
    if value.is_number:  # the box fixes every symbol of the condition: decide exactly
        on_box = "everywhere" if value == 0 else "nowhere"
        shown = sp.sstr(value) if value == 0 or value.is_Rational else f"{float(value):.4g}"
        steps.append(f"at {at}: {sp.sstr(condition)} = {shown}" + ("" if value == 0 else " != 0"))
    else:
        interval = _interval_of(value, symbols, ranges)
        lo, hi = float(interval.a), float(interval.b)
        on_box = "nowhere" if lo > 0 or hi < 0 else "somewhere"
        steps.append(f"on the box{f' ({at})' if at else ''}, {sp.sstr(value)} lies in "
                     f"[{lo:.4g}, {hi:.4g}] (intervals): "
                     f"{'never 0' if on_box == 'nowhere' else 'may be 0'}")
    return Equilibrium("where", f"{sp.sstr(condition)} = 0", on_box, steps)
