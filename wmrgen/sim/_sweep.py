"""Parameter sweeps: many runs of one scenario, drawn at random, on a grid, or both.

``wmrgen sweep SCENARIO --n N --vary KEY=LO:HI ... --grid KEY=LO:HI:N ...``
and :func:`sweep` take what to vary as typed, self-checking values
(:mod:`._sweep_spec`) and run the cells of the grid (:mod:`._sweep_plan`), each
with N seeded random draws of the ``--vary`` keys, every value checked before
the first run. The runs go chunk by chunk to the SIMD batch kernel of each
cell's structure, which reduces each run to its metrics in C; the chunks run on
the threads of this machine (:mod:`._sweep_run`; ctypes releases the GIL) or on
a Dask cluster (:mod:`._sweep_dask`), and come back in run order. With ``out``,
one row per run streams to runs.csv and runs.parquet (:mod:`._sweep_files`). The
same seed gives byte-identical files on any number of threads or workers.
"""

from __future__ import annotations

import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._arguments import whole_number
from .._io import replace_directory, save_figure, staging_directory, write_json
from .._locations import SWEEP_SUFFIX
from .._metrics import METRIC_DEFINITIONS
from ..codegen._batch import LANES, load_batch
from ..errors import ArgumentError
from ..model import DT, T_END
from ..scenario import Scenario
from ._run_folder import check_disk, check_memory
from ._sweep_cells import key_units, write_cell_table
from ._sweep_files import RunsWriter, summary_document, sweep_plot
from ._sweep_plan import CHECK_CHUNK, chunks, plan
from ._sweep_run import ordered, run_chunk
from ._sweep_spec import SweepSpec

#: 8-byte values of memory a run's status takes when the sweep's results are returned.
STATUS_VALUES = 8

#: Runs per task of a sweep: a multiple of the SIMD width (no padded lanes), small
#: enough that the progress moves and both threads have work from 128 runs on
#: (make bench measures 8, 64 and 512: the kernel keeps no signals, so it is not
#: the cache that decides).
CHUNK_RUNS = 8 * LANES
#: Runs per task on Dask: each task costs the scheduler and the client about a
#: millisecond, so a task there does about 0.3 s of work (1024 runs of 40 s).
DASK_CHUNK_RUNS = 16 * CHUNK_RUNS


@dataclass
class SweepResult:
    """A sweep's runs: ``values`` (n, len(keys)) grid and drawn values in ``keys``
    order (grid axes first; an object array when an axis holds names);
    ``metrics`` the metrics.json figures, each (n,), and ``"status"``; the files'
    folder (None when nothing was written). Without ``keep``, values and metrics
    are None and the files hold the runs."""

    keys: list[str]
    values: np.ndarray | None
    metrics: dict[str, np.ndarray] | None
    seconds: float
    directory: Path | None = None
    summary: dict = field(default_factory=dict)  # as written to summary.json
    #: The unit of each swept key ("" where it has none), for the figure's axes.
    units: dict = field(default_factory=dict)

    @property
    def statuses(self) -> np.ndarray:
        """(n,) "ok", "not converged" or "diverged"."""
        return self.metrics["status"]

    @property
    def diverged(self) -> np.ndarray:
        return self.statuses == "diverged"

    def plot(self):
        """sweep.png's figure (a grid's cells, or the runs' histograms and scatters), from
        the runs in memory or, without them, from the files; a notebook shows it."""
        return sweep_plot(self, None if self.metrics is not None else self.directory)

    def to_pandas(self):
        """One row per run, as runs.csv (the swept keys, the metrics, the status), as a
        pandas DataFrame; needs the extra ``wmrgen[pandas]``."""
        from ._tables import pandas

        pd = pandas()
        if self.metrics is None:
            import pyarrow.parquet as pq

            return pq.read_table(self.directory / "runs.parquet").to_pandas()
        columns = {"run": np.arange(len(self.statuses))}
        columns.update({k: self.values[:, i] for i, k in enumerate(self.keys)})
        columns.update({k: self.metrics[k] for k in METRIC_DEFINITIONS})
        columns["status"] = self.statuses
        return pd.DataFrame(columns)


def _progress(done: int, total: int, start: float, stream=None) -> None:
    stream = stream or sys.stderr  # looked up now: the caller may have redirected it
    elapsed = time.perf_counter() - start
    left = elapsed / done * (total - done) if done else 0.0
    width = 30
    filled = int(width * done / total)
    stream.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs "
                 f"{elapsed:5.1f} s elapsed, ~{left:4.1f} s left")
    if done == total:
        stream.write("\n")
    stream.flush()


def sweep_arguments(vary=None, grid=None, n: int | None = None, seed: int = 0,
                    threads: int = 1, chunk_runs: int | None = None) -> SweepSpec:
    """The spec of a :func:`sweep` of these arguments, each checked as far as it can be
    without the scenario (ArgumentError): what :func:`sweep` checks first, and what a
    caller checks before it says what it is about to run."""
    spec = SweepSpec.of(vary, grid, n, seed)
    whole_number(threads, "threads")
    if chunk_runs is not None:
        whole_number(chunk_runs, "chunk_runs")
    return spec


def sweep(scenario, vary=None, n: int | None = None, seed: int = 0, threads: int = 1,
          out: Path | None = None, *, grid=None, client=None, keep: bool = True,
          progress: bool = False, root: Path | None = None, compiler: str | None = None,
          chunk_runs: int | None = None) -> SweepResult:
    """Runs of ``scenario`` (a Scenario or a TOML path) over the cells of ``grid`` (a
    dict ``{key: [values]}`` or GridAxes: any scenario key, ``time.dt`` and structural
    ones included), each cell with ``n`` draws of the keys of ``vary`` (a dict ``{key:
    (low, high)}`` or Variations, of runtime numbers, drawn uniformly from one seeded
    generator)::

        result = wmrgen.sweep("scenarios/circle_proposed.toml",
                              vary={"gains.kD": (2.0, 4.0)}, n=1000, seed=1)
        result.values[:, 0], result.metrics["rms_pos_err_last10s"], result.statuses
        wmrgen.sweep(scenario, grid={"time.dt": [0.01, 0.02], "controller.law": ["bc", "point"]})

    A wrong argument (a range that is not finite low <= high, nothing to vary, a
    count below 1) raises ArgumentError; every value is checked against the scenario
    (ScenarioError) before the first run. Each run is reduced to its metrics
    inside the C kernel (no signal is kept). The chunks of ``chunk_runs`` runs
    (default :data:`CHUNK_RUNS`, on Dask :data:`DASK_CHUNK_RUNS`) go to
    ``threads`` threads, or to the workers of the Dask ``client`` when one is given.
    Files (runs.csv, runs.parquet, summary.json, sweep.png in ``out/<name>-sweep``)
    are written only when ``out`` is given, whole beside their folder and swapped in
    at the end: a killed sweep leaves the previous one.
    ``keep=False`` keeps no runs in memory (the files hold them). The same seed
    gives the same values, metrics and files whatever the threads or workers.
    """
    from ..scenario import load_scenario

    spec = sweep_arguments(vary, grid, n, seed, threads, chunk_runs)
    if out is None and not keep:
        reason = "keep=False without out would keep the runs nowhere"
        raise ArgumentError(f"sweep: {reason}", reason)
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    cells = plan(scenario, spec)
    total = sum(cell.n for cell in cells)
    keys, numeric = spec.keys, spec.numeric
    per_run = 1 + len(keys) + len(METRIC_DEFINITIONS) + 1  # index, values, figures, status
    directory = None if out is None else Path(out) / f"{scenario.name}{SWEEP_SUFFIX}"
    # from the counts alone, before a value is drawn (drawing 1e12 runs to check them
    # took hours)
    if directory is not None:  # runs.csv and runs.parquet: each run's values and figures
        check_disk(directory, 2 * total * per_run, "sweep", "run fewer runs, or give another --out")
    if keep:
        # + the statuses as text at the end (numpy's <U13: 52 bytes a run)
        check_memory(total * (per_run + STATUS_VALUES), "sweep",
                     "run fewer runs, or keep=False with an out folder")
    for _ in chunks(cells, spec, CHECK_CHUNK):
        pass  # a value outside its declaration stops here, before any run
    workers = _worker_count(client) if client is not None else threads
    if chunk_runs is None:
        chunk_runs = CHUNK_RUNS if client is None else DASK_CHUNK_RUNS
    size = min(chunk_runs, LANES * -(-total // (LANES * workers)))  # every worker gets work

    def tasks():
        for chunk in chunks(cells, spec, size, check_paths=False):  # checked above
            cell = chunk.cell.scenario
            column = [e.name for e in cell.assembly.entries].index(DT.key)
            yield ((chunk.first, chunk.cell, chunk.values),
                   cell.structure, chunk.poses, chunk.P, column, cell[T_END], root, compiler)

    if client is not None:
        from ._sweep_dask import dask_ordered
        results = dask_ordered(client, run_chunk, tasks())
    else:  # each structure's build before the runs, so that the estimate is of runs
        for structure in dict.fromkeys(cell.scenario.structure for cell in cells):
            if not structure.assemble().plant.external:
                load_batch(structure, root, compiler)
        results = ordered(run_chunk, tasks(), threads)
    values = np.empty((total, len(keys)), dtype=float if all(numeric) else object) if keep \
        else None
    kept = {k: np.empty(total) for k in METRIC_DEFINITIONS} if keep else None
    statuses = np.empty(total, dtype=object) if keep else None
    staging = None if directory is None else staging_directory(directory)
    writer = None
    try:
        writer = RunsWriter(staging, keys, numeric) if staging else None
        start = time.perf_counter()
        for (first, cell, drawn), (m, status) in results:
            rows = _row_values(cell, drawn, all(numeric))
            b = first + len(status)
            if keep:
                values[first:b] = rows
                for k in kept:
                    kept[k][first:b] = m[k]
                statuses[first:b] = status
            if writer:
                writer.rows(first, rows, m, status)
            if progress:
                _progress(b, total, start)
        if writer:
            writer.close()  # before the files are read back and the folder swapped in
        seconds = time.perf_counter() - start
        if keep:
            kept["status"] = statuses.astype(str)
        result = SweepResult(keys, values, kept, seconds, directory,
                             units=key_units(scenario, keys))
        result.summary = summary_document(result, staging, spec, scenario)
        if staging:
            write_json(staging / "summary.json", result.summary)
            if spec.axes:
                write_cell_table(result.summary["cells"], spec, staging, result.units)
            save_figure(sweep_plot(result, None if keep else staging), staging / "sweep.png",
                        dpi=110)
            replace_directory(staging, directory)
    finally:
        try:
            if writer:
                writer.close()  # may fail itself (a full disk): the staging goes anyway
        finally:
            if staging:
                shutil.rmtree(staging, ignore_errors=True)
    return result


def _worker_count(client) -> int:
    return max(1, len(client.scheduler_info().get("workers", {})))


def _row_values(cell, drawn: np.ndarray, numeric: bool) -> np.ndarray:
    """Each run's grid values then drawn values, (m, n_keys)."""
    point = [v for _, v in cell.point]
    rows = np.empty((len(drawn), len(point) + drawn.shape[1]), dtype=float if numeric else object)
    if point:
        rows[:, :len(point)] = point
    rows[:, len(point):] = drawn
    return rows
