"""Figures of one run: inputs, errors, trajectory, observer; and the sample-time study.

Plotting only: every function takes a run as a dict of named signal arrays (as
written to ``trajectory.npz``) and returns a matplotlib Figure whose plotted
data tests can inspect. Figures are built with matplotlib's object API
(``matplotlib.figure.Figure``), so nothing here selects a backend or touches
pyplot's global state: in a notebook the returned figures display inline. No
CasADi here. The paper's figures 2-11 are these same functions with the
paper's titles (:mod:`wmrgen.paper`).

Labels are the mathtext labels and units of the signal declarations
(:data:`wmrgen.spec.CORE_SIGNALS`, and the law's own signals passed as
``signals``, e.g. from a run's scenario.json); a column that is declared
nowhere is labelled with its name. A title is only what the caller passes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._io import save_figure
from ..spec import Signal
from ._style import (CORE, REFERENCE_COLOR, axis_label, color, fit_title, label_of, new_figure,
                     signal_table, time_series, unit_of, with_unit)

Run = dict[str, np.ndarray]
Signals = Iterable[Signal] | Mapping[str, Signal] | None
FIGURE_SIZE = (7.0, 4.2)
#: Panel height of the errors figure [in].
PANEL_HEIGHT = 1.85
#: The posture errors, one panel each; the law's own signals in metres join the first.
ERRORS = ("e_D", "e_L", "e_theta")
#: Line style of a law's own signal beside a core one.
LAW_STYLE = "--"


def robot_frame(run: Run, x_key: str, y_key: str) -> tuple[np.ndarray, np.ndarray]:
    """A world-frame vector signal rotated into the robot's D (driving) and L (lateral) axes."""
    c, s = np.cos(run["theta"]), np.sin(run["theta"])
    return c * run[x_key] + s * run[y_key], -s * run[x_key] + c * run[y_key]


def law_signals(run: Run) -> list[str]:
    """The run's columns that are not core signals (the law's own, e.g. ``e_D_norm``),
    in column order."""
    return [name for name in run if name not in CORE]


def _suptitle(fig: Figure, title: str | None) -> None:
    if title:
        fig.suptitle(fit_title(title, fig))


def _legend(ax) -> None:
    """A legend where an axes holds more than one labelled line."""
    if sum(not line.get_label().startswith("_") for line in ax.lines) > 1:
        ax.legend(loc="upper right")


def control_figure(run: Run, title: str | None = None, *, signals: Signals = None) -> Figure:
    """Forward velocity v [m/s] and angular velocity w [rad/s] against time (figs 2, 6, 7)."""
    table = signal_table(signals)
    fig, axes = new_figure(FIGURE_SIZE, 2, 1, sharex=True)
    for i, (ax, name) in enumerate(zip(axes[:, 0], ("v", "w"))):
        ax.plot(*time_series(run, name, table), color=color(i), label=label_of(name, table))
        ax.set_ylabel(axis_label(name, table))
    axes[-1, 0].set_xlabel(axis_label("t", table))
    _suptitle(fig, title)
    return fig


def _unit_groups(names: list[str], table) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for name in names:
        groups.setdefault(unit_of(name, table), []).append(name)
    return groups


def error_figure(run: Run, title: str | None = None, *, signals: Signals = None) -> Figure:
    """Posture errors e_D, e_L [m] and e_theta [rad] against time, one panel each (figs 3,
    8, 9), and the law's own signals.

    A law signal in metres (the BFLBC's n(e_D)) is drawn dashed beside e_D; the
    others in one extra panel per unit (a signal of unknown unit, one the run does
    not declare, in a panel of its own kind). e_theta is drawn with its line broken
    where it wraps at +-pi, never with a vertical jump across the plot.
    """
    table = signal_table(signals)
    groups = _unit_groups(law_signals(run), table)
    beside_e_D = groups.pop("m", [])
    panels = [["e_D", *beside_e_D], ["e_L"], ["e_theta"], *groups.values()]
    fig, axes = new_figure((7.0, PANEL_HEIGHT * len(panels) + 0.5), len(panels), 1, sharex=True)
    n_colors = 0
    for ax, names in zip(axes[:, 0], panels):
        for name in names:
            ax.plot(*time_series(run, name, table), LAW_STYLE if name not in CORE else "-",
                    color=color(n_colors), label=label_of(name, table))
            n_colors += 1
        if names[0] in CORE:
            ax.set_ylabel(axis_label(names[0], table))
        else:
            labels = ", ".join(label_of(name, table) for name in names)
            ax.set_ylabel(with_unit(labels, unit_of(names[0], table)))
        _legend(ax)
    axes[-1, 0].set_xlabel(axis_label("t", table))
    _suptitle(fig, title)
    return fig


def trajectory_figure(run: Run, title: str | None = None, *, signals: Signals = None) -> Figure:
    """The path of point C against the reference in the plane, equal axes, with the
    start of both and the robot's end marked (figs 4, 5)."""
    table = signal_table(signals)
    fig, axes = new_figure((6.0, 6.0))
    ax = axes[0, 0]
    robot = color(0)
    ax.plot(run["x_d"], run["y_d"], "--", color=REFERENCE_COLOR, linewidth=1.0,
            label="reference")
    ax.plot(run["x"], run["y"], color=robot, label="robot (point C)")
    ax.plot(run["x_d"][:1], run["y_d"][:1], "o", color=REFERENCE_COLOR, markerfacecolor="white",
            linestyle="none", label="reference start")
    ax.plot(run["x"][:1], run["y"][:1], "o", color=robot, linestyle="none", label="robot start")
    ax.plot(run["x"][-1:], run["y"][-1:], "s", color=robot, linestyle="none", label="robot end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(axis_label("x", table))
    ax.set_ylabel(axis_label("y", table))
    ax.legend(loc="best")
    if title:
        ax.set_title(fit_title(title, fig))
    return fig


def _component_label(name: str, axis: str, table) -> str:
    """The label of a world-frame x component turned to the robot's D or L axis, e.g.
    ``$\\hat d_x$`` -> ``$\\hat d_D$``."""
    label = label_of(name, table)
    if label.endswith("_x$"):
        return label[:-3] + f"_{axis}$"
    return f"{label} along {axis}"


def disturbance_figure(run: Run, axis: str, title: str | None = None, *,
                       signals: Signals = None) -> Figure:
    """True disturbance and NDOB estimate [m/s] along the robot's D or L axis (figs 10, 11)."""
    table = signal_table(signals)
    index = {"D": 0, "L": 1}[axis]
    true = robot_frame(run, "d_x", "d_y")[index]
    estimate = robot_frame(run, "d_hat_x", "d_hat_y")[index]
    fig, axes = new_figure(FIGURE_SIZE)
    ax = axes[0, 0]
    ax.plot(run["t"], true, color=color(0), label=f"{_component_label('d_x', axis, table)} (true)")
    ax.plot(run["t"], estimate, "--", color=color(1),
            label=f"{_component_label('d_hat_x', axis, table)} (NDOB)")
    ax.set_xlabel(axis_label("t", table))
    ax.set_ylabel(with_unit(f"disturbance along {axis}", unit_of("d_x", table)))
    ax.legend(loc="upper right")
    if title:
        ax.set_title(fit_title(title, fig))
    return fig


class Figures(dict):
    """Figures by name; a notebook shows them all, each under its name."""

    def _repr_html_(self) -> str:
        import base64

        parts = []
        for name, figure in self.items():
            data = base64.b64encode(figure._repr_png_()).decode("ascii")
            parts.append(f'<figure style="display:inline-block;margin:4px"><img '
                         f'src="data:image/png;base64,{data}"/><figcaption>{name}'
                         '</figcaption></figure>')
        return "<div>" + "".join(parts) + "</div>"


def run_figures(run: Run, title: str | None = None, *, signals: Signals = None
                ) -> Figures:
    """The figures of one run by file stem: the inputs (``control``), ``errors``,
    ``trajectory`` and the observer along the robot's D and L axes (``ndob_D``,
    ``ndob_L``, when the run records the disturbance and its estimate): what the
    paper's figures 2-11 show for its runs. Each is titled with what it shows, then
    ``title`` (e.g. the run's name and description) when given."""
    heading = lambda what: f"{what} — {title}" if title else what
    figures = {"control": control_figure(run, heading("Control inputs"), signals=signals),
               "errors": error_figure(run, heading("Posture errors"), signals=signals),
               "trajectory": trajectory_figure(run, heading("Trajectory"), signals=signals)}
    if {"d_x", "d_y", "d_hat_x", "d_hat_y"} <= set(run):
        for axis in "DL":
            figures[f"ndob_{axis}"] = disturbance_figure(
                run, axis, heading(f"Disturbance and NDOB estimate along {axis}"),
                signals=signals)
    return Figures(figures)


def save_figures(figures: dict[str, Figure], directory: Path, dpi: int = 110) -> list[Path]:
    """Write each figure as PNG and SVG into ``directory``; return the paths."""
    written = []
    for stem, fig in figures.items():
        for suffix in (".png", ".svg"):
            written.append(save_figure(fig, directory / (stem + suffix), dpi=dpi))
    return written


def sample_time_figure(study: dict, tracking_growth: float) -> Figure:
    """RMS position error over the last 10 s against the sample time, per law; a
    hollow marker where the run does not track, a dashed line at each law's largest
    tracking dt. ``study`` is what :func:`wmrgen.sim._sample_times.sample_time_study`
    returns; a run tracks when ok and within ``tracking_growth`` times the error at the
    smallest dt."""
    figure, axes = new_figure((7.0, 4.2))
    axes = np.ravel(axes)[0]
    finite = [r for row in study.values() for r in row["rms"] if r is not None]
    ceiling = 2 * max(finite) if finite else 1.0  # where a diverged run is marked
    for i, (law, row) in enumerate(study.items()):
        dts, rms = np.array(row["dt"]), np.array([np.nan if r is None else r for r in row["rms"]])
        ok = np.array([s == "ok" for s in row["status"]])
        lost = ~np.isfinite(rms)
        axes.plot(dts, rms, "-", color=color(i), label=law)
        axes.plot(dts[ok], rms[ok], "o", color=color(i))
        axes.plot(dts[~ok], rms[~ok], "o", color=color(i), markerfacecolor="none")
        axes.plot(dts[lost], np.full(lost.sum(), ceiling), "x", color=color(i))
        if row["largest_tracking_dt"] is not None:
            axes.axvline(row["largest_tracking_dt"], color=color(i), linestyle="--", linewidth=0.8)
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("zoh sample time dt [s]")
    axes.set_ylabel("RMS position error, last 10 s [m]")
    axes.set_title("Largest sample time that still tracks the paper's circle (dashed)\n"
                   f"hollow: not ok; x (top): diverged; tracking: ok and within "
                   f"{tracking_growth:g}x the smallest dt's error", fontsize=9)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    return figure
