"""The folder of one run, the only code that knows its files: ``trajectory.csv``,
``trajectory.npz``, ``metrics.json`` and ``scenario.json``.

``scenario.json`` says what was run: the name, description, structure, the
values given (``given``, from which the scenario is rebuilt) and every value
that shaped the run (``values``), the signals' declarations, ``every`` (every
K-th grid point is kept) and the backend. ``metrics.json`` holds the figures
and the status, computed from every grid point, however few the files keep.

A run is written whole or not at all (:class:`RunWriter`): its files go into
a staging folder beside the target, which is swapped in with one rename
(:func:`wmrgen._io.replace_directory`). :func:`read_run` reads a folder back
as a :class:`RunFolder`; a missing or damaged file raises :class:`RunError`
naming it. Numpy and json only (no CasADi): figures and the report read runs
through this module.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import shutil
import zipfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .._io import atomic_write, json_text, read_json_if_present, replace_directory, staging_directory
from .._metrics import METRIC_DEFINITIONS, STATUSES
from ..errors import OutputError, RunError
from ..spec import Signal, core_signals

FILES = ("trajectory.csv", "trajectory.npz", "metrics.json", "scenario.json")
#: Sources of core signals a reader does without: the slip and the observer's estimate
#: are drawn when present.
OPTIONAL_SOURCES = ("d", "d_hat")
#: Columns every reader of a run needs: the core signals of every other source.
REQUIRED = tuple(s.name for s in core_signals() if s.source not in OPTIONAL_SOURCES)
#: The core declarations by name: where a scenario.json written before signals recorded
#: their source names a core signal, its source and index are the core declaration's.
CORE_BY_NAME = {s.name: s for s in core_signals()}
#: Bytes a kept value costs on disk while a run is written: about 24 in the CSV
#: (%.17g and a comma), 8 in the npz and 8 in its staging .npy file.
BYTES_PER_VALUE = 40
#: Largest magnitude of a saved signal: a run is saved only when it did not diverge
#: (every signal within 10 times its scale, _metrics), far below this; beyond it the
#: figures' axes overflow (a 1e308 value ended plot in an OverflowError).
MAX_SIGNAL = 1e15
#: Free space kept beyond the estimate (the file system's own needs, rounding).
DISK_MARGIN = 1.1
#: The time stamp of every npz member: a fixed one keeps reruns identical to the byte.
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


# -- the documents -----------------------------------------------------------------

def metrics_document(result) -> dict:
    """What metrics.json holds of a :class:`~wmrgen.sim.SimulationResult`: the figures
    (null where not finite), status and its reason."""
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


def plain(value):
    """JSON's view of a value: lists for tuples."""
    return [plain(x) for x in value] if isinstance(value, tuple) else value


def scenario_document(scenario, every: int = 1, backend: str = "compiled") -> dict:
    """What scenario.json holds of a :class:`~wmrgen.Scenario` run keeping every
    ``every``-th grid point on ``backend``."""
    return {"name": scenario.name, "description": scenario.description,
            "source": str(scenario.source),
            "structure": scenario.structure.as_dict(), "label": scenario.structure.label,
            "given": {k: plain(v) for k, v in scenario.values.items()},
            "values": {k: plain(v) for k, v in scenario.effective_values().items()},
            "signals": [dataclasses.asdict(s) for s in scenario.assembly.signals],
            "every": every, "backend": backend}


def check_replaces(directory: Path, scenario, record: str = "scenario.json",
                   what: str = "run") -> None:
    """Refuse (OutputError) to replace the run (or sweep) in ``directory`` by one of
    ``scenario`` from another file with other values: a copied scenario file keeps its
    ``name``, and its run would silently take the place of the original's. The same
    file run again (edited or not) replaces its own run; a folder without a readable
    ``record`` (scenario.json, a sweep's summary.json) that names its file is not a run
    this rule can tell apart."""
    path = Path(directory) / record
    try:
        document = json.loads(path.read_text())
        given, source = document["given"], document["source"]
    except (OSError, ValueError, KeyError, TypeError):
        return
    if _same_file(source, str(scenario.source)):
        return
    new = {k: plain(v) for k, v in scenario.values.items()}  # JSON's view: lists, numbers
    if given == new:
        return
    changed = sorted(k for k in set(given) | set(new) if given.get(k) != new.get(k))
    raise OutputError(f"{directory}: holds a {what} of {source} with other values "
                      f"({', '.join(changed[:3])}{', ...' if len(changed) > 3 else ''}) than "
                      f"{scenario.source}; give the run another name (--name, or a name = in "
                      "the file) or another --out, or --force to replace it")


def _same_file(a: str, b: str) -> bool:
    try:
        return a == b or Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def csv_text(signals: np.ndarray) -> str:
    """Rows in full double precision."""
    buffer = io.StringIO()
    np.savetxt(buffer, signals, delimiter=",", fmt="%.17g")
    return buffer.getvalue()


def check_disk(directory: Path, n_values: int, what: str = "run",
               advice: str = "keep fewer points with --every K") -> None:
    """Refuse, before anything is written, a run (or sweep) the disk cannot hold."""
    need = n_values * BYTES_PER_VALUE * DISK_MARGIN
    existing = next(p for p in (directory, *directory.parents) if p.exists())
    free = shutil.disk_usage(existing).free
    if need > free:
        raise OutputError(f"{directory}: the {what} needs about {need / 1e9:.3g} GB and "
                          f"{free / 1e9:.3g} GB are free; {advice}")


def available_memory() -> int:
    """Bytes of memory available to a new allocation (Linux: MemAvailable), else the
    free physical pages."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_memory(n_values: int, what: str, advice: str) -> None:
    """Refuse, before it is allocated, a result of ``n_values`` 8-byte values that the
    memory cannot hold."""
    need, free = 8 * n_values, available_memory()
    if need > free:
        raise OutputError(f"the {what} keeps about {need / 1e9:.3g} GB of results in memory "
                          f"and {free / 1e9:.3g} GB are available; {advice}")


# -- writing -------------------------------------------------------------------------

def _member(npz: zipfile.ZipFile, name: str):
    """A writable member ``name.npy`` of the npz, stored uncompressed with ZIP_TIME."""
    info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_TIME)
    info.compress_type = zipfile.ZIP_STORED
    return npz.open(info, "w", force_zip64=True)


class RunWriter:
    """A run folder written block by block: ``with RunWriter(directory, names, n_points)
    as writer``, :meth:`append` the rows (n, len(names)) in time order, then
    :meth:`commit` the two documents. The signals stream to disk (one staging .npy
    file per column, the CSV), so memory does not grow with the run; the folder
    replaces ``directory`` only at :meth:`commit`, and leaving the block without
    it leaves ``directory`` as it was."""

    def __init__(self, directory: Path, names: tuple[str, ...], n_points: int):
        self.directory, self.names, self.n_points = Path(directory), tuple(names), n_points
        self.written = 0
        self._files: list = []

    def __enter__(self) -> "RunWriter":
        self.staging = staging_directory(self.directory)
        try:
            self.columns = [self._open(self._column(name), "wb") for name in self.names]
            for handle in self.columns:
                np.lib.format.write_array_header_1_0(
                    handle, {"descr": "<f8", "fortran_order": False, "shape": (self.n_points,)})
            self.csv = self._open(self.staging / "trajectory.csv", "w")
            self.csv.write(",".join(self.names) + "\n")
        except BaseException:
            self.__exit__()
            raise
        return self

    def _open(self, path: Path, mode: str):
        self._files.append(open(path, mode))
        return self._files[-1]

    def _column(self, name: str) -> Path:
        return self.staging / f".{name}.npy"

    def append(self, rows: np.ndarray) -> None:
        """The next rows of the signals, (n, len(names)) in ``names`` order."""
        self.csv.write(csv_text(rows))
        for i, handle in enumerate(self.columns):
            handle.write(np.ascontiguousarray(rows[:, i], dtype="<f8").tobytes())
        self.written += len(rows)

    def commit(self, metrics: dict, scenario: dict) -> None:
        """Write metrics.json and scenario.json (strict JSON: a figure that is not a
        finite number raises here) and the npz, then swap the folder in."""
        texts = {"metrics.json": json_text(metrics), "scenario.json": json_text(scenario)}
        if self.written != self.n_points:
            raise OutputError(f"{self.directory}: {self.written} rows written, "
                              f"{self.n_points} announced")
        for handle in self._files:
            handle.close()
        with zipfile.ZipFile(self.staging / "trajectory.npz", "w", zipfile.ZIP_STORED,
                             allowZip64=True) as npz:
            for name in self.names:  # streamed from the staging files, one at a time
                with open(self._column(name), "rb") as source, _member(npz, name) as member:
                    shutil.copyfileobj(source, member, 1 << 20)
                self._column(name).unlink()
        for name, text in texts.items():
            atomic_write(self.staging / name, text)
        replace_directory(self.staging, self.directory)

    def __exit__(self, *exc) -> None:
        for handle in self._files:
            handle.close()
        shutil.rmtree(self.staging, ignore_errors=True)


# -- reading -------------------------------------------------------------------------

#: JSON's names of the documents' kinds.
JSON_KINDS = {dict: "object", list: "array"}


def read_document(path: Path, required: bool = False, kind: type = dict):
    """The JSON value of ``path`` (a ``kind``), or None when there is no such file and it
    is not ``required``; :class:`RunError` naming the file otherwise."""
    path = Path(path)
    if required and not path.is_file():
        raise RunError(f"{path}: cannot read a run: no such file")
    document = read_json_if_present(path)
    if document is not None and not isinstance(document, kind):
        raise RunError(f"{path}: cannot read: expected a JSON {JSON_KINDS[kind]}, got "
                       f"{type(document).__name__}")
    return document


def _signals(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path) as data:
            signals = {name: np.asarray(data[name], dtype=float) for name in data.files}
    except NotADirectoryError:
        raise RunError(f"{path.parent}: cannot read a run: a file, not a run folder (give a "
                       "folder written by `wmrgen sim`, such as out/<scenario name>)") from None
    except FileNotFoundError:
        folder = "no such folder" if not path.parent.is_dir() else "no such file"
        raise RunError(f"{path}: cannot read a run: {folder} (give a folder written by "
                       "`wmrgen sim`)") from None
    except (OSError, ValueError, EOFError, KeyError, TypeError, zipfile.BadZipFile) as exc:
        raise RunError(f"{path}: cannot read a run: {exc}") from None
    missing = [name for name in REQUIRED if name not in signals]
    if missing:
        raise RunError(f"{path}: cannot read a run: no column {', '.join(missing)}")
    lengths = {name: values.shape for name, values in signals.items()}
    if any(len(shape) != 1 for shape in lengths.values()) or len(set(lengths.values())) != 1:
        raise RunError(f"{path}: cannot read a run: its columns are not 1-D arrays of one "
                       "length")
    if signals["t"].size == 0:
        raise RunError(f"{path}: cannot read a run: it holds no grid point")
    for name, values in signals.items():  # a saved run did not diverge: finite, bounded
        bad = np.flatnonzero(~(np.abs(values) <= MAX_SIGNAL))
        if bad.size:
            raise RunError(f"{path}: cannot read a run: {name} is {float(values[bad[0]])!r} at row "
                           f"{bad[0]} (a saved run's signals are finite and within "
                           f"{MAX_SIGNAL:g})")
    return signals


#: What scenario.json's entries must be, where a reader uses them (a key may be absent).
SCENARIO_TYPES = {"name": str, "description": str, "source": str, "label": str,
                  "backend": str, "structure": dict, "given": dict, "values": dict,
                  "signals": (list, dict), "every": int}


def _checked_documents(directory: Path, scenario: dict | None, metrics: dict | None) -> None:
    """RunError naming the file and the entry where scenario.json or metrics.json is not
    what wmrgen writes (a structure that is text, values that are a list, a figure that
    is not a number, a status that is none of the three)."""
    for key, kind in SCENARIO_TYPES.items():
        value = (scenario or {}).get(key)
        if value is not None and (not isinstance(value, kind) or isinstance(value, bool)):
            raise RunError(f"{directory / 'scenario.json'}: {key} is "
                           f"{type(value).__name__}, not what wmrgen writes there")
    if metrics is None:
        return
    for name in METRIC_DEFINITIONS:  # one an older wmrgen did not write may be absent
        value = metrics.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise RunError(f"{directory / 'metrics.json'}: {name} is {repr(value)[:40]}, not a "
                           "number or null")
    if metrics.get("status") not in STATUSES:
        raise RunError(f"{directory / 'metrics.json'}: status is {metrics.get('status')!r:.40}, "
                       f"not one of {', '.join(STATUSES)}")


def _checked_coverage(run: "RunFolder") -> None:
    """RunError unless the time column rises from 0 to the run's ``time.t_end`` (to
    within one kept interval): a trajectory cut short (10 points of a 40 s run) would
    be read as the whole run, its last sample as where the errors settle. A run that
    diverged ends where it diverged."""
    t, path = run.signals["t"], run.directory / "trajectory.npz"
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise RunError(f"{path}: cannot read a run: its time column t does not rise")
    t_end, dt = run.values.get("time.t_end"), run.values.get("time.dt")
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (t_end, dt))
    if not numbers or run.status == "diverged":
        return
    kept = dt * (run.every or 1)
    if abs(t[0]) > dt / 2 or t[-1] < t_end - kept - dt / 2:
        raise RunError(f"{path}: cannot read a run: it covers t = {t[0]:g} to {t[-1]:g} s of a "
                       f"run from 0 to time.t_end = {t_end:g} s (cut short?)")


def _declared(entry: dict) -> Signal:
    """One signal of scenario.json: name, unit, meaning, label, source and index; an entry
    without a source (written before signals recorded one) takes the core declaration's
    for a core signal, and is the law's own otherwise."""
    name = str(entry["name"])
    core = CORE_BY_NAME.get(name)
    if "source" in entry:
        source, index = str(entry["source"]), entry.get("index")
    else:
        source, index = (core.source, core.index) if core else ("law", None)
    if index is not None and (isinstance(index, bool) or not isinstance(index, int)):
        raise ValueError(f"signal {name}: index must be a whole number or null, got {index!r}")
    return Signal(name, str(entry.get("unit", "")), str(entry.get("meaning", "")),
                  str(entry.get("label", "") or ""), source, index)


def declared_signals(document: dict | None, path: Path) -> tuple[Signal, ...]:
    """The signal declarations of a scenario.json document (``()`` when it has none):
    a list of ``{"name", "unit", "meaning", "label", "source", "index"}`` objects, or an
    object of such objects by name."""
    entries = (document or {}).get("signals")
    if entries is None:
        return ()
    if isinstance(entries, dict):
        entries = [{"name": name, **entry} for name, entry in entries.items()]
    try:
        return tuple(_declared(e) for e in entries)
    except (TypeError, KeyError, ValueError, AttributeError) as exc:
        raise RunError(f"{path}: cannot read its signals: {exc}") from None


@dataclass(frozen=True)
class RunFolder:
    """One saved run: ``signals`` (the kept samples' columns by name), ``document``
    (scenario.json, None when the folder has none) and ``metrics`` (metrics.json: the
    figures of every grid point; None when absent)."""

    directory: Path
    signals: dict[str, np.ndarray]
    document: dict | None = None
    metrics: dict | None = None

    @property
    def name(self) -> str:
        """The scenario's name, else the folder's."""
        return str((self.document or {}).get("name") or self.directory.name)

    @property
    def description(self) -> str:
        return str((self.document or {}).get("description") or "")

    @property
    def values(self) -> dict:
        """Every value that shaped the run, by key ({} when not recorded)."""
        return dict((self.document or {}).get("values") or {})

    def _structure(self, key: str):
        return ((self.document or {}).get("structure") or {}).get(key, self.values.get(key))

    @property
    def law(self) -> str:
        """The law, ``+ndob`` with compensation, e.g. ``bflbc+ndob``; "" when unknown."""
        law = self._structure("controller.law")
        if law is None:
            return ""
        return f"{law}+ndob" if self._structure("controller.ndob") else str(law)

    @property
    def mode(self) -> str:
        """The control mode (``continuous``, ``zoh``); "" when unknown."""
        return str(self._structure("time.control") or "")

    @property
    def status(self) -> str:
        return str((self.metrics or {}).get("status") or "")

    @property
    def offset(self) -> float:
        """The offset r [m] of point C ahead of the wheel axle (0 when not recorded)."""
        value = self.values.get("robot.r", 0.0)
        return float(value) if isinstance(value, (int, float)) else 0.0

    @property
    def every(self) -> int | None:
        """The files keep every ``every``-th grid point; None when not recorded."""
        value = (self.document or {}).get("every")
        return value if isinstance(value, int) and not isinstance(value, bool) else None

    @cached_property
    def declared(self) -> tuple[Signal, ...]:
        """The signals scenario.json declares (the law's own among them)."""
        return declared_signals(self.document, self.directory / "scenario.json")

    def write(self) -> None:
        """Write this run into ``directory``, whole (signals in their order; ``document``
        and ``metrics`` must be there)."""
        if self.document is None or self.metrics is None:
            raise OutputError(f"{self.directory}: a run is written with its scenario.json and "
                              "metrics.json documents")
        names = tuple(self.signals)
        rows = np.column_stack([self.signals[name] for name in names])
        with RunWriter(self.directory, names, len(rows)) as writer:
            writer.append(rows)
            writer.commit(self.metrics, self.document)


def read_run(directory: Path, metrics: bool = False) -> RunFolder:
    """The run saved in ``directory``; ``metrics``: its metrics.json must be there too.
    A missing or damaged file raises :class:`RunError` naming it."""
    directory = Path(directory)
    signals = _signals(directory / "trajectory.npz")
    run = RunFolder(directory, signals, read_document(directory / "scenario.json"),
                    read_document(directory / "metrics.json", metrics))
    _checked_documents(directory, run.document, run.metrics)  # damaged: raise it now
    _checked_coverage(run)
    declared_signals(run.document, directory / "scenario.json")
    return run


def read_runs(directory: Path) -> dict[str, RunFolder]:
    """Every run saved under ``directory`` (its subfolders with a trajectory.npz), by
    folder name; a damaged one raises :class:`RunError` naming its file."""
    return {npz.parent.name: read_run(npz.parent)
            for npz in sorted(Path(directory).glob("*/trajectory.npz"))}
