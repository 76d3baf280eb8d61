"""Certified counterexamples: points of a box where V_dot > 0.

IPOPT (through ``casadi.nlpsol``) maximises V_dot over the box from seeded
random starts, with ``bound_relax_factor = 0`` and every point clipped into the
box, optionally subject to g(x) <= 0 (the reachable set of
:mod:`wmrgen.verify._reachable`). A hit counts only when an outward-rounded
interval evaluation of the V_dot graph at that point has a positive lower
bound (and, with g, when the point satisfies it).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import mpmath
import numpy as np

from ._algebra import to_interval

#: Random starts per search.
N_STARTS = 12
#: IPOPT iteration cap per start (the problems have ~20 variables).
MAX_ITERATIONS = 200


@dataclass(frozen=True)
class Counterexample:
    point: dict[str, float]
    vdot: float
    vdot_interval: tuple[float, float]
    terms: dict[str, float]


def _solver(vdot: ca.Function, names: list[str], constraint: ca.Function | None) -> ca.Function:
    x = ca.SX.sym("x", len(names))
    objective = -vdot(*[x[i] for i in range(len(names))])[0]
    problem = {"x": x, "f": objective}
    if constraint is not None:
        by_name = dict(zip(names, (x[i] for i in range(len(names)))))
        problem["g"] = constraint(*[by_name[n] for n in constraint.name_in()])
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
               "ipopt.bound_relax_factor": 0.0, "ipopt.max_iter": MAX_ITERATIONS}
    return ca.nlpsol("vdot_max", "ipopt", problem, options)


def certified_value(vdot: ca.Function, point: dict[str, float]) -> tuple[float, float]:
    """Outward-rounded enclosure of V_dot at ``point`` (degenerate intervals)."""
    boxes = [[mpmath.iv.mpf(point[n])] for n in vdot.name_in()]
    value = to_interval(vdot, boxes)[0][0]
    return float(value.a), float(value.b)


def search(vdot: ca.Function, box: dict[str, tuple[float, float]], seed: int = 0,
           constraint: ca.Function | None = None, admits=None) -> Counterexample | None:
    """The best certified point with V_dot > 0 in ``box``, or None if none is found;
    with ``constraint``, only points where it is <= 0, and ``admits(point)`` (a dict
    by input name) must accept the point found."""
    names = vdot.name_in()
    lower = np.array([box[n][0] for n in names], dtype=float)
    upper = np.array([box[n][1] for n in names], dtype=float)
    solver = _solver(vdot, names, constraint)
    bounds = {} if constraint is None else {"ubg": 0.0}
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(N_STARTS):
        start = rng.uniform(lower, upper)
        solution = solver(x0=start, lbx=lower, ubx=upper, **bounds)
        x = np.clip(np.array(solution["x"]).ravel(), lower, upper)
        value = float(vdot(*x)[0])
        if admits is not None and not admits(dict(zip(names, map(float, x)))):
            continue
        if value > 0 and (best is None or value > best[0]):
            best = (value, x)
    if best is None:
        return None
    point = {n: float(v) for n, v in zip(names, best[1])}
    lo, hi = certified_value(vdot, point)
    if lo <= 0:
        return None
    outputs = vdot(*best[1])
    terms = {vdot.name_out(i): float(outputs[i]) for i in range(1, vdot.n_out())}
    return Counterexample(point, best[0], (lo, hi), terms)
