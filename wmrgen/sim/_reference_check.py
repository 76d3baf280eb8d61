"""The reference over a run's horizon: checked before any run, and its ranges.

A path gives the heading theta_d = atan2(y_d', x_d'), undefined where the
reference stands still, and a run reads it at RK4's times, the grid points and
the half steps. So before a run the reference is evaluated at those times (of
every step, or of every s-th step of a run of more than :data:`CHECK_POINTS`
of them; the graph evaluated on numpy arrays) and refused where it is not
finite, stands still, turns back or moves otherwise than its velocity says
(:mod:`._reference_faults`). A run that diverges anyway is checked again at every
step before its divergence (:func:`reference_cause`), so that a divergence the
path caused says so. The profile on :data:`PROFILE_POINTS` points of the grid
gives the ranges of v_r and w_r that the verification box takes.
"""

from __future__ import annotations

import numpy as np

from ..codegen._walk import evaluate_arrays
from ..errors import ScenarioError
from ..model import DT, T_END
from ..model._closed_loop import reference_function
from ..model._reference import REFERENCE_NAMES
from ..scenario import Scenario
from ._reference_faults import described, first_faults, masks, rk4_times

#: Points of the horizon the reference is evaluated at (at most: a run's grid if shorter).
PROFILE_POINTS = 20_001
#: Profiles remembered (a sweep of paths checks each once; the oldest goes first).
CACHED = 256
_CHECKED: dict = {}
#: RK4 times at which a run's reference is checked (at most: every step and half step of
#: a run of up to 20 000 steps, as many as the grid profile's points; 25 ms of numpy for
#: a spline through six points).
CHECK_POINTS = 40_001


def reference_profile(scenario: Scenario, p: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The reference (t, x_d, y_d, theta_d, v_r, w_r) over the horizon: its graph
    evaluated on numpy arrays, every point at once."""
    n = min(scenario.n_steps + 1, PROFILE_POINTS)
    t = np.linspace(0.0, scenario[T_END], n)
    values = evaluate_arrays(reference_function(scenario.assembly),
                             [t[None, :], scenario.parameter_vector() if p is None else p], n)
    profile = {"t": t}
    profile.update({name: v.ravel() for name, v in
                    zip(REFERENCE_NAMES, values)})
    return profile


def check_reference(scenario: Scenario) -> dict[str, np.ndarray]:
    """The profile, after refusing a reference that is wrong at the RK4 times (not finite,
    standing still, turning back, or off the course its velocity gives; remembered per
    structure, parameter vector and horizon: a repeated run is not checked twice)."""
    key = (scenario.structure, tuple(scenario.parameter_vector()), scenario[T_END],
           scenario.n_steps)
    return _checked(key, scenario)


def _checked(key, scenario: Scenario) -> dict[str, np.ndarray]:
    cached = _CHECKED.get(key)
    if cached is not None:
        return cached
    profile = _check(scenario)
    if len(_CHECKED) >= CACHED:
        _CHECKED.pop(next(iter(_CHECKED)))
    _CHECKED[key] = profile
    return profile


def _check(scenario: Scenario) -> dict[str, np.ndarray]:
    t, fine = rk4_times(scenario.n_steps, scenario[DT], CHECK_POINTS)
    fault = _first_fault(scenario, t, fine)
    if fault is not None:
        raise ScenarioError(f"{scenario.source}: path: the reference {fault}")
    return reference_profile(scenario)


def _first_fault(scenario: Scenario, t: np.ndarray, fine: np.ndarray) -> str | None:
    """The first fault of the scenario's reference at times ``t``, worded, or None."""
    ref = _evaluated(scenario, t, scenario.parameter_vector()[None, :])
    first = first_faults(masks(t, fine, ref))[0]
    if first is None:
        return None
    return described(*first, t, {name: v[0] for name, v in ref.items()})


def _evaluated(scenario: Scenario, t: np.ndarray, P: np.ndarray) -> dict[str, np.ndarray]:
    """The reference of each run (rows of ``P``) at times ``t``: arrays (runs, points)."""
    n_runs, n = len(P), len(t)
    values = evaluate_arrays(reference_function(scenario.assembly),
                             [np.tile(t, n_runs)[None, :], np.repeat(P, n, axis=0).T], n * n_runs)
    return {name: v.reshape(n_runs, n) for name, v in zip(REFERENCE_NAMES, values)}


#: Steps before a divergence whose reference is read again for its cause: a reference
#: that is not finite or jumps drives the run out of its bounds in the step it is read
#: or the next (the position error takes the jump at once); ten leave a margin.
CAUSE_STEPS = 10


def reference_cause(scenario: Scenario, t: float) -> str | None:
    """Why the reference itself is wrong just before the time ``t`` [s] at which the run
    diverged (every step and half step of the last :data:`CAUSE_STEPS` steps read, as
    the check before the run reads them), or None where it is not."""
    dt = scenario[DT]
    last = min(int(round(t / dt)), scenario.n_steps)
    first = max(last - CAUSE_STEPS, 0)
    return _first_fault(scenario, *rk4_times(last, dt, CHECK_POINTS, first))


#: Points of the horizon at which a sweep checks each run whose path it varies.
SWEEP_PROFILE_POINTS = 201


#: Runs whose references are evaluated together (201 points x ~20 parameters x this many
#: doubles: 8 MB), so that a check of 65 536 runs does not hold gigabytes at once.
CHECK_RUNS = 256


def first_bad_reference(scenario: Scenario, P: np.ndarray) -> tuple[int, str] | None:
    """(run, reason) of the first of the runs with parameter rows ``P`` whose reference
    is wrong (:mod:`._reference_faults`) at the RK4 times of :data:`SWEEP_PROFILE_POINTS`
    points of the horizon."""
    for first in range(0, len(P), CHECK_RUNS):
        bad = _first_bad_of(scenario, P[first:first + CHECK_RUNS])
        if bad is not None:
            return first + bad[0], bad[1]
    return None


#: The reason a sweep gives for each kind of fault.
_SWEEP_REASONS = {"not finite": "is not finite", "stands still": "stands still (v_r = 0)",
                  "turns back": "stands still (v_r = 0)",
                  "off course": "does not move as its velocity says"}


def _first_bad_of(scenario: Scenario, P: np.ndarray) -> tuple[int, str] | None:
    t, fine = rk4_times(scenario.n_steps, scenario[DT], SWEEP_PROFILE_POINTS)
    faults = first_faults(masks(t, fine, _evaluated(scenario, t, P)))
    run = next((i for i, fault in enumerate(faults) if fault is not None), None)
    if run is None:
        return None
    kind, at = faults[run]
    return run, f"the reference {_SWEEP_REASONS[kind]} at t = {t[at]:.6g} s"
