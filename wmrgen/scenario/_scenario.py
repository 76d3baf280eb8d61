"""A scenario: one experiment's values, validated against the declared parameters.

Which keys a scenario may hold follows from the components: the loop's own
keys (time, robot, disturbance, controller), the keys of the chosen path kind
(the ``[path]`` table belongs to its kind), and the keys of every registered
law and plant (a file may keep the gains of the law it does not use, or the
numbers of another plant; only the chosen ones reach the graph). Every value is checked by its declaration, then every
constraint of the chosen components; the first failure raises
:class:`ScenarioError` naming the source and the key.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Mapping

import numpy as np

from .._locations import FOLDER_SUFFIXES, OUT_NAMES
from ..model import (COMPENSATE, CONTROL, DT, LAW, LAWS, PATH_KIND, PATHS, PLANT_KIND, PLANTS,
                     STRUCTURAL, T_END, Assembly, Structure, n_steps)
from ..model.laws import Composite
from ..model._observer import BOUNDED, D_MAX, INPUT as OBSERVER_INPUT, NDOB
from ..model._plant import DISTURBANCE_MODEL, DISTURBANCE_SCALE, INITIAL_POSE, R
from ..model import _sensor, _shaping
from ..spec import Parameter, shown, split_element
from ..errors import InvalidValue, Rejected, ScenarioError

#: Keys of the loop itself, whatever the components.
CORE = (T_END, DT, CONTROL, R, INITIAL_POSE, DISTURBANCE_MODEL, DISTURBANCE_SCALE, LAW, COMPENSATE,
        PATH_KIND, PLANT_KIND, _sensor.NOISE, _sensor.DELAY, _sensor.SEED, BOUNDED,
        OBSERVER_INPUT, _shaping.SHAPING)
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


#: Longest key echoed in a message (a hostile file may hold a key of any length).
KEY_SHOWN = 80


def fail(source: str, key: str, message: str):
    if len(key) > KEY_SHOWN:
        key = f"{key[:KEY_SHOWN]}... ({len(key)} characters)"
    raise ScenarioError(f"{source}: {key}: {message}")


def accepted_parameters(path_kind: str) -> dict[str, Parameter]:
    """Every key a scenario with this path kind may hold, by key."""
    table: dict[str, Parameter] = {p.key: p for p in CORE}
    others = [*PATHS.get(path_kind).parameters, *Composite.parameters, *NDOB.parameters,
              _sensor.SIGMA, _sensor.KEY, _sensor.STREAM, D_MAX, *_shaping.CommandShaper.parameters]
    for component in (*LAWS.all().values(), *PLANTS.all().values()):
        others += component.parameters
    for p in others:
        table.setdefault(p.key, p)
    return table


#: Names the commands' own outputs beside the runs take (``out/figures/``, ``out/compare/``,
#: ``out/report.md`` ...), from the one list of them.
RESERVED_NAMES = OUT_NAMES
#: A run named like this would collide with the sweep or tuning folder of another scenario.
RESERVED_SUFFIX = FOLDER_SUFFIXES
#: Longest name (one path component, with room for the suffixes wmrgen adds).
MAX_NAME = 200


def name_problem(name) -> str | None:
    """Why ``name`` cannot name a run's folder, or None. A name is one safe path
    component: letters, digits, '_', '-', '.', not starting with '.' or '-', and not
    a name the outputs use themselves."""
    if not isinstance(name, str) or not _NAME.match(name):
        return ("must be letters, digits, '-', '_' or '.', not starting with '.' or '-', "
                f"got {shown(name)}")
    if len(name) > MAX_NAME:
        return f"must be at most {MAX_NAME} characters, got {len(name)}"
    if name in RESERVED_NAMES or name.endswith(RESERVED_SUFFIX):
        return (f"{name!r} is taken by wmrgen's own outputs ({', '.join(RESERVED_NAMES)}, "
                f"{', '.join('*' + suffix for suffix in RESERVED_SUFFIX)})")
    return None


def valid_name(name: str) -> bool:
    return name_problem(name) is None


@dataclass(frozen=True)
class Scenario:
    """One experiment. ``values`` holds the keys given (a file's, or a dict's);
    every other key takes its declared default (the paper's, section 3).

    ``scenario["gains.kD"]`` reads a value; :meth:`with_values` returns a
    validated copy with some changed (``values`` is not to be changed in place).
    Construction validates, like a file.
    """

    name: str = "circle_proposed"
    description: str = ""
    values: Mapping[str, Any] = field(default_factory=dict)
    source: str = field(default="", compare=False)

    def __post_init__(self):
        source = self.source or f"scenario {self.name!r}"
        object.__setattr__(self, "source", source)
        problem = name_problem(self.name)
        if problem:
            fail(source, "name", problem)
        if not isinstance(self.description, str):
            fail(source, "description", f"must be a string, got {shown(self.description)}")
        if not isinstance(self.values, Mapping):
            raise TypeError(f"Scenario values must be a mapping of keys to values, "
                            f"got {type(self.values).__name__}")
        converted, resolved = _validated(dict(self.values), source)
        object.__setattr__(self, "values", converted)
        object.__setattr__(self, "_resolved", resolved)

    def __hash__(self):
        return hash((self.name, self.description, tuple(sorted(self.values.items()))))

    # -- reading -----------------------------------------------------------
    def __getitem__(self, key):
        if isinstance(key, Parameter):
            key = key.key
        if key in self.values:
            return self.values[key]
        if key in self._resolved:
            return self._resolved[key]
        parameter = self._accepted.get(key)
        if parameter is None:
            raise KeyError(f"{self.source}: no key {key!r}")
        return parameter.default

    @cached_property
    def _accepted(self) -> dict[str, Parameter]:
        return accepted_parameters(self.values.get(PATH_KIND.key, PATH_KIND.default))

    @cached_property
    def structure(self) -> Structure:
        return Structure.from_values(self.__getitem__)

    @property
    def assembly(self) -> Assembly:
        return self.structure.assemble()

    def parameter_vector(self) -> np.ndarray:
        """The runtime vector p of this scenario's structure, shape (len(assembly.entries),)."""
        return self.assembly.vector(self.__getitem__)

    @property
    def dt(self) -> float:
        return self[DT]

    @property
    def n_steps(self) -> int:
        """Steps of the grid; it has n_steps + 1 points, t = 0 included."""
        return n_steps(self[T_END], self[DT])

    @property
    def initial_pose(self) -> tuple[float, float, float]:
        return self[INITIAL_POSE]

    def read_keys(self) -> tuple[str, ...]:
        """Every key that shapes this scenario's runs: the structural ones, the time's,
        the initial pose, and those its components read. A file may hold other keys
        (another law's gains, kept for when it switches); they change nothing."""
        keys = [p.key for p in (*STRUCTURAL.values(), T_END, INITIAL_POSE, *self.assembly.parameters,
                                *self.assembly.path.parameters)]
        return tuple(dict.fromkeys(keys))

    def effective_values(self) -> dict[str, Any]:
        """Every key that shapes this scenario's runs, with its value (given or default)."""
        return {key: self[key] for key in self.read_keys()}

    # -- changing ------------------------------------------------------------
    def with_values(self, updates: Mapping[str, Any], name: str | None = None, *,
                    by: str = "with_values") -> "Scenario":
        """A validated copy with ``updates`` applied; ``key[i]`` sets one list element.
        An error names this scenario's source and what changed it (``by``: Python's
        ``with_values``, the command line's ``--set ...``); the copy keeps the source."""
        source = f"{self.source}, changed by {by}"
        values = dict(self.values)
        for key, value in updates.items():
            base, index = split_element(key)
            if index is not None:
                current = values.get(base, self[base] if _is_list(self, base) else None)
                if not isinstance(current, (tuple, list)) or index >= len(current):
                    fail(source, key, f"{base} has no element {index}")
                values[base] = (*current[:index], value, *current[index + 1:])
            else:
                values[key] = value
        changed = Scenario(name or self.name, self.description, values, source)
        object.__setattr__(changed, "source", self.source)  # where it was read from
        return changed


def _is_list(scenario: Scenario, key: str) -> bool:
    try:
        return isinstance(scenario[key], tuple)
    except KeyError:
        return False


def _validated(values: dict, source: str) -> tuple[dict, dict]:
    """``values`` converted by their declarations, then the components' checks and the
    constraints; also the runtime values the path resolves from settings."""
    converted = {}
    registries = {LAW.key: LAWS, PATH_KIND.key: PATHS, PLANT_KIND.key: PLANTS}
    for parameter in (LAW, PATH_KIND, PLANT_KIND):  # these decide which other keys exist
        if parameter.key in values:
            try:
                converted[parameter.key] = parameter.convert(values[parameter.key])
            except Rejected as exc:
                registry = registries[parameter.key]
                given = values[parameter.key]
                skipped = registry.skipped.get(given) if isinstance(given, str) else None
                if skipped:
                    fail(source, parameter.key, skipped)
                fail(source, parameter.key, f"{exc.reason} (plug-ins add more through the "
                                            f"entry-point group {registry.group}"
                                            f"{registry.skipped_note()})")
    table = accepted_parameters(converted.get(PATH_KIND.key, PATH_KIND.default))
    for key, value in values.items():
        parameter = table.get(key)
        if parameter is None:
            fail(source, key, unknown_key_message(key, table))
        converted[key] = _convert(parameter, value, source)
    given = lambda key: converted[key] if key in converted else table[key].default
    path = PATHS.get(given(PATH_KIND.key))
    try:
        resolved = {**path.resolve(given, set(converted)),
                    **_sensor.resolve(given, set(converted))}
        value_of = lambda key: resolved[key] if key in resolved else given(key)
        path.validate(value_of)  # before its shape is taken
        assembly = Structure.from_values(value_of).assemble()
        for component in assembly.components:
            if component is not assembly.path:
                component.validate(value_of)
    except InvalidValue as exc:
        fail(source, exc.key, exc.reason)
    for constraint in assembly.constraints:
        args = [value_of(k) for k in constraint.keys]
        if not bool(constraint.test(*args)):
            fail(source, constraint.reported, constraint.message(*args))
    return converted, resolved


def _convert(parameter: Parameter, value, source: str):
    try:
        return parameter.convert(value)
    except Rejected as exc:
        key = parameter.key if exc.index is None else f"{parameter.key}[{exc.index}]"
        fail(source, key, exc.reason)


def unknown_key_message(key: str, table: Mapping[str, Parameter]) -> str:
    section = key.partition(".")[0]
    names = sorted(p.name for p in table.values() if p.section == section)
    if names:
        return f"unknown key (allowed: {', '.join(names)})"
    sections = sorted({p.section for p in table.values()} | {"name", "description"})
    return f"unknown key (allowed: {', '.join(sections)})"
