"""A run on disk: ``trajectory.csv``, ``trajectory.npz``, ``metrics.json`` and
``scenario.json`` (what was run: the name, description, structure and every value
that shaped it, for figures and comparisons of any run).

A run is written whole or not at all: its three files go into a staging
folder beside ``out/<name>/``, which is swapped in with one rename
(:func:`wmrgen._io.replace_directory`), so a killed run leaves the earlier
complete folder, and a diverged run never replaces it. :func:`run_to_folder`
streams: the signals go to disk block by block (every ``every``-th grid point),
so the memory of a run does not grow with its length. Before writing, the
disk space the run needs is estimated and checked.
"""

from __future__ import annotations

import dataclasses
import io
import shutil
import warnings
import zipfile
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from ..errors import OutputError
from .._io import (atomic_write, json_text, read_json_if_present, replace_directory,
                   staging_directory)
from .._metrics import STATUSES, Tracker
from ..codegen import Library, load_library
from ..model import T_END
from ..scenario import Scenario
from ._reference_check import check_reference
from ._simulate import (SimulationDiverged, SimulationResult, divergence_message, finish,
                        foreseen_instabilities, signal_blocks)

FILES = ("trajectory.csv", "trajectory.npz", "metrics.json", "scenario.json")
#: Bytes a kept value costs on disk while a run is written: about 24 in the CSV
#: (%.17g and a comma), 8 in the npz and 8 in its staging .npy file.
BYTES_PER_VALUE = 40
#: Free space kept beyond the estimate (the file system's own needs, rounding).
DISK_MARGIN = 1.1


def csv_text(signals: np.ndarray) -> str:
    """Rows in full double precision."""
    buffer = io.StringIO()
    np.savetxt(buffer, signals, delimiter=",", fmt="%.17g")
    return buffer.getvalue()


def metrics_document(result: SimulationResult) -> dict:
    """What metrics.json holds: the figures (null where not finite), status and its reason."""
    document = dict(result.metrics)
    document["status"] = result.status
    if result.divergence is not None:
        document["divergence"] = {"t": result.divergence.t, "signal": result.divergence.signal,
                                  "reason": result.divergence.reason}
    nulls = [k for k, v in result.metrics.items() if v is None]
    if nulls:
        document["null_because"] = {k: ("the run diverged" if result.status == "diverged" else
                                        "no grid point in its window (the run is too short)")
                                    for k in nulls}
    return document


#: The time stamp of every npz member: a fixed one keeps reruns identical to the byte.
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def _member(npz: zipfile.ZipFile, name: str):
    """A writable member ``name.npy`` of the npz, stored uncompressed with ZIP_TIME."""
    info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_TIME)
    info.compress_type = zipfile.ZIP_STORED
    return npz.open(info, "w", force_zip64=True)


def npz_bytes(columns: dict[str, np.ndarray]) -> bytes:
    """An npz of named 1-D arrays (as ``np.savez`` writes it, without the time stamps)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED, allowZip64=True) as npz:
        for name, values in columns.items():
            with _member(npz, name) as member:
                np.lib.format.write_array(member, np.ascontiguousarray(values, dtype="<f8"))
    return buffer.getvalue()


def scenario_document(scenario: Scenario, every: int = 1) -> dict:
    """What scenario.json holds: the scenario as it was run (lists for tuples)."""
    plain = lambda v: list(plain(x) for x in v) if isinstance(v, tuple) else v
    return {"name": scenario.name, "description": scenario.description,
            "structure": scenario.structure.as_dict(), "label": scenario.structure.label,
            "values": {k: plain(v) for k, v in scenario.effective_values().items()},
            "signals": [dataclasses.asdict(s) for s in scenario.assembly.signals],
            "every": every}


def read_scenario_document(directory: Path) -> dict | None:
    """A run folder's scenario.json, or None for a folder written without one."""
    return read_json_if_present(Path(directory) / "scenario.json")


def check_disk(directory: Path, n_values: int) -> None:
    """Refuse, before anything is written, a run the disk cannot hold."""
    need = n_values * BYTES_PER_VALUE * DISK_MARGIN
    existing = next(p for p in (directory, *directory.parents) if p.exists())
    free = shutil.disk_usage(existing).free
    if need > free:
        raise OutputError(f"{directory}: the run needs about {need / 1e9:.3g} GB and "
                          f"{free / 1e9:.3g} GB are free; keep fewer points with --every K")


def write_run(result: SimulationResult, directory: Path) -> dict:
    """Write the files of an in-memory run into ``directory`` (swapped in whole); return
    its metrics. A diverged run is refused (nothing is written)."""
    if result.status == "diverged":
        raise SimulationDiverged(divergence_message(result), result)
    text = json_text(metrics_document(result))  # strict: before anything is written
    staging = staging_directory(directory)
    try:
        header = ",".join(result.names) + "\n"
        atomic_write(staging / "trajectory.csv", header + csv_text(result.signals))
        atomic_write(staging / "trajectory.npz", npz_bytes(result.as_dict()))
        atomic_write(staging / "metrics.json", text)
        atomic_write(staging / "scenario.json",
                     json_text(scenario_document(result.scenario, result.every)))
        replace_directory(staging, directory)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return result.metrics


def run_to_folder(scenario: Scenario, directory: Path, library: Library | None = None,
                  every: int = 1) -> SimulationResult:
    """Simulate ``scenario`` and stream its files into ``directory``.

    The returned result holds no signals (an empty array); its metrics and
    status are those of metrics.json. A diverged run raises SimulationDiverged
    and leaves ``directory`` as it was.
    """
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a whole number >= 1, got {every!r}")
    library = library or load_library(scenario)
    names = scenario.assembly.signal_names
    n_kept = -(-(scenario.n_steps + 1) // every)
    check_disk(directory, n_kept * len(names))
    check_reference(scenario)
    for message in foreseen_instabilities(scenario):
        warnings.warn(message, RuntimeWarning, stacklevel=2)
    staging = staging_directory(directory)
    try:
        tracker = Tracker(scenario[T_END])
        with ExitStack() as files:
            columns = {name: files.enter_context(open(staging / f".{name}.npy", "wb"))
                       for name in names}
            for handle in columns.values():
                np.lib.format.write_array_header_1_0(
                    handle, {"descr": "<f8", "fortran_order": False, "shape": (n_kept,)})
            csv = files.enter_context(open(staging / "trajectory.csv", "w"))
            csv.write(",".join(names) + "\n")
            for start, signals in signal_blocks(scenario, library):
                tracker.update({name: signals[:, i] for i, name in enumerate(names)}, signals)
                kept = signals[(-start) % every::every]
                csv.write(csv_text(kept))
                for i, handle in enumerate(columns.values()):
                    handle.write(np.ascontiguousarray(kept[:, i], dtype="<f8").tobytes())
        result = finish(scenario, np.empty((0, len(names))), library.backend, tracker, every)
        if result.status == "diverged":
            raise SimulationDiverged(divergence_message(result), result)
        with zipfile.ZipFile(staging / "trajectory.npz", "w", zipfile.ZIP_STORED,
                             allowZip64=True) as npz:
            for name in names:  # streamed from the staging files, one at a time
                with open(staging / f".{name}.npy", "rb") as source, _member(npz, name) as member:
                    shutil.copyfileobj(source, member, 1 << 20)
                (staging / f".{name}.npy").unlink()
        atomic_write(staging / "metrics.json", json_text(metrics_document(result)))
        atomic_write(staging / "scenario.json", json_text(scenario_document(scenario, every)))
        replace_directory(staging, directory)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return result


def read_trajectory(directory: Path) -> dict[str, np.ndarray]:
    """Signals of a written run, from its ``trajectory.npz``, by name; a missing or
    damaged file is a ValueError naming it."""
    path = Path(directory) / "trajectory.npz"
    try:
        with np.load(path) as data:
            return {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file (not a folder written by `wmrgen sim`)") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from None


__all__ = ["FILES", "OutputError", "STATUSES", "check_disk", "csv_text", "metrics_document",
           "read_scenario_document", "scenario_document",
           "read_trajectory", "run_to_folder", "write_run"]
