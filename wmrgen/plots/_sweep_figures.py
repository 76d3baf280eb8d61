"""Figures of a sweep: random draws as histograms and scatters, a grid as what fits
its axes (a heatmap of two numeric axes, a line over one, bars over names), with
one panel per value of the other axes (small multiples).

Every swept key's axis carries its unit from the specification (``units``), and an
axis whose values span :data:`DECADES` decades or more is drawn on a log scale.
"""

from __future__ import annotations

import itertools

import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from ._style import CORE, color, new_figure, with_unit

#: Values that span this many decades (all positive) go on a log scale.
DECADES = 1.0
#: The metric a grid figure shows per cell (median over the cell's runs).
GRID_METRIC = "rms_pos_err_last10s"
GRID_METRIC_LABEL = "RMS position error, last 10 s [m]"
#: Panels per row of a grid figure's small multiples.
PANEL_COLUMNS = 4
#: A heatmap axis with at most this many values has a tick at each (else the scale's).
MAX_TICKED = 12
#: Size of one panel [in].
PANEL_SIZE = (3.6, 3.0)


def spans_decades(values) -> bool:
    """Whether the finite values are all positive and span DECADES decades or more."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return bool(values.size and values.min() > 0 and
                np.log10(values.max() / values.min()) >= DECADES)


def _histogram_bins(data: np.ndarray, log: bool, bins: int = 30) -> dict:
    """Histogram bins, logarithmic with ``log``, that also work when every run has the
    same value (to rounding): numpy cannot split a range narrower than the spacing."""
    if data.size == 0:
        return {"bins": 1, "range": (0.0, 1.0)}
    lo, hi = float(np.min(data)), float(np.max(data))
    scale = max(abs(lo), abs(hi), 1e-300)
    if hi - lo <= 1e-9 * scale:
        half = 1e-6 * scale
        return {"bins": 1, "range": (lo - half, hi + half)}
    if log:
        return {"bins": np.geomspace(lo, hi, bins + 1)}
    return {"bins": bins, "range": (lo, hi)}


def _metric_label(text: str, name: str) -> str:
    return with_unit(text.format(CORE[name].label), CORE[name].unit)


def sweep_figure(values: np.ndarray, keys: list[str], metrics: dict[str, np.ndarray],
                 title: str, units: dict[str, str] | None = None) -> Figure:
    """Histograms of final errors and peak velocities, and final position error
    against each varied key (one scatter per key, the key's unit on its axis)."""
    units = units or {}
    hist_keys = (("final_abs_e_D", _metric_label("$|${}$(t_{{end}})|$", "e_D")),
                 ("final_abs_e_L", _metric_label("$|${}$(t_{{end}})|$", "e_L")),
                 ("final_abs_e_theta", _metric_label("$|${}$(t_{{end}})|$", "e_theta")),
                 ("peak_abs_v", _metric_label("peak $|${}$|$", "v")),
                 ("peak_abs_w", _metric_label("peak $|${}$|$", "w")))
    columns = max(len(hist_keys), len(keys))
    fig, axes = new_figure((3.0 * columns, 6.0), 2, columns)
    # Fixed margins: the panels are alike, and constrained layout's search for them made
    # drawing and saving this figure (200 runs, two keys) 1.47 s against 0.94 s without.
    fig.set_layout_engine(None)
    fig.subplots_adjust(left=0.6 / (3.0 * columns), right=1 - 0.2 / (3.0 * columns),
                        bottom=0.09, top=0.92, wspace=0.38, hspace=0.36)
    for ax, (key, text) in zip(axes[0], hist_keys):
        data = metrics[key][np.isfinite(metrics[key])]
        log = spans_decades(data)
        ax.hist(data, **_histogram_bins(data, log), color=color(0))
        if log:
            ax.set_xscale("log")
        else:  # one value (a single bin) would be ticked as an offset from it
            ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_xlabel(text)
        ax.set_ylabel("runs")
    position = np.hypot(metrics["final_abs_e_D"], metrics["final_abs_e_L"])
    for ax, (index, key) in zip(axes[1], enumerate(keys)):
        ax.plot(values[:, index], position, ".", markersize=3, color=color(1))
        ax.set_xlabel(with_unit(key, units.get(key, "")))
        ax.set_ylabel("final position error [m]")
        if spans_decades(position):
            ax.set_yscale("log")
    for ax in list(axes[0][len(hist_keys):]) + list(axes[1][len(keys):]):
        ax.set_visible(False)
    fig.suptitle(title)
    return fig


def grid_figure(cells: list[dict], axes: list[tuple[str, tuple]], title: str,
                units: dict[str, str] | None = None, metric: str = GRID_METRIC) -> Figure:
    """The median of ``metric`` per cell of a grid (``cells`` as summary.json holds
    them; ``axes`` the grid's (key, values) in order). The first two numeric axes
    make a heatmap, one numeric axis a line (the 5th to 95th percentile shaded when
    cells hold several runs), names alone bars; every other axis makes one panel per
    value. A cell where every run diverged is marked x."""
    units = units or {}
    numeric = [(k, v) for k, v in axes if all(isinstance(x, float) for x in v)]
    if not numeric:
        return _bar_figure(cells, [k for k, _ in axes], title, metric)
    shown = numeric[:2]
    panels = [(k, v) for k, v in axes if (k, v) not in shown]
    panel_points = list(itertools.product(*(v for _, v in panels))) or [()]
    rows = -(-len(panel_points) // PANEL_COLUMNS)
    columns = min(len(panel_points), PANEL_COLUMNS)
    figure, grid = new_figure((PANEL_SIZE[0] * columns + (1.0 if len(shown) == 2 else 0.0),
                               PANEL_SIZE[1] * rows + 0.6), rows, columns)
    by_point = {tuple(c["point"][k] for k, _ in axes): c for c in cells}
    medians = [_median(c, metric) for c in cells]
    log = spans_decades([m for m in medians if m is not None])
    finite = [m for m in medians if m is not None]
    norm = (LogNorm if log else Normalize)(min(finite), max(finite)) if finite else Normalize(0, 1)
    image = None
    for ax, where in zip(grid.flat, panel_points):
        fixed = dict(zip((k for k, _ in panels), where))

        def cell(values, fixed=fixed):
            at = {**fixed, **dict(zip((k for k, _ in shown), values))}
            return by_point[tuple(at[k] for k, _ in axes)]

        if len(shown) == 2:
            image = _heatmap(ax, shown, cell, metric, norm, units)
        else:
            _line(ax, shown[0], cell, metric, log, units)
        if fixed:
            ax.set_title(", ".join(f"{k} = {_shown(v)}" for k, v in fixed.items()), fontsize=9)
    for ax in list(grid.flat)[len(panel_points):]:
        ax.set_visible(False)
    if image is not None:
        figure.colorbar(image, ax=grid.ravel().tolist(), label=GRID_METRIC_LABEL
                        if metric == GRID_METRIC else metric)
    figure.suptitle(title)
    return figure


def _median(cell: dict, metric: str) -> float | None:
    figures = cell["percentiles"][metric]
    return None if figures is None else figures["p50"]


def _shown(value) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def _edges(values) -> tuple[np.ndarray, bool]:
    """Cell edges around the values of a heatmap axis (geometric on a log axis)."""
    values = np.asarray(values, dtype=float)
    log = len(values) > 1 and spans_decades(values)
    centres = np.log10(values) if log else values
    if len(centres) == 1:
        edges = centres + np.array([-0.5, 0.5])
    else:
        middle = (centres[:-1] + centres[1:]) / 2
        edges = np.concatenate([[2 * centres[0] - middle[0]], middle,
                                [2 * centres[-1] - middle[-1]]])
    return (10.0 ** edges if log else edges), log


def _heatmap(ax, shown, cell, metric, norm, units):
    (xkey, xs), (ykey, ys) = shown
    z = np.full((len(ys), len(xs)), np.nan)
    lost = []
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            value = _median(cell((x, y)), metric)
            if value is None:
                lost.append((x, y))
            else:
                z[i, j] = value
    xedges, xlog = _edges(xs)
    yedges, ylog = _edges(ys)
    image = ax.pcolormesh(xedges, yedges, np.ma.masked_invalid(z), norm=norm, cmap="viridis")
    if lost:
        ax.plot(*zip(*lost), "x", color="0.3", markersize=7, linestyle="none",
                label="every run diverged")
    if xlog:
        ax.set_xscale("log")
    if ylog:
        ax.set_yscale("log")
    for axis, values in ((ax.xaxis, xs), (ax.yaxis, ys)):  # a tick at each grid value
        if len(values) <= MAX_TICKED:
            axis.set_ticks(values, [f"{v:g}" for v in values])
            axis.set_ticks([], minor=True)
    ax.grid(False)
    ax.set_xlabel(with_unit(xkey, units.get(xkey, "")))
    ax.set_ylabel(with_unit(ykey, units.get(ykey, "")))
    return image


def _line(ax, axis, cell, metric, log, units):
    key, xs = axis
    figures = [cell((x,))["percentiles"][metric] for x in xs]
    x = np.array(xs, dtype=float)
    p50 = np.array([np.nan if f is None else f["p50"] for f in figures])
    ax.plot(x, p50, "o-", color=color(0), markersize=4, label="median")
    if any(cell((v,))["runs"] > 1 for v in xs):
        p5 = np.array([np.nan if f is None else f["p5"] for f in figures])
        p95 = np.array([np.nan if f is None else f["p95"] for f in figures])
        ax.fill_between(x, p5, p95, color=color(0), alpha=0.25, label="5th to 95th percentile")
    lost = [v for v, f in zip(x, figures) if f is None]
    if lost:
        top = np.nanmax(p50) if np.isfinite(p50).any() else 1.0
        ax.plot(lost, np.full(len(lost), top), "x", color="0.3", label="every run diverged")
    if spans_decades(x):
        ax.set_xscale("log")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(with_unit(key, units.get(key, "")))
    ax.set_ylabel(GRID_METRIC_LABEL if metric == GRID_METRIC else metric)


def _bar_figure(cells: list[dict], keys: list[str], title: str, metric: str) -> Figure:
    """A grid of names only (e.g. laws): one bar per cell, its median, the 5th to 95th
    percentile as an error bar when cells hold several runs."""
    figure, grid = new_figure((max(4.0, 0.9 * len(cells) + 1.5), 3.6))
    ax = grid[0, 0]
    medians = [_median(c, metric) for c in cells]
    heights = [np.nan if m is None else m for m in medians]
    bars = ax.bar(range(len(cells)), heights, color=color(0))
    if any(c["runs"] > 1 for c in cells):
        low = [np.nan if c["percentiles"][metric] is None else m - c["percentiles"][metric]["p5"]
               for c, m in zip(cells, heights)]
        high = [np.nan if c["percentiles"][metric] is None else c["percentiles"][metric]["p95"] - m
                for c, m in zip(cells, heights)]
        ax.errorbar(range(len(cells)), heights, yerr=[low, high], fmt="none", color="0.2")
    for bar, m in zip(bars, medians):
        if m is None:
            ax.text(bar.get_x() + bar.get_width() / 2, 0.5, "every run\ndiverged", ha="center",
                    fontsize=8, transform=ax.get_xaxis_transform())
    ax.set_xticks(range(len(cells)),
                  [", ".join(_shown(c["point"][k]) for k in keys) for c in cells],
                  rotation=30 if len(cells) > 6 else 0)
    ax.set_xlabel(", ".join(keys))
    if spans_decades([m for m in medians if m is not None]):
        ax.set_yscale("log")
    ax.set_ylabel(GRID_METRIC_LABEL if metric == GRID_METRIC else metric)
    figure.suptitle(title)
    return figure
