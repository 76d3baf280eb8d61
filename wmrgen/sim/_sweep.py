"""Parameter sweeps: many runs of one scenario with seeded random variations.

``wmrgen sweep SCENARIO --n N --vary KEY=LO:HI ...`` draws each varied key
uniformly in [LO, HI] (any numeric scenario key, e.g. ``gains.kD`` or
``robot.initial_pose[0]``), runs the batch on the SIMD simulator of
:mod:`wmrgen.batch` across threads, and streams one row of metrics per run to
``out/<name>-sweep/runs.csv``. The same seed gives the same CSV, whatever the
number of threads.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path

import numpy as np

from .batch import BatchSimulator, load_batch, map_chunks
from .metrics import METRIC_DEFINITIONS, metric_arrays
from .parameters import SIGNAL_NAMES, Scenario
from .runtime import load_library
from .scenario import ScenarioError, check_runnable

#: Runs per call of the batch simulator: a multiple of the SIMD width whose
#: signals (CHUNK_RUNS x 4001 x 19 doubles = 39 MB) stay small per thread.
CHUNK_RUNS = 64
#: Percentiles of the summary.
PERCENTILES = (5, 50, 95)
SUMMARY_METRICS = ("final_abs_e_D", "final_abs_e_L", "final_abs_e_theta",
                   "rms_pos_err_last10s", "peak_abs_v", "peak_abs_w")
_KEY = re.compile(r"^(\w+)\.(\w+)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Variation:
    """One varied key and its uniform range."""

    key: str
    low: float
    high: float


def parse_variation(text: str) -> Variation:
    """``KEY=LO:HI`` -> Variation; raises ScenarioError naming the argument."""
    key, eq, bounds = text.partition("=")
    low, colon, high = bounds.partition(":")
    if not (eq and colon and key):
        raise ScenarioError(f"--vary {text!r}: expected KEY=LO:HI, e.g. gains.kD=2:4")
    try:
        lo, hi = float(low), float(high)
    except ValueError:
        raise ScenarioError(f"--vary {text!r}: LO and HI must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ScenarioError(f"--vary {text!r}: need finite LO <= HI")
    return Variation(key, lo, hi)


def set_value(scenario: Scenario, key: str, value: float) -> Scenario:
    """A copy of ``scenario`` with numeric ``key`` (``section.field[index]``) set."""
    match = _KEY.match(key)
    if not match:
        raise ScenarioError(f"--vary {key}: not of the form section.field or section.field[i]")
    section_name, field_name, index = match.group(1), match.group(2), match.group(3)
    if section_name == "time":
        raise ScenarioError(f"--vary {key}: the time grid cannot vary within a sweep")
    section = getattr(scenario, section_name, None)
    if not is_dataclass(section) or field_name not in {f.name for f in fields(section)}:
        raise ScenarioError(f"--vary {key}: no such scenario key")
    current = getattr(section, field_name)
    if index is not None:
        if not isinstance(current, tuple) or int(index) >= len(current):
            raise ScenarioError(f"--vary {key}: {section_name}.{field_name} has no element {index}")
        items = list(current)
        items[int(index)] = float(value)
        new = tuple(items)
    elif isinstance(current, float):
        new = float(value)
    else:
        raise ScenarioError(f"--vary {key}: not a number (it is {current!r}); "
                            "vary one element of a list as key[i]")
    return replace(scenario, **{section_name: replace(section, **{field_name: new})})


def draw(variations: list[Variation], n: int, seed: int) -> np.ndarray:
    """(n, len(variations)) uniform draws from a seeded generator."""
    rng = np.random.default_rng(seed)
    lows = np.array([v.low for v in variations])
    highs = np.array([v.high for v in variations])
    return rng.uniform(lows, highs, size=(n, len(variations)))


@dataclass
class SweepResult:
    directory: Path
    values: np.ndarray  # (n, n_varied) drawn values
    metrics: dict[str, np.ndarray]  # name -> (n,)
    diverged: np.ndarray  # (n,) bool
    seconds: float
    summary: dict | None = None  # as written to summary.json


def chunk_metrics(signals: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """(metrics, diverged) of a chunk of runs, signals (n_points, 19, n_runs);
    a run with any non-finite signal has NaN metrics and diverged = True."""
    finite = np.all(np.isfinite(signals), axis=(0, 1))
    with np.errstate(invalid="ignore", over="ignore"):
        m = metric_arrays({name: signals[:, j, :] for j, name in enumerate(SIGNAL_NAMES)})
    return {k: np.where(finite, v, np.nan) for k, v in m.items()}, ~finite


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
              progress: bool = True) -> SweepResult:
    """Run the sweep and write runs.csv, summary.json and sweep.png into out/<name>-sweep/."""
    if n < 1:
        raise ScenarioError("--n must be at least 1")
    if threads < 1:
        raise ScenarioError("--threads must be at least 1")
    values = draw(variations, n, seed)
    runs = []
    for i, row in enumerate(values):
        varied = scenario
        for variation, value in zip(variations, row):
            varied = set_value(varied, variation.key, value)
        try:
            check_runnable(varied, f"sweep run {i} ({', '.join(f'{v.key}={x:g}' for v, x in zip(variations, row))})")
        except ScenarioError as exc:
            raise ScenarioError(f"{exc}; narrow the --vary range") from None
        runs.append(varied)

    simulator = simulator or load_batch()
    mode = scenario.time.control
    n_points = scenario.time.n_steps + 1
    initial = load_library().function(f"initial_state_{mode}")
    P = np.array([r.parameter_vector() for r in runs])
    X0 = np.array([initial(np.array(r.robot.initial_pose), p)[0].ravel() for r, p in zip(runs, P)])

    directory = out / f"{scenario.name}-sweep"
    directory.mkdir(parents=True, exist_ok=True)
    metrics = {k: np.empty(n) for k in METRIC_DEFINITIONS}
    diverged = np.zeros(n, dtype=bool)
    partial = directory / "runs.csv.partial"
    start = time.perf_counter()
    with open(partial, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["run", *(v.key for v in variations), *METRIC_DEFINITIONS, "diverged"])
        for (a, b), (m, bad) in map_chunks(simulator, mode, X0, P, n_points, chunk_metrics,
                                           threads, CHUNK_RUNS):
            for k in metrics:
                metrics[k][a:b] = m[k]
            diverged[a:b] = bad
            for i in range(a, b):
                writer.writerow([i, *(repr(float(x)) for x in values[i]),
                                 *(repr(float(metrics[k][i])) for k in METRIC_DEFINITIONS),
                                 int(diverged[i])])
            handle.flush()
            if progress:
                _progress(b, n, start)
    os.replace(partial, directory / "runs.csv")
    result = SweepResult(directory, values, metrics, diverged, time.perf_counter() - start)
    result.summary = summary(result, variations, scenario, seed)
    (directory / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
    from .plots import save_figures, sweep_figure
    save_figures({"sweep": sweep_figure(values, [v.key for v in variations], metrics,
                                        f"Sweep of {scenario.name}: {n} runs, seed {seed}")},
                 directory)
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
