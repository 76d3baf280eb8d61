"""Figures of runs: inputs, errors, trajectory, observer, comparisons, sweeps.

Plotting only: every function takes runs as dicts of named signal arrays (as
written to ``trajectory.npz``) and returns a matplotlib Figure whose plotted
data tests can inspect. Figures are built with matplotlib's object API
(``matplotlib.figure.Figure``), so nothing here selects a backend or touches
pyplot's global state: in a notebook the returned figures display inline. No
CasADi here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._io import save_figure

Run = dict[str, np.ndarray]
FIGURE_SIZE = (7.0, 4.2)


def robot_frame(run: Run, x_key: str, y_key: str) -> tuple[np.ndarray, np.ndarray]:
    """A world-frame vector signal rotated into the robot's D (driving) and L (lateral) axes."""
    c, s = np.cos(run["theta"]), np.sin(run["theta"])
    return c * run[x_key] + s * run[y_key], -s * run[x_key] + c * run[y_key]


def control_figure(run: Run, title: str) -> Figure:
    """Forward velocity v [m/s] and angular velocity w [rad/s] against time (figs 2, 6, 7)."""
    fig = Figure(figsize=FIGURE_SIZE, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(run["t"], run["v"], label="v")
    top.set_ylabel("v [m/s]")
    bottom.plot(run["t"], run["w"], color="C1", label="w")
    bottom.set_ylabel("w [rad/s]")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    fig.suptitle(title)
    return fig


def error_figure(run: Run, title: str) -> Figure:
    """Posture errors e_D with e_D_norm beside it, e_L [m] and e_theta [rad] (figs 3, 8, 9)."""
    fig = Figure(figsize=(7.0, 5.6), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(run["t"], run["e_D"], label="e_D")
    if "e_D_norm" in run:  # the BFLBC's normalised error; other laws have none
        axes[0].plot(run["t"], run["e_D_norm"], "--", label="e_D_norm = n(e_D)")
    axes[0].set_ylabel("e_D [m]")
    axes[1].plot(run["t"], run["e_L"], color="C2", label="e_L")
    axes[1].set_ylabel("e_L [m]")
    axes[2].plot(run["t"], run["e_theta"], color="C3", label="e_theta")
    axes[2].set_ylabel("e_theta [rad]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    fig.suptitle(title)
    return fig


def trajectory_figure(run: Run, title: str) -> Figure:
    """Robot path against the reference in the plane, start points marked (figs 4, 5)."""
    fig = Figure(figsize=(6.0, 6.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(run["x_d"], run["y_d"], "k--", label="reference")
    ax.plot(run["x"], run["y"], color="C0", label="robot")
    ax.plot(run["x_d"][:1], run["y_d"][:1], "ks", label="reference start")
    ax.plot(run["x"][:1], run["y"][:1], "o", color="C0", label="robot start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title)
    return fig


def disturbance_figure(run: Run, axis: str, title: str) -> Figure:
    """True disturbance and NDOB estimate [m/s] along the robot's D or L axis (figs 10, 11)."""
    index = {"D": 0, "L": 1}[axis]
    true = robot_frame(run, "d_x", "d_y")[index]
    estimate = robot_frame(run, "d_hat_x", "d_hat_y")[index]
    fig = Figure(figsize=FIGURE_SIZE, layout="constrained")
    ax = fig.subplots()
    ax.plot(run["t"], true, label=f"d_{axis} (true)")
    ax.plot(run["t"], estimate, "--", label=f"d_hat_{axis} (NDOB)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"disturbance along {axis} [m/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    ax.set_title(title)
    return fig


def comparison_figure(runs: dict[str, Run], title: str) -> Figure:
    """Errors and velocities of several runs on shared axes; ``runs`` maps a legend
    label to a run."""
    rows = (("e_D", "e_D [m]"), ("e_L", "e_L [m]"), ("e_theta", "e_theta [rad]"),
            ("v", "v [m/s]"), ("w", "w [rad/s]"))
    fig = Figure(figsize=(7.5, 8.5), layout="constrained")
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (key, label) in zip(axes, rows):
        for legend, run in runs.items():
            ax.plot(run["t"], run[key], label=legend)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def run_figures(run: Run, title: str) -> dict[str, Figure]:
    """The figures of one run by file stem: inputs, errors, trajectory and the observer
    along the robot's D and L axes (what the paper's figures 2-11 show for its runs)."""
    return {"control": control_figure(run, f"Control signals: {title}"),
            "errors": error_figure(run, f"Posture error: {title}"),
            "trajectory": trajectory_figure(run, f"Trajectory: {title}"),
            "ndob_D": disturbance_figure(run, "D", f"NDOB estimate along D: {title}"),
            "ndob_L": disturbance_figure(run, "L", f"NDOB estimate along L: {title}")}


def save_figures(figures: dict[str, Figure], directory: Path, dpi: int = 110) -> list[Path]:
    """Write each figure as PNG and SVG into ``directory``; return the paths."""
    written = []
    for stem, fig in figures.items():
        for suffix in (".png", ".svg"):
            written.append(save_figure(fig, directory / (stem + suffix), dpi=dpi))
    return written


def _histogram_bins(data: np.ndarray, bins: int = 30) -> dict:
    """Histogram arguments that also work when every run has the same value (to
    rounding): numpy cannot split a range narrower than the values' spacing."""
    if data.size == 0:
        return {"bins": 1, "range": (0.0, 1.0)}
    lo, hi = float(np.min(data)), float(np.max(data))
    scale = max(abs(lo), abs(hi), 1e-300)
    if hi - lo <= 1e-9 * scale:
        half = 1e-6 * scale
        return {"bins": 1, "range": (lo - half, hi + half)}
    return {"bins": bins, "range": (lo, hi)}


def sweep_figure(values: np.ndarray, keys: list[str], metrics: dict[str, np.ndarray],
                 title: str) -> Figure:
    """Histograms of final errors and peak velocities, and final position error
    against each varied key (one scatter per key)."""
    hist_keys = (("final_abs_e_D", "|e_D(t_end)| [m]"), ("final_abs_e_L", "|e_L(t_end)| [m]"),
                 ("final_abs_e_theta", "|e_theta(t_end)| [rad]"), ("peak_abs_v", "peak |v| [m/s]"),
                 ("peak_abs_w", "peak |w| [rad/s]"))
    columns = max(len(hist_keys), len(keys))
    fig = Figure(figsize=(3.0 * columns, 6.0), layout="constrained")
    axes = fig.subplots(2, columns, squeeze=False)
    for ax, (key, label) in zip(axes[0], hist_keys):
        data = metrics[key][np.isfinite(metrics[key])]
        ax.hist(data, **_histogram_bins(data), color="C0")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    position = np.hypot(metrics["final_abs_e_D"], metrics["final_abs_e_L"])
    for ax, (index, key) in zip(axes[1], enumerate(keys)):
        ax.plot(values[:, index], position, ".", markersize=3, color="C1")
        ax.set_xlabel(key)
        ax.set_ylabel("final position error [m]")
    for ax in list(axes[0][len(hist_keys):]) + list(axes[1][len(keys):]):
        ax.set_visible(False)
    fig.suptitle(title)
    return fig
