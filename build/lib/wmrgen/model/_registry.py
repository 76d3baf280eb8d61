"""The components a scenario can choose: built-in ones and those of installed packages.

Packages add laws and paths through the entry-point groups ``wmrgen.laws``
and ``wmrgen.paths`` (``docs/EXTENDING.md``). Built-ins and plug-ins pass the
same protocol check; a plug-in that fails it is skipped with a warning naming
its entry point, so a broken package cannot stop the rest of the toolkit.
"""

from __future__ import annotations

import warnings
from importlib.metadata import entry_points

from ..spec import CORE_SIGNALS, Parameter, Signal
from ._component import Candidate, Law, Path
from .laws import BoundedFuzzyBackstepping, ConventionalBackstepping
from .paths import Circle, Line

LAW_GROUP = "wmrgen.laws"
PATH_GROUP = "wmrgen.paths"
#: Sections a law's parameters may not use: they belong to the loop's own keys.
RESERVED_SECTIONS = ("time", "robot", "disturbance", "controller", "path")
_CORE_SIGNAL_NAMES = {s.name for part in CORE_SIGNALS for s in part}


class ComponentError(TypeError):
    """A component that does not follow the protocol of ``docs/EXTENDING.md``."""


def _instance(obj, base: type, origin: str):
    component = obj() if isinstance(obj, type) else obj
    if not isinstance(component, base):
        raise ComponentError(f"{origin}: {component!r} is not a wmrgen.components.{base.__name__}")
    name = getattr(component, "name", "")
    if not (isinstance(name, str) and name and all(ch.isalnum() or ch in "_-" for ch in name)):
        raise ComponentError(f"{origin}: name must be a non-empty string of letters, digits, "
                             f"'_' or '-', got {name!r}")
    method = "control" if base is Law else "position"
    if getattr(type(component), method) is getattr(base, method):
        raise ComponentError(f"{origin}: {name} does not define {method}()")
    params = component.parameters
    if not isinstance(params, tuple) or not all(isinstance(p, Parameter) for p in params):
        raise ComponentError(f"{origin}: parameters must be a tuple of wmrgen.components.Parameter")
    for p in params:
        if base is Path and p.section != "path":
            raise ComponentError(f"{origin}: path parameter {p.key} must be in the [path] table")
        if base is Law and p.section in RESERVED_SECTIONS:
            raise ComponentError(f"{origin}: law parameter {p.key} may not use the "
                                 f"[{p.section}] table")
        if p.role != "runtime":
            raise ComponentError(f"{origin}: parameter {p.key} must be a runtime number or list")
    if base is Law:
        _check_law(component, origin)
    return component


def _check_law(law: Law, origin: str) -> None:
    if not all(isinstance(s, Signal) for s in law.signals):
        raise ComponentError(f"{origin}: signals must be a tuple of wmrgen.components.Signal")
    clash = [s.name for s in law.signals if s.name in _CORE_SIGNAL_NAMES]
    if clash:
        raise ComponentError(f"{origin}: signal {clash[0]!r} is a core signal of every run")
    if not all(isinstance(c, Candidate) for c in law.candidates):
        raise ComponentError(f"{origin}: candidates must be a tuple of wmrgen.components.Candidate")


class Registry:
    """Components of one kind by name: the built-ins, then installed plug-ins."""

    def __init__(self, base: type, group: str, builtins: tuple):
        self.base, self.group = base, group
        self._builtins = {c.name: c for c in (_instance(b, base, "wmrgen") for b in builtins)}
        self._all: dict | None = None

    def builtin(self) -> dict:
        return dict(self._builtins)

    def all(self) -> dict:
        """Every component by name, plug-ins loaded on first use."""
        if self._all is None:
            found = dict(self._builtins)
            for point in entry_points(group=self.group):
                origin = f"entry point {point.name!r} ({point.value}) of group {self.group}"
                try:
                    component = _instance(point.load(), self.base, origin)
                except Exception as exc:  # a plug-in's import error is the plug-in's, not ours
                    warnings.warn(f"skipping {origin}: {exc}", RuntimeWarning, stacklevel=2)
                    continue
                if component.name in found and found[component.name] is not component:
                    warnings.warn(f"skipping {origin}: the name {component.name!r} is taken",
                                  RuntimeWarning, stacklevel=2)
                    continue
                found[component.name] = component
            self._all = found
        return self._all

    def names(self) -> tuple[str, ...]:
        return tuple(self.all())

    def get(self, name: str):
        try:
            return self.all()[name]
        except KeyError:
            raise KeyError(f"no {self.base.__name__.lower()} named {name!r} (known: "
                           f"{', '.join(self.all())}; plug-ins register in the entry-point "
                           f"group {self.group})") from None


LAWS = Registry(Law, LAW_GROUP, (BoundedFuzzyBackstepping, ConventionalBackstepping))
PATHS = Registry(Path, PATH_GROUP, (Circle, Line))
