"""One tuning of the paper's law (four gains, the paper's circle with slip, |w| <= 5
rad/s and |v| <= 5 m/s) by ``wmrgen.tune`` (IPOPT, exact gradients) against scipy's
Nelder-Mead from the same start, on the same compiled rollout, with the limits (and
wmrgen's divergence guard) as a quadratic penalty, since Nelder-Mead takes no
constraints.

Work is counted in rollout-equivalents: a rollout is 1, a Jacobian counts by its
measured time over a rollout's. Nelder-Mead gets 10 times the gradient method's
rollout-equivalents; the figure is the number it needed to reach the gradient
method's final cost at a point that holds the limits (its whole budget, and the
cost it reached, when it never did).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import wmrgen
from wmrgen.tuning import Cost, Limit
from wmrgen.tuning._rollout import compiled, rollout

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("gains.kD", "gains.kL", "gains.ktheta", "gains.T")
LIMITS = ("peak_abs_w<=5", "peak_abs_v<=5")
#: Nelder-Mead's budget, in the gradient method's rollout-equivalents.
BUDGET = 10
#: The weight of the squared constraint excess in Nelder-Mead's penalised cost.
PENALTY = 1e4
#: A Nelder-Mead point holds the limits when it exceeds none by more than this share.
FEASIBLE = 1e-6
#: The rollout Nelder-Mead calls against IPOPT's objective at the tuned gains (one
#: compiled function: rounding only).
SAME_COST = 1e-12
#: Rounds of the rollout and Jacobian timings (the least is kept).
ROUNDS = 20


def _least(call, rounds: int = ROUNDS) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


def compare(root) -> dict:
    """The two tunings' work and costs (see the module docstring)."""
    from scipy.optimize import minimize

    scenario = wmrgen.load_scenario(ROOT / "scenarios" / "circle_proposed.toml")
    began = time.perf_counter()
    tuned = wmrgen.tune(scenario, KEYS, limits=LIMITS, root=root)
    ipopt_s = time.perf_counter() - began
    roll = rollout(scenario, KEYS, Cost.parse(tuned.cost), tuple(map(Limit.parse, LIMITS)))
    run = compiled(roll, root)
    theta0 = roll.start()
    tuned_J = float(run(np.array([tuned.values[k] for k in KEYS]), roll.q)[0])
    # the baseline's rollout is the tuning's: the same cost at the tuned gains
    assert abs(tuned_J - tuned.cost_optimiser) <= SAME_COST * abs(tuned.cost_optimiser)
    J, g = run(theta0, roll.q)
    jacobian = run.jacobian()
    rollout_s = _least(lambda: run(theta0, roll.q))
    jacobian_s = _least(lambda: jacobian(theta0, roll.q, J, g))
    equivalents = tuned.rollouts + tuned.jacobians * jacobian_s / rollout_s
    budget = int(np.ceil(BUDGET * equivalents))
    entries = {e.name: e.parameter.rule for e in scenario.assembly.entries}
    bounds = [(r.low, r.high) for r in (entries[k] for k in KEYS)]
    target = tuned.cost_optimiser
    seen = {"evaluations": 0, "reached": None, "best": np.inf}

    def penalised(theta):
        seen["evaluations"] += 1
        J, g = (np.array(v).ravel() for v in run(np.asarray(theta), roll.q))
        excess = np.maximum(g - roll.upper, 0) + np.maximum(roll.lower - g, 0)
        cost = float(J[0])
        feasible = np.all(excess <= FEASIBLE * np.maximum(np.abs(roll.upper), 1.0))
        if not np.isfinite(cost):
            return 1e30
        if feasible:
            seen["best"] = min(seen["best"], cost)
            if seen["reached"] is None and cost <= target:
                seen["reached"] = seen["evaluations"]
        return cost + PENALTY * float(np.sum(excess ** 2))

    began = time.perf_counter()
    minimize(penalised, theta0, method="Nelder-Mead", bounds=bounds,
             options={"maxfev": budget, "xatol": 0.0, "fatol": 0.0})
    nelder_s = time.perf_counter() - began
    needed = seen["reached"] if seen["reached"] is not None else seen["evaluations"]
    return {"ipopt": {"cost": target, "rollouts": tuned.rollouts, "jacobians": tuned.jacobians,
                      "rollout_equivalents": equivalents, "seconds": ipopt_s,
                      "status": tuned.status, "iterations": tuned.iterations},
            "rollout_s": rollout_s, "jacobian_s": jacobian_s,
            "nelder_mead": {"budget": budget, "evaluations": seen["evaluations"],
                            "reached_at": seen["reached"], "best_feasible_cost": seen["best"],
                            "seconds": nelder_s},
            "ratio": needed / equivalents, "reached": seen["reached"] is not None}
