"""A path through waypoints: a C^2 cubic spline in time, open or closed.

The points and their times are *structure*: they are built into the graph as
constants (a new set of points builds once, then is cached like any structure;
a sweep cannot vary them). Times come from ``path.times`` or, by default, from
the chord lengths at ``path.speed``. An open path is a natural spline (no
curvature at its ends); a closed one is periodic (the path returns to its first
point, C^2 all round). In the graph, the segment is chosen by comparisons of
t with the knots, and its four coefficients are gated sums of the segments'
coefficients, so the time derivatives (by AD) are those of one cubic.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ...errors import InvalidValue
from ...spec import POSITIVE, Parameter
from .._component import Path, Values
from .._time import T_END

#: Most points a path may have (each adds a segment to every evaluation of the graph).
MAX_POINTS = 200

POINTS = Parameter("path.points", ((10.0, 10.0), (14.0, 10.0), (14.0, 14.0), (10.0, 14.0)), "m",
                   "the points [x, y] the path passes through, in order", role="structural",
                   items="point", min_items=2, max_items=MAX_POINTS)
SPEED = Parameter("path.speed", 1.0, "m/s", "speed along each chord (the times are chord "
                  "length / speed), unless path.times is given", rule=POSITIVE, role="structural")
TIMES = Parameter("path.times", (), "s", "the time at each point (closed: one more, the time "
                  "back at the first point); strictly increasing, from 0 for an open path "
                  "(which must cover the run: no extrapolation)", role="structural",
                  items="number", min_items=0, max_items=MAX_POINTS + 1)
CLOSED = Parameter("path.closed", True, meaning="a closed loop back to the first point "
                   "(periodic), or an open path", role="structural")


def knot_times(points, speed: float, times, closed: bool) -> tuple[float, ...]:
    """The times of the spline's knots (closed: n + 1 of them, the last back at point 0)."""
    if times:
        return tuple(times)
    loop = [*points, points[0]] if closed else list(points)
    chords = [math.dist(a, b) for a, b in zip(loop, loop[1:])]
    return tuple(float(x) for x in np.concatenate([[0.0], np.cumsum(chords) / speed]))


def second_derivatives(knots: np.ndarray, y: np.ndarray, closed: bool) -> np.ndarray:
    """The spline's second derivatives at the knots (natural open / periodic closed)."""
    h = np.diff(knots)
    slope = np.diff(y) / h
    n = len(y)
    if not closed:
        M = np.zeros(n)
        if n > 2:
            A = np.zeros((n - 2, n - 2))
            for i in range(n - 2):
                A[i, i] = 2 * (h[i] + h[i + 1])
                if i > 0:
                    A[i, i - 1] = h[i]
                if i < n - 3:
                    A[i, i + 1] = h[i + 1]
            M[1:-1] = np.linalg.solve(A, 6 * np.diff(slope))
        return M
    m = n - 1  # distinct points; y[m] == y[0]
    A = np.zeros((m, m))
    rhs = np.zeros(m)
    for i in range(m):
        before, after = h[i - 1], h[i]
        A[i, i] = 2 * (before + after)
        A[i, (i - 1) % m] += before
        A[i, (i + 1) % m] += after
        rhs[i] = 6 * (slope[i] - slope[i - 1])
    M = np.linalg.solve(A, rhs)
    return np.append(M, M[0])


def coefficients(knots: np.ndarray, y: np.ndarray, closed: bool) -> np.ndarray:
    """(segments, 4): a + b s + c s^2 + d s^3 on each segment, s = t - knot."""
    M = second_derivatives(knots, y, closed)
    h = np.diff(knots)
    a = y[:-1]
    b = np.diff(y) / h - h * (2 * M[:-1] + M[1:]) / 6
    return np.column_stack([a, b, M[:-1] / 2, np.diff(M) / (6 * h)])


class Waypoints(Path):
    """A C^2 cubic spline through ``path.points`` (see the module docstring)."""

    name = "waypoints"
    description = "a C^2 cubic spline through waypoints, open or closed"
    parameters = (POINTS, SPEED, TIMES, CLOSED)

    def __init__(self, shape: tuple = ()):
        self._shape = shape

    def resolve(self, value_of, given) -> dict:
        if TIMES.key in given and SPEED.key in given:
            raise InvalidValue(TIMES.key, "give path.speed or path.times, not both")
        return {}

    def validate(self, value_of) -> None:
        points, times, closed = value_of(POINTS.key), value_of(TIMES.key), value_of(CLOSED.key)
        if closed and len(points) < 3:
            raise InvalidValue(POINTS.key, f"a closed path needs 3 points or more, got "
                                           f"{len(points)}")
        loop = [*points, points[0]] if closed else list(points)
        for i, (a, b) in enumerate(zip(loop, loop[1:])):
            if a == b:
                raise InvalidValue(POINTS.key, f"points {i} and {(i + 1) % len(points)} are the "
                                               "same: the path would stop there")
        if times:
            want = len(points) + 1 if closed else len(points)
            if len(times) != want:
                raise InvalidValue(TIMES.key, f"needs {want} times for {len(points)} points"
                                              + (" (closed: one more, back at the first)"
                                                 if closed else "") + f", got {len(times)}")
            if any(b <= a for a, b in zip(times, times[1:])):
                raise InvalidValue(TIMES.key, "must be strictly increasing")
            if times[0] < 0:
                raise InvalidValue(TIMES.key, f"must start at t >= 0, got {times[0]}")
        knots = knot_times(points, value_of(SPEED.key), times, closed)
        self._fits_in_doubles(loop, knots, closed)
        t_end = value_of(T_END.key)
        if not closed:
            self._covers_the_run(knots, t_end, TIMES.key if times else SPEED.key)

    @staticmethod
    def _fits_in_doubles(loop, knots, closed: bool) -> None:
        """Points so far apart that their distances, the knot times or the spline's
        coefficients overflow are refused here, before a build (numpy's overflow is
        named, not warned of; the reference would be NaN everywhere)."""
        with np.errstate(all="ignore"):
            fits = np.all(np.isfinite(knots)) and all(
                np.all(np.isfinite(coefficients(np.array(knots), np.array(column, dtype=float),
                                                closed)))
                for column in zip(*loop))
        if not fits:
            raise InvalidValue(POINTS.key, "the spline through these points overflows double "
                                           "precision: bring the points nearer each other "
                                           "and to the origin")

    @staticmethod
    def _covers_the_run(knots, t_end: float, key: str) -> None:
        """An open path is a spline only between its first and last times: outside them
        the end cubics would be extrapolated (x_d(0) hundreds of metres off for points
        a few metres apart), so its times cover the run, [0, t_end]."""
        if knots[0] > 0:
            raise InvalidValue(key, f"the open path starts at t = {knots[0]:.6g} s, after t = 0: "
                                    "before its first time the spline would be extrapolated; "
                                    f"start {key} at 0, or close the path (path.closed = true)")
        if knots[-1] < t_end:
            raise InvalidValue(key, f"the open path ends at t = {knots[-1]:.6g} s, before "
                                    f"time.t_end = {t_end:g} s: lower time.t_end, change {key}, "
                                    "or close the path (path.closed = true)")

    def shape(self, value_of) -> tuple:
        points, closed = value_of(POINTS.key), value_of(CLOSED.key)
        return (points, knot_times(points, value_of(SPEED.key), value_of(TIMES.key), closed),
                closed)

    def configured(self, shape: tuple) -> "Waypoints":
        return Waypoints(shape)

    def position(self, t, p: Values):
        points, knots, closed = self._shape
        knots = np.array(knots)
        loop = np.array([*points, points[0]] if closed else points, dtype=float)
        if closed:
            period = knots[-1] - knots[0]
            # fmod keeps the sign of t - knots[0]: times before the first knot (a path
            # timed from knots[0] > 0) are first moved on by whole periods, so that every
            # t >= 0 wraps into [knots[0], knots[-1]) (none is extrapolated)
            ahead = math.ceil(knots[0] / period) * period
            t = ca.fmod(t - knots[0] + ahead if ahead else t - knots[0], period) + knots[0]
        segments = len(knots) - 1
        # gate i is 1 on segment i (the first reaches back, the last forward)
        gates = [(1 if i == 0 else (t >= knots[i])) * (1 if i == segments - 1 else
                                                       (t < knots[i + 1]))
                 for i in range(segments)]
        start = sum(g * knots[i] for i, g in enumerate(gates))
        s = t - start
        out = []
        for column in range(2):
            c = coefficients(knots, loop[:, column], closed)
            a, b, c2, d = (sum(g * c[i, j] for i, g in enumerate(gates)) for j in range(4))
            out.append(a + s * (b + s * (c2 + s * d)))
        return ca.vertcat(*out)
