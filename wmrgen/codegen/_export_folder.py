"""The folder ``export-c`` writes into: new, empty, or written by export-c before.

An export leaves a marker file, ``.wmrgen-export``, listing the scenario and the
files it wrote; exporting into the folder again replaces (or removes) only
those, and files the user added stay: they are carried over (hard links where
the file system allows) into the new folder that takes the old one's place. A folder holding other files is refused
unless ``force`` is given (then files of the export's names are replaced).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from ..errors import ExportError, ForeignFolder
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
        raise ForeignFolder(directory, foreign, SHOWN_FILES)
    return []


def mark(directory: Path, scenario_name: str, names) -> None:
    """Write the marker of ``directory``: the scenario and the files ``names``."""
    atomic_write(directory / MARKER, json_text({"written_by": "wmrgen export-c",
                                                "scenario": scenario_name,
                                                "files": sorted(names)}))


def _link_or_copy(source: str, destination: str) -> None:
    try:
        os.link(source, destination)
    except OSError:  # a file system without hard links
        shutil.copy2(source, destination)


def carry_over(directory: Path, staging: Path, skip) -> None:
    """Put the entries of ``directory`` whose names are not in ``skip`` (the user's own
    files and folders) into ``staging``, as they are: links kept as links."""
    if not directory.is_dir():
        return
    for entry in directory.iterdir():
        if entry.name in skip:
            continue
        target = staging / entry.name
        if entry.is_symlink():
            os.symlink(os.readlink(entry), target)
        elif entry.is_dir():
            shutil.copytree(entry, target, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(str(entry), str(target))
