"""A sweep's chunks of runs: each reduced to its metrics inside the batch kernel of its
structure, the chunks computed on the threads of this machine and yielded in run
order (on Dask: :mod:`._sweep_dask`, which runs the same :func:`run_chunk`)."""

from __future__ import annotations

from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .._metrics import METRIC_DEFINITIONS, Tracker, figures
from .._metrics import statuses as judged_statuses
from ..codegen._batch import BatchSimulator, load_batch
from ..model._time import n_steps as grid_steps


def kernel_metrics(simulator: BatchSimulator, poses: np.ndarray, P: np.ndarray,
                   n_points: int, dt: float, t_end: float):
    """(metrics, statuses) of whole runs from their initial poses, reduced inside the
    batch kernel: the Tracker's figures and rule, without a signal in memory."""
    tracker = Tracker(t_end)
    windows = tracker.windows(dt, n_points)
    reductions = simulator.reductions(poses, P, n_points, windows)
    state = tracker.state_from(reductions, n_points, windows)
    lost = reductions["diverged"] > 0
    return figures(state, lost), judged_statuses(state, lost)


def run_chunk(structure, poses: np.ndarray, P: np.ndarray, dt_column: int, t_end: float,
              root: Path | None = None, compiler: str | None = None):
    """(metrics, statuses) of a chunk of runs of ``structure``, its batch library built
    (or reused) where this runs: a thread here or a Dask worker. Runs whose time
    grids differ (a varied ``time.dt``) go to the kernel in groups of one grid."""
    if structure.assemble().plant.external:
        return plant_metrics(structure, poses, P, t_end, root, compiler)
    simulator = load_batch(structure, root, compiler)
    dts = P[:, dt_column]
    lengths = np.array([grid_steps(t_end, dt) + 1 for dt in dts])
    metrics = {k: np.empty(len(P)) for k in METRIC_DEFINITIONS}
    statuses = np.empty(len(P), dtype=object)
    for n_points, dt in sorted(set(zip(lengths.tolist(), dts.tolist()))):
        rows = (lengths == n_points) & (dts == dt)
        m, status = kernel_metrics(simulator, poses[rows], P[rows], n_points, dt, t_end)
        for k in metrics:
            metrics[k][rows] = m[k]
        statuses[rows] = status
    return metrics, statuses


def plant_metrics(structure, poses: np.ndarray, P: np.ndarray, t_end: float,
                  root: Path | None = None, compiler: str | None = None):
    """(metrics, statuses) of runs on a plant simulated outside the graphs (MuJoCo), one
    run at a time with its own model and data, judged by the Tracker like a run of
    ``wmrgen.simulate``."""
    from ..codegen import load_library
    from ._mujoco import MujocoRun
    from ._simulate import judged
    library = load_library(structure, root=root, compiler=compiler)
    names = structure.assemble().signal_names
    metrics = {k: np.empty(len(P)) for k in METRIC_DEFINITIONS}
    statuses = np.empty(len(P), dtype=object)
    for i, (pose, p) in enumerate(zip(poses, P)):
        run = MujocoRun(structure, library, p, pose)
        dt = run.dt
        signals, reported = run.run(grid_steps(t_end, dt) + 1, len(names))
        tracker = Tracker(t_end)
        tracker.update({name: signals[:, j] for j, name in enumerate(names)}, signals)
        figures_of_run, statuses[i], _ = judged(tracker, reported)
        for k in metrics:
            value = figures_of_run[k]
            metrics[k][i] = np.nan if value is None else value
    return metrics, statuses


def ordered(function, items, threads: int = 1):
    """Yield ``(bounds, function(*args))`` for the items ``(bounds, *args)`` in order,
    computed on ``threads`` threads (ctypes releases the GIL), at most two per thread
    ahead of the one being yielded, so the inputs are built as the runs go."""
    threads = max(1, threads)
    pending = deque()
    items = iter(items)
    with ThreadPoolExecutor(threads) as pool:
        while True:
            while len(pending) < 2 * threads:
                item = next(items, None)
                if item is None:
                    break
                bounds, *args = item
                pending.append((bounds, pool.submit(function, *args)))
            if not pending:
                return
            bounds, future = pending.popleft()
            yield bounds, future.result()
