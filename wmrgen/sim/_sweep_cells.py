"""A grid sweep's cells: the statistics of each cell's runs (summary.json's ``cells``)
and the table of them (cells.csv, cells.md).

The runs of a cell are contiguous (:mod:`._sweep_plan`: the cells of the grid in
order, the first axis slowest, each with ``spec.runs_per_cell`` draws), so a
cell's statistics are those of one block of each metric's column.
"""

from __future__ import annotations

import csv
import itertools
import warnings
from pathlib import Path

import numpy as np

from .._metrics import STATUSES

#: The metrics of the cell table, with what the table's header calls them and their unit.
CELL_METRICS = {"rms_pos_err_last10s": ("RMS position error, last 10 s", "m"),
                "final_abs_e_D": ("|e_D(t_end)|", "m"),
                "final_abs_e_L": ("|e_L(t_end)|", "m"),
                "final_abs_e_theta": ("|e_theta(t_end)|", "rad"),
                "peak_abs_v": ("peak |v|", "m/s"),
                "peak_abs_w": ("peak |w|", "rad/s")}
#: Percentiles of a cell's runs (one run per cell without draws: all three equal it).
CELL_PERCENTILES = (5, 50, 95)


def cell_points(spec) -> list[dict]:
    """Each cell's grid values by key, in run order (the first axis slowest)."""
    keys = [a.key for a in spec.axes]
    return [dict(zip(keys, values)) for values in itertools.product(*(a.values for a in spec.axes))]


def cells_of(spec, metric_column, status_masks: dict[str, np.ndarray]) -> list[dict]:
    """Per cell of ``spec``'s grid: its point, run count, count per status, and the
    percentiles of each metric over its runs that did not diverge (None where all
    did). ``metric_column(name)`` gives a metric over all runs; ``status_masks`` a
    boolean array per status."""
    points = cell_points(spec)
    m = spec.runs_per_cell
    counts = {s: status_masks[s].reshape(len(points), m).sum(axis=1) for s in STATUSES}
    kept = ~status_masks["diverged"].reshape(len(points), m)
    table = {}
    for name in CELL_METRICS:
        values = np.asarray(metric_column(name), dtype=float).reshape(len(points), m)
        values = np.where(kept & np.isfinite(values), values, np.nan)
        with warnings.catch_warnings():  # a cell where every run diverged: NaN, said as None
            warnings.simplefilter("ignore", RuntimeWarning)
            table[name] = np.nanpercentile(values, CELL_PERCENTILES, axis=1)
    cells = []
    for i, point in enumerate(points):
        percentiles = {}
        for name, rows in table.items():
            column = rows[:, i]
            percentiles[name] = (None if np.isnan(column[0]) else
                                 {f"p{q}": float(x) for q, x in zip(CELL_PERCENTILES, column)})
        cells.append({"point": point, "runs": m,
                      "statuses": {s: int(counts[s][i]) for s in STATUSES},
                      "percentiles": percentiles})
    return cells


def _columns(draws: bool) -> list[tuple[str, str]]:
    """(metric, percentile) of the table's metric columns: the median, and with draws
    per cell the 5th and 95th percentiles beside it."""
    shown = CELL_PERCENTILES if draws else (50,)
    return [(name, f"p{q}") for name in CELL_METRICS for q in shown]


def _number(value) -> str:
    return "" if value is None else repr(float(value))


def write_cell_table(cells: list[dict], spec, directory: Path, units: dict[str, str]) -> None:
    """cells.csv (every figure at full precision) and cells.md (a readable table, units
    in the header) in ``directory``: one row per cell."""
    keys = [a.key for a in spec.axes]
    draws = spec.runs_per_cell > 1
    columns = _columns(draws)
    rows = []
    for cell in cells:
        figures = [(cell["percentiles"][name] or {}).get(q) for name, q in columns]
        rows.append(([cell["point"][k] for k in keys], cell["statuses"], figures))
    names = [f"{name}_{q}" for name, q in columns]
    with open(directory / "cells.csv", "w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow([*keys, "runs", *STATUSES, *names])
        for point, statuses, figures in rows:
            writer.writerow([*(v if isinstance(v, str) else repr(v) for v in point),
                             spec.runs_per_cell, *(statuses[s] for s in STATUSES),
                             *(_number(x) for x in figures)])
    header = [_with_unit(k, units.get(k, "")) for k in keys] + ["runs", "diverged"]
    header += [_with_unit(CELL_METRICS[name][0] + (f" {q}" if draws else ""), CELL_METRICS[name][1])
               for name, q in columns]
    header = [h.replace("|", "\\|") for h in header]  # a bar inside a cell is escaped
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for point, statuses, figures in rows:
        cells_text = [v if isinstance(v, str) else f"{v:.4g}" for v in point]
        cells_text += [str(spec.runs_per_cell), str(statuses["diverged"])]
        cells_text += ["-" if x is None else f"{x:.4g}" for x in figures]
        lines.append("| " + " | ".join(cells_text) + " |")
    median = "p50: median over each cell's runs; " if draws else ""
    note = (f"\nOne row per grid cell ({median}the figures leave out runs that diverged;"
            " - where every run of the cell diverged).\n")
    (directory / "cells.md").write_text("\n".join(lines) + "\n" + note)


def _with_unit(text: str, unit: str) -> str:
    return f"{text} [{unit}]" if unit and unit != "-" else text


def key_units(scenario, keys) -> dict[str, str]:
    """The unit of each swept key from its declaration ("" where it has none: names,
    pure numbers, keys the scenario does not declare)."""
    from ..model import PATH_KIND
    from ..scenario import accepted_parameters
    from ..spec import split_element
    from ..spec._units import element_unit

    table = accepted_parameters(scenario[PATH_KIND])
    units = {}
    for key in keys:
        base, index = split_element(key)
        parameter = table.get(base)
        unit = element_unit(parameter.unit, index) if parameter else ""
        units[key] = "" if unit == "-" else unit
    return units
