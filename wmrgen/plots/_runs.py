"""A saved run as the figures see it: its signals, what was run and how it did.

Reads the folders ``wmrgen sim`` writes (``trajectory.npz``, ``scenario.json``,
``metrics.json``; see :mod:`wmrgen.sim`) with numpy and json only, so that
figures, comparisons and animations of any run load no CasADi. A run written
before scenario.json existed is still drawn: its name is its folder's name
and its columns are labelled with their names where no declaration says more.

The law's own signals (any column not in :data:`wmrgen.spec.CORE_SIGNALS`)
are labelled from scenario.json's ``"signals"`` entry when it has one: a list
of ``{"name", "unit", "meaning", "label"}`` objects (the fields of
:class:`wmrgen.spec.Signal`), or an object of such objects by name.
"""

from __future__ import annotations

import json
import textwrap
import zipfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..spec import Signal
from ._style import plain_text
from ..errors import RunError

#: Columns every figure needs (the disturbance columns are drawn when present).
REQUIRED = ("t", "x", "y", "theta", "v", "w", "x_d", "y_d", "e_D", "e_L", "e_theta")
#: Characters of a run's description kept in a legend entry.
LEGEND_DESCRIPTION = 60


def run_title(name: str, description: str = "", with_name: bool = False) -> str:
    """A figure title (shown as written: no mathtext): the description, or the name
    where there is none; ``name: description`` when ``with_name``."""
    if not description:
        return plain_text(name)
    return plain_text(f"{name}: {description}" if with_name else description)


def _json(path: Path, required: bool) -> dict | None:
    if not path.is_file():
        if required:
            raise RunError(f"{path}: cannot read a run: no such file")
        return None
    try:
        document = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RunError(f"{path}: cannot read: {exc}") from None
    if not isinstance(document, dict):
        raise RunError(f"{path}: cannot read: expected a JSON object, got "
                       f"{type(document).__name__}")
    return document


def _signals(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path) as data:
            signals = {name: np.asarray(data[name], dtype=float) for name in data.files}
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
    return signals


def declared_signals(document: dict | None, path: Path) -> tuple[Signal, ...]:
    """The signal declarations of a scenario.json document (``()`` when it has none)."""
    entries = (document or {}).get("signals")
    if entries is None:
        return ()
    if isinstance(entries, dict):
        entries = [{"name": name, **entry} for name, entry in entries.items()]
    try:
        return tuple(Signal(str(e["name"]), str(e.get("unit", "")), str(e.get("meaning", "")),
                            str(e.get("label", "") or "")) for e in entries)
    except (TypeError, KeyError, ValueError, AttributeError) as exc:
        raise RunError(f"{path}: cannot read its signals: {exc}") from None


@dataclass(frozen=True)
class RunFolder:
    """One saved run: ``signals`` (columns by name), ``document`` (scenario.json, None
    when the folder has none) and ``metrics`` (metrics.json, None when absent)."""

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

    def _structure(self, key: str):
        document = self.document or {}
        return (document.get("structure") or {}).get(key, (document.get("values") or {}).get(key))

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
        value = ((self.document or {}).get("values") or {}).get("robot.r", 0.0)
        return float(value) if isinstance(value, (int, float)) else 0.0

    @cached_property
    def declared(self) -> tuple[Signal, ...]:
        """The signals scenario.json declares (the law's own among them)."""
        return declared_signals(self.document, self.directory / "scenario.json")

    @property
    def title(self) -> str:
        """The description (the name where there is none), for figure titles."""
        return run_title(self.name, self.description)

    @property
    def named_title(self) -> str:
        """``name: description``, for titles that name the scenario."""
        return run_title(self.name, self.description, with_name=True)

    @property
    def legend(self) -> str:
        """Law, control mode and description (shortened), e.g. ``bflbc+ndob, continuous:
        Section 4.2 ...``; the folder's name for a run without scenario.json."""
        if self.document is None:
            return plain_text(self.directory.name)
        what = ", ".join(part for part in (self.law, self.mode) if part) or self.name
        if self.description:
            what += ": " + textwrap.shorten(self.description, LEGEND_DESCRIPTION,
                                            placeholder=" ...")
        return plain_text(what)


def read_run(directory: Path, metrics: bool = False) -> RunFolder:
    """The run saved in ``directory``; ``metrics``: its metrics.json must be there too.
    A missing or damaged file raises :class:`RunError` naming it."""
    directory = Path(directory)
    signals = _signals(directory / "trajectory.npz")
    run = RunFolder(directory, signals, _json(directory / "scenario.json", False),
                    _json(directory / "metrics.json", metrics))
    declared_signals(run.document, directory / "scenario.json")  # damaged: raise it now
    return run


def legends(runs: list[RunFolder]) -> list[str]:
    """One legend entry per run, distinct: entries that coincide get the folder's path."""
    entries = [run.legend for run in runs]
    return [f"{entry} [{plain_text(str(run.directory))}]" if entries.count(entry) > 1 else entry
            for entry, run in zip(entries, runs)]
