"""A sweep's files, written as the runs come: runs.csv and runs.parquet (one row
per run: the run number, the grid and drawn values, the metrics.json figures and
the status), then summary.json and sweep.png, from the runs in memory or read back
from the parquet file one column at a time, so a sweep of any size is written
without its runs in memory.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .._metrics import METRIC_DEFINITIONS, STATUSES
from ._run_folder import plain
from ._sweep_cells import cells_of

#: Rows per parquet row group (64k rows of ~14 columns: a few MB buffered).
ROW_GROUP = 1 << 16
#: Runs drawn in sweep.png at most (every k-th run beyond that).
FIGURE_RUNS = 20_000
#: Percentiles of the summary.
PERCENTILES = (5, 50, 95)
SUMMARY_METRICS = ("final_abs_e_D", "final_abs_e_L", "final_abs_e_theta",
                   "rms_pos_err_last10s", "peak_abs_v", "peak_abs_w")


class RunsWriter:
    """runs.csv and runs.parquet in ``directory``, one row per run in run order.

    ``columns`` are the varied keys (grid axes first); ``numeric[i]`` says whether
    column i holds numbers (else names, e.g. a grid of laws).
    """

    def __init__(self, directory: Path, columns: list[str], numeric: list[bool]):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._pa = pa
        self.columns, self.numeric = columns, numeric
        self._csv_file = open(directory / "runs.csv", "w", newline="")
        self._csv = csv.writer(self._csv_file, lineterminator="\n")
        self._csv.writerow(["run", *columns, *METRIC_DEFINITIONS, "status"])
        fields = [pa.field("run", pa.int64())]
        fields += [pa.field(c, pa.float64() if num else pa.string())
                   for c, num in zip(columns, numeric)]
        fields += [pa.field(m, pa.float64()) for m in METRIC_DEFINITIONS]
        fields += [pa.field("status", pa.string())]
        self._schema = pa.schema(fields)
        self._parquet = pq.ParquetWriter(directory / "runs.parquet", self._schema)
        self._buffer: list[dict] = []
        self._buffered = 0

    def rows(self, first: int, values, metrics: dict, statuses) -> None:
        """Runs first, first + 1, ...: values (m, n_columns), metrics name -> (m,)."""
        m = len(statuses)
        for i in range(m):
            self._csv.writerow([first + i, *(_text(x, num) for x, num in
                                             zip(values[i], self.numeric)),
                                *(repr(float(metrics[k][i])) for k in METRIC_DEFINITIONS),
                                statuses[i]])
        block = {"run": np.arange(first, first + m, dtype=np.int64)}
        for j, (column, num) in enumerate(zip(self.columns, self.numeric)):
            block[column] = (np.array([float(v[j]) for v in values]) if num
                             else [str(v[j]) for v in values])
        block.update({k: np.asarray(metrics[k], dtype=float) for k in METRIC_DEFINITIONS})
        block["status"] = [str(s) for s in statuses]
        self._buffer.append(block)
        self._buffered += m
        if self._buffered >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if not self._buffer:
            return
        pa = self._pa
        arrays = []
        for field in self._schema:
            parts = [b[field.name] for b in self._buffer]
            if pa.types.is_string(field.type):
                arrays.append(pa.array([x for part in parts for x in part], pa.string()))
            else:
                arrays.append(pa.array(np.concatenate(parts), field.type))
        self._parquet.write_table(pa.Table.from_arrays(arrays, schema=self._schema))
        self._buffer, self._buffered = [], 0

    def close(self) -> None:
        """Flush and close both files (a second call does nothing)."""
        if self._csv_file.closed:
            return
        self._flush()
        self._parquet.close()
        self._csv_file.close()


def _text(value, numeric: bool) -> str:
    return repr(float(value)) if numeric else str(value)


def read_column(path: Path, name: str) -> np.ndarray:
    """One column of runs.parquet as a numpy array."""
    return read_arrow_column(path, name).to_numpy()


def summary_of(metric_column, masks: dict[str, np.ndarray]) -> dict:
    """Counts per status, and percentiles of the figures over the runs that did not
    diverge (all runs pooled); ``metric_column(name)`` gives one metric's values over
    the runs, and ``masks`` a boolean array per status (:func:`status_masks`)."""
    kept = ~masks["diverged"]
    counts = {s: int(np.sum(masks[s])) for s in STATUSES}
    table = {}
    for name in SUMMARY_METRICS:
        values = np.asarray(metric_column(name))[kept]
        values = values[np.isfinite(values)]
        table[name] = ({f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES}
                       if values.size else None)
    return {"runs": int(len(kept)), "statuses": counts, "diverged": counts["diverged"],
            "percentiles": table}


def status_masks(statuses) -> dict[str, np.ndarray]:
    """A boolean array per status, from an array of statuses or a pyarrow column
    (compared there: a million statuses never become Python strings)."""
    if isinstance(statuses, np.ndarray):
        return {s: statuses == s for s in STATUSES}
    import pyarrow.compute as pc

    return {s: pc.equal(statuses, s).to_numpy(zero_copy_only=False) for s in STATUSES}


def read_arrow_column(path: Path, name: str):
    """One column of runs.parquet as a pyarrow ChunkedArray."""
    import pyarrow.parquet as pq

    return pq.read_table(path, columns=[name]).column(name)


def figure_rows(n: int) -> np.ndarray:
    """The runs sweep.png draws: all of them up to FIGURE_RUNS, else every k-th."""
    return np.arange(0, n, max(1, -(-n // FIGURE_RUNS)))


def summary_document(result, staging: Path | None, spec, scenario) -> dict:
    """summary.json of a sweep: counts and percentiles over all runs
    (:func:`summary_of`) of ``result`` (a SweepResult), or of runs.parquet in
    ``staging`` when it keeps none; with a grid, the same per cell
    (:func:`._sweep_cells.cells_of`); what was varied, the seed and the seconds."""
    if result.metrics is not None:
        column, statuses = (lambda name: result.metrics[name]), result.statuses
    else:
        path = staging / "runs.parquet"
        column, statuses = (lambda name: read_column(path, name)), read_arrow_column(path, "status")
    masks = status_masks(statuses)  # once: a million statuses compared three times
    counts = summary_of(column, masks)
    cells = {"cells": cells_of(spec, column, masks)} if spec.axes else {}
    return {"scenario": scenario.name, "source": str(scenario.source),
            "given": {k: plain(v) for k, v in scenario.values.items()}, **counts, "seed": spec.seed,
            "varied": {v.key: list(v.bounds) for v in spec.variations},
            "grid": {a.key: list(a.values) for a in spec.axes},
            "units": result.units, "runs_per_cell": spec.runs_per_cell, **cells,
            "seconds": result.seconds}


def sweep_plot(result, files: Path | None):
    """The figure of a sweep (a SweepResult with its summary): a grid's cells
    (:func:`~wmrgen.plots.grid_figure`), else its runs (at most FIGURE_RUNS of them),
    from memory, or from runs.parquet in ``files`` when ``result`` keeps none."""
    from ..plots import grid_figure, sweep_figure

    summary = result.summary
    total = summary["runs"]
    draws = summary.get("runs_per_cell", 1)
    if summary.get("grid"):
        axes = [(key, tuple(values)) for key, values in summary["grid"].items()]
        per_cell = f", {draws} draws per cell" if draws > 1 else ""
        return grid_figure(summary["cells"], axes, f"Sweep of {summary['scenario']}: {total} "
                           f"runs{per_cell}, seed {summary['seed']}", result.units)
    keys = result.keys
    rows = figure_rows(total)
    if files is None:
        values = result.values[rows]
        metrics = {k: result.metrics[k][rows] for k in METRIC_DEFINITIONS}
    else:
        path = files / "runs.parquet"
        metrics = {k: read_column(path, k)[rows] for k in METRIC_DEFINITIONS}
        values = np.column_stack([read_column(path, k)[rows] for k in keys]) if keys \
            else np.empty((len(rows), 0))
    shown = f" ({len(rows)} shown)" if len(rows) < total else ""
    return sweep_figure(values, keys, metrics, f"Sweep of {summary['scenario']}: {total} "
                        f"runs{shown}, seed {summary['seed']}", result.units)


def load_sweep(directory: Path):
    """The sweep saved in ``directory`` (``out/<name>-sweep``) as a SweepResult: its
    runs from runs.parquet, its summary from summary.json. A folder that is not a
    complete sweep raises :class:`~wmrgen.errors.RunError` naming the file."""
    import pyarrow.parquet as pq

    from ..errors import RunError
    from ._run_folder import read_document
    from ._sweep import SweepResult

    directory = Path(directory)
    path = directory / "summary.json"
    if not directory.is_dir():
        raise RunError(f"{directory}: not a sweep folder (no such folder)")
    summary = read_document(path, required=True)  # RunError naming a missing or bad file
    try:
        table = pq.read_table(directory / "runs.parquet")
    except (OSError, ValueError) as exc:
        raise RunError(f"{directory / 'runs.parquet'}: cannot read: {exc}") from None
    if not {"grid", "varied", "scenario", "runs"} <= set(summary):
        raise RunError(f"{path}: not a sweep's summary (written by another version?)")
    keys = [*summary["grid"], *summary["varied"]]
    missing = [c for c in (*keys, *METRIC_DEFINITIONS, "status") if c not in table.column_names]
    if missing:
        raise RunError(f"{directory / 'runs.parquet'}: no column {missing[0]!r}")
    columns = [table.column(k).to_numpy(zero_copy_only=False) for k in keys]
    numeric = all(c.dtype.kind == "f" for c in columns)
    values = (np.column_stack(columns).astype(float if numeric else object) if keys
              else np.empty((table.num_rows, 0)))
    metrics = {k: table.column(k).to_numpy() for k in METRIC_DEFINITIONS}
    metrics["status"] = np.asarray(table.column("status").to_pylist(), dtype=str)
    return SweepResult(keys, values, metrics, float(summary.get("seconds", 0.0)), directory,
                       summary, dict(summary.get("units") or {}))
