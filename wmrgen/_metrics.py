"""Figures of merit and the status of a run, computed as the run streams by.

A :class:`Tracker` takes the signals chunk by chunk (arrays of shape
(n_points,) for one run, or (n_points, n_runs) for a batch) and keeps running
reductions, so a run of any length is judged without holding it in memory,
and one run, a long streamed run and a sweep are judged by the same code.

The status of a run (:data:`STATUSES`):

- ``diverged``: a signal is not finite, or the run leaves the bounds its own
  scenario explains: |v| above :data:`DIVERGENCE_FACTOR` times the largest of
  |v(0)|, the reference speed so far and :data:`SCALE_FLOOR` [m/s]; |w|
  likewise with |w(0)|, |w_r| and SCALE_FLOOR [rad/s]; the position error
  |p_d - p| above DIVERGENCE_FACTOR times the larger of its initial value and
  SCALE_FLOOR [m]. No law and path of a tracking problem need more: beyond
  that the run is numerically lost, however finite. Where the command is
  shaped (``command.shaping``), v(0) and w(0) include what the law asked for at
  t = 0 (:data:`DEMANDED`): a shaped command that ramps up to it is explained.
- ``not converged``: finite and bounded, but it does not track: the RMS
  position error over the last :data:`FINAL_WINDOW` (the last half of a run
  shorter than twice that, so that a short run is not judged on its
  transient) is above both :data:`NOT_CONVERGED_FRACTION` of the initial
  position error and :data:`TRACKING_FLOOR`.
- ``ok``: otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Window lengths [s] of the steady-state metrics.
FINAL_WINDOW = 10.0
OBSERVER_SETTLE = 10.0
#: Relative slack on window edges: grid times k dt carry rounding, so t = 30 s
#: may be stored as 29.999999999999996; 1e-9 of the time is far below one step.
TIME_SLACK = 1e-9
#: How far beyond what the scenario explains a run may go before it counts as diverged.
#: The batch metrics kernel is emitted with this rule (wmrgen.codegen._batch), and
#: its build is keyed by it.
DIVERGENCE_FACTOR = 10.0
#: The least scale of |v| [m/s], |w| [rad/s] and the position error [m] (see above).
SCALE_FLOOR = 1.0
#: A run tracks when its final RMS position error is below this fraction of the
#: initial one (or below TRACKING_FLOOR [m], for runs that start on the path).
NOT_CONVERGED_FRACTION = 0.5
TRACKING_FLOOR = 0.5

STATUSES = ("ok", "not converged", "diverged")
#: The law's own demand of v and w, recorded where the command is shaped.
DEMANDED = {"v": "v_demand", "w": "w_demand"}

METRIC_DEFINITIONS = {
    "peak_abs_v": "max |v| over the run [m/s]",
    "peak_abs_w": "max |w| over the run [rad/s]",
    "v0": "v at t = 0 [m/s]",
    "w0": "w at t = 0 [rad/s]",
    "final_abs_e_D": "|e_D| at t_end [m]",
    "final_abs_e_L": "|e_L| at t_end [m]",
    "final_abs_e_theta": "|e_theta| at t_end [rad]",
    "rms_pos_err_last10s": "RMS of sqrt(e_D^2 + e_L^2) over t >= t_end - 10 s [m]",
    "max_dhat_err_after10s": "max |d_hat - d| (Euclidean) over t >= 10 s [m/s]; null if the run is shorter",
}


#: Why a run diverged, in the order the checks are made at a grid point (the C
#: reducer of one run reports the index): a signal not finite, then |v|, |w| and the
#: position error beyond their bounds.
DIVERGENCE_REASONS = (
    "not finite",
    f"|v| beyond {DIVERGENCE_FACTOR:g}x max(|v(0)|, v_r, {SCALE_FLOOR:g} m/s)",
    f"|w| beyond {DIVERGENCE_FACTOR:g}x max(|w(0)|, |w_r|, {SCALE_FLOOR:g} rad/s)",
    f"position error beyond {DIVERGENCE_FACTOR:g}x max(its initial value, {SCALE_FLOOR:g} m)")


@dataclass(frozen=True)
class Divergence:
    """Where a run first diverged: grid time [s], signal, its value, and why."""

    t: float
    signal: str
    value: float
    reason: str

    def text(self) -> str:
        return f"at t = {self.t:.4g} s, where {self.signal} = {self.value:.4g} ({self.reason})"


class Tracker:
    """Running metrics and status of one run or a batch of runs.

    ``t_end`` [s] places the final window; feed the chunks in time order with
    :meth:`update`, then read :meth:`metric_arrays`, :meth:`statuses`, :meth:`divergences`.
    """

    def __init__(self, t_end: float):
        slack = TIME_SLACK * max(1.0, t_end)
        self.final_from = t_end - FINAL_WINDOW - slack
        self.judged_from = t_end - min(FINAL_WINDOW, t_end / 2) - slack
        self.settled_from = OBSERVER_SETTLE - TIME_SLACK * OBSERVER_SETTLE
        self._state: dict | None = None

    def update(self, signals: dict[str, np.ndarray], block: np.ndarray | None = None) -> None:
        """Take the next chunk of signals (arrays with time along axis 0). ``block``, when
        given, is the same chunk as one array (n_points, n_signals[, n_runs]): its
        finiteness is then checked in one pass."""
        t = signals["t"] if signals["t"].ndim == 1 else signals["t"][:, 0]
        with np.errstate(invalid="ignore", over="ignore"):
            self._update(t, signals, block)

    def _update(self, t, s, block) -> None:
        v, w = np.abs(s["v"]), np.abs(s["w"])
        squared = s["e_D"] ** 2 + s["e_L"] ** 2  # the position error, squared
        position = np.sqrt(squared)
        if self._state is None:
            v_ask, w_ask = (np.abs(s[DEMANDED[n]][0]) if DEMANDED[n] in s else 0.0
                            for n in ("v", "w"))
            self._state = {"v0": s["v"][0], "w0": s["w"][0], "e0": position[0],
                           "v_scale": np.maximum(np.maximum(np.abs(s["v"][0]), v_ask),
                                                 SCALE_FLOOR),
                           "w_scale": np.maximum(np.maximum(np.abs(s["w"][0]), w_ask),
                                                 SCALE_FLOOR),
                           "peak_v": np.zeros_like(v[0]), "peak_w": np.zeros_like(w[0]),
                           "sum_sq": np.zeros_like(v[0]), "count": 0,
                           "judged_sq": np.zeros_like(v[0]), "judged": 0,
                           "dhat": np.full_like(v[0], -np.inf), "settled": False,
                           "diverged": None}
        st = self._state
        st["peak_v"] = np.fmax(st["peak_v"], np.max(v, axis=0))
        st["peak_w"] = np.fmax(st["peak_w"], np.max(w, axis=0))
        st["last"] = {k: np.abs(s[k][-1]) for k in ("e_D", "e_L", "e_theta")}
        final, judged, settled = np.searchsorted(
            t, [self.final_from, self.judged_from, self.settled_from])  # t is increasing
        st["sum_sq"] = st["sum_sq"] + np.sum(squared[final:], axis=0)
        st["count"] += len(t) - int(final)
        st["judged_sq"] = st["judged_sq"] + np.sum(squared[judged:], axis=0)
        st["judged"] += len(t) - int(judged)
        if settled < len(t):
            after = slice(int(settled), None)
            dhat = np.sqrt((s["d_hat_x"][after] - s["d_x"][after]) ** 2
                           + (s["d_hat_y"][after] - s["d_y"][after]) ** 2)
            st["dhat"] = np.fmax(st["dhat"], np.max(dhat, axis=0))
            st["settled"] = True
        self._check_divergence(t, s, v, w, position, block)

    def _check_divergence(self, t, s, v, w, position, block) -> None:
        """Record, per run, the first grid point where the run leaves its bounds."""
        st = self._state
        e_scale = np.maximum(st["e0"], SCALE_FLOOR)
        finite_all = np.isfinite(block).all() if block is not None else None
        if finite_all and np.all(np.max(v, axis=0) <= DIVERGENCE_FACTOR * st["v_scale"]) and \
                np.all(np.max(w, axis=0) <= DIVERGENCE_FACTOR * st["w_scale"]) and \
                np.all(np.max(position, axis=0) <= DIVERGENCE_FACTOR * e_scale):
            # within even the bounds of the scales so far: no event in this chunk
            st["v_scale"] = np.maximum(st["v_scale"], np.max(np.abs(s["v_r"]), axis=0))
            st["w_scale"] = np.maximum(st["w_scale"], np.max(np.abs(s["w_r"]), axis=0))
            return
        v_scale = np.maximum(st["v_scale"], np.fmax.accumulate(np.abs(s["v_r"]), axis=0))
        w_scale = np.maximum(st["w_scale"], np.fmax.accumulate(np.abs(s["w_r"]), axis=0))
        st["v_scale"], st["w_scale"] = v_scale[-1], w_scale[-1]
        if block is not None:
            finite = np.isfinite(block).all(axis=1)
        else:
            finite = np.logical_and.reduce([np.isfinite(value) for value in s.values()])
        reasons = DIVERGENCE_REASONS
        checks = [(~finite, reasons[0], None),
                  (v > DIVERGENCE_FACTOR * v_scale, reasons[1], "v"),
                  (w > DIVERGENCE_FACTOR * w_scale, reasons[2], "w"),
                  (position > DIVERGENCE_FACTOR * e_scale, reasons[3], "position error")]
        events = np.zeros(v.shape, dtype=bool)
        for bad, _, _ in checks:
            events |= bad
        if not events.any():
            return
        diverged = st["diverged"] if st["diverged"] is not None else np.full(v.shape[1:], None,
                                                                             dtype=object)
        values = {"v": s["v"], "w": s["w"], "position error": position}
        for index in np.ndindex(v.shape[1:]):
            if diverged[index] is not None or not events[(slice(None), *index)].any():
                continue
            row = int(np.argmax(events[(slice(None), *index)]))
            for bad, reason, signal in checks:
                if bad[(row, *index)]:
                    if signal is None:
                        name = next(n for n, a in s.items() if not np.isfinite(a[(row, *index)]))
                        value = float(s[name][(row, *index)])
                    else:
                        name, value = signal, float(values[signal][(row, *index)])
                    diverged[index] = Divergence(float(t[row]), name, value, reason)
                    break
        st["diverged"] = diverged

    # -- results -----------------------------------------------------------------
    def metric_arrays(self) -> dict[str, np.ndarray]:
        """The :data:`METRIC_DEFINITIONS` figures, each of shape () or (n_runs,); NaN where
        a figure has no samples in its window or its run diverged."""
        if self._state is None:
            raise ValueError("no signals were given")
        return figures(self._state, self.diverged())

    def diverged(self) -> np.ndarray:
        d = self._state["diverged"]
        shape = np.shape(self._state["v0"])
        return np.zeros(shape, dtype=bool) if d is None else np.vectorize(
            lambda x: x is not None, otypes=[bool])(d)

    def divergences(self):
        """Per run, the :class:`Divergence` or None (a single value for one run)."""
        d = self._state["diverged"]
        if d is None:
            return None if np.ndim(self._state["v0"]) == 0 else [None] * len(self._state["v0"])
        return d[()] if d.ndim == 0 else list(d)

    def statuses(self) -> np.ndarray:
        """``ok``, ``not converged`` or ``diverged`` per run (the rule of the module docstring)."""
        return statuses(self._state, self.diverged())

    def windows(self, dt: float, n_points: int) -> tuple[int, int, int]:
        """First grid points (t = k dt) of the final, judged and settled windows."""
        t = np.arange(n_points) * dt  # the graphs' own t = k dt, the same doubles
        return tuple(int(k) for k in np.searchsorted(
            t, [self.final_from, self.judged_from, self.settled_from]))

    def state_from(self, reductions: dict[str, np.ndarray], n_points: int,
                   windows: tuple[int, int, int]) -> dict:
        """The state of a tracker that saw whole runs, from the reductions the batch
        metrics kernel made of them in C (:data:`wmrgen.codegen._batch.REDUCTIONS`)."""
        final, judged, settled = windows
        r = reductions
        return {"v0": r["v0"], "w0": r["w0"], "e0": r["e0"], "peak_v": r["peak_v"],
                "peak_w": r["peak_w"], "sum_sq": r["sum_sq"], "count": n_points - final,
                "judged_sq": r["judged_sq"], "judged": n_points - judged, "dhat": r["dhat"],
                "settled": settled < n_points,
                "last": {"e_D": r["last_e_D"], "e_L": r["last_e_L"],
                         "e_theta": r["last_e_theta"]}}


def figures(state: dict, lost: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`METRIC_DEFINITIONS` figures of a tracker's state; NaN where a run is
    ``lost`` (diverged), a window has no samples or a figure is not finite."""
    st = state
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(st["sum_sq"] / st["count"]) if st["count"] else np.full_like(
            st["sum_sq"], np.nan)
    values = {"peak_abs_v": st["peak_v"], "peak_abs_w": st["peak_w"], "v0": st["v0"],
              "w0": st["w0"], "final_abs_e_D": st["last"]["e_D"],
              "final_abs_e_L": st["last"]["e_L"], "final_abs_e_theta": st["last"]["e_theta"],
              "rms_pos_err_last10s": rms,
              "max_dhat_err_after10s": (st["dhat"] if st["settled"]
                                        else np.full_like(st["dhat"], np.nan))}
    with np.errstate(invalid="ignore"):
        return {k: np.where(lost | ~np.isfinite(v), np.nan, v) for k, v in values.items()}


def statuses(state: dict, lost: np.ndarray) -> np.ndarray:
    """``ok``, ``not converged`` or ``diverged`` per run of a tracker's state."""
    st = state
    with np.errstate(invalid="ignore"):
        rms = np.sqrt(st["judged_sq"] / max(st["judged"], 1))
    limit = np.maximum(NOT_CONVERGED_FRACTION * st["e0"], TRACKING_FLOOR)
    status = np.where(rms > limit, "not converged", "ok").astype(object)
    return np.where(lost, "diverged", status)


def metric_arrays(signals: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The :data:`METRIC_DEFINITIONS` figures of whole runs, reduced over axis 0 (time)."""
    tracker = Tracker(float(np.ravel(signals["t"])[-1]))
    tracker.update(signals)
    return tracker.metric_arrays()


def as_figures(arrays: dict[str, np.ndarray]) -> dict[str, float | None]:
    """One run's figures as floats, None where a figure is not a finite number."""
    return {name: (float(value) if np.isfinite(value) else None) for name, value in arrays.items()}


def compute_metrics(signals: dict[str, np.ndarray]) -> dict[str, float | None]:
    """The :data:`METRIC_DEFINITIONS` figures of one run (1-D signals), as floats;
    ``max_dhat_err_after10s`` is None for a run shorter than 10 s."""
    return as_figures(metric_arrays(signals))
