"""The observer's own claims: its error dynamics exactly, its error bound on runs.

d_hat' = L (d - d_hat) is proved on the sympy translation of the generated
``ndob_rate`` graph (eq (8)-(10), readings R1-R2) for a symbolic input u and
d = xi' - g(theta) u: whatever the observer reads, the command (eq (9)) or the
velocity the robot achieved (``observer.input = "achieved"``, where d is then
the slip itself, and not the slip plus the command the robot did not
achieve), the same identity is the proof; then e = d_hat - d obeys
e' = -L e - d', whose solution is bounded by exp(-L t) |e(0)| + (1 - exp(-L t))
max |d'| / L, checked on the runs of the continuous loop with slip
(:class:`ObserverBound`, in verify.json).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import sympy as sp

from ..model._observer import GAIN, ndob_rate_function
from ..model._plant import input_matrix
from ._algebra import to_sympy


def observer_identity() -> bool:
    """d_hat' == L (d - d_hat) exactly, on the sympy translation of the generated ndob_rate graph."""
    z = sp.symbols("z_x z_y", real=True)
    xi = sp.symbols("x y", real=True)
    theta, r, L = sp.symbols("theta r L", real=True)
    u = sp.symbols("v w", real=True)
    d = sp.symbols("d_x d_y", real=True)
    z_dot, d_hat = to_sympy(ndob_rate_function(), [list(z), list(xi), [theta], list(u), [r], [L]])
    g_graph = ca.Function("g", [th := ca.SX.sym("th"), rr := ca.SX.sym("rr")],
                          [ca.reshape(input_matrix(th, rr), 4, 1)])
    (g_flat,) = to_sympy(g_graph, [[theta], [r]])
    g = sp.Matrix(2, 2, g_flat).T  # column-major nonzeros
    xi_dot = g * sp.Matrix(u) + sp.Matrix(d)
    d_hat_m = sp.Matrix(d_hat)
    rate = d_hat_m.jacobian(z) * sp.Matrix(z_dot) + d_hat_m.jacobian(xi) * xi_dot
    difference = sp.simplify(rate - L * (sp.Matrix(d) - d_hat_m))
    return difference == sp.zeros(2, 1)


#: Slack of the run check of the observer bound [m/s]: d' is taken by central
#: differences at dt = 0.01 s and the run itself is RK4 (errors ~1e-7 measured).
OBSERVER_BOUND_SLACK = 1e-5
#: The bound checked on runs, as verify.json and the command state it.
OBSERVER_BOUND = "|d_hat - d| <= exp(-L t)|e(0)| + (1 - exp(-L t)) max|d'|/L"


@dataclass
class ObserverBound:
    """The observer's error bound checked on runs: per run the worst excess [m/s] of
    |d_hat - d| over the bound, and whether it stays within ``slack``."""

    slack: float = OBSERVER_BOUND_SLACK
    runs: list[dict] = field(default_factory=list)

    @staticmethod
    def applies(scenario) -> bool:
        """The bound is that of the continuous observer, with a disturbance to estimate."""
        return scenario.structure.control == "continuous" and scenario.structure.slip

    def check(self, name: str, result) -> bool:
        """Check the run ``result`` of the scenario ``name``; True when the bound holds."""
        excess = observer_bound_excess(result)
        holds = excess <= self.slack
        self.runs.append({"scenario": name,
                          "worst_excess": excess if math.isfinite(excess) else None,
                          "verdict": "holds" if holds else "VIOLATED"})
        return holds

    def as_dict(self) -> dict:
        return {"bound": OBSERVER_BOUND, "slack": self.slack, "runs": self.runs}

    def rows(self) -> list[str]:
        """One line per run, as ``wmrgen verify`` prints them."""
        return [f"observer on a run of {r['scenario']}: {OBSERVER_BOUND} {r['verdict']} (worst "
                f"excess {_excess(r['worst_excess'])} m/s, slack {self.slack:g})"
                for r in self.runs]


def _excess(value: float | None) -> str:
    return "not finite" if value is None else f"{value:.2e}"


def observer_bound_excess(result) -> float:
    """max over the run of (|d_hat - d| - bound), per component; <= slack means it holds.

    Only for a ``continuous`` run: the bound is that of the continuous observer."""
    d = np.c_[result.d_x, result.d_y]
    d_hat = np.c_[result.d_hat_x, result.d_hat_y]
    error, bound = estimation_error_bound(result.t, d, d_hat, result.scenario[GAIN])
    return float(np.max(error - bound))


def estimation_error_bound(t: np.ndarray, d: np.ndarray, d_hat: np.ndarray, L: float):
    """(error, bound) per component: |e(t)| <= exp(-L t) |e(0)| + (1 - exp(-L t)) max|d'| / L,
    the bound of e' = -L e - d' (e = d_hat - d); d' by central differences."""
    error = d_hat - d
    rate = np.gradient(d, t, axis=0)
    sup_rate = np.maximum.accumulate(np.abs(rate), axis=0)
    decay = np.exp(-L * t)[:, None]
    bound = decay * np.abs(error[0]) + (1 - decay) * sup_rate / L
    return np.abs(error), bound
