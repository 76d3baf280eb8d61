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
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_writer, save_figure, write_json
from ..codegen import load_library
from ..codegen._batch import LANES, BatchSimulator, load_batch
from ..model import DT
from ..model._plant import INITIAL_POSE
from ..scenario import Scenario, ScenarioError
from ..spec import slices, split_element
from .._metrics import METRIC_DEFINITIONS, metric_arrays

#: Runs per call of the batch simulator: a multiple of the SIMD width whose
#: signals (CHUNK_RUNS x 4001 x 19 doubles = 39 MB) stay small per thread.
CHUNK_RUNS = 64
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


def sweep_inputs(scenario: Scenario, variations: list[Variation], values: np.ndarray):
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
                           v.key, f"must be {rule.text}")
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
            _first_failure(variations, values, bad, constraint.reported, message)
    return poses, P


def _columns_by_key(scenario: Scenario, P: np.ndarray) -> dict:
    """Each runtime parameter's values over the runs: a column, or a tuple of columns."""
    return {parameter.key: tuple(P[:, start:stop].T) if parameter.kind == "list" else P[:, start]
            for parameter, start, stop in slices(scenario.assembly.parameters)}


def _row(value, i):
    if isinstance(value, tuple):
        return tuple(_row(v, i) for v in value)
    return float(value[i]) if np.ndim(value) else value


def _first_failure(variations, values, bad: np.ndarray, key: str, message: str) -> None:
    if not bad.any():
        return
    i = int(np.argmax(bad))
    drawn = ", ".join(f"{v.key}={x:g}" for v, x in zip(variations, values[i]))
    raise ScenarioError(f"sweep run {i} ({drawn}): {key}: {message}; narrow the --vary range")


@dataclass
class SweepResult:
    directory: Path
    values: np.ndarray  # (n, n_varied) drawn values
    metrics: dict[str, np.ndarray]  # name -> (n,)
    diverged: np.ndarray  # (n,) bool
    seconds: float
    summary: dict = field(default_factory=dict)  # as written to summary.json


def chunk_metrics(signals: np.ndarray, names) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """(metrics, diverged) of a chunk of runs, signals (n_points, n_signals, n_runs);
    a run with any non-finite signal has NaN metrics and diverged = True."""
    finite = np.all(np.isfinite(signals), axis=(0, 1))
    with np.errstate(invalid="ignore", over="ignore"):
        m = metric_arrays({name: signals[:, j, :] for j, name in enumerate(names)})
    return {k: np.where(finite, v, np.nan) for k, v in m.items()}, ~finite


def map_chunks(simulator: BatchSimulator, X0: np.ndarray, p: np.ndarray, n_points: int, reduce,
               threads: int = 1, chunk: int = CHUNK_RUNS):
    """Yield ``((a, b), reduce(signals))`` for consecutive chunks of runs a:b, in order.

    ``signals`` has shape (n_points, n_signals, b - a). The chunks run on
    ``threads`` threads (ctypes releases the GIL); each call allocates its own
    buffers, and the C is pure, so nothing is shared between threads.
    """
    if chunk % LANES:
        raise ValueError(f"chunk must be a multiple of {LANES}, got {chunk}")
    bounds = [(a, min(a + chunk, len(X0))) for a in range(0, len(X0), chunk)]
    work = lambda ab: reduce(simulator.run(X0[ab[0]:ab[1]], p[ab[0]:ab[1]], n_points))
    with ThreadPoolExecutor(max(1, threads)) as pool:
        yield from zip(bounds, pool.map(work, bounds))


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


def run_sweep(scenario: Scenario, variations: list[Variation], n: int, seed: int = 0,
              threads: int = 1, out: Path = Path("out"), simulator: BatchSimulator | None = None,
              progress: bool = True, root: Path | None = None,
              compiler: str | None = None) -> SweepResult:
    """Run the sweep and write runs.csv, summary.json and sweep.png into out/<name>-sweep/."""
    if n < 1:
        raise ScenarioError("--n must be at least 1")
    if threads < 1:
        raise ScenarioError("--threads must be at least 1")
    values = draw(variations, n, seed)
    poses, P = sweep_inputs(scenario, variations, values)

    simulator = simulator or load_batch(scenario.structure, root, compiler)
    n_points = scenario.n_steps + 1
    initial = load_library(scenario, root=root, compiler=compiler).function("initial_state")
    X0 = np.array([initial(pose, p)[0].ravel() for pose, p in zip(poses, P)])
    names = scenario.assembly.signal_names

    directory = out / f"{scenario.name}-sweep"
    metrics = {k: np.empty(n) for k in METRIC_DEFINITIONS}
    diverged = np.zeros(n, dtype=bool)
    start = time.perf_counter()
    with atomic_writer(directory / "runs.csv") as handle:  # streamed, renamed when complete
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["run", *(v.key for v in variations), *METRIC_DEFINITIONS, "diverged"])
        for (a, b), (m, bad) in map_chunks(simulator, X0, P, n_points,
                                           lambda y: chunk_metrics(y, names), threads):
            for k in metrics:
                metrics[k][a:b] = m[k]
            diverged[a:b] = bad
            for i in range(a, b):
                writer.writerow([i, *(repr(float(x)) for x in values[i]),
                                 *(repr(float(metrics[k][i])) for k in METRIC_DEFINITIONS),
                                 int(diverged[i])])
            if progress:
                _progress(b, n, start)
    result = SweepResult(directory, values, metrics, diverged, time.perf_counter() - start)
    result.summary = summary(result, variations, scenario, seed)
    write_json(directory / "summary.json", result.summary)
    from ..plots import sweep_figure
    figure = sweep_figure(values, [v.key for v in variations], metrics,
                          f"Sweep of {scenario.name}: {n} runs, seed {seed}")
    save_figure(figure, directory / "sweep.png", dpi=110)
    return result


def summary(result: SweepResult, variations, scenario: Scenario, seed: int) -> dict:
    ok = ~result.diverged
    table = {}
    for name in SUMMARY_METRICS:
        values = result.metrics[name][ok]
        values = values[np.isfinite(values)]  # a run near divergence may overflow one figure
        table[name] = ({f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES}
                       if values.size else None)
    return {"scenario": scenario.name, "runs": int(len(ok)), "diverged": int(result.diverged.sum()),
            "seed": seed, "varied": {v.key: [v.low, v.high] for v in variations},
            "seconds": result.seconds, "percentiles": table}
