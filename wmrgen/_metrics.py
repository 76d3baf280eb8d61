"""Scalar figures of merit of one run (written to ``metrics.json``)."""

from __future__ import annotations

import numpy as np

#: Window lengths [s] of the steady-state metrics.
FINAL_WINDOW = 10.0
OBSERVER_SETTLE = 10.0
#: Relative slack on window edges: grid times k dt carry rounding, so t = 30 s
#: may be stored as 29.999999999999996; 1e-9 of the time is far below one step.
TIME_SLACK = 1e-9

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


def metric_arrays(signals: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The :data:`METRIC_DEFINITIONS` figures, reduced over axis 0 (time).

    Signals are arrays of shape (n_points,) for one run or (n_points, n_runs)
    for many; each figure then has shape () or (n_runs,). A figure with no
    samples in its window is NaN.
    """
    t = signals["t"] if signals["t"].ndim == 1 else signals["t"][:, 0]
    position_error = np.hypot(signals["e_D"], signals["e_L"])
    last = t >= t[-1] - FINAL_WINDOW - TIME_SLACK * max(1.0, t[-1])
    settled = t >= OBSERVER_SETTLE - TIME_SLACK * OBSERVER_SETTLE
    dhat_error = np.hypot(signals["d_hat_x"] - signals["d_x"], signals["d_hat_y"] - signals["d_y"])
    nan = np.full(np.shape(signals["v"][0]), np.nan)
    return {
        "peak_abs_v": np.max(np.abs(signals["v"]), axis=0),
        "peak_abs_w": np.max(np.abs(signals["w"]), axis=0),
        "v0": signals["v"][0],
        "w0": signals["w"][0],
        "final_abs_e_D": np.abs(signals["e_D"][-1]),
        "final_abs_e_L": np.abs(signals["e_L"][-1]),
        "final_abs_e_theta": np.abs(signals["e_theta"][-1]),
        "rms_pos_err_last10s": np.sqrt(np.mean(position_error[last] ** 2, axis=0)),
        "max_dhat_err_after10s": np.max(dhat_error[settled], axis=0) if settled.any() else nan,
    }


def compute_metrics(signals: dict[str, np.ndarray]) -> dict[str, float | None]:
    """The :data:`METRIC_DEFINITIONS` figures of one run (1-D signals), as floats;
    ``max_dhat_err_after10s`` is None for a run shorter than 10 s."""
    return {name: (None if np.isnan(value) else float(value))
            for name, value in metric_arrays(signals).items()}
