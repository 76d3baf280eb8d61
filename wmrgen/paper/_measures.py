"""What the claims and the inconsistencies measure on a run's saved samples: the
final window, the errors' tails, convergence, settling and rates.

The windows are those of the metrics (:data:`~wmrgen._metrics.FINAL_WINDOW`
before the end, :data:`~wmrgen._metrics.OBSERVER_SETTLE` after the start),
with their edges taken as the metrics take them. Numpy only (no CasADi).
"""

from __future__ import annotations

import numpy as np

from .._metrics import FINAL_WINDOW, OBSERVER_SETTLE, TIME_SLACK
from ..plots import Run

#: An error "goes to zero" when |e_D|, |e_L| [m] and |e_theta| [rad] all stay below
#: this over the final window (FINAL_WINDOW before the end of the run): 1 mm / 1 mrad
#: is far below the metre-scale errors of the figures and far above integration error
#: (~1e-9).
CONVERGED = 1e-3
#: The posture errors, in the order the claims quote them.
ERRORS = ("e_D", "e_L", "e_theta")
#: The windows as the statements word them.
LAST = f"the last {FINAL_WINDOW:g} s"
SETTLED = f"after {OBSERVER_SETTLE:g} s"


def final_window(run: Run) -> np.ndarray:
    """The samples of the last FINAL_WINDOW seconds (a boolean mask)."""
    return run["t"] >= run["t"][-1] - FINAL_WINDOW - TIME_SLACK * max(1.0, run["t"][-1])


def after_settling(run: Run) -> np.ndarray:
    """The samples from OBSERVER_SETTLE seconds on (a boolean mask)."""
    return run["t"] >= OBSERVER_SETTLE * (1 - TIME_SLACK)


def max_tail_errors(run: Run) -> dict[str, float]:
    """max |e_D|, |e_L|, |e_theta| over the final window, by evidence key."""
    tail = final_window(run)
    return {f"max_abs_{k}_last10s": float(np.max(np.abs(run[k][tail]))) for k in ERRORS}


def converged(run: Run) -> bool:
    return max(max_tail_errors(run).values()) < CONVERGED


def settling_time(run: Run) -> float | None:
    """First time [s] after which |e_D|, |e_L|, |e_theta| all stay below CONVERGED; None if never."""
    inside = np.maximum.reduce([np.abs(run[k]) for k in ERRORS]) < CONVERGED
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(run["t"][outside[-1] + 1]) if outside.size else 0.0


def max_rate(run: Run, key: str) -> tuple[float, float]:
    """(max |d signal / dt| by finite differences, time [s] where it occurs)."""
    rates = np.abs(np.diff(run[key]) / np.diff(run["t"]))
    i = int(np.argmax(rates))
    return float(rates[i]), float(run["t"][i])


def errors_evidence(name: str, run: Run) -> dict[str, float]:
    """The errors' maxima over the final window, whether the run settled and when."""
    evidence = {f"{name}.{k}": v for k, v in max_tail_errors(run).items()}
    settled = settling_time(run)
    evidence[f"{name}.settled"] = float(settled is not None)
    if settled is not None:
        evidence[f"{name}.settling_time_s"] = settled
    return evidence
