"""A scenario as the TOML file it can be read back from (``wmrgen tune`` writes one).

Each key goes under the table of its first part (``gains.kD`` -> ``[gains]`` ``kD``);
numbers are written with ``repr``, which reads back as the same double, so the file
runs exactly the scenario it was written from.
"""

from __future__ import annotations

import json

from ._scenario import Scenario


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return json.dumps(str(value))  # a JSON string is a TOML basic string


def scenario_toml(scenario: Scenario, comment: str = "") -> str:
    """The TOML text of ``scenario``: its name, description and given values, under
    ``comment`` (each line a ``#`` comment)."""
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    lines += [f"name = {_value(scenario.name)}"]
    if scenario.description:
        lines += [f"description = {_value(scenario.description)}"]
    tables: dict[str, list[str]] = {}
    for key, value in scenario.values.items():
        table, _, rest = key.partition(".")
        tables.setdefault(table, []).append(f"{rest} = {_value(value)}")
    for table, entries in tables.items():
        lines += ["", f"[{table}]", *entries]
    return "\n".join(lines) + "\n"
