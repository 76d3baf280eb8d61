"""The time grid of a run and how its controller is run (reading R6)."""

from __future__ import annotations

import numpy as np

from ..spec import POSITIVE, Constraint, Parameter, choice

#: ``continuous``: control and observer re-evaluated at every RK4 stage;
#: ``zoh``: a digital controller with sample time dt, input held over each step.
CONTROL_MODES = ("continuous", "zoh")
#: Longest horizon accepted, in steps (keeps a typo in dt from filling memory).
MAX_STEPS = 10_000_000
#: t_end / dt must be this close to a whole number of steps (relative).
GRID_TOLERANCE = 1e-9

T_END = Parameter("time.t_end", 40.0, "s", "length of the run", "section 3", POSITIVE,
                  role="setting")
DT = Parameter("time.dt", 0.01, "s", "integrator step and controller sample time", "section 3",
               POSITIVE)
CONTROL = choice("time.control", "continuous", CONTROL_MODES,
                 "continuous: RK4 of the whole closed loop; zoh: a sampled controller with the "
                 "input held over each step", "reading R6")


def n_steps(t_end: float, dt: float) -> int:
    """Steps of the grid; it has n_steps + 1 points, t = 0 included."""
    return int(round(t_end / dt))


def _steps(t_end, dt):
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # inf steps is the answer
        return np.divide(t_end, dt)


def _within_limit(t_end, dt):
    steps = _steps(t_end, dt)
    return np.isfinite(steps) & (steps <= MAX_STEPS)


def _whole(t_end, dt):
    steps = _steps(t_end, dt)
    with np.errstate(invalid="ignore"):
        return np.abs(steps - np.round(steps)) <= GRID_TOLERANCE * np.maximum(steps, 1.0)


CONSTRAINTS = (
    Constraint((T_END.key, DT.key), lambda t_end, dt: dt <= t_end,
               lambda t_end, dt: f"must not exceed time.t_end = {t_end} (the run would have no "
                                 f"step), got {dt}", "dt <= t_end"),
    Constraint((T_END.key, DT.key), _within_limit,
               lambda t_end, dt: f"gives {_steps(t_end, dt):.10g} steps, more than {MAX_STEPS}",
               f"t_end / dt <= {MAX_STEPS}"),
    Constraint((T_END.key, DT.key), _whole,
               lambda t_end, dt: f"must divide time.t_end = {t_end} into whole steps, got {dt}",
               "t_end / dt is a whole number"),
)
