"""The heading left over when a law holds point C on the path (its zero dynamics).

If e_D' = e_L' = 0 at e_D = e_L = 0 for every heading (nominal loop, d_hat =
0), a run that reaches (e_D, e_L) = 0 stays there, and the heading error then
obeys e_theta' = F(e_theta) alone. Its roots are the steady offsets and the one
with dF/de_theta < 0 is where the heading settles. For the point law
F = w_r - (v_r / r) sin e_theta, so e_theta -> asin(r w_r / v_r): the heading
the offset point C needs to turn at w_r while moving at v_r.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from ..model._plant import R
from ._algebra import to_sympy
from ._error_dynamics import Configuration, Setting
from ._identity import sympy_symbols
from ._stored import stored


#: A run's final e_theta against the offset [rad]: the run approaches (e_D, e_L) = 0
#: exponentially (|eps| ~ 1e-9 m after 40 s on the paper's circle), and e_theta follows
#: within a factor of order v_r / r; 1e-6 rad leaves room for slower runs, while a
#: wrong branch (pi - asin) or a missed r is off by more than 0.1 rad.
HEADING_TOL = 1e-6


#: A reference speed is constant when it varies by no more than this, relative (the
#: circle's v_r = R |omega| comes out of AD within an ulp or two of 2 m/s).
CONSTANT_RTOL = 1e-12


def _constant(values: np.ndarray) -> bool:
    return float(np.ptp(values)) <= CONSTANT_RTOL * max(1.0, float(np.max(np.abs(values))))


@dataclass
class HeadingOffset:
    """``offset`` (text) is the stable root of e_theta' on (e_D, e_L) = 0, or None when
    the law does not hold (e_D, e_L) = 0; ``expression`` the same in sympy."""

    offset: str | None
    derivation: list[str] = field(default_factory=list)
    expression: sp.Expr | None = None
    symbols: dict = field(default_factory=dict)
    runs: list[dict] = field(default_factory=list)  # final e_theta of runs against it

    def check(self, scenario, result) -> bool | None:
        """Compare a run's final e_theta with the offset when its reference has constant
        v_r and w_r (a circle, a line); None when it has not."""
        if result.status != "ok" or not (_constant(result.v_r) and _constant(result.w_r)):
            return None
        expected = self.value(float(result.v_r[-1]), float(result.w_r[-1]),
                              float(scenario[R]))
        final = float(result.e_theta[-1])
        within = abs(final - expected) <= HEADING_TOL
        self.runs.append({"scenario": scenario.name, "final_e_theta": final,
                          "predicted": expected, "within": within})
        return within

    def value(self, v_r: float, w_r: float, r: float) -> float:
        """The offset [rad] at constant v_r [m/s], w_r [rad/s] and r [m]."""
        s = self.symbols
        return float(self.expression.subs({s["v_r"]: v_r, s["w_r"]: w_r, s["robot.r"]: r}))

    def as_dict(self) -> dict:
        return {"offset": self.offset, "derivation": self.derivation, "runs": self.runs,
                "tolerance": HEADING_TOL}


def heading_offset(config: Configuration) -> HeadingOffset:
    """The steady heading error of ``config`` on (e_D, e_L) = 0, without slip (a new
    object each call: runs are checked against it; the algebra is done once)."""
    offset, steps, root, symbols = _derivation(config, config.component)
    return HeadingOffset(offset, list(steps), root, dict(symbols))


@lru_cache(maxsize=64)
def _derivation(config: Configuration, law) -> tuple:
    """(offset text, steps, root, symbols by name) of :func:`heading_offset` for
    ``config`` with its law object ``law``."""
    if config.disturbance:
        return None, ("only for the loop without slip",), None, {}
    setting = Setting(config)
    rate = setting.error_rate()
    graph = setting.function("rate", [rate[i] for i in range(3)], ["D", "L", "theta"])
    symbols = sympy_symbols(setting)
    by_name = dict(zip(setting.names, symbols))
    on_goal = {by_name["e_D"]: 0, by_name["e_L"]: 0, by_name["d_hat_x"]: 0,
               by_name["d_hat_y"]: 0}
    if "robot.r" in by_name:  # a law that needs r != 0 has r > 0 (r >= 0 by its rule)
        positive = sp.Symbol(by_name["robot.r"].name, positive=True)
        on_goal[by_name["robot.r"]] = by_name["robot.r"] = positive
    else:
        by_name["robot.r"] = sp.nsimplify(config.r)
    rates = tuple(r[0].subs(on_goal) for r in to_sympy(graph, [[s] for s in symbols]))
    offset, steps, root = stored("heading", _zero_dynamics, rates, by_name["e_theta"])
    return offset, steps, root, (by_name if root is not None else {})


def _zero_dynamics(rates: tuple, e_theta) -> tuple:
    """(offset text or None, steps, root or None) from the error rates on (e_D, e_L) = 0."""
    rates = [sp.simplify(sp.expand_trig(r)) for r in rates]
    steps = [f"on (e_D, e_L) = 0 with d_hat = 0: e_D' = {sp.sstr(rates[0])}, "
             f"e_L' = {sp.sstr(rates[1])}"]
    if rates[0] != 0 or rates[1] != 0:
        steps.append("the law does not hold (e_D, e_L) = 0: no zero dynamics")
        return None, tuple(steps), None
    F = rates[2]
    slope = sp.simplify(sp.diff(F, e_theta))
    steps.append(f"there e_theta' = F(e_theta) = {sp.sstr(F)}, dF/de_theta = {sp.sstr(slope)}")
    roots = sp.solve(F, e_theta)
    steps.append(f"F = 0 at e_theta = {', '.join(sp.sstr(x) for x in roots)}")
    stable = [x for x in roots if _settles(slope, e_theta, x)]
    if len(stable) != 1:
        steps.append("no single root with dF/de_theta < 0: undecided")
        return None, tuple(steps), None
    (root,) = stable
    steps.append(f"dF/de_theta = {sp.sstr(sp.simplify(slope.subs(e_theta, root)))} < 0 at "
                 f"e_theta = {sp.sstr(root)} (|r w_r / v_r| < 1, r > 0): the heading settles there")
    return sp.sstr(root), tuple(steps), root


def _settles(slope, e_theta, root) -> bool:
    """dF/de_theta < 0 at ``root`` wherever the root is real: each square root there
    (cos(asin x) = sqrt(1 - x^2)) is positive where |x| < 1; sympy decides the sign
    with the symbols' signs (v_r > 0, r > 0)."""
    at_root = sp.simplify(slope.subs(e_theta, root))
    roots = {a: sp.Dummy("root", positive=True) for a in at_root.atoms(sp.Pow)
             if a.exp == sp.Rational(1, 2)}
    return bool(at_root.xreplace(roots).is_negative)
