"""A scenario's whole run as one function of the tuned keys, and its exact Jacobian.

``rollout(theta, q) -> (J, g)``: the closed loop's step (the same graph
``wmrgen sim`` compiles, :func:`~wmrgen.model._closed_loop.step_function`)
accumulated over the run's N + 1 grid points with CasADi's ``mapaccum`` (a loop
in the generated C, not N copies), the cost J of :mod:`._objective` and the
limited signals g at every grid point, then the signals the divergence rule
bounds (:func:`guard_bounds`). ``theta`` holds the tuned keys' values,
``q`` the scenario's runtime vector p and its start pose, whose tuned entries
theta replaces.

``jac_rollout`` is its Jacobian in theta, by forward sensitivities of the
fixed-step rollout: a handful of tuned keys is a handful of directions carried
along the N steps (about 9 times a rollout's cost for four keys, measured), and
the limits need every row of dg/dtheta (2 N rows for |v| and |w|), which
adjoints would get one sweep per row. Both are compiled into one cached library
(:func:`~wmrgen.codegen._build.build_library`) and called through
``casadi.external``, which takes ``jac_rollout`` for the derivative IPOPT asks for.
"""

from __future__ import annotations

import math
from pathlib import Path
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..codegen._build import build_library
from .._locations import default_build_root
from .._metrics import DIVERGENCE_FACTOR, SCALE_FLOOR
from ..model._closed_loop import initial_state_function, step_function
from ..scenario import Scenario
from ._objective import Cost, Limit, term_values

#: The bound IPOPT is given is the limit less this share of it: IPOPT meets its
#: constraints to within its tolerance (1e-8), so the tuned run then holds the
#: limit itself at every sample.
LIMIT_MARGIN = 1e-6


@dataclass(frozen=True)
class Rollout:
    """The rollout of ``scenario`` in ``keys``: ``function`` (theta, q) -> (J, g) and
    its Jacobian ``jacobian``, with the numeric ``q`` of the scenario and the bounds
    ``lower`` <= g <= ``upper``: first one block of N + 1 rows per limit, then the
    divergence guard (see :func:`guard_bounds`)."""

    scenario: Scenario
    keys: tuple[str, ...]
    function: ca.Function
    jacobian: ca.Function
    q: np.ndarray
    n_points: int
    lower: np.ndarray
    upper: np.ndarray

    def start(self) -> np.ndarray:
        """The tuned keys' values in the scenario."""
        names = [e.name for e in self.scenario.assembly.entries]
        p = self.scenario.parameter_vector()
        return np.array([p[names.index(k)] for k in self.keys])


def _selection(scenario: Scenario, keys) -> np.ndarray:
    """(len(p), len(keys)): column j picks key j's entry of the runtime vector."""
    names = [e.name for e in scenario.assembly.entries]
    S = np.zeros((len(names), len(keys)))
    for j, key in enumerate(keys):
        S[names.index(key), j] = 1.0
    return S


def rollout(scenario: Scenario, keys, cost: Cost, limits: tuple[Limit, ...]) -> Rollout:
    """The symbolic rollout of ``scenario`` (see the module docstring)."""
    a = scenario.assembly
    signals = list(a.signal_names)
    step, init = step_function(a), initial_state_function(a)
    N, n_p, n_k = scenario.n_steps, len(a.entries), len(keys)
    S = _selection(scenario, keys)
    theta, q = ca.MX.sym("theta", n_k), ca.MX.sym("q", n_p + 3)
    p = ca.mtimes(ca.DM(np.eye(n_p) - S @ S.T), q[:n_p]) + ca.mtimes(ca.DM(S), theta)
    X0 = init(q[n_p:], p)
    _, Y = step.mapaccum("run", N + 1)(X0, ca.DM(np.arange(N + 1)).T, ca.repmat(p, 1, N + 1))
    rows = {name: Y[signals.index(name), :] for name in signals}
    terms = term_values(rows, N + 1, scenario.dt, lambda a: ca.sum2(a) / a.size2(),
                        lambda a: a ** 2, lambda a, first: a[:, first:])
    J = sum(w * terms[t] for w, t in cost.parts)
    q_value = np.r_[scenario.parameter_vector(), np.array(scenario.initial_pose, dtype=float)]
    guarded = [rows["v"].T, rows["w"].T, (rows["e_D"] ** 2 + rows["e_L"] ** 2).T]
    g = ca.vertcat(*[rows[limit.signal].T for limit in limits], *guarded)
    start = ca.Function("signals", [theta, q], [Y])(_selection(scenario, keys).T
                                                    @ q_value[:n_p], q_value)
    at_start = {name: np.array(start[i, :]).ravel() for i, name in enumerate(signals)}
    margin = 1 - LIMIT_MARGIN
    lower = [np.full(N + 1, -limit.bound * margin) for limit in limits]
    upper = [np.full(N + 1, limit.bound * margin) for limit in limits]
    for low, high in guard_bounds(at_start):
        lower.append(low)
        upper.append(high)
    function = ca.Function("rollout", [theta, q], [J, g], ["theta", "q"], ["J", "g"])
    ng = g.size1()
    both = ca.jacobian(ca.vertcat(J, g), theta)  # forward: n_k directions
    jacobian = ca.Function(  # CasADi's full-Jacobian signature; q is data, not a variable
        "jac_rollout", [theta, q, ca.MX.sym("out_J", ca.Sparsity(1, 1)),
                        ca.MX.sym("out_g", ca.Sparsity(ng, 1))],
        [both[0, :], ca.MX(1, n_p + 3), both[1:, :], ca.MX(ng, n_p + 3)],
        ["theta", "q", "out_J", "out_g"], ["jac_J_theta", "jac_J_q", "jac_g_theta", "jac_g_q"])
    return Rollout(scenario, tuple(keys), function, jacobian, q_value, N + 1,
                   np.concatenate(lower), np.concatenate(upper))


def guard_bounds(run: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """Bounds on |v|, |w| and the squared position error at each grid point that keep
    a run inside the divergence rule of ``wmrgen sim`` (:mod:`wmrgen._metrics`), a
    little inside: the rule's scales without |v(0)| and |w(0)| (which the gains move),
    with the reference's speeds so far and the start's position error, which they do
    not move (the reference of ``run``, the start's run). A tuned scenario then runs
    in ``wmrgen sim`` without being judged diverged."""
    v = DIVERGENCE_FACTOR * np.maximum(np.fmax.accumulate(np.abs(run["v_r"])), SCALE_FLOOR)
    w = DIVERGENCE_FACTOR * np.maximum(np.fmax.accumulate(np.abs(run["w_r"])), SCALE_FLOOR)
    e0 = math.hypot(run["e_D"][0], run["e_L"][0])
    e = np.full(run["t"].size, (DIVERGENCE_FACTOR * max(e0, SCALE_FLOOR)) ** 2)
    margin = 1 - LIMIT_MARGIN
    return [(-v * margin, v * margin), (-w * margin, w * margin), (np.full(e.size, -np.inf),
                                                                   e * margin)]


def compiled(roll: Rollout, root=None) -> ca.Function:
    """The rollout and its Jacobian compiled (cached under the build root like the
    simulators) and loaded as one ``casadi.external`` function."""
    theta = roll.start()
    build = build_library([roll.function, roll.jacobian], Path(root or default_build_root()),
                          about={"kind": "rollout", "label": f"{roll.scenario.structure.label} "
                                 f"in {', '.join(roll.keys)}"},
                          check_at={"rollout": [theta, roll.q],  # a run the scenario makes
                                    "jac_rollout": [theta, roll.q, [], []]})
    return ca.external("rollout", str(build.library))
