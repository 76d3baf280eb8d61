"""The folder ``export-c`` writes into: new, empty, or written by export-c before.

An export leaves a marker file, ``.wmrgen-export``, listing the scenario and the
files it wrote; exporting into the folder again replaces (or removes) only
those, and files the user added stay. A folder holding other files is refused
unless ``force`` is given (then files of the export's names are replaced).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ExportError
from .._io import atomic_write, json_text

#: The marker file of a folder export-c wrote: the scenario and the files written.
MARKER = ".wmrgen-export"
#: Foreign files named in the error of a refused folder.
SHOWN_FILES = 5


def _plain_name(name) -> bool:
    """A file name of the folder itself (a marker never points elsewhere)."""
    return (isinstance(name, str) and name not in ("", ".", "..")
            and Path(name).name == name and "\\" not in name)


def previous_export(directory: Path) -> list[str] | None:
    """The files an earlier export-c wrote into ``directory`` (from its marker), or None
    when there is no readable marker."""
    try:
        record = json.loads((Path(directory) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    files = record.get("files") if isinstance(record, dict) else None
    if not isinstance(files, list) or not all(_plain_name(n) for n in files):
        return None
    return [name for name in files if name != MARKER]


def claim(directory: Path, force: bool) -> list[str]:
    """The files of an earlier export in ``directory`` (empty for a new or empty folder);
    raises ExportError for a folder holding files export-c did not write, unless ``force``."""
    if not directory.exists():
        return []
    if not directory.is_dir():
        raise ExportError(f"{directory} exists and is not a folder")
    previous = previous_export(directory)
    if previous is not None:
        return previous
    foreign = sorted(p.name for p in directory.iterdir())
    if foreign and not force:
        raise ForeignFolder(directory, foreign)
    return []


class ForeignFolder(ExportError):
    """A folder that holds files export-c did not write. The message says ``force=True``
    (Python's words); :meth:`worded` says the option as a caller names it (``--force``)."""

    def __init__(self, directory: Path, names: list[str]):
        self.directory, self.names = directory, names
        super().__init__(self.worded("force=True"))

    def worded(self, force: str) -> str:
        listed = ", ".join(self.names[:SHOWN_FILES])
        more = len(self.names) - SHOWN_FILES
        return (f"{self.directory} is not empty and was not written by export-c (it holds "
                f"{listed}{f' and {more} more' if more > 0 else ''}); choose a new or empty "
                f"folder, or pass {force} to write into it: files of the export's names are "
                "replaced, the others are left alone")

    def __reduce__(self):
        return type(self), (self.directory, self.names)


def mark(directory: Path, scenario_name: str, names) -> None:
    """Write the marker of ``directory``: the scenario and the files ``names``."""
    atomic_write(directory / MARKER, json_text({"written_by": "wmrgen export-c",
                                                "scenario": scenario_name,
                                                "files": sorted(names)}))
