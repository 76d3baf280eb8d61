"""``wmrgen tune``: the gains that minimise a run's cost under limits on its signals,
found by IPOPT with the exact gradient of the compiled rollout.

IPOPT (CasADi's ``nlpsol``, shipped with CasADi) is the optimiser: the limits are
constraints at every grid point (thousands of them), which an interior-point
method takes as they are, where a penalty would trade them against the cost.
Its Hessian is the limited-memory (L-BFGS) approximation: the rollout's exact
second derivatives would cost a sweep per pair of keys. Several scenarios are
tuned together, by their mean cost or, with ``aggregate="worst"``, the largest
(the epigraph: minimise tau with every J_i <= tau).

The arguments are checked before anything is built: the keys must be runtime
keys of every scenario, the bounds within each key's declared range, the cost's
terms and the limits known, and the cost finite at the start (the rollout
evaluated once on CasADi's VM).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .._arguments import positive_number, whole_number
from ..errors import ArgumentError
from ..scenario import Scenario, load_scenario
from ._objective import DEFAULT_COST, Cost, Limit, cost_of
from ._rollout import Rollout, compiled, guard_bounds, rollout

#: How the active constraints of the divergence guard are named (guard_bounds' order).
GUARDED = ("divergence guard |v|", "divergence guard |w|", "divergence guard position error")

#: A limit (or a bound) is active at the end when the run comes within this share of it.
ACTIVE = 1e-4
#: IPOPT's iterations at most, its convergence tolerance, and when it may stop at the
#: acceptable level: its scaled error within ACCEPTABLE and the cost changing by less
#: than ACCEPTABLE_CHANGE (relative) over ACCEPTABLE_ITER iterations in a row.
MAX_ITER = 200
TOLERANCE = 1e-8
ACCEPTABLE = 1e-5
ACCEPTABLE_ITER = 10
ACCEPTABLE_CHANGE = 1e-9
#: The longest a tuning may take [s] before IPOPT stops with what it has.
MAX_SECONDS = 600.0
AGGREGATES = ("mean", "worst")


@dataclass(frozen=True)
class TuneResult:
    """The tuning of ``keys``: their values before and after, the cost before and after
    (as ``wmrgen sim`` computes it from the runs, per scenario and aggregated), the
    limits and bounds active at the end, IPOPT's status and the history of its
    iterations, and what it cost (rollouts, Jacobians, seconds)."""

    keys: tuple[str, ...]
    start: dict
    values: dict
    cost: str
    limits: tuple[str, ...]
    aggregate: str
    cost_before: float
    cost_after: float
    #: IPOPT's objective at the solution, of the compiled rollout (cost_after is the
    #: same cost of the tuned runs as ``wmrgen sim`` runs them).
    cost_optimiser: float
    scenario_costs: dict
    #: max |dL/dtheta| at the solution over max |dJ/dtheta| at the start: L, the
    #: Lagrangian with IPOPT's multipliers, is stationary at a local optimum (the
    #: plain gradient where no limit, guard or bound is active).
    stationarity: float
    status: str
    iterations: int
    history: list = field(repr=False)
    active: tuple[str, ...] = ()
    rollouts: int = 0
    jacobians: int = 0
    seconds: float = 0.0
    scenarios: tuple[Scenario, ...] = field(default=(), repr=False)
    tuned: tuple[Scenario, ...] = field(default=(), repr=False)
    #: Each scenario's run before and after, as ``wmrgen sim`` runs it (signal -> array).
    runs_before: tuple[dict, ...] = field(default=(), repr=False)
    runs_after: tuple[dict, ...] = field(default=(), repr=False)

    def document(self) -> dict:
        """history.json: the result as JSON (a number that is not finite as null)."""
        return _finite_or_null({"keys": list(self.keys), "start": self.start, "values": self.values,
                "cost": self.cost, "limits": list(self.limits), "aggregate": self.aggregate,
                "cost_before": self.cost_before, "cost_after": self.cost_after,
                "cost_optimiser": self.cost_optimiser, "stationarity": self.stationarity,
                "scenario_costs": self.scenario_costs, "status": self.status,
                "iterations": self.iterations, "active": list(self.active),
                "rollouts": self.rollouts, "jacobians": self.jacobians,
                "seconds": self.seconds, "history": self.history})


def _finite_or_null(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_null(v) for v in value]
    return value


def _scenarios(scenario, scenarios) -> list[Scenario]:
    runs = [s if isinstance(s, Scenario) else load_scenario(s) for s in (scenario, *scenarios)]
    names = [s.name for s in runs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ArgumentError(f"--scenarios: two scenarios are named {', '.join(twice)}; each "
                            "tuned file is named after its scenario", "same name")
    return runs


def _checked_keys(keys, runs: list[Scenario]) -> tuple[str, ...]:
    keys = tuple(str(k).strip() for k in ([keys] if isinstance(keys, str) else keys))
    keys = tuple(k for key in keys for k in key.split(",") if k)
    if not keys:
        raise ArgumentError("--keys: give the runtime keys to tune, e.g. gains.kD,gains.kL",
                            "no keys")
    if len(set(keys)) != len(keys):
        raise ArgumentError(f"--keys {','.join(keys)}: a key is given twice", "twice")
    for s in runs:
        names = [e.name for e in s.assembly.entries]
        for key in keys:
            if key not in names:
                raise ArgumentError(f"--keys: {key} is not a runtime key of {s.name} "
                                    f"({s.structure.label}; its runtime keys: "
                                    f"{', '.join(names)})", "not a runtime key")
    return keys


def _ranges(keys, bounds, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Each key's range: its declaration's, within the ``bounds`` given."""
    bounds = dict(bounds or {})
    unknown = set(bounds) - set(keys)
    if unknown:
        raise ArgumentError(f"--bounds: {', '.join(sorted(unknown))} is not a tuned key "
                            f"(--keys {','.join(keys)})", "not tuned")
    entries = {e.name: e for e in scenario.assembly.entries}
    low, high = [], []
    for key in keys:
        rule = entries[key].parameter.rule
        lo = -math.inf if rule.low is None else rule.low
        hi = math.inf if rule.high is None else rule.high
        if rule.low is not None and not rule.holds(rule.low):
            lo = math.nextafter(lo, math.inf)  # "> 0": 0 itself is refused
        if rule.high is not None and not rule.holds(rule.high):
            hi = math.nextafter(hi, -math.inf)
        if key in bounds:
            b_lo, b_hi = (float(v) for v in bounds[key])
            if not (math.isfinite(b_lo) and math.isfinite(b_hi) and b_lo < b_hi):
                raise ArgumentError(f"--bounds {key}={b_lo:g}:{b_hi:g}: give finite LO < HI",
                                    "range")
            if b_lo < lo or b_hi > hi:
                raise ArgumentError(f"--bounds {key}={b_lo:g}:{b_hi:g}: outside the key's "
                                    f"range ({rule.text})", "outside the range")
            lo, hi = b_lo, b_hi
        low.append(lo)
        high.append(hi)
    return np.array(low), np.array(high)


def _checked_limits(limits, runs: list[Scenario]) -> tuple[Limit, ...]:
    parsed = tuple(limit if isinstance(limit, Limit) else Limit.parse(limit) for limit in limits)
    for s in runs:
        signals = s.assembly.signal_names
        for limit in parsed:
            if limit.signal not in signals:
                raise ArgumentError(f"--limit {limit}: {s.name} has no signal {limit.signal} "
                                    f"(its signals: {', '.join(signals)})", "no such signal")
    return parsed


class _Iterations(ca.Callback):
    """IPOPT's iteration callback: each iterate to ``seen(x, f, g)``."""

    def __init__(self, nx: int, ng: int, seen):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.seen = nx, ng, seen
        #: A stop (Ctrl-C, SIGTERM) raised while IPOPT ran: the callback asks IPOPT to
        #: stop (CasADi would print an exception's traceback), and it is raised again after.
        self.stopped: BaseException | None = None
        self.construct("iterations", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        try:
            self.seen(np.array(arg[0]).ravel(), float(arg[1]), np.array(arg[2]).ravel())
        except BaseException as exc:  # Python runs signal handlers here, inside IPOPT
            self.stopped = exc
            return [1]  # a non-zero return asks IPOPT to stop
        return [0]


def _say(progress):
    if progress is True:
        return lambda line: print(line, file=sys.stderr, flush=True)
    return progress or (lambda line: None)


def tune(scenario, keys, bounds: dict | None = None, cost: str = DEFAULT_COST,
         limits=(), scenarios=(), aggregate: str = "mean", max_iter: int = MAX_ITER,
         progress=None, root=None, max_seconds: float = MAX_SECONDS) -> TuneResult:
    """Tune ``keys`` (runtime keys, e.g. ``["gains.kD", "gains.kL"]``) of ``scenario``
    (a Scenario or a file) to minimise ``cost`` (:mod:`._objective`) under ``limits``
    (``"peak_abs_w<=5"``, at every grid point), within each key's declared range and
    ``bounds`` ({key: (lo, hi)}); with ``scenarios``, over all of them by their
    ``aggregate`` ("mean" or "worst") cost. ``progress``: True prints a line per
    iteration on stderr, a callable takes each line."""
    runs = _scenarios(scenario, scenarios)
    keys = _checked_keys(keys, runs)
    cost = cost if isinstance(cost, Cost) else Cost.parse(cost)
    limits = _checked_limits(limits, runs)
    if aggregate not in AGGREGATES:
        raise ArgumentError(f"--aggregate {aggregate!r}: one of {', '.join(AGGREGATES)}",
                            "aggregate")
    max_iter = whole_number(max_iter, "max_iter", where="tune")
    max_seconds = positive_number(max_seconds, "max_seconds", where="tune")
    low, high = _ranges(keys, bounds, runs[0])
    rolls = [rollout(s, keys, cost, limits) for s in runs]
    start = np.clip(rolls[0].start(), low, high)
    for roll in rolls:  # on CasADi's VM: nothing is built for a start that cannot run
        J0 = float(roll.function(start, roll.q)[0])
        if not math.isfinite(J0):
            raise ArgumentError(f"tune: the cost of {roll.scenario.name} is not finite at "
                                f"the start ({', '.join(f'{k} = {v:g}' for k, v in zip(keys, start))}"
                                f"): the run diverges there; start from gains it runs with",
                                "not finite")
    say = _say(progress)
    functions = [compiled(roll, root) for roll in rolls]
    began = time.perf_counter()
    solution, objective, stationarity, stats, history = _solve(
        rolls, functions, keys, start, low, high, limits, aggregate, max_iter, say, max_seconds)
    seconds = time.perf_counter() - began
    values = {k: float(v) for k, v in zip(keys, solution)}
    tuned = tuple(s.with_values(values, name=f"{s.name}_tuned", by="tune") for s in runs)
    runs_before, runs_after = [_run(s) for s in runs], [_run(s) for s in tuned]
    before = [cost_of(r, s.dt, cost)[0] for r, s in zip(runs_before, runs)]
    after = [cost_of(r, s.dt, cost)[0] for r, s in zip(runs_after, tuned)]
    combine = (lambda c: float(np.mean(c))) if aggregate == "mean" else max
    return TuneResult(
        keys, {k: float(v) for k, v in zip(keys, rolls[0].start())}, values, str(cost),
        tuple(map(str, limits)), aggregate, combine(before), combine(after), objective,
        {s.name: {"before": b, "after": a} for s, b, a in zip(runs, before, after)},
        stationarity, stats["return_status"], int(stats["iter_count"]), history,
        _active(keys, solution, low, high, limits, runs_after), int(stats.get("n_call_nlp_f", 0)),
        int(stats.get("n_call_nlp_grad_f", 0) + stats.get("n_call_nlp_jac_g", 0)), seconds,
        tuple(runs), tuned, tuple(runs_before), tuple(runs_after))


def _run(scenario: Scenario) -> dict:
    """The run of ``scenario`` as ``wmrgen sim`` runs it (signal -> array)."""
    from ..sim import simulate

    return simulate(scenario, allow_divergence=True).as_dict()


def _solve(rolls: list[Rollout], functions, keys, start, low, high, limits, aggregate,
           max_iter, say, max_seconds):
    """IPOPT over the compiled rollouts; (solution, objective, stationarity, IPOPT's
    stats, history)."""
    n = len(keys)
    worst = aggregate == "worst"
    x = ca.MX.sym("x", n + worst)
    costs, limited = [], []
    for function, roll in zip(functions, rolls):
        J, g = function(x[:n], roll.q)
        costs.append(J)
        limited.append(g)
    g = ca.vertcat(*limited)
    lbg = np.concatenate([roll.lower for roll in rolls])
    ubg = np.concatenate([roll.upper for roll in rolls])
    # the rows of the user's limits in g, with their bounds (the rest guard divergence)
    rows = np.concatenate([offset + np.arange(roll.n_points * len(limits)) for offset, roll in
                           zip(np.cumsum([0] + [r.lower.size for r in rolls[:-1]]), rolls)])
    bound = np.concatenate([np.full(roll.n_points, limit.bound) for roll in rolls
                            for limit in limits]) if limits else np.zeros(0)
    if worst:  # minimise tau with J_i - tau <= 0
        f = x[n]
        g = ca.vertcat(g, *[J - x[n] for J in costs])
        lbg, ubg = np.r_[lbg, np.full(len(costs), -np.inf)], np.r_[ubg, np.zeros(len(costs))]
        start0 = np.r_[start, max(float(fn(start, r.q)[0]) for fn, r in zip(functions, rolls))]
        low, high = np.r_[low, -np.inf], np.r_[high, np.inf]
    else:
        f = sum(costs) / len(costs)
        start0 = start
    history = []

    def seen(xk, fk, gk):
        excess = float(np.max(np.abs(gk[rows.astype(int)]) - bound, initial=0.0))
        shown_cost = fk if math.isfinite(fk) else None  # a trial step that overflowed
        history.append({"iteration": len(history), "cost": shown_cost,
                        "limit_excess": max(excess, 0.0) if math.isfinite(excess) else None,
                        "values": {k: float(v) for k, v in zip(keys, xk[:n])}})
        shown = "  ".join(f"{k}={v:.6g}" for k, v in zip(keys, xk[:n]))
        say(f"tune: iteration {len(history) - 1:3d}  cost {fk:.6g}  limits exceeded by "
            f"{max(excess, 0.0):.3g}  {shown}")

    callback = _Iterations(n + worst, g.size1(), seen)
    options = {"print_time": False, "iteration_callback": callback,
               "show_eval_warnings": False,  # IPOPT steps back from a NaN trial point
               "ipopt": {"hessian_approximation": "limited-memory", "print_level": 0,
                         "max_iter": max_iter, "tol": TOLERANCE, "sb": "yes",
                         # a rollout's cost is flat to rounding near its optimum: stop
                         # once it has stopped changing, within ACCEPTABLE
                         "acceptable_tol": ACCEPTABLE, "acceptable_iter": ACCEPTABLE_ITER,
                         "acceptable_obj_change_tol": ACCEPTABLE_CHANGE,
                         "max_wall_time": max_seconds,
                         # the keys' ranges as declared: a gain "> 0" is never -1e-8
                         "bound_relax_factor": 0.0}}
    solver = ca.nlpsol("tune", "ipopt", {"x": x, "f": f, "g": g}, options)
    result = solver(x0=start0, lbx=low, ubx=high, lbg=lbg, ubg=ubg)
    if callback.stopped is not None:
        raise callback.stopped
    gradients = ca.Function("gradients", [x], [ca.gradient(f, x), ca.jacobian(g, x)])
    # the scale: the cost's gradient in the keys at the start (of the worst: the largest
    # of the scenarios' costs' gradients, tau's own being 1)
    scale = ca.Function("scale", [x], [ca.jacobian(ca.vertcat(*costs), x)])
    grad0 = np.array(scale(start0)).ravel()[:n] if not worst else \
        np.array(scale(start0))[:, :n].ravel()
    grad, jac = (np.array(m) for m in gradients(result["x"]))
    lagrangian = grad.ravel() + jac.T @ np.array(result["lam_g"]).ravel() \
        + np.array(result["lam_x"]).ravel()
    stationarity = float(np.max(np.abs(lagrangian[:n])) / max(np.max(np.abs(grad0)), 1e-300))
    solution = np.clip(np.array(result["x"]).ravel()[:n], low[:n], high[:n])
    return solution, float(result["f"]), stationarity, solver.stats(), history


def _active(keys, solution, low, high, limits, runs) -> tuple[str, ...]:
    """The limits and bounds the tuned runs come within ACTIVE of."""
    active = []
    for key, v, lo, hi in zip(keys, solution, low, high):
        if math.isfinite(lo) and v - lo <= ACTIVE * max(1.0, abs(lo)):
            active.append(f"{key} >= {lo:g}")
        if math.isfinite(hi) and hi - v <= ACTIVE * max(1.0, abs(hi)):
            active.append(f"{key} <= {hi:g}")
    for limit in limits:
        peak = max(float(np.max(np.abs(run[limit.signal]))) for run in runs)
        if peak >= limit.bound * (1 - ACTIVE):
            active.append(str(limit))
    for run in runs:  # the divergence guard, in the order of guard_bounds
        for what, (_, high), values in zip(GUARDED, guard_bounds(run),
                                           (np.abs(run["v"]), np.abs(run["w"]),
                                            run["e_D"] ** 2 + run["e_L"] ** 2)):
            if np.any(values >= high * (1 - ACTIVE)) and what not in active:
                active.append(what)
    return tuple(active)
