"""A run on disk: ``trajectory.csv``, ``trajectory.npz`` and ``metrics.json``.

Each file goes through :func:`wmrgen._io.atomic_write`, so an interrupted run
never leaves a half-written file in place of an earlier result.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .._io import atomic_write, json_text
from .._metrics import compute_metrics
from ._simulate import SimulationResult


def csv_bytes(signals: np.ndarray, names) -> bytes:
    """The CSV text: a header of the signal names, rows in full double precision."""
    buffer = io.StringIO()
    np.savetxt(buffer, signals, delimiter=",", fmt="%.17g", header=",".join(names), comments="")
    return buffer.getvalue().encode()


def write_run(result: SimulationResult, directory: Path) -> dict:
    """Write the three files of one run into ``directory``; return its metrics."""
    metrics = compute_metrics(result.as_dict())
    text = json_text(metrics)  # before anything is written: a non-finite figure stops here
    npz = io.BytesIO()
    np.savez(npz, **result.as_dict())
    atomic_write(directory / "trajectory.csv", csv_bytes(result.signals, result.names))
    atomic_write(directory / "trajectory.npz", npz.getvalue())
    atomic_write(directory / "metrics.json", text)
    return metrics


def read_trajectory(directory: Path) -> dict[str, np.ndarray]:
    """Signals of a written run, from its ``trajectory.npz``, by name."""
    with np.load(directory / "trajectory.npz") as data:
        return {name: data[name] for name in data.files}
