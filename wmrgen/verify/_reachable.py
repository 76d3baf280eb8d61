"""What the closed loop can reach: the set a counterexample of V_dot <= 0 must lie in.

A point of the box where V_dot > 0 refutes the proof only if a run of the
closed loop can be there. The estimate d_hat is not free:

- without disturbance d = 0, and the observer, started at d_hat(0) = 0 (reading
  R2), keeps d_hat = 0 for all time (d_hat' = L (d - d_hat), eq (10));
- with it, e = d_hat - d obeys e' = -L e - d', so per component
  |e_i(t)| <= exp(-L t) |d_i(0)| + max |d_i'| / L, with |d_i(0)| <= D_MAX scale
  for the slip of eq (2)-(4) and max |d_i'| taken from the configuration's runs
  (the bound itself is checked on runs by ``observer_bound_excess``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

#: |d_x|, |d_y| <= sqrt(1 + 0.2^2) x scale: (tanh v, 0.2 tanh w) rotated by theta, eq (2)-(4).
D_MAX = math.hypot(1.0, 0.2)
#: Slack of the membership test of a found point [m/s]: IPOPT meets the constraint
#: to its tolerance (1e-8), not exactly.
MEMBERSHIP_TOL = 1e-6


@dataclass(frozen=True)
class Reach:
    """The reachable set of one configuration (the hull over its scenarios)."""

    disturbed: bool
    gain: float = math.inf  # observer.L [1/s], the smallest of the scenarios'
    #: max |d_x'|, |d_y'| over the runs [m/s^2]; None: no run bounds the estimate's error
    rate: tuple[float, float] | None = None
    scale: float = 1.0  # disturbance.scale, the largest of the scenarios'

    @property
    def free(self) -> bool:
        """A disturbed loop without runs: the estimate is left free on the box."""
        return self.disturbed and self.rate is None

    def hull(self, other: "Reach") -> "Reach":
        if self.free or other.free:
            return Reach(self.disturbed)
        return Reach(self.disturbed, min(self.gain, other.gain),
                     tuple(max(a, b) for a, b in zip(self.rate, other.rate)),
                     max(self.scale, other.scale))

    def describe(self) -> str:
        if not self.disturbed:
            return "d_hat = 0 (no disturbance: the observer keeps its initial estimate)"
        if self.free:
            return "d_hat free on the box (no run bounds the observer's error)"
        return (f"|d_hat_i - d_i| <= exp(-L t) {D_MAX * self.scale:.4g} + max|d_i'| / L with "
                f"L = {self.gain:g} 1/s, max|d'| = ({self.rate[0]:.4g}, {self.rate[1]:.4g}) "
                "m/s^2 from the runs")

    def narrowed(self, box: dict) -> dict:
        """``box`` with d_hat pinned to 0 where the loop cannot move it."""
        if self.disturbed:
            return box
        return {**box, "d_hat_x": (0.0, 0.0), "d_hat_y": (0.0, 0.0)}

    def constraint(self, setting) -> ca.Function | None:
        """g(inputs) <= 0 on the reachable set (2 outputs), or None when the box's
        narrowing says it all."""
        if not self.disturbed or self.free:
            return None
        v = setting.variables
        d = setting.disturbance()
        d_hat = ca.vertcat(v["d_hat_x"], v["d_hat_y"])
        decay = ca.exp(-self.gain * v["t"]) * D_MAX * self.scale
        bound = decay + ca.DM(list(self.rate)) / self.gain
        return setting.function("reach", [(d_hat - d) ** 2 - bound**2], ["g"])

    def contains(self, setting, point: dict) -> bool:
        """The found ``point`` (by input name) lies in the set."""
        if not self.disturbed:
            return point["d_hat_x"] == 0.0 and point["d_hat_y"] == 0.0
        if self.free:
            return True
        g = self.constraint(setting)
        value = np.asarray(g(*[point[n] for n in setting.names])).ravel()
        return bool(np.all(value <= MEMBERSHIP_TOL))


def observed_reach(scenario, result) -> Reach:
    """The reachable set of a scenario's configuration from one of its runs."""
    from ..model import DISTURBANCE_SCALE, GAIN

    disturbed = scenario.structure.slip and scenario[DISTURBANCE_SCALE] != 0
    if not disturbed:
        return Reach(False)
    if result.status == "diverged":  # no bound from a run that left every bound
        return Reach(True)
    rates = [float(np.max(np.abs(np.gradient(result.signals[:, result.names.index(n)],
                                             result.t)))) for n in ("d_x", "d_y")]
    return Reach(True, float(scenario[GAIN]), tuple(rates), float(scenario[DISTURBANCE_SCALE]))
