"""Scenario files: TOML in, a validated :class:`~wmrgen.parameters.Scenario` out.

The contract is the README's "Scenarios" section. Missing keys take the paper's defaults;
unknown keys, wrong types and out-of-range values raise :class:`ScenarioError`
naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields, replace
from pathlib import Path

from .parameters import (CONTROL_MODES, DISTURBANCE_MODELS, LAWS, CirclePath, Controller,
                         Disturbance, Gains, LinePath, Normaliser, Observer, Robot, Scenario,
                         TimeGrid)

#: Longest horizon accepted, in steps (keeps a typo in dt from filling memory).
MAX_STEPS = 10_000_000
#: t_end / dt must be this close to a whole number of steps (relative).
GRID_TOLERANCE = 1e-9

SECTIONS = {
    "time": TimeGrid, "robot": Robot, "disturbance": Disturbance, "controller": Controller,
    "gains": Gains, "normaliser": Normaliser, "observer": Observer,
}
PATH_KINDS = {"line": LinePath, "circle": CirclePath}
TOP_LEVEL = {"name", "description", "path", *SECTIONS}


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the file and the key."""


def _fail(source: str, key: str, message: str):
    raise ScenarioError(f"{source}: {key}: {message}")


def _convert(source: str, key: str, value, default):
    """``value`` checked against the type of the dataclass default ``default``."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            _fail(source, key, f"must be true or false, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(source, key, f"must be a number, got {value!r}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            _fail(source, key, f"must be a finite double-precision number, got {value!r}")
        return number
    if isinstance(default, str):
        if not isinstance(value, str):
            _fail(source, key, f"must be a string, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, list) or len(value) != len(default):
            _fail(source, key, f"must be a list of {len(default)} numbers, got {value!r}")
        return tuple(_convert(source, f"{key}[{i}]", v, 0.0) for i, v in enumerate(value))
    raise TypeError(f"no conversion for {key}")  # a new dataclass field type


def _section(source: str, table, cls, prefix: str, defaults):
    if not isinstance(table, dict):
        _fail(source, prefix, f"must be a table, got {table!r}")
    allowed = {f.name for f in fields(cls) if f.init}
    for key in table:
        if key not in allowed:
            _fail(source, f"{prefix}.{key}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    values = {key: _convert(source, f"{prefix}.{key}", value, getattr(defaults, key))
              for key, value in table.items()}
    return cls(**{**{k: getattr(defaults, k) for k in allowed}, **values})


def _path(source: str, table):
    if not isinstance(table, dict):
        _fail(source, "path", f"must be a table, got {table!r}")
    kind = table.get("kind", "circle")
    if not isinstance(kind, str) or kind not in PATH_KINDS:
        _fail(source, "path.kind", f"must be one of {', '.join(PATH_KINDS)}, got {kind!r}")
    cls = PATH_KINDS[kind]
    return _section(source, {k: v for k, v in table.items() if k != "kind"}, cls, "path", cls())


def parse_scenario(document: dict, source: str = "<scenario>") -> Scenario:
    """A validated Scenario from a parsed TOML document; ``source`` names it in errors."""
    for key in document:
        if key not in TOP_LEVEL:
            _fail(source, key, f"unknown key (allowed: {', '.join(sorted(TOP_LEVEL))})")
    default = Scenario()
    values = {}
    for key in ("name", "description"):
        if key in document:
            values[key] = _convert(source, key, document[key], "")
    if "path" in document:
        values["path"] = _path(source, document["path"])
    for key, cls in SECTIONS.items():
        if key in document:
            values[key] = _section(source, document[key], cls, key, getattr(default, key))
    scenario = replace(default, **values)
    check_runnable(scenario, source)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate one scenario file; its name defaults to the file's stem."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    if "name" not in document:
        if not _valid_name(path.stem):
            _fail(str(path), "name", f"missing, and the file name {path.stem!r} is not a valid "
                                     "scenario name (letters, digits, '-', '_', '.'): add name = ...")
        document["name"] = path.stem
    return parse_scenario(document, str(path))


def _valid_name(name: str) -> bool:
    return bool(name) and all(c.isalnum() or c in "-_." for c in name)


def _positive(source, key, value, strict=True):
    if value <= 0 if strict else value < 0:
        _fail(source, key, f"must be {'>' if strict else '>='} 0, got {value!r}")


def check_runnable(scenario: Scenario, source: str | None = None) -> None:
    """Range checks shared by files and Scenarios built in Python."""
    source = source or f"scenario {scenario.name!r}"
    if not _valid_name(scenario.name):
        _fail(source, "name", f"must be non-empty letters, digits, '-', '_' or '.', got "
                              f"{scenario.name!r}")
    time = scenario.time
    _positive(source, "time.t_end", time.t_end)
    _positive(source, "time.dt", time.dt)
    steps = time.t_end / time.dt
    if not math.isfinite(steps) or steps > MAX_STEPS:
        _fail(source, "time.dt", f"gives {steps:.3g} steps, more than {MAX_STEPS}")
    if abs(steps - round(steps)) > GRID_TOLERANCE * max(steps, 1.0):
        _fail(source, "time.dt", f"must divide time.t_end = {time.t_end} into whole steps, "
                                 f"got {time.dt}")
    if time.control not in CONTROL_MODES:
        _fail(source, "time.control", f"must be one of {', '.join(CONTROL_MODES)}, "
                                      f"got {time.control!r}")
    path = scenario.path
    if isinstance(path, CirclePath):
        _positive(source, "path.radius", path.radius)
        if path.omega == 0:
            _fail(source, "path.omega", "must be non-zero (the reference would stand still)")
    elif math.hypot(*path.velocity) == 0:
        _fail(source, "path.velocity", "must be non-zero (the reference would stand still)")
    _positive(source, "robot.r", scenario.robot.r, strict=False)
    if scenario.disturbance.model not in DISTURBANCE_MODELS:
        _fail(source, "disturbance.model", f"must be one of {', '.join(DISTURBANCE_MODELS)}, "
                                           f"got {scenario.disturbance.model!r}")
    _positive(source, "disturbance.scale", scenario.disturbance.scale, strict=False)
    if scenario.controller.law not in LAWS:
        _fail(source, "controller.law", f"must be one of {', '.join(LAWS)}, "
                                        f"got {scenario.controller.law!r}")
    if scenario.controller.ndob and scenario.robot.r == 0:
        _fail(source, "controller.ndob", "the composite law eq (11)-(13) needs robot.r != 0: "
                                         "mu = -g^-1 C and det g = r (reading R3); set ndob = false "
                                         "or r > 0")
    gains = scenario.gains
    for key in ("k1", "k2", "k3", "kD", "ktheta"):
        _positive(source, f"gains.{key}", getattr(gains, key), strict=False)
    _positive(source, "gains.kL", gains.kL)
    _positive(source, "gains.T", gains.T)
    norm = scenario.normaliser
    _positive(source, "normaliser.E", norm.E)
    if norm.E * norm.slope < 2:
        _fail(source, "normaliser.slope", f"must be >= 2 / E = {2 / norm.E:g} so that "
                                          f"n'(0) = 1 is reachable, got {norm.slope!r}")
    _positive(source, "observer.L", scenario.observer.L)
    for i, c in enumerate(scenario.observer.C):
        _positive(source, f"observer.C[{i}]", c, strict=False)
