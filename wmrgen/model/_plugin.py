"""Plug-in code behind one guard: what a mistake in it gives is one line.

The registry wraps every method wmrgen calls on a plug-in's component (``control``,
``position``, a plant's ``rate`` ..., its candidates' ``lyapunov`` and ``claim``) in
:func:`guarded`. An exception escaping one becomes a
:class:`~wmrgen.errors.ComponentError` naming the plug-in, the function, the line of
the plug-in's code that raised, the mistake and its fix. The mistakes a graph makes
likely have their own words: a Python ``if`` or ``float()`` on a CasADi symbol (the
function is traced once, with symbols for the numbers) and a parameter read that
the component does not declare. wmrgen's own errors (``InvalidValue`` from
``validate``) pass unchanged.

CasADi answers ``float(symbol)`` (and so ``math.sin(symbol)``) with nan instead of an
error; while a guarded function runs, on its thread, it raises
:class:`~wmrgen.errors.SymbolWithoutValue` instead. Outside plug-in code CasADi
behaves as ever.
"""

from __future__ import annotations

import functools
import re
import threading
from dataclasses import dataclass, replace

import casadi as ca

from ..errors import ComponentError, SymbolWithoutValue, UndeclaredParameter, WmrgenError
from ._component import Component, EstimationError, Law, Path, Plant, Sector, Term

#: The methods wmrgen calls on a component of each kind (``docs/EXTENDING.md``).
CALLED = {
    Law: ("control", "initial_state", "state_rate", "state_update", "velocity_parts",
          "validate"),
    Path: ("position", "shape", "configured", "resolve", "validate"),
    Plant: ("initial_state", "achieved", "rate", "held", "recorded", "mode_constraints",
            "validate"),
}
#: Where the docs say how to write the code inside a component.
INSIDE = "docs/EXTENDING.md, 'Python inside a component'"
#: Longest exception text quoted [characters]: the line stays readable on a terminal.
MAX_QUOTED = 300
#: Mistakes of Python on CasADi symbols: words of CasADi's or Python's error, the
#: mistake, its fix.
SYMBOL_MISTAKES = (
    (("truth value",),
     "a Python if, while, and, or, not, min() or max() asked a CasADi symbol whether it is "
     "true",
     "the function is traced once with symbols, not run with numbers: write the choice into "
     "the graph with ca.if_else(condition, a, b), ca.fmin, ca.fmax, ca.logic_and or "
     f"ca.logic_or ({INSIDE})"),
    (("to_int", "interpreted as an integer", "indices must be integers"),
     "an integer asked of a CasADi symbol (int(), range(), a list index)",
     "counts and indices are fixed when the graph is traced: choose between values with "
     f"ca.if_else ({INSIDE})"),
)
FLOAT_MISTAKE = (
    "a Python number asked of a CasADi symbol (float(), math.sin, math.exp, numpy's float "
    "arrays)",
    "the function is traced once with symbols, not run with numbers: use CasADi's functions "
    f"(ca.sin, ca.exp, ca.fabs, ca.fmax ...) ({INSIDE})")


@dataclass(frozen=True)
class Origin:
    """Where a plug-in's component comes from: its kind (``law``, ``path``, ``plant``),
    its entry point's name and value (``module:object``), and its package."""

    kind: str
    name: str
    value: str
    package: str = ""

    @classmethod
    def of(cls, point, kind: str) -> Origin:
        dist = getattr(point, "dist", None)
        package = f"{dist.name} {dist.version}" if dist is not None else ""
        return cls(kind, point.name, point.value, package)

    @property
    def distribution(self) -> str:
        """The package's name, or the entry point's module when it is not known."""
        return self.package.partition(" ")[0] or self.module

    @property
    def module(self) -> str:
        return self.value.partition(":")[0].strip()

    def __str__(self) -> str:
        package = f", package {self.package}" if self.package else ""
        return f"plug-in {self.kind} {self.name!r} ({self.value}{package})"


# -- the guard -------------------------------------------------------------------------
_calls = threading.local()  # .depth: guarded calls running on this thread
_float_of_sx = ca.SX.__float__


def _checked_float(x) -> float:
    if getattr(_calls, "depth", 0) and x.is_scalar() and not x.is_constant():
        raise SymbolWithoutValue(f"float() of the CasADi symbol {str(x)[:60]}")
    return _float_of_sx(x)


ca.SX.__float__ = _checked_float


def guarded(component: Component, origin: Origin) -> Component:
    """``component`` with the methods wmrgen calls (and its candidates' functions)
    behind the guard; the same object."""
    if getattr(component, "_wmrgen_origin", None) is not None:
        return component
    component._wmrgen_origin = origin
    guard = _Guard(origin, type(component))
    for base, methods in CALLED.items():
        if isinstance(component, base):
            for method in methods:
                setattr(component, method, guard(getattr(component, method),
                                                 f"{guard.owner}.{method}()"))
    if isinstance(component, Law):
        component.candidates = tuple(guard.candidate(c) for c in component.candidates)
    return component


class _Guard:
    """Wraps the functions of one plug-in's component."""

    def __init__(self, origin: Origin, cls: type):
        self.origin, self.owner = origin, cls.__name__
        #: Top-level modules of the plug-in's code (its frames name the failing line).
        self.modules = {origin.module.partition(".")[0],
                        cls.__module__.partition(".")[0]} - {"wmrgen"}

    def candidate(self, candidate):
        def label(function, role):
            name = getattr(function, "__qualname__", role)
            return f"the {role} of candidate {candidate.name!r}, {name}()"
        claim = candidate.claim
        return replace(candidate,
                       lyapunov=self(candidate.lyapunov, label(candidate.lyapunov, "lyapunov")),
                       claim=None if claim is None else self(claim, label(claim, "claim")))

    def __call__(self, function, label: str):
        @functools.wraps(function)
        def call(*args, **kwargs):
            _calls.depth = getattr(_calls, "depth", 0) + 1
            try:
                result = function(*args, **kwargs)
            except (UndeclaredParameter, SymbolWithoutValue) as exc:
                raise ComponentError(self.fault(label, exc)) from exc
            except WmrgenError:
                raise  # wmrgen's own words (validate's InvalidValue, an inner guard's line)
            except Exception as exc:  # noqa: BLE001 -- the plug-in's mistake, in one line
                raise ComponentError(self.fault(label, exc)) from exc
            finally:
                _calls.depth -= 1
            return self._result(result, label)
        return call

    def _result(self, result, label: str):
        """``result`` with the plug-in's code it holds guarded too: the path a
        ``configured()`` returns, the sector functions and weights of a claim's terms."""
        if isinstance(result, Component):
            return guarded(result, self.origin)
        if isinstance(result, (list, tuple)) and result and all(isinstance(t, Term)
                                                               for t in result):
            return type(result)(replace(t, sign=self._sign(t, label)) for t in result)
        return result

    def _sign(self, term: Term, label: str):
        sign, of = term.sign, f"of term {term.name!r} in {label}"
        if isinstance(sign, Sector):
            argument = sign.argument and self(sign.argument, f"the sector argument {of}")
            return replace(sign, function=self(sign.function, f"the sector function {of}"),
                           argument=argument)
        if isinstance(sign, EstimationError):
            return replace(sign, weight=self(sign.weight, f"the estimation weight {of}"))
        return sign

    def fault(self, label: str, exc: Exception) -> str:
        reason, fix = _diagnosis(exc, self.owner, "of candidate" in label)
        where = _where(exc, self.modules)
        return f"{self.origin}: {label}{where}: {reason}; {fix or _own_mistake(where)}"


# -- the words -----------------------------------------------------------------------------
def _diagnosis(exc: Exception, owner: str, candidate: bool) -> tuple[str, str]:
    """(the mistake, its fix) of an exception out of the code of the class ``owner``
    (``candidate``: out of one of its candidates' functions)."""
    if isinstance(exc, UndeclaredParameter):
        where = f"{owner}.parameters" + (" or the candidate's parameters" if candidate else "")
        return (f"reads parameter {exc.key!r}, which no component of this graph declares",
                f"add its Parameter to {where} (a key another component declares: share that "
                "component's Parameter object; docs/EXTENDING.md, 'Parameters')")
    if isinstance(exc, SymbolWithoutValue):
        return FLOAT_MISTAKE
    text = str(exc)
    for words, mistake, fix in SYMBOL_MISTAKES:
        if any(w in text for w in words):
            return mistake, fix
    return f"raised {described(exc)}", ""


def described(exc: BaseException) -> str:
    """``Type: message`` on one line (CasADi's source locations dropped, cut to
    :data:`MAX_QUOTED` characters)."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    text = re.sub(r"\.\.\./casadi/\S+:\d+: ", "", text)
    if len(text) > MAX_QUOTED:
        text = text[:MAX_QUOTED] + " …"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _own_mistake(where: str) -> str:
    return "the mistake is in the plug-in's code" + (" at that line" if where else "")


def _where(exc: BaseException, modules: set) -> str:
    """`` at FILE:LINE`` of the innermost frame of the plug-in's own code in the
    traceback of ``exc`` (empty when none is)."""
    found, tb = None, exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_globals.get("__name__", "").partition(".")[0] in modules:
            found = tb
        tb = tb.tb_next
    return f" at {found.tb_frame.f_code.co_filename}:{found.tb_lineno}" if found else ""


def import_fault(origin: Origin, exc: Exception) -> str:
    """The line of a plug-in whose module raised when it was imported."""
    missing = getattr(exc, "name", None) if isinstance(exc, ModuleNotFoundError) else None
    own = origin.module.partition(".")[0]
    if missing and missing.partition(".")[0] == own:
        fix = f"its module is not installed: reinstall or uninstall {origin.distribution}"
    else:
        fix = (f"install {missing!r}, which it imports," if missing else "fix the module") + \
            f" or uninstall {origin.distribution}"
    return (f"{origin} was skipped: import failed{_where(exc, {own})}: {described(exc)}; "
            f"{fix}")


def object_fault(origin: Origin, exc: Exception) -> str:
    """The line of a plug-in whose module imports but lacks its entry point's object."""
    return (f"{origin} was skipped: its module has no such object ({described(exc)}); "
            f"correct the entry point of {origin.distribution}")


def load_fault(origin: Origin, exc: Exception) -> str:
    """The line of a plug-in whose object does not make a component wmrgen takes."""
    if isinstance(exc, ComponentError):
        return f"{origin} was skipped: {exc}"
    where = _where(exc, {origin.module.partition(".")[0]})
    return (f"{origin} was skipped: making its component raised{where} {described(exc)}; "
            f"{_own_mistake(where)}")
