"""``docs/SCENARIOS.md``: the scenario-file reference, written from the declarations.

Every key with its type, unit, default, range and meaning, grouped by the
component that declares it. ``make docs`` writes the file; a test fails when
the file differs from what the declarations give.
"""

from __future__ import annotations

from ..model import LAWS, PATHS, PLANTS, STRUCTURAL
from ..model.laws import Composite
from ..model._observer import NDOB
from ..model._reference import MOTION_TOLERANCE
from ..model._sensor import Sensor
from ..model._shaping import CommandShaper
from ._scenario import CORE

INTRO = """\
# Scenario files

One TOML file per experiment. `name` and `description` stand at the top; every
other key belongs to a table (`[time]`, `[path]`, `[gains]` ...). A missing key
takes its default, the paper's value (section 3). An unknown key, a wrong type
or a value outside its range is an error naming the file and the key, and
nothing is written. This page is generated from the parameters each component
declares (`wmrgen keys` prints it with installed plug-ins included).

Roles: *structural* keys choose the graph (one build per combination);
*runtime* keys are numbers of the parameter vector (changing them never
rebuilds; a sweep may vary them, all but `time.dt`, since the runs of a sweep
share one time grid); *setting* keys are used outside the graph.
The `[gains]` table may hold the gains of every law; only the chosen law's
reach the graph. The `[path]` table holds `kind` and the keys of that kind
only. The `[plant]` table holds `kind` and the numbers of any plant (shared
keys, such as the wheel radius, mean the same on every plant); only the
chosen plant's reach the graph. docs/PLANTS.md gives the plants' equations.
"""


#: What every path's reference must do, checked before a run (under "Path kinds").
REFERENCE_RULES = f"""\
Before a run the reference of every kind is evaluated where RK4 reads it, at
the grid points and the half steps (of every step, or of every s-th step of a
long run), and refused, naming the time, where it is not
finite, stands still (v_r = 0: its heading is undefined), turns back between two
samples, or does not move as its velocity says: over each half step the
position's change must match the trapezoid of v_r along theta_d to within
{MOTION_TOLERANCE:g} of the distance v_r predicts (a point held still by a time
rounded away, as in `cos(t + 1e300)`, or a pole between grid points, is
refused so). A run that diverges where its reference is wrong says the path
caused it."""


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return repr(value)


HEADER = ["| key | type | unit | default | range | role | meaning |", "|---|---|---|---|---|---|---|"]
#: The two top-level keys, which belong to no component.
TOP_LEVEL_ROWS = [
    "| `name` | text | - | the file name | letters, digits, `_`, `-`, `.` | setting | name of the "
    "run and of its output folder |",
    "| `description` | text | - | `\"\"` | | setting | free text, shown in reports |",
]


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _table(parameters) -> list[str]:
    rows = []
    for p in parameters:
        where = f"; {p.equation}" if p.equation else ""
        rule = p.rule.text if p.kind in ("number", "list") else ""
        rows.append(f"| `{p.key}` | {p.type_text()} | {p.unit} | `{_value(p.default)}` | {rule} | "
                    f"{p.role} | {_cell(p.meaning + where)} |")
    return [*HEADER, *rows]


def _constraints(component) -> list[str]:
    if not component.constraints:
        return []
    return ["", "Constraints: " + "; ".join(f"`{c.text}` (reported at `{c.reported}`)"
                                            for c in component.constraints) + "."]


def _constraints_by_mode(plant) -> list[str]:
    from ..model import CONTROL_MODES
    lines = []
    for mode in CONTROL_MODES:
        found = plant.mode_constraints(mode)
        if found:
            lines += ["", f"In the {mode} mode: " + "; ".join(
                f"`{c.text}` (reported at `{c.reported}`)" for c in found) + "."]
    return lines


def _component(title: str, component, extra: list[str] = ()) -> list[str]:
    lines = ["", f"### {title}", "", component.description[:1].upper() + component.description[1:]
             + ".", ""]
    lines += _table(component.parameters) if component.parameters else ["No parameters."]
    return lines + _constraints(component) + list(extra)


def scenario_reference(builtin_only: bool = True) -> str:
    """The Markdown text of ``docs/SCENARIOS.md`` (plug-ins included unless ``builtin_only``)."""
    if not builtin_only:  # the components listed: a plug-in skipped is said here
        for registry in (LAWS, PATHS, PLANTS):
            registry.warn_skipped()
    laws = LAWS.builtin() if builtin_only else LAWS.all()
    paths = PATHS.builtin() if builtin_only else PATHS.all()
    structural = {p.key for p in STRUCTURAL.values()}
    lines = [INTRO, "## The loop's own keys", "", *HEADER, *TOP_LEVEL_ROWS, *_table(CORE)[2:]]
    lines += ["", f"Structural keys: {', '.join(f'`{k}`' for k in sorted(structural))}."]
    lines += ["", "## Control laws (`controller.law`)"]
    for name, law in laws.items():
        signals = [f"Records: {', '.join(f'`{s.name}` [{s.unit}] ({s.meaning})' for s in law.signals)}."
                   ] if law.signals else []
        candidates = [f"Lyapunov candidates: {', '.join(c.name for c in law.candidates)}."
                      ] if law.candidates else []
        lines += _component(f"`{name}`", law, ["", *signals, *([""] if signals else []),
                                               *candidates] if signals or candidates else [])
    lines += ["", "## Compensation (`controller.ndob = true`)"]
    lines += _component("`composite`", Composite())
    lines += ["", "## Observer (always runs, reading R7)"]
    lines += _component("`ndob`", NDOB(bounded=True))
    lines += ["", "## Command shaping (`command.shaping = true`)"]
    shaper = CommandShaper()
    states = f"States: {', '.join(f'`{s.name}` [{s.unit}] ({s.meaning})' for s in shaper.states)}."
    records = f"Records: {', '.join(f'`{s.name}` [{s.unit}] ({s.meaning})' for s in shaper.signals)}."
    lines += _component("`command`", shaper, ["", states, "", records])
    lines += ["", "## Sensor (`sensor.noise = true` or `sensor.delay` > 0)"]
    lines += _component("`sensor`", Sensor(noise=True, delay=1))
    lines += ["", "## Path kinds (`path.kind`)", "", REFERENCE_RULES]
    for name, path in paths.items():
        lines += _component(f"`{name}`", path)
    lines += ["", "## Plants (`plant.kind`)"]
    plants = PLANTS.builtin() if builtin_only else PLANTS.all()
    for name, plant in plants.items():
        states = [f"States: {', '.join(f'`{s.name}` [{s.unit}] ({s.meaning})' for s in plant.states)}."
                  ] if plant.states else []
        signals = [f"Records: {', '.join(f'`{s.name}` [{s.unit}] ({s.meaning})' for s in plant.signals)}."
                   ] if plant.signals else []
        lines += _component(f"`{name}`", plant, [x for part in (states, signals) if part
                                                 for x in ("", *part)])
        lines += _constraints_by_mode(plant)
    return "\n".join(lines).rstrip() + "\n"
