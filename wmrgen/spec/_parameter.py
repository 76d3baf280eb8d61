"""The declaration of one scenario parameter, its range rule, and cross-key constraints.

A rule or constraint is a plain Python expression over its values (``x > 0``,
``E * slope >= 2``), so the same test runs on a float (a scenario file), a
numpy array (every run of a sweep at once) and a CasADi symbol (the check
compiled into exported C).
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from typing import Any, Callable

from ..errors import Rejected

#: What a parameter is to the generated code.
#: ``runtime``: a number in the parameter vector p (changing it never rebuilds);
#: ``structural``: a choice that shapes the graph (one build per combination);
#: ``setting``: used outside the graph (horizon, initial pose, labels).
ROLES = ("runtime", "structural", "setting")


@dataclass(frozen=True)
class Rule:
    """A range rule of a number (applied to each element of a list)."""

    text: str  # as the documentation shows it, e.g. "> 0"
    test: Callable[[Any], Any]  # x -> truth; works on floats, numpy arrays and SX
    #: The closed bounds of the values the rule allows (None: unbounded on that side):
    #: an FMU's min and max. "> 0" has low 0 (0 itself is then refused by the test).
    low: float | None = None
    high: float | None = None

    def holds(self, value) -> bool:
        return bool(self.test(value))


#: Largest finite double: no finite value is beyond it, NaN fails every comparison.
DBL_MAX = sys.float_info.max
#: Finiteness, the rule of a number with no range of its own. A scenario's numbers
#: are refused when not finite before any rule runs; the sweep's arrays and the
#: exported C's check of each field (WMR_ERR_PARAM_NOT_FINITE) apply it as it stands.
FINITE = Rule("finite", lambda x: abs(x) <= DBL_MAX)
POSITIVE = Rule("> 0", lambda x: x > 0, low=0.0)
NONNEGATIVE = Rule(">= 0", lambda x: x >= 0, low=0.0)
NONZERO = Rule("!= 0", lambda x: x != 0)


@dataclass(frozen=True)
class Entry:
    """One scalar of the runtime vector: a number, or element ``index`` of a list."""

    parameter: "Parameter"
    index: int | None = None

    @property
    def name(self) -> str:
        """The key as a scenario, a sweep or a box names it: ``gains.kD``, ``observer.C[1]``."""
        key = self.parameter.key
        return key if self.index is None else f"{key}[{self.index}]"

    @property
    def symbol(self) -> str:
        """Short mathematical name (generated code, printed formulas): ``kD``, ``C_1``."""
        base = self.parameter.symbol
        return base if self.index is None else f"{base}_{self.index}"

    @property
    def c_name(self) -> str:
        """Identifier in exported C: ``gains_kD``, ``observer_C_1``."""
        return self.name.replace(".", "_").replace("[", "_").replace("]", "")


@dataclass(frozen=True)
class Parameter:
    """One scenario key, declared by the component that uses it.

    The type follows the default: a float is a number, a tuple of floats a list
    of that many numbers, a bool true/false, a str one of ``choices`` (or free
    text without them). With ``items`` set, the value is a list of any length
    from ``min_items`` to ``max_items``: of numbers (``items="number"``) or of
    points ``[x, y]`` (``items="point"``); such a parameter is never runtime.
    """

    key: str  # "section.name" in the TOML file
    default: Any
    unit: str = "-"
    meaning: str = ""
    equation: str = ""  # the paper's equation or reading, e.g. "eq (6)"
    rule: Rule = FINITE
    role: str = "runtime"
    symbol: str = ""  # defaults to the key's last part
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] = ()
    items: str = ""  # "number" or "point": a list of any length (see the class docstring)
    min_items: int = 0
    max_items: int = 0

    def __post_init__(self):
        section, dot, name = self.key.partition(".")
        if not (dot and section.isidentifier() and name.isidentifier()):
            raise ValueError(f"parameter key {self.key!r} must be 'section.name'")
        if self.role not in ROLES:
            raise ValueError(f"{self.key}: role must be one of {ROLES}, got {self.role!r}")
        if isinstance(self.default, int) and not isinstance(self.default, bool):
            object.__setattr__(self, "default", float(self.default))  # 3 means 3.0
        elif isinstance(self.default, (tuple, list)):
            object.__setattr__(self, "default", tuple(
                float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                for v in self.default))
        if not self.symbol:
            object.__setattr__(self, "symbol", name)
        if self.items and (self.items not in ("number", "point") or self.role == "runtime"):
            raise ValueError(f"{self.key}: items must be 'number' or 'point', and such a list "
                             "is structural or a setting, not runtime")
        if not callable(self.choices):  # choices given late (registries) are checked when used
            try:
                self.convert(self.default)  # a declaration's own default must be valid
            except Rejected as exc:
                where = "" if exc.index is None else f"[{exc.index}]"
                raise Rejected(f"{self.key}{where}: the declared default {exc.reason}",
                               exc.index) from None

    @property
    def section(self) -> str:
        return self.key.partition(".")[0]

    @property
    def name(self) -> str:
        return self.key.partition(".")[2]

    @property
    def kind(self) -> str:
        """``number``, ``list``, ``sequence`` (any length), ``flag``, ``choice`` or ``text``."""
        if self.items:
            return "sequence"
        if isinstance(self.default, bool):
            return "flag"
        if isinstance(self.default, float):
            return "number"
        if isinstance(self.default, tuple):
            return "list"
        if isinstance(self.default, str):
            return "choice" if self.choices else "text"
        raise TypeError(f"{self.key}: unsupported default {self.default!r}")

    def allowed(self) -> tuple[str, ...]:
        return self.choices() if callable(self.choices) else self.choices

    def entries(self) -> list[Entry]:
        """Scalars this parameter contributes to the runtime vector (none unless runtime)."""
        if self.role != "runtime":
            return []
        if self.kind == "list":
            return [Entry(self, i) for i in range(len(self.default))]
        return [Entry(self)]

    def type_text(self) -> str:
        """The value's type as the documentation states it."""
        kind = self.kind
        if kind == "list":
            return f"list of {len(self.default)} numbers"
        if kind == "sequence":
            what = "numbers" if self.items == "number" else "points [x, y]"
            return f"list of {self.min_items} to {self.max_items} {what}"
        if kind == "choice":
            return "one of " + ", ".join(f'"{c}"' for c in self.allowed())
        return {"number": "number", "flag": "true or false", "text": "text"}[kind]

    def convert(self, value):
        """``value`` checked against the type and rule; raises :class:`Rejected`."""
        kind = self.kind
        if kind == "flag":
            if not isinstance(value, bool):
                raise Rejected(f"must be true or false, got {shown(value)}")
            return value
        if kind in ("choice", "text"):
            if not isinstance(value, str):
                raise Rejected(f"must be a string, got {shown(value)}")
            allowed = self.allowed()
            if allowed and value not in allowed:
                raise Rejected(f"must be one of {', '.join(allowed)}, got {shown(value)}")
            return value
        if kind == "list":
            if not isinstance(value, (list, tuple)) or len(value) != len(self.default):
                raise Rejected(f"must be a list of {len(self.default)} numbers, got {shown(value)}")
            return tuple(self._number(v, i) for i, v in enumerate(value))
        if kind == "sequence":
            return self._sequence(value)
        return self._number(value, None)

    def _sequence(self, value) -> tuple:
        if not isinstance(value, (list, tuple)) or not (
                self.min_items <= len(value) <= self.max_items):
            raise Rejected(f"must be a {self.type_text()}, got {shown(value)}")
        if self.items == "number":
            return tuple(self._number(v, i) for i, v in enumerate(value))
        points = []
        for i, point in enumerate(value):
            if not isinstance(point, (list, tuple)) or len(point) != 2:
                raise Rejected(f"must be a point [x, y], got {shown(point)}", i)
            points.append((self._number(point[0], i), self._number(point[1], i)))
        return tuple(points)

    def _number(self, value, index: int | None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise Rejected(f"must be a number, got {shown(value)}", index)
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise Rejected(f"must be a finite double-precision number, got {shown(value)}", index)
        if not self.rule.holds(number):
            raise Rejected(f"must be {self.rule.text}, got {shown(value)}", index)
        return number


def choice(key: str, default: str, choices, meaning: str, equation: str = "") -> Parameter:
    """A structural choice among named alternatives (``choices`` may be a callable)."""
    return Parameter(key, default, meaning=meaning, equation=equation, role="structural",
                     choices=choices)


@dataclass(frozen=True)
class Constraint:
    """A rule over several keys, e.g. ``E * slope >= 2``.

    ``test(*values)`` takes the values of ``keys`` in order; ``message(*values)``
    says what is wrong, for the key ``reported`` (the last of ``keys`` unless
    given) in the error.
    """

    keys: tuple[str, ...]
    test: Callable[..., Any]
    message: Callable[..., str]
    text: str  # as the documentation shows it
    reported: str = ""

    def __post_init__(self):
        if not self.reported:
            object.__setattr__(self, "reported", self.keys[-1])


def entries_of(parameters) -> list[Entry]:
    """The runtime entries of ``parameters``, in order."""
    return [entry for p in parameters for entry in p.entries()]


def slices(parameters):
    """(parameter, start, stop) of each runtime parameter in the vector of ``parameters``."""
    start = 0
    for p in parameters:
        stop = start + len(p.entries())
        yield p, start, stop
        start = stop


_ELEMENT = re.compile(r"^(\w+\.\w+)\[(\d+)\]$")


def split_element(name: str) -> tuple[str, int | None]:
    """``"observer.C[1]"`` -> ``("observer.C", 1)``; a plain key -> ``(key, None)``."""
    match = _ELEMENT.match(name)
    return (match.group(1), int(match.group(2))) if match else (name, None)


#: Longest value echoed in an error message.
SHOWN = 60


def shown(value) -> str:
    text = repr(value)
    return text if len(text) <= SHOWN else text[:SHOWN] + f"... ({len(text)} characters)"

