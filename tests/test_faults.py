"""Kill safety: a run or a sweep killed (SIGKILL) at a random moment leaves the earlier
complete outputs or the new complete ones, never a mixture, and its leftovers are
cleaned up by the next run."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tiers import slow

#: Kills per kind of output (the issue's count).
TRIALS = 10
#: A run long enough that a kill lands in its simulation or its writing (~0.5 s here).
LONG_RUN = '[time]\nt_end = 400.0\n[gains]\nkD = {kD}\n'
SWEEP = '[time]\nt_end = 12.0\n[gains]\nkD = {kD}\n'
#: Long enough (~1 s on 2 threads) that most kills land in the simulation or the writing.
SWEEP_RUNS = 300


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def _wmrgen(*arguments, cwd):
    return subprocess.Popen([sys.executable, "-m", "wmrgen", *arguments], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _complete(process) -> float:
    """Run to the end; its wall time [s] (from just after the start)."""
    start = time.perf_counter()
    _, err = process.communicate()
    assert process.returncode == 0, err
    return time.perf_counter() - start


def _hidden(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith("."))


def _a_complete_run(folder: Path) -> float:
    """The three files of one run agree with each other; returns its peak |v|."""
    assert sorted(p.name for p in folder.iterdir()) == ["metrics.json", "scenario.json",
                                                        "trajectory.csv", "trajectory.npz"]
    metrics = json.loads((folder / "metrics.json").read_text())
    with np.load(folder / "trajectory.npz") as data:
        v = data["v"]
    rows = (folder / "trajectory.csv").read_text().splitlines()
    assert len(rows) == len(v) + 1
    assert float(rows[-1].split(",")[4]) == v[-1]
    assert metrics["peak_abs_v"] == float(np.max(np.abs(v)))
    return metrics["peak_abs_v"]


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20261215)


@slow
def test_a_killed_run_leaves_the_old_or_the_new_complete_folder(tmp_path, rng):
    for kD, name in ((3.0, "old.toml"), (2.0, "new.toml")):
        (tmp_path / name).write_text('name = "long"\n' + LONG_RUN.format(kD=kD))
    out = tmp_path / "out"
    _complete(_wmrgen("sim", "new.toml", "--out", "new_out", cwd=tmp_path))  # builds; times it
    new_peak = _a_complete_run(tmp_path / "new_out" / "long")
    duration = _complete(_wmrgen("sim", "old.toml", "--out", "out", cwd=tmp_path))
    old = _digest(out / "long")
    old_peak = _a_complete_run(out / "long")
    kept = shutil.copytree(out / "long", tmp_path / "kept")  # to put back after a trial
    assert old_peak != new_peak
    outcomes = []
    for delay in rng.uniform(0.05, 1.5 * duration, TRIALS):
        process = _wmrgen("sim", "new.toml", "--out", "out", cwd=tmp_path)
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait()
        peak = _a_complete_run(out / "long")
        assert peak in (old_peak, new_peak)
        if peak == old_peak:
            assert _digest(out / "long") == old
        outcomes.append("old" if peak == old_peak else "new")
        if peak == new_peak:  # put the old one back for the next trial
            shutil.rmtree(out / "long")
            shutil.copytree(kept, out / "long")
    print(f"killed runs left: {outcomes}")
    _complete(_wmrgen("sim", "old.toml", "--out", "out", cwd=tmp_path))
    assert _digest(out / "long") == old  # runs are reproducible to the byte
    assert _hidden(out) == []  # the staging folders of killed runs are gone


def _a_complete_sweep(folder: Path) -> int:
    """runs.csv, summary.json and sweep.png of one sweep; returns its run count."""
    assert sorted(p.name for p in folder.iterdir()) == ["runs.csv", "runs.parquet",
                                                        "summary.json", "sweep.png"]
    summary = json.loads((folder / "summary.json").read_text())
    rows = (folder / "runs.csv").read_text().splitlines()
    assert len(rows) == summary["runs"] + 1
    return summary["runs"]


@slow
def test_a_killed_sweep_leaves_the_previous_complete_sweep(tmp_path, rng):
    (tmp_path / "s.toml").write_text('name = "s"\n' + SWEEP.format(kD=3.0))
    sweep = lambda n: _wmrgen("sweep", "s.toml", "--n", str(n), "--vary", "gains.kD=2:4",
                              "--threads", "2", "--out", "out", cwd=tmp_path)
    _complete(sweep(40))  # builds the batch simulator
    duration = _complete(sweep(SWEEP_RUNS))
    _complete(sweep(40))
    folder = tmp_path / "out" / "s-sweep"
    old = _digest(folder)
    kept = shutil.copytree(folder, tmp_path / "kept")  # the small sweep, to put back
    outcomes = []
    for delay in rng.uniform(0.05, 1.5 * duration, TRIALS):
        process = sweep(SWEEP_RUNS)
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait()
        runs = _a_complete_sweep(folder)
        assert runs in (40, SWEEP_RUNS)
        if runs == 40:
            assert _digest(folder) == old
        else:  # put the small sweep back for the next trial
            shutil.rmtree(folder)
            shutil.copytree(kept, folder)
        outcomes.append(runs)
    print(f"killed sweeps left: {outcomes}")
    _complete(sweep(40))
    assert _hidden(tmp_path / "out") == []


def test_stale_staging_of_a_dead_process_is_removed(tmp_path):
    """A staging folder whose process is gone is removed by the next run of that name."""
    from wmrgen._io import staging_directory

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".run.{pid}.abc123.tmp"
    stale.mkdir()
    (stale / "trajectory.csv").write_text("half")
    alive = tmp_path / f".run.{os.getppid()}.def456.tmp"  # a running process's: kept
    alive.mkdir()
    mine = staging_directory(tmp_path / "run")
    assert not stale.exists() and alive.exists()
    assert mine.name.startswith(f".run.{os.getpid()}.") and mine.name.endswith(".tmp")
    assert staging_directory(tmp_path / "run") != mine  # a second writer stages apart


def test_a_staging_folder_of_a_sibling_output_is_not_taken_for_a_dead_ones(tmp_path):
    """``run_kD-2.75`` stages as ``.run_kD-2.75.<pid>.<random>.tmp``, which the glob of
    ``run_kD-2`` matches: its 75 is no process id, and the folder stays."""
    from wmrgen._io import staging_directory

    sibling = staging_directory(tmp_path / "run_kD-2.75")
    staging_directory(tmp_path / "run_kD-2")
    assert sibling.exists()
