"""Several runs side by side: overlaid figures and a table of their metrics.

:func:`overlay_figure` draws chosen signals of several runs against time on
shared axes (the paper's comparison figure is one), :func:`trajectories_figure`
their paths in one x-y plane; :func:`write_comparison` writes what
``wmrgen compare`` shows: those figures, ``compare.md`` and ``compare.csv``
(one row per run: name, law, control mode, status and every metrics.json figure).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .._io import atomic_write
from ._figures import PANEL_HEIGHT, Run, Signals, save_figures
from ._runs import RunFolder, legend_lines, legends
from ._style import (REFERENCE_COLOR, axis_label, color, fit_title, new_figure, signal_table,
                     time_series)

#: The rows of the paper's comparison figure.
COMPARED = ("e_D", "e_L", "e_theta", "v", "w")
ERRORS, INPUTS = ("e_D", "e_L", "e_theta"), ("v", "w")
#: The leading columns of the metrics table; every metric of the runs follows.
TABLE_COLUMNS = ("name", "law", "mode", "status")
#: Entries of metrics.json that are not one number per run.
NOT_METRICS = {"status", "null_because", "divergence"}


def _figure_legend(fig: Figure, handles=None) -> None:
    """The runs' legend below the plots, one entry a line (the entries may be long)."""
    fig.legend(handles=handles, loc="outside lower center", ncols=1, frameon=False)


def overlay_figure(runs: dict[str, Run], keys=COMPARED, title: str | None = None, *,
                   signals: Signals = None) -> Figure:
    """``keys`` of several runs against time, one panel per key, one colour per run;
    ``runs`` maps a legend entry to a run (lines follow its order). Angles are
    drawn with their line broken where they wrap at +-pi."""
    table = signal_table(signals)
    fig, axes = new_figure((7.5, PANEL_HEIGHT * len(keys) + 0.6 + 0.2 * legend_lines(runs)),
                           len(keys), 1, sharex=True)
    for ax, key in zip(axes[:, 0], keys):
        for i, (legend, run) in enumerate(runs.items()):
            ax.plot(*time_series(run, key, table), color=color(i), label=legend)
        ax.set_ylabel(axis_label(key, table))
    axes[-1, 0].set_xlabel(axis_label("t", table))
    _figure_legend(fig, axes[0, 0].lines)
    if title:
        fig.suptitle(fit_title(title, fig))
    return fig


def comparison_figure(runs: dict[str, Run], title: str | None = None, *,
                      signals: Signals = None) -> Figure:
    """Errors and velocities of several runs on shared axes; ``runs`` maps a legend
    label to a run."""
    return overlay_figure(runs, COMPARED, title, signals=signals)


def _same_path(a: Run, b: Run) -> bool:
    return a["x_d"].shape == b["x_d"].shape and bool(
        np.array_equal(a["x_d"], b["x_d"]) and np.array_equal(a["y_d"], b["y_d"]))


def trajectories_figure(runs: dict[str, Run], title: str | None = None, *,
                        signals: Signals = None) -> Figure:
    """The paths of several runs' point C in one plane (equal axes), each with its start
    (circle) and end (square); a reference the runs share is drawn once, black dashed,
    others dashed in their run's colour."""
    table = signal_table(signals)
    fig, axes = new_figure((6.5, 6.0 + 0.2 * legend_lines(runs)))
    ax = axes[0, 0]
    drawn: list[Run] = []
    shared = all(_same_path(run, next(iter(runs.values()))) for run in runs.values())
    for i, (legend, run) in enumerate(runs.items()):
        if not any(_same_path(run, other) for other in drawn):
            ax.plot(run["x_d"], run["y_d"], "--", linewidth=1.0,
                    color=REFERENCE_COLOR if shared else color(i),
                    label="reference" if shared else f"_reference of {legend}")
            drawn.append(run)
    robots = []
    for i, (legend, run) in enumerate(runs.items()):
        robots += ax.plot(run["x"], run["y"], color=color(i), label=legend)
        ax.plot(run["x"][:1], run["y"][:1], "o", color=color(i), linestyle="none",
                label="_start")
        ax.plot(run["x"][-1:], run["y"][-1:], "s", color=color(i), linestyle="none",
                label="_end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(axis_label("x", table))
    ax.set_ylabel(axis_label("y", table))
    marks = [Line2D([], [], marker="o", color="gray", linestyle="none", label="start"),
             Line2D([], [], marker="s", color="gray", linestyle="none", label="end"),
             Line2D([], [], linestyle="--", color=REFERENCE_COLOR if shared else "gray",
                    label="reference" if shared else "references (dashed)")]
    _figure_legend(fig, robots + marks)
    if title:
        ax.set_title(fit_title(title, fig))
    return fig


def compare_figures(runs: list[RunFolder], title: str | None = None) -> dict[str, Figure]:
    """The figures of ``wmrgen compare`` by file stem: ``trajectories``, ``errors`` and
    ``inputs`` of the runs overlaid, legends from each run's law, mode and description."""
    named = dict(zip(legends(runs), (run.signals for run in runs)))
    declared = [s for run in runs for s in run.declared]
    heading = lambda what: f"{what} — {title}" if title else what
    return {"trajectories": trajectories_figure(named, heading("Trajectories"), signals=declared),
            "errors": overlay_figure(named, ERRORS, heading("Posture errors"), signals=declared),
            "inputs": overlay_figure(named, INPUTS, heading("Control inputs"), signals=declared)}


def metric_names(runs: list[RunFolder]) -> list[str]:
    """Every metric of the runs' metrics.json, in the order they first appear."""
    names: dict[str, None] = {}
    for run in runs:
        names.update((k, None) for k in (run.metrics or {}) if k not in NOT_METRICS)
    return list(names)


def metrics_rows(runs: list[RunFolder]) -> tuple[list[str], list[list]]:
    """(columns, one row per run): name, law, mode, status, then every metric (None
    where a run's metrics.json has no number for it)."""
    metrics = metric_names(runs)
    rows = [[run.name, run.law, run.mode, run.status,
             *((run.metrics or {}).get(name) for name in metrics)] for run in runs]
    return [*TABLE_COLUMNS, *metrics], rows


def _cell(value, markdown: bool) -> str:
    if value is None:
        return "–" if markdown else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        text = str(value)
        return text.replace("|", r"\|") if markdown else text
    return f"{value:.4g}" if markdown else repr(value)


def metrics_csv(runs: list[RunFolder]) -> str:
    """The table as CSV: numbers in full precision, an empty cell where there is none."""
    columns, rows = metrics_rows(runs)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([_cell(v, markdown=False) for v in row] for row in rows)
    return buffer.getvalue()


def metrics_markdown(runs: list[RunFolder], figures=()) -> str:
    """The table as Markdown (4 significant digits), each run's folder, then the figures."""
    columns, rows = metrics_rows(runs)
    lines = [f"# Comparison of {len(runs)} runs", "",
             "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(v, markdown=True) for v in row) + " |" for row in rows]
    lines += ["", "Runs (legend: folder):", ""]
    lines += [f"- {legend}: `{run.directory}`" for legend, run in zip(legends(runs), runs)]
    if figures:
        lines += [""] + [f"![{stem}]({stem}.png)" for stem in figures]
    return "\n".join(lines) + "\n"


def write_comparison(runs: list[RunFolder], directory: Path) -> list[Path]:
    """Write the comparison figures (PNG and SVG), compare.md and compare.csv into
    ``directory``; return the paths."""
    figures = compare_figures(runs)
    written = save_figures(figures, Path(directory))
    written.append(atomic_write(Path(directory) / "compare.md", metrics_markdown(runs, figures)))
    written.append(atomic_write(Path(directory) / "compare.csv", metrics_csv(runs)))
    return written
