"""What makes a reference wrong, read from its samples at the times the run reads it.

RK4 reads the reference at the grid points k dt and the half steps k dt + dt/2
(:func:`rk4_times` gives those of every step, or of every s-th step of a longer
run). Over those samples (arrays (runs, points)) a reference is wrong where it

- is not finite;
- stands still: v_r at or below :data:`STANDSTILL` of its largest (reliable) value,
  where its heading is undefined;
- turns back between two samples: its heading changes by more than pi/2 although its
  turn rate explains less than :data:`RESOLVED_TURN` (it passed through v_r = 0);
- moves otherwise than its velocity says, over a half step: the position's change and
  the trapezoid of its velocity (v_r, theta_d) differ by more than
  :data:`~wmrgen.model._reference.MOTION_TOLERANCE` of the distance v_r predicts. A
  point that stands still although v_r > 0 (``cos(t + 1e300)``: the time rounded
  away) and one that jumps (a pole between grid points) are found so.

:func:`first_faults` gives each run's first fault; :func:`described` says it in words.
"""

from __future__ import annotations

import math

import numpy as np

from ..model._reference import MOTION_TOLERANCE, REFERENCE_NAMES

#: v_r at or below this fraction of the path's largest speed counts as standing still
#: (a path that truly stops reaches 0 there; rounding leaves ~1e-16 of the speed).
STANDSTILL = 1e-9
#: A step whose heading change the reference's own turn rate explains (|w_r| h at
#: either end at least this) is a fast turn sampled coarsely, not a reversal; nor is its
#: motion compared with the trapezoid, which misses a turn of pi/4 by 5 %.
RESOLVED_TURN = np.pi / 4
#: A position that misses its velocity's course by less than this [m] over a half step
#: is on it: a nanometre is no motion a wheeled robot tracks, and it covers the rounding
#: of positions up to a million metres (spacing 1.2e-10 m there). A reference whose
#: motion its doubles cannot show at all (a line from x = 1e15 m, doubles 0.125 m
#: apart, at 1 m/s) still misses by far more.
MOTION_FLOOR = 1e-9

#: The kinds of fault, in the order a tie at one sample is reported (a jump whose velocity
#: also flips is named as a jump, not as a turn back).
KINDS = ("not finite", "stands still", "off course", "turns back")


def rk4_times(n_steps: int, dt: float, points: int, first: int = 0
              ) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], fine): the times at which RK4 reads the reference in steps ``first`` to
    ``n_steps``, k dt and k dt + dt/2 (the loop's own arithmetic), for every step if
    they are at most ``points``, else for every s-th step, then n_steps dt; ``fine``
    (one shorter) is True for each interval half a step long (from k dt to k dt + dt/2,
    and on to (k + 1) dt when every step is read)."""
    stride = max(1, math.ceil((n_steps - first) / ((points - 1) // 2)))
    steps = np.arange(first, n_steps, stride, dtype=float)
    t = np.append(np.column_stack([steps * dt, steps * dt + dt / 2]).ravel(), n_steps * dt)
    fine = np.ones(len(t) - 1, dtype=bool)
    if stride > 1:
        fine[1::2] = False  # from a checked step's half step to the next checked step
    return t, fine


def masks(t: np.ndarray, fine: np.ndarray, ref: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each kind of :data:`KINDS` as a mask (runs, points) over the samples ``ref`` (x_d,
    y_d, theta_d, v_r, w_r, each (runs, points)) at times ``t``; a fault between two
    samples is marked at the first."""
    finite = np.all([np.isfinite(ref[n]) for n in REFERENCE_NAMES], axis=0)
    x, y, theta, v, w = (np.where(finite, ref[n], 0.0) for n in REFERENCE_NAMES)
    h = np.diff(t)
    off = _at_first(off_course(x, y, theta, v, w, h, fine) & finite[:, :-1] & finite[:, 1:])
    # the speed of a sample next to an interval off course (a pole's 1e18 m/s) is no
    # scale of the path's own speed
    reliable = finite & ~off & ~np.roll(off, 1, axis=1)
    top = np.max(np.where(reliable, v, -np.inf), axis=1, keepdims=True)
    top = np.where(np.isfinite(top), top, np.max(v, axis=1, keepdims=True))
    still = finite & (v <= STANDSTILL * np.maximum(top, 1e-300))
    back = _at_first(_turns(theta, w, h) & finite[:, :-1] & finite[:, 1:])
    return {"not finite": ~finite, "stands still": still, "off course": off, "turns back": back}


def _at_first(interval_mask: np.ndarray) -> np.ndarray:
    """A mask over intervals (runs, points - 1) as one over their first samples."""
    return np.pad(interval_mask, ((0, 0), (0, 1)))


def _turns(theta_d: np.ndarray, w_r: np.ndarray, h: np.ndarray) -> np.ndarray:
    """True at each interval (``h`` s long) where the heading changes by more than pi/2
    although the turn rate at both ends predicts less than :data:`RESOLVED_TURN`: the
    velocity reversed there, so the path passed through zero speed between two samples
    (a standstill the samples themselves may miss). A path that turns fast between
    coarse samples is not flagged."""
    change = np.abs(np.angle(np.exp(1j * np.diff(theta_d, axis=-1))))
    return (change > np.pi / 2) & (_turn_rate(w_r) * h < RESOLVED_TURN)


def _turn_rate(w_r: np.ndarray) -> np.ndarray:
    """The larger |w_r| of each interval's two ends."""
    rate = np.abs(w_r)
    return np.maximum(rate[..., 1:], rate[..., :-1])


def motion(x, y, theta, v, h):
    """(moved, predicted, miss) [m] per interval: how far the position moves, the distance
    v_r predicts (trapezoid), and how far the position's change lies from the trapezoid
    of the velocity vector v_r (cos theta_d, sin theta_d)."""
    with np.errstate(over="ignore", invalid="ignore"):
        vx, vy = v * np.cos(theta), v * np.sin(theta)
        dx, dy = np.diff(x, axis=-1), np.diff(y, axis=-1)
        ex = dx - h * (vx[..., 1:] + vx[..., :-1]) / 2
        ey = dy - h * (vy[..., 1:] + vy[..., :-1]) / 2
        return np.hypot(dx, dy), h * (v[..., 1:] + v[..., :-1]) / 2, np.hypot(ex, ey)


def off_course(x, y, theta, v, w, h, fine) -> np.ndarray:
    """True at each half-step interval, resolved in heading, where the position's
    change misses the trapezoid of its velocity by more than MOTION_TOLERANCE of the
    distance v_r predicts and by more than :data:`MOTION_FLOOR`."""
    _, predicted, miss = motion(x, y, theta, v, h)
    with np.errstate(invalid="ignore"):
        # NaN (an overflow of finite but absurd values) compares False: a fault
        within = miss <= MOTION_TOLERANCE * predicted + MOTION_FLOOR
    return fine & (_turn_rate(w) * h < RESOLVED_TURN) & ~within


def first_faults(found: dict[str, np.ndarray]) -> list[tuple[str, int] | None]:
    """Per run, (kind, sample index) of its first fault, a tie at a sample going to the
    first kind of :data:`KINDS`; None for a run without fault."""
    stacked = np.stack([found[k] for k in KINDS])  # (kinds, runs, points)
    first = np.where(stacked.any(axis=2), np.argmax(stacked, axis=2), stacked.shape[2])
    kind, at = np.argmin(first, axis=0), np.min(first, axis=0)  # argmin: the first kind
    return [(KINDS[k], int(i)) if i < stacked.shape[2] else None for k, i in zip(kind, at)]


def described(kind: str, i: int, t: np.ndarray, ref: dict[str, np.ndarray]) -> str:
    """The fault ``kind`` at sample ``i`` of one run (``ref``'s arrays 1-D), worded after
    "the reference"."""
    if kind == "not finite":
        name = next(n for n in REFERENCE_NAMES if not np.isfinite(ref[n][i]))
        return f"is not finite at t = {t[i]:.6g} s ({name} is {ref[name][i]})"
    if kind == "stands still":
        return (f"stands still at t = {t[i]:.6g} s (v_r = {ref['v_r'][i]:.3g} m/s): its "
                "heading is undefined there; change the path")
    if kind == "turns back":
        return (f"stands still between t = {t[i]:.6g} s and {t[i + 1]:.6g} s (it turns back: "
                "its heading changes by more than 90 degrees from one point to the next); "
                "change the path")
    pair = slice(i, i + 2)
    moved, predicted, _ = (float(a[0]) for a in motion(
        ref["x_d"][pair], ref["y_d"][pair], ref["theta_d"][pair], ref["v_r"][pair],
        t[i + 1] - t[i]))
    return (f"does not move as its velocity says between t = {t[i]:.6g} s and "
            f"{t[i + 1]:.6g} s: it moves {moved:.3g} m where v_r = {ref['v_r'][i]:.3g} m/s "
            f"along theta_d predicts {predicted:.3g} m (off by more than {MOTION_TOLERANCE:g} "
            "of that: a pole or a jump of the path there, or the time rounded away as in "
            "t + c with a huge c); change the path")
