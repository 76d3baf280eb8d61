"""Writing a run to disk: ``trajectory.csv``, ``trajectory.npz``, ``metrics.json``.

Each file is written to a temporary name and renamed, so an interrupted run
never leaves a half-written file in place of an earlier result.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .metrics import compute_metrics
from .parameters import SIGNAL_NAMES
from .simulation import SimulationResult


def _atomic_write(path: Path, data: bytes) -> None:
    descriptor, staging = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
        os.replace(staging, path)
    except BaseException:
        Path(staging).unlink(missing_ok=True)
        raise


def csv_bytes(signals: np.ndarray) -> bytes:
    """The CSV text: header of :data:`SIGNAL_NAMES`, rows in full double precision."""
    buffer = io.StringIO()
    np.savetxt(buffer, signals, delimiter=",", fmt="%.17g", header=",".join(SIGNAL_NAMES),
               comments="")
    return buffer.getvalue().encode()


def write_run(result: SimulationResult, directory: Path) -> dict:
    """Write the three files of one run into ``directory``; return its metrics."""
    directory.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result.as_dict())
    npz = io.BytesIO()
    np.savez(npz, **result.as_dict())
    _atomic_write(directory / "trajectory.csv", csv_bytes(result.signals))
    _atomic_write(directory / "trajectory.npz", npz.getvalue())
    _atomic_write(directory / "metrics.json", (json.dumps(metrics, indent=2) + "\n").encode())
    return metrics


def read_trajectory(directory: Path) -> dict[str, np.ndarray]:
    """Signals of a written run, from its ``trajectory.npz``."""
    with np.load(directory / "trajectory.npz") as data:
        return {name: data[name] for name in SIGNAL_NAMES}
