"""Scenario files: TOML in, a validated :class:`Scenario` out.

A file has ``name`` and ``description`` at the top and one table per section
(``[time]``, ``[path]``, ``[gains]`` ...); ``docs/SCENARIOS.md`` lists every
key. Errors name the file and the key.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path

from ..model import PATH_KIND
from ..spec import shown
from ._scenario import (Scenario, ScenarioError, accepted_parameters, fail, name_problem,
                        unknown_key_message)

TOP_LEVEL = ("name", "description")


def parse_scenario(document: dict, source: str = "<scenario>") -> Scenario:
    """A validated Scenario from a parsed TOML document; ``source`` names it in errors."""
    table = accepted_parameters(PATH_KIND.default)  # every kind keeps its keys in [path]
    sections = {p.section for p in table.values()}
    values = {}
    for key, content in document.items():
        if key in TOP_LEVEL:
            continue
        if key not in sections:
            fail(source, key, unknown_key_message(key, table))
        if not isinstance(content, dict):
            fail(source, key, f"must be a table, got {content!r:.60}")
        values.update({f"{key}.{name}": value for name, value in content.items()})
    name = document.get("name", Scenario.name)
    if not isinstance(name, str):
        fail(source, "name", f"must be a string, got {name!r:.60}")
    return Scenario(name, document.get("description", ""), values, source)


#: Largest scenario file read [bytes]: a scenario is a page of TOML (the bundled ones are
#: under 2 kB; a waypoint list of 10 000 points is about 300 kB).
MAX_FILE_BYTES = 4 << 20


def _read_limited(path: Path) -> bytes:
    """The bytes of the regular file ``path``, at most MAX_FILE_BYTES; ScenarioError for
    anything else (a device such as /dev/zero, a FIFO that would block, a larger file),
    decided before a byte is read. The file is opened without blocking."""
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    with os.fdopen(descriptor, "rb") as handle:
        info = os.fstat(handle.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f"{path}: not a regular file: a scenario is a .toml file")
        if info.st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{path}: {info.st_size} bytes, more than a scenario file "
                                f"holds ({MAX_FILE_BYTES})")
        data = handle.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:  # it grew while read
        raise ScenarioError(f"{path}: more than {MAX_FILE_BYTES} bytes")
    return data


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate one scenario file (a regular file of at most MAX_FILE_BYTES);
    its name defaults to the file's stem."""
    path = Path(path)
    try:
        text = _read_limited(path).decode("utf-8-sig")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}): scenario files are "
                            "TOML, which is UTF-8") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer literal longer than Python reads (4300 digits)
        raise ScenarioError(f"{path}: cannot read its values: {shown(str(exc))}") from None
    if "name" not in document:
        problem = name_problem(path.stem)
        if problem:
            fail(str(path), "name", f"missing, and the file name cannot stand in for it "
                                    f"({problem}): add name = ...")
        document["name"] = path.stem
    return parse_scenario(document, str(path))
