"""Figures of the paper's experiments (figs 2-11) and a comparison figure.

Plotting only: every function takes runs as dicts of named signal arrays (as
written to ``trajectory.npz``) and returns a matplotlib Figure whose plotted
data tests can inspect. No CasADi here.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Run = dict[str, np.ndarray]

#: The paper's experiments (sections 4.1, 4.2) as scenario names.
STRAIGHT, CIRCLE, CONVENTIONAL = "straight_proposed", "circle_proposed", "circle_conventional"
FIGURE_SIZE = (7.0, 4.2)


def robot_frame(run: Run, x_key: str, y_key: str) -> tuple[np.ndarray, np.ndarray]:
    """A world-frame vector signal rotated into the robot's D (driving) and L (lateral) axes."""
    c, s = np.cos(run["theta"]), np.sin(run["theta"])
    return c * run[x_key] + s * run[y_key], -s * run[x_key] + c * run[y_key]


def control_figure(run: Run, title: str) -> plt.Figure:
    """Forward velocity v [m/s] and angular velocity w [rad/s] against time (figs 2, 6, 7)."""
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=FIGURE_SIZE, layout="constrained")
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


def error_figure(run: Run, title: str) -> plt.Figure:
    """Posture errors e_D with e_D_norm beside it, e_L [m] and e_theta [rad] (figs 3, 8, 9)."""
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7.0, 5.6), layout="constrained")
    axes[0].plot(run["t"], run["e_D"], label="e_D")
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


def trajectory_figure(run: Run, title: str) -> plt.Figure:
    """Robot path against the reference in the plane, start points marked (figs 4, 5)."""
    fig, ax = plt.subplots(figsize=(6.0, 6.0), layout="constrained")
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


def disturbance_figure(run: Run, axis: str, title: str) -> plt.Figure:
    """True disturbance and NDOB estimate [m/s] along the robot's D or L axis (figs 10, 11)."""
    index = {"D": 0, "L": 1}[axis]
    true = robot_frame(run, "d_x", "d_y")[index]
    estimate = robot_frame(run, "d_hat_x", "d_hat_y")[index]
    fig, ax = plt.subplots(figsize=FIGURE_SIZE, layout="constrained")
    ax.plot(run["t"], true, label=f"d_{axis} (true)")
    ax.plot(run["t"], estimate, "--", label=f"d_hat_{axis} (NDOB)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"disturbance along {axis} [m/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    ax.set_title(title)
    return fig


def comparison_figure(proposed: Run, conventional: Run, title: str) -> plt.Figure:
    """Errors and velocities of both controllers on shared axes."""
    rows = (("e_D", "e_D [m]"), ("e_L", "e_L [m]"), ("e_theta", "e_theta [rad]"),
            ("v", "v [m/s]"), ("w", "w [rad/s]"))
    fig, axes = plt.subplots(len(rows), 1, sharex=True, figsize=(7.5, 8.5), layout="constrained")
    for ax, (key, label) in zip(axes, rows):
        ax.plot(proposed["t"], proposed[key], label="proposed (BFLBC + NDOB)")
        ax.plot(conventional["t"], conventional[key], label="conventional BC, eq (5)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def paper_figures(runs: dict[str, Run]) -> dict[str, plt.Figure]:
    """Our figs 2-11 and the comparison, by file stem, from the runs present in ``runs``."""
    makers = {
        STRAIGHT: [
            ("fig02_straight_control", lambda r: control_figure(r, "Fig 2: control signals, straight path (proposed)")),
            ("fig03_straight_errors", lambda r: error_figure(r, "Fig 3: posture error, straight path (proposed)")),
        ],
        CIRCLE: [
            ("fig04_circle_proposed_trajectory", lambda r: trajectory_figure(r, "Fig 4: circle, proposed controller")),
            ("fig06_circle_proposed_control", lambda r: control_figure(r, "Fig 6: control signals, circle (proposed)")),
            ("fig08_circle_proposed_errors", lambda r: error_figure(r, "Fig 8: posture error, circle (proposed)")),
            ("fig10_ndob_D", lambda r: disturbance_figure(r, "D", "Fig 10: NDOB estimate along D, circle (proposed)")),
            ("fig11_ndob_L", lambda r: disturbance_figure(r, "L", "Fig 11: NDOB estimate along L, circle (proposed)")),
        ],
        CONVENTIONAL: [
            ("fig05_circle_conventional_trajectory", lambda r: trajectory_figure(r, "Fig 5: circle, conventional BC")),
            ("fig07_circle_conventional_control", lambda r: control_figure(r, "Fig 7: control signals, circle (conventional BC)")),
            ("fig09_circle_conventional_errors", lambda r: error_figure(r, "Fig 9: posture error, circle (conventional BC)")),
        ],
    }
    figures = {}
    for scenario, entries in makers.items():
        if scenario in runs:
            for stem, make in entries:
                figures[stem] = make(runs[scenario])
                _name_scenario(figures[stem], scenario)
    if CIRCLE in runs and CONVENTIONAL in runs:
        figures["comparison_circle"] = comparison_figure(
            runs[CIRCLE], runs[CONVENTIONAL],
            f"Circle: proposed against conventional backstepping [{CIRCLE}, {CONVENTIONAL}]")
    return dict(sorted(figures.items()))


def _name_scenario(fig: plt.Figure, scenario: str) -> None:
    """Append the scenario's name to the figure's title (suptitle or axes title)."""
    if fig.get_suptitle():
        fig.suptitle(f"{fig.get_suptitle()} [{scenario}]")
    else:
        ax = fig.axes[0]
        ax.set_title(f"{ax.get_title()} [{scenario}]")


def save_figures(figures: dict[str, plt.Figure], directory: Path) -> list[Path]:
    """Write each figure as PNG and SVG into ``directory``; close them; return the paths."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, fig in figures.items():
        for suffix in (".png", ".svg"):
            path = directory / (stem + suffix)
            fig.savefig(path, dpi=110)
            written.append(path)
        plt.close(fig)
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
                 title: str) -> plt.Figure:
    """Histograms of final errors and peak velocities, and final position error
    against each varied key (one scatter per key)."""
    hist_keys = (("final_abs_e_D", "|e_D(t_end)| [m]"), ("final_abs_e_L", "|e_L(t_end)| [m]"),
                 ("final_abs_e_theta", "|e_theta(t_end)| [rad]"), ("peak_abs_v", "peak |v| [m/s]"),
                 ("peak_abs_w", "peak |w| [rad/s]"))
    columns = max(len(hist_keys), len(keys))
    fig, axes = plt.subplots(2, columns, figsize=(3.0 * columns, 6.0), layout="constrained",
                             squeeze=False)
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
