"""The components a scenario can choose: built-in ones and those of installed packages.

Packages add laws, paths and plants through the entry-point groups
``wmrgen.laws``, ``wmrgen.paths`` and ``wmrgen.plants`` (``docs/EXTENDING.md``); wmrgen declares its own the
same way in its ``pyproject.toml``. Built-ins and plug-ins pass the same
protocol check; a plug-in that fails it (or fails to import) is skipped, so a
broken package cannot stop the rest of the toolkit, and said where it matters: by
the scenario that asks for it, and by ``wmrgen keys``. A plug-in that is taken has
its code behind one guard (:mod:`._plugin`): a mistake in it is one line.
"""

from __future__ import annotations

import importlib
import keyword
import warnings
from importlib.metadata import entry_points

import casadi as ca
import numpy as np

from ..errors import ComponentError
from ..spec import CORE_SIGNALS, Parameter, Signal
from ._component import Candidate, Law, Path, Plant, State
from ._plugin import Origin, described, guarded, import_fault, load_fault, object_fault
from .laws import BoundedFuzzyBackstepping, Composite, ConventionalBackstepping, PointLaw
from .paths import Circle, ExpressionPath, Lemniscate, Line, Waypoints
from .plants import Actuated, Dynamic, Kinematic, Mujoco

LAW_GROUP = "wmrgen.laws"
PATH_GROUP = "wmrgen.paths"
PLANT_GROUP = "wmrgen.plants"
#: Tables a law's parameters may not use: they belong to the loop's own keys.
RESERVED_SECTIONS = ("time", "robot", "disturbance", "controller", "path", "observer", "plant")
#: Names a law's signal may not take: the core signals, the names of the generated
#: functions' inputs and outputs, and C keywords (signals become C struct fields).
RESERVED_SIGNALS = ({s.name for part in CORE_SIGNALS for s in part}
                    | {"u", "e", "ref", "d_hat", "z", "z_next", "pose", "q", "p", "X", "y", "k"}
                    | {"auto", "char", "const", "double", "float", "int", "long", "return",
                       "short", "signed", "sizeof", "static", "struct", "unsigned", "void"})


def _fail(message: str):
    raise ComponentError(message)


def _probe(test, parameters, what: str) -> None:
    """A rule or constraint must work on floats, numpy arrays and CasADi symbols alike
    (a list parameter's value is a tuple of its elements)."""
    for sample in (1.0, np.ones(3), ca.SX.sym("x")):
        values = [tuple([sample] * len(p.default)) if p.kind == "list" else sample
                  for p in parameters]
        try:
            np.asarray(test(*values))
        except Exception as exc:  # noqa: BLE001 -- the component's mistake, said in one line
            _fail(f"{what} does not work on {type(sample).__name__} values "
                  f"({described(exc)}); write it with arithmetic and comparisons only, "
                  "elementwise")


def _check_parameters(component, base: type) -> None:
    params = component.parameters
    if not isinstance(params, tuple) or not all(isinstance(p, Parameter) for p in params):
        _fail("parameters must be a tuple of wmrgen.components.Parameter")
    symbols = [e.symbol for p in params for e in p.entries()]  # runtime ones
    if len(set(symbols)) != len(symbols):
        _fail(f"two parameters share a symbol: {sorted(symbols)}")
    for p in params:
        if base is Path and (p.section != "path" or p.name == "kind"):
            _fail(f"path parameter {p.key} must be in the [path] table (and not be its kind)")
        if base is Plant and (p.section != "plant" or p.name == "kind"):
            _fail(f"plant parameter {p.key} must be in the [plant] table (and not be its kind)")
        if base is Law and p.section in RESERVED_SECTIONS:
            _fail(f"law parameter {p.key} may not use the [{p.section}] table")
        if p.role == "runtime" and p.kind not in ("number", "list"):
            _fail(f"runtime parameter {p.key} must be a number or a list of numbers")
        if p.role != "runtime" and (base in (Law, Plant) or p.kind == "choice"):
            _fail(f"parameter {p.key} must be runtime (a path may declare structural keys and "
                  "settings too, not choices)")
        _probe(p.rule.test, [Parameter(p.key, 1.0)], f"the rule of {p.key}")
    declared = {p.key: p for p in (*_loop_parameters(), *params)}
    for constraint in component.constraints:
        missing = [k for k in constraint.keys if k not in declared]
        if missing:
            _fail(f"a constraint names {missing[0]}, which neither the component nor the loop "
                  "declares")
        _probe(constraint.test, [declared[k] for k in constraint.keys],
               f"the constraint {constraint.text!r}")


def _check_signals(component, source: str) -> None:
    if not isinstance(component.signals, (tuple, list)) or not all(
            isinstance(s, Signal) and s.source == source for s in component.signals):
        _fail(f"signals must be a tuple of wmrgen.components.Signal with source {source!r}")
    names = [s.name for s in component.signals]
    reserved = [n for n in names if n in RESERVED_SIGNALS or keyword.iskeyword(n)]
    if reserved:
        _fail(f"signal name {reserved[0]!r} is reserved (core signals, generated inputs and "
              "outputs, C keywords)")
    if len(set(names)) != len(names):
        _fail(f"two signals share a name: {names}")


def _check_plant(plant: Plant) -> None:
    _check_signals(plant, "plant")
    if not isinstance(plant.states, (tuple, list)) or not all(isinstance(s, State)
                                                              for s in plant.states):
        _fail("states must be a tuple of wmrgen.components.State")


def _check_law(law: Law) -> None:
    _check_signals(law, "law")
    if not isinstance(law.states, (tuple, list)) or not all(isinstance(s, State)
                                                            for s in law.states):
        _fail("states must be a tuple of wmrgen.components.State")
    names = [s.name for s in law.states]
    taken = {s.name for s in law.signals} | RESERVED_SIGNALS
    clash = [n for n in names if n in taken or not n.isidentifier() or keyword.iskeyword(n)]
    if clash or len(set(names)) != len(names):
        _fail(f"state name {(clash or names)[0]!r} clashes with a signal, a generated name or "
              "another state (states are recorded as signals of their names)")
    if not isinstance(law.candidates, (tuple, list)) or not all(
            isinstance(c, Candidate) and callable(c.lyapunov) and (c.claim is None or callable(c.claim))
            for c in law.candidates):
        _fail("candidates must be a tuple of wmrgen.components.Candidate (callable lyapunov, "
              "claim callable or None)")


def _instance(obj, base: type):
    """The component behind an entry point's object, checked against the protocol."""
    component = obj() if isinstance(obj, type) else obj
    if not isinstance(component, base):
        _fail(f"{component!r} is not a wmrgen.components.{base.__name__}")
    name = getattr(component, "name", "")
    if not (isinstance(name, str) and name and all(ch.isalnum() or ch in "_-" for ch in name)):
        _fail(f"name must be a non-empty string of letters, digits, '_' or '-', got {name!r}")
    if not isinstance(component.description, str):
        _fail("description must be a string")
    method = {Law: "control", Path: "position"}.get(base)  # a plant's defaults are eq (1)'s
    if method and getattr(type(component), method) is getattr(base, method):
        _fail(f"{name} does not define {method}()")
    _check_parameters(component, base)
    if base is Law:
        _check_law(component)
    if base is Plant:
        _check_plant(component)
    return component


def _loop_parameters() -> tuple[Parameter, ...]:
    """Keys the loop and its fixed components declare (no plug-in may redeclare them)."""
    from . import _plant, _time
    from ._observer import NDOB
    from ._shaping import SHAPING, CommandShaper
    from .laws import COMPENSATE
    return (_time.T_END, _time.DT, _time.CONTROL, _plant.R, _plant.INITIAL_POSE,
            _plant.DISTURBANCE_MODEL, _plant.DISTURBANCE_SCALE, COMPENSATE,
            *Composite.parameters, *NDOB.parameters, SHAPING, *CommandShaper.parameters)


class Registry:
    """Components of one kind by name: the built-ins, then installed plug-ins.

    A plug-in that cannot be imported or fails the protocol is skipped, its reason kept
    in ``skipped`` (one line naming it) under its entry point's name and, when known,
    its component's: a scenario that asks for it says why (``Registry.get``, the
    scenario's check), and :meth:`warn_skipped` warns of each once, where the list of
    components is shown (``wmrgen keys``). Other commands say nothing of it."""

    def __init__(self, base: type, group: str, builtins: tuple):
        self.base, self.group, self.kind = base, group, base.__name__.lower()
        self._builtins = {c.name: c for c in (_instance(b, base) for b in builtins)}
        self._all: dict | None = None
        self._skipped: dict[str, str] = {}  # entry point or component name -> why
        self._warned: set[str] = set()

    def builtin(self) -> dict:
        return dict(self._builtins)

    def all(self) -> dict:
        """Every component by name, plug-ins loaded on first use."""
        if self._all is None:
            found = dict(self._builtins)
            owners = {p.key: (p, "the loop") for p in _loop_parameters()}
            for name, component in found.items():
                owners.update({p.key: (p, f"the built-in {self.kind} {name!r}")
                               for p in component.parameters})
            self._skipped = {}
            for point in entry_points(group=self.group):
                self._take(point, found, owners)
            self._all = found
        return self._all

    def _take(self, point, found: dict, owners: dict) -> None:
        """Add the component of entry point ``point`` to ``found``, or record why not."""
        origin = Origin.of(point, self.kind)
        try:
            importlib.import_module(origin.module)
        except Exception as exc:  # noqa: BLE001 -- a plug-in's error is the plug-in's
            self._skipped[point.name] = import_fault(origin, exc)
            return
        try:
            obj = point.load()
        except Exception as exc:  # noqa: BLE001 -- as above
            self._skipped[point.name] = object_fault(origin, exc)
            return
        component = None
        try:
            component = _instance(obj, self.base)
            if self._builtin_listed(component, found):
                return
            self._admit(component, origin, found, owners)
        except Exception as exc:  # noqa: BLE001 -- as above
            why = load_fault(origin, exc)
            self._skipped[point.name] = why
            if component is not None:
                self._skipped.setdefault(component.name, why)
            return
        found[component.name] = guarded(component, origin)

    @property
    def skipped(self) -> dict[str, str]:
        """Why each skipped plug-in was skipped (one line), by entry point and component
        name."""
        self.all()
        return self._skipped

    @staticmethod
    def _builtin_listed(component, found: dict) -> bool:
        """A built-in listed in wmrgen's own entry points."""
        return component.name in found and type(found[component.name]) is type(component)

    def _admit(self, component, origin: Origin, found: dict, owners: dict) -> None:
        """Refuse a plug-in whose name or keys another component has, naming that one;
        then record its keys as its own."""
        if component.name in found:
            holder = getattr(found[component.name], "_wmrgen_origin", None) or \
                f"the built-in {self.kind}"
            _fail(f"the name {component.name!r} is taken by {holder}; choose another name")
        if self.base in (Law, Plant):  # law and plant keys are global; [path] keys belong to a kind
            for p in component.parameters:
                if p.key in owners and owners[p.key][0] is not p:
                    _fail(f"parameter {p.key} is already declared by {owners[p.key][1]}; "
                          "share its Parameter object instead of declaring it again "
                          "(docs/EXTENDING.md, 'Parameters')")
            owners.update({p.key: (p, str(origin)) for p in component.parameters})

    def warn_skipped(self) -> None:
        """Warn of each skipped plug-in once per process."""
        for why in dict.fromkeys(self.skipped.values()):
            self._warn_once(why)

    def _warn_once(self, why: str) -> None:
        if why not in self._warned:
            self._warned.add(why)
            warnings.warn(why, RuntimeWarning, stacklevel=3)

    def names(self) -> tuple[str, ...]:
        return tuple(self.all())

    def get(self, name: str):
        """The component ``name``; where a skipped plug-in wanted that name too (it was
        taken), a warning says so once: the scenario runs the other component."""
        found, skipped = self.all(), self.skipped
        if name in found:
            if name in skipped:
                self._warn_once(skipped[name])
            return found[name]
        if name in skipped:
            raise KeyError(skipped[name])
        raise KeyError(f"no {self.kind} named {name!r} (known: {', '.join(found)}; plug-ins "
                       f"register in the entry-point group {self.group}{self.skipped_note()})")

    def skipped_note(self) -> str:
        """``; skipped ...: NAMES`` when plug-ins of this group were skipped, else empty."""
        return (f"; skipped plug-ins, `wmrgen keys` says why: {', '.join(self.skipped)}"
                if self.skipped else "")


LAWS = Registry(Law, LAW_GROUP, (BoundedFuzzyBackstepping, ConventionalBackstepping, PointLaw))
PATHS = Registry(Path, PATH_GROUP, (Circle, Line, Lemniscate, Waypoints, ExpressionPath))
PLANTS = Registry(Plant, PLANT_GROUP, (Kinematic, Actuated, Dynamic, Mujoco))
