"""The reference over a run's horizon: checked before any run, and its ranges.

A path gives the heading theta_d = atan2(y_d', x_d'), undefined where the
reference stands still; so before a run the reference speed v_r is evaluated
over the horizon (on the grid, or on :data:`PROFILE_POINTS` points of it for a
longer run; the graph evaluated on numpy arrays) and must stay above :data:`STANDSTILL` of its largest value, and
every reference signal must be finite. The same profile gives the ranges of
v_r and w_r that the verification box takes.
"""

from __future__ import annotations

import numpy as np

from ..codegen._walk import evaluate_arrays
from ..errors import ScenarioError
from ..model import T_END
from ..model._closed_loop import reference_function
from ..scenario import Scenario

#: Points of the horizon the reference is evaluated at (at most: a run's grid if shorter).
PROFILE_POINTS = 20_001
#: Profiles remembered (a sweep of paths checks each once; the oldest goes first).
CACHED = 256
_CHECKED: dict = {}
#: v_r at or below this fraction of the path's largest speed counts as standing still
#: (a path that truly stops reaches 0 there; rounding leaves ~1e-16 of the speed).
STANDSTILL = 1e-9


def reference_profile(scenario: Scenario, p: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The reference (t, x_d, y_d, theta_d, v_r, w_r) over the horizon: its graph
    evaluated on numpy arrays, every point at once."""
    n = min(scenario.n_steps + 1, PROFILE_POINTS)
    t = np.linspace(0.0, scenario[T_END], n)
    values = evaluate_arrays(reference_function(scenario.assembly),
                             [t[None, :], scenario.parameter_vector() if p is None else p], n)
    profile = {"t": t}
    profile.update({name: v.ravel() for name, v in
                    zip(("x_d", "y_d", "theta_d", "v_r", "w_r"), values)})
    return profile


def check_reference(scenario: Scenario) -> dict[str, np.ndarray]:
    """The profile, after refusing a reference that is not finite or stands still
    (remembered per structure, parameter vector and horizon: a repeated run is not
    checked twice)."""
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
    profile = reference_profile(scenario)
    for name in ("x_d", "y_d", "theta_d", "v_r", "w_r"):
        bad = ~np.isfinite(profile[name])
        if bad.any():
            t = profile["t"][np.argmax(bad)]
            raise ScenarioError(f"{scenario.source}: path: the reference is not finite at "
                                f"t = {t:.6g} s ({name} is {profile[name][np.argmax(bad)]})")
    v_r = profile["v_r"]
    still = v_r <= STANDSTILL * max(np.max(v_r), 1e-300)
    if still.any():
        t = profile["t"][np.argmax(still)]
        raise ScenarioError(f"{scenario.source}: path: the reference stands still at "
                            f"t = {t:.6g} s (v_r = {v_r[np.argmax(still)]:.3g} m/s): its heading "
                            "is undefined there; change the path")
    turn = turns_back(profile["theta_d"], profile["w_r"], profile["t"][1] - profile["t"][0])
    if turn is not None:
        t = profile["t"]
        raise ScenarioError(f"{scenario.source}: path: the reference stands still between "
                            f"t = {t[turn]:.6g} s and {t[turn + 1]:.6g} s (it turns back: its "
                            "heading changes by more than 90 degrees from one point to the "
                            "next); change the path")
    return profile


#: A step whose heading change the reference's own turn rate explains (|w_r| dt at
#: either end at least this) is a fast turn sampled coarsely, not a reversal.
RESOLVED_TURN = np.pi / 4


def _turns(theta_d: np.ndarray, w_r: np.ndarray, dt: float, axis: int = -1) -> np.ndarray:
    """True at each step where the heading changes by more than pi/2 although the turn
    rate at both ends predicts less than :data:`RESOLVED_TURN`: the velocity reversed
    there, so the path passed through zero speed between two samples (a standstill the
    samples themselves may miss). A path that turns fast between coarse samples is not
    flagged."""
    change = np.abs(np.angle(np.exp(1j * np.diff(theta_d, axis=axis))))
    rate = np.abs(w_r)
    slow = np.maximum(np.delete(rate, 0, axis=axis), np.delete(rate, -1, axis=axis)) * dt
    return (change > np.pi / 2) & (slow < RESOLVED_TURN)


def turns_back(theta_d: np.ndarray, w_r: np.ndarray, dt: float) -> int | None:
    """Index of the first such step of one profile (samples ``dt`` s apart), or None."""
    turned = _turns(theta_d, w_r, dt)
    return int(np.argmax(turned)) if turned.any() else None


#: Points of the horizon at which a sweep checks each run whose path it varies.
SWEEP_PROFILE_POINTS = 201


#: Runs whose references are evaluated together (201 points x ~20 parameters x this many
#: doubles: 8 MB), so that a check of 65 536 runs does not hold gigabytes at once.
CHECK_RUNS = 256


def first_bad_reference(scenario: Scenario, P: np.ndarray) -> tuple[int, str] | None:
    """(run, reason) of the first of the runs with parameter rows ``P`` whose reference
    is not finite or stands still on :data:`SWEEP_PROFILE_POINTS` points of the horizon."""
    for first in range(0, len(P), CHECK_RUNS):
        bad = _first_bad_of(scenario, P[first:first + CHECK_RUNS])
        if bad is not None:
            return first + bad[0], bad[1]
    return None


def _first_bad_of(scenario: Scenario, P: np.ndarray) -> tuple[int, str] | None:
    n_runs, n = len(P), min(scenario.n_steps + 1, SWEEP_PROFILE_POINTS)
    t = np.linspace(0.0, scenario[T_END], n)
    values = [v.reshape(n_runs, n) for v in evaluate_arrays(
        reference_function(scenario.assembly), [np.tile(t, n_runs)[None, :],
                                                np.repeat(P, n, axis=0).T], n * n_runs)]
    finite = np.all([np.isfinite(v) for v in values], axis=0)
    v_r = values[3]
    still = v_r <= STANDSTILL * np.maximum(np.nanmax(np.where(finite, v_r, -np.inf), axis=1,
                                                     keepdims=True), 1e-300)
    reversed_ = np.zeros_like(still)
    reversed_[:, 1:] = _turns(np.where(finite, values[2], 0.0), np.where(finite, values[4], 0.0),
                              t[1] - t[0], axis=1)
    bad = ~finite | still | reversed_
    if not bad.any():
        return None
    run = int(np.argmax(bad.any(axis=1)))
    at = t[np.argmax(bad[run])]
    reason = ("is not finite" if not finite[run].all() else "stands still (v_r = 0)")
    return run, f"the reference {reason} at t = {at:.6g} s"
