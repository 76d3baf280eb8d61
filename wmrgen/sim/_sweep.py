"""Parameter sweeps: many runs of one scenario with seeded random variations.

``wmrgen sweep SCENARIO --n N --vary KEY=LO:HI ...`` draws each varied key
uniformly in [LO, HI] (a runtime number of the scenario's structure, e.g.
``gains.kD`` or ``observer.C[1]``, or an element of ``robot.initial_pose``),
checks every drawn value against its declaration before the first run, runs
the batch on the SIMD simulator of the structure across threads, and streams
one row of metrics per run to ``out/<name>-sweep/runs.csv``. The same seed
gives the same CSV, whatever the number of threads.
"""

from __future__ import annotations

import csv
import math
import shutil
import sys
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import replace_directory, save_figure, staging_directory, write_json
from .._metrics import METRIC_DEFINITIONS, STATUSES, Tracker, figures
from .._metrics import statuses as judged_statuses
from ..codegen._batch import LANES, BatchSimulator, load_batch
from ..model import DT, T_END
from ..model._plant import INITIAL_POSE
from ..scenario import Scenario, ScenarioError
from ..spec import slices, split_element
from ._reference_check import check_reference, first_bad_reference

#: Runs per task of a sweep: a multiple of the SIMD width (no padded lanes), small
#: enough that the progress moves and both threads have work from 128 runs on
#: (make bench measures 8, 64 and 512: the kernel keeps no signals, so it is not
#: the cache that decides).
CHUNK_RUNS = 8 * LANES
#: Runs per chunk of the check of every drawn value before the first run (the same
#: draws as the runs', whatever the chunk: one seeded generator, read in order).
CHECK_CHUNK = 1 << 16
#: Percentiles of the summary.
PERCENTILES = (5, 50, 95)
SUMMARY_METRICS = ("final_abs_e_D", "final_abs_e_L", "final_abs_e_theta",
                   "rms_pos_err_last10s", "peak_abs_v", "peak_abs_w")


@dataclass(frozen=True)
class Variation:
    """One varied key and its uniform range."""

    key: str
    low: float
    high: float


def parse_variation(text: str) -> Variation:
    """``KEY=LO:HI`` -> Variation; raises ValueError naming the argument."""
    key, eq, bounds = text.partition("=")
    low, colon, high = bounds.partition(":")
    if not (eq and colon and key):
        raise ValueError(f"--vary {text!r}: expected KEY=LO:HI, e.g. gains.kD=2:4")
    try:
        lo, hi = float(low), float(high)
    except ValueError:
        raise ValueError(f"--vary {text!r}: LO and HI must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"--vary {text!r}: need finite LO <= HI")
    return Variation(key, lo, hi)


def varied_columns(scenario: Scenario, variations: list[Variation]) -> list[tuple[str, int]]:
    """Where each varied key goes: (``"p"``, entry index) or (``"pose"``, element index)."""
    names = [e.name for e in scenario.assembly.entries]
    places = []
    for v in variations:
        if v.key == DT.key:
            raise ScenarioError(f"--vary {v.key}: the runs of a sweep share one time grid")
        if v.key in names:
            places.append(("p", names.index(v.key)))
            continue
        base, index = split_element(v.key)
        if base == INITIAL_POSE.key and index is not None and index < len(INITIAL_POSE.default):
            places.append(("pose", index))
            continue
        raise ScenarioError(f"--vary {v.key}: not a number of this scenario's graph (its runtime "
                            f"keys: {', '.join(names)}; and robot.initial_pose[0..2])")
    return places


def draw(variations: list[Variation], n: int, seed: int) -> np.ndarray:
    """(n, len(variations)) uniform draws from a seeded generator."""
    rng = np.random.default_rng(seed)
    lows = np.array([v.low for v in variations])
    highs = np.array([v.high for v in variations])
    return rng.uniform(lows, highs, size=(n, len(variations)))


def sweep_inputs(scenario: Scenario, variations: list[Variation], values: np.ndarray,
                 first: int = 0):
    """(poses (n, 3), P (n, n_p)) of every run, each drawn value checked by its
    declaration's rule and the structure's constraints (all runs at once)."""
    places = varied_columns(scenario, variations)
    n = len(values)
    P = np.tile(scenario.parameter_vector(), (n, 1))
    poses = np.tile(np.array(scenario.initial_pose, dtype=float), (n, 1))
    entries = scenario.assembly.entries
    for (target, index), column in zip(places, values.T):
        if target == "p":
            P[:, index] = column
        else:
            poses[:, index] = column
    for (target, index), v in zip(places, variations):
        if target == "p":
            rule = entries[index].parameter.rule
            _first_failure(variations, values, ~np.asarray(rule.test(P[:, index]), dtype=bool),
                           v.key, f"must be {rule.text}", first)
    path_keys = {q.key for q in scenario.assembly.path.parameters}
    if any(entries[index].parameter.key in path_keys
           for (target, index) in places if target == "p"):
        bad = first_bad_reference(scenario, P)
        if bad is not None:
            _first_failure(variations, values, np.arange(n) == bad[0], "path", bad[1], first)
    by_key = _columns_by_key(scenario, P)
    value_of = lambda key: by_key.get(key, scenario[key])
    for constraint in scenario.assembly.constraints:
        if not any(key in by_key for key in constraint.keys):
            continue
        args = [value_of(k) for k in constraint.keys]
        bad = ~np.broadcast_to(np.asarray(constraint.test(*args), dtype=bool), (n,))
        if bad.any():
            i = int(np.argmax(bad))
            message = constraint.message(*(_row(a, i) for a in args))
            _first_failure(variations, values, bad, constraint.reported, message, first)
    return poses, P


def _columns_by_key(scenario: Scenario, P: np.ndarray) -> dict:
    """Each runtime parameter's values over the runs: a column, or a tuple of columns."""
    return {parameter.key: tuple(P[:, start:stop].T) if parameter.kind == "list" else P[:, start]
            for parameter, start, stop in slices(scenario.assembly.parameters)}


def _row(value, i):
    if isinstance(value, tuple):
        return tuple(_row(v, i) for v in value)
    return float(value[i]) if np.ndim(value) else value


def _first_failure(variations, values, bad: np.ndarray, key: str, message: str,
                   first: int = 0) -> None:
    if not bad.any():
        return
    i = int(np.argmax(bad))
    drawn = ", ".join(f"{v.key}={x:g}" for v, x in zip(variations, values[i]))
    raise ScenarioError(f"sweep run {first + i} ({drawn}): {key}: {message}; narrow the --vary "
                        "range")


@dataclass
class SweepResult:
    """A sweep's runs: ``values`` (n, n_varied) drawn values in ``keys`` order;
    ``metrics`` the metrics.json figures, each (n,), and ``"status"``; the files'
    folder (None when nothing was written)."""

    keys: list[str]
    values: np.ndarray
    metrics: dict[str, np.ndarray]
    seconds: float
    directory: Path | None = None
    summary: dict = field(default_factory=dict)  # as written to summary.json

    @property
    def statuses(self) -> np.ndarray:
        """(n,) "ok", "not converged" or "diverged"."""
        return self.metrics["status"]

    @property
    def diverged(self) -> np.ndarray:
        return self.statuses == "diverged"


def chunk_metrics(signals: np.ndarray, names, t_end: float):
    """(metrics, statuses) of a chunk of runs, signals (n_points, n_signals, n_runs);
    a diverged run has NaN metrics. (The sweep reduces inside its C kernel instead;
    this is the same judgement on recorded signals.)"""
    tracker = Tracker(t_end)
    tracker.update({name: signals[:, j, :] for j, name in enumerate(names)}, signals)
    return tracker.metric_arrays(), tracker.statuses()


def input_chunks(scenario: Scenario, variations: list[Variation], n: int, seed: int,
                 chunk: int = CHUNK_RUNS):
    """Yield ((a, b), values, poses, P) for consecutive chunks of runs a:b, drawn from one
    seeded generator (the same values whatever the chunk size) and checked."""
    rng = np.random.default_rng(seed)
    lows = np.array([v.low for v in variations])
    highs = np.array([v.high for v in variations])
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        values = rng.uniform(lows, highs, size=(b - a, len(variations)))
        poses, P = sweep_inputs(scenario, variations, values, first=a)
        yield (a, b), values, poses, P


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


def map_chunks(simulator: BatchSimulator, chunks, n_points: int, reduce, threads: int = 1):
    """Yield ``((a, b), reduce(signals))`` for the chunks ``((a, b), X0, P)``, in order.

    ``signals`` has shape (n_points, n_signals, b - a). Each call allocates its
    own buffers, and the C is pure: nothing is shared between threads.
    """
    return ordered(lambda X0, P: reduce(simulator.run(X0, P, n_points)), chunks, threads)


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


def variations_of(vary) -> list[Variation]:
    """``vary`` as Variations: a dict ``{key: (low, high)}``, or Variations already."""
    if isinstance(vary, dict):
        out = []
        for key, bounds in vary.items():
            try:
                low, high = (float(b) for b in bounds)
            except (TypeError, ValueError):
                raise ScenarioError(f"sweep: vary[{key!r}] must be (low, high), got "
                                    f"{bounds!r}") from None
            out.append(parse_variation(f"{key}={low!r}:{high!r}"))
        return out
    return list(vary)


def sweep(scenario, vary, n: int, seed: int = 0, threads: int = 1, out: Path | None = None, *,
          progress: bool = False, simulator: BatchSimulator | None = None,
          root: Path | None = None, compiler: str | None = None,
          chunk_runs: int = CHUNK_RUNS) -> SweepResult:
    """``n`` runs of ``scenario`` (a Scenario or a TOML path), each key of ``vary``
    drawn uniformly in its range from one seeded generator, on the SIMD batch
    simulator of the structure over ``threads`` threads::

        result = wmrgen.sweep("scenarios/circle_proposed.toml",
                              vary={"gains.kD": (2.0, 4.0)}, n=1000, seed=1)
        result.values[:, 0], result.metrics["rms_pos_err_last10s"], result.statuses

    Every drawn value is checked before the first run. Each run is reduced to its
    metrics inside the C kernel (no signal is kept), so memory does not grow with
    n beyond the result's arrays. Files (runs.csv, summary.json, sweep.png in
    ``out/<name>-sweep``) are written only when ``out`` is given, whole beside
    their folder and swapped in at the end: a killed sweep leaves the previous one.
    The same seed gives the same values and metrics whatever ``threads`` (and
    ``chunk_runs``, the runs per task: a multiple of the SIMD width).
    """
    from ..scenario import load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    variations = variations_of(vary)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ScenarioError(f"sweep: n must be a whole number >= 1, got {n!r}")
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ScenarioError(f"sweep: threads must be a whole number >= 1, got {threads!r}")
    varied_columns(scenario, variations)
    check_reference(scenario)
    for _ in input_chunks(scenario, variations, n, seed, CHECK_CHUNK):
        pass  # a value outside its declaration stops here, before any run

    simulator = simulator or load_batch(scenario.structure, root, compiler)
    n_points, t_end, dt = scenario.n_steps + 1, scenario[T_END], scenario[DT]
    values = np.empty((n, len(variations)))
    metrics = {k: np.empty(n) for k in METRIC_DEFINITIONS}
    statuses = np.empty(n, dtype=object)
    # a small sweep is cut finer, so that every thread has a share of it
    chunk_runs = min(chunk_runs, LANES * -(-n // (LANES * threads)))
    chunks = ((((a, b), drawn), poses, P) for (a, b), drawn, poses, P
              in input_chunks(scenario, variations, n, seed, chunk_runs))
    work = lambda poses, P: kernel_metrics(simulator, poses, P, n_points, dt, t_end)
    keys = [v.key for v in variations]
    directory = None if out is None else Path(out) / f"{scenario.name}-sweep"
    staging = None if directory is None else staging_directory(directory)
    writer = None
    try:
        writer = _CsvRows(staging / "runs.csv", keys) if staging else None
        start = time.perf_counter()
        for ((a, b), drawn), (m, status) in ordered(work, chunks, threads):
            values[a:b] = drawn
            for k in metrics:
                metrics[k][a:b] = m[k]
            statuses[a:b] = status
            if writer:
                writer.rows(a, values[a:b], {k: metrics[k][a:b] for k in metrics}, status)
            if progress:
                _progress(b, n, start)
        if writer:
            writer.close()  # before the folder is swapped in
        metrics["status"] = statuses.astype(str)
        result = SweepResult(keys, values, metrics, time.perf_counter() - start, directory)
        result.summary = summary(result, variations, scenario, seed)
        if staging:
            write_json(staging / "summary.json", result.summary)
            from ..plots import sweep_figure
            figure = sweep_figure(values, keys, metrics,
                                  f"Sweep of {scenario.name}: {n} runs, seed {seed}")
            save_figure(figure, staging / "sweep.png", dpi=110)
            replace_directory(staging, directory)
    finally:
        if writer:
            writer.close()
        if staging:
            shutil.rmtree(staging, ignore_errors=True)
    return result


class _CsvRows:
    """runs.csv: a header, then one row per run as the chunks come."""

    def __init__(self, path: Path, keys):
        self._handle = open(path, "w", newline="")
        self._writer = csv.writer(self._handle, lineterminator="\n")
        self._writer.writerow(["run", *keys, *METRIC_DEFINITIONS, "status"])

    def rows(self, first: int, values, metrics, statuses) -> None:
        for i in range(len(values)):
            self._writer.writerow([first + i, *(repr(float(x)) for x in values[i]),
                                   *(repr(float(metrics[k][i])) for k in METRIC_DEFINITIONS),
                                   statuses[i]])

    def close(self) -> None:
        self._handle.close()  # a second close does nothing


def summary(result: SweepResult, variations, scenario: Scenario, seed: int) -> dict:
    """Counts per status, and percentiles of the figures over the runs that did not diverge."""
    kept = ~result.diverged
    table = {}
    for name in SUMMARY_METRICS:
        values = result.metrics[name][kept]
        values = values[np.isfinite(values)]
        table[name] = ({f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES}
                       if values.size else None)
    counts = {status: int(np.sum(result.statuses == status)) for status in STATUSES}
    return {"scenario": scenario.name, "runs": int(len(kept)), "statuses": counts,
            "diverged": counts["diverged"], "seed": seed,
            "varied": {v.key: [v.low, v.high] for v in variations},
            "seconds": result.seconds, "percentiles": table}
