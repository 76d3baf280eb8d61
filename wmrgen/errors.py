"""Every error wmrgen raises on purpose, under one base, :class:`WmrgenError`.

A message is one sentence a user can act on: it names the file, the key or
the cause. ``except wmrgen.errors.WmrgenError`` catches them all; each class
also derives from the built-in exception its kind of fault has always been
(a bad value is a ``ValueError``, a failed build a ``RuntimeError``), so code
that catches those keeps working. No imports: every layer may raise these.
"""

from __future__ import annotations


class WmrgenError(Exception):
    """Base of every error wmrgen raises on purpose."""


# -- specification, components, scenarios -------------------------------------------
class Rejected(WmrgenError, ValueError):
    """A value a parameter does not accept: ``reason``, and the list ``index`` it concerns."""

    def __init__(self, reason: str, index: int | None = None):
        super().__init__(reason)
        self.reason, self.index = reason, index


class ComponentError(WmrgenError, TypeError):
    """A component that does not follow the protocol of ``docs/EXTENDING.md``."""


class UndeclaredParameter(ComponentError, KeyError):
    """A graph's parameter values read by a ``key`` no component of the graph declares
    (``declared``: the keys it has). A ``KeyError`` too, so ``key in p`` stays false."""

    def __init__(self, key: str, declared: tuple[str, ...]):
        super().__init__(key, declared)  # args as given, so it pickles
        self.key, self.declared = key, tuple(declared)

    def __str__(self) -> str:
        return (f"parameter {self.key!r} is not declared by the components of this graph "
                f"(declared: {', '.join(self.declared)})")


class SymbolWithoutValue(ComponentError):
    """A Python number asked of a CasADi symbol while a plug-in builds a graph
    (``float(x)``, ``math.sin(x)``): CasADi answers nan, so wmrgen refuses instead."""


class UnitError(WmrgenError, ValueError):
    """A unit the specification cannot express in SI exponents (``wmrgen.spec._units``)."""


class InvalidValue(WmrgenError, ValueError):
    """A value a component refuses beyond its declaration's rule (``validate``)."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"{key}: {reason}")
        self.key, self.reason = key, reason


class ExpressionError(WmrgenError, ValueError):
    """Text outside the grammar of a path expression: ``key`` (e.g. ``"path.x"``), the
    1-based ``column`` of the fault and the ``reason``; str() is "column N: reason"."""

    def __init__(self, key: str, column: int, reason: str):
        super().__init__(key, column, reason)  # args as given, so it pickles
        self.key, self.column, self.reason = key, column, reason

    def __str__(self) -> str:
        return f"column {self.column}: {self.reason}"


class ScenarioError(WmrgenError, ValueError):
    """A scenario that cannot be run; the message names the file (or source) and the key."""


# -- code generation, builds, exports -------------------------------------------------
class CodegenError(WmrgenError, RuntimeError):
    """CasADi produced C that cannot be compiled (for example an ``#error`` line)."""


class BuildError(WmrgenError, RuntimeError):
    """The C compiler failed; the message carries its own output."""


class CompilerNotFound(BuildError):
    """No C compiler could be found or run."""


class DamagedBuild(BuildError):
    """A cached build folder whose library does not match its manifest."""

    def __init__(self, directory, problem: str):
        super().__init__(f"cached build {directory}: {problem}")
        self.directory, self.problem = directory, problem


class ExportError(WmrgenError, RuntimeError):
    """An export (C folder or FMU) that cannot be written: bad scenario, unwritable
    folder, failed compile or measurement."""


class ForeignFolder(ExportError):
    """export-c's folder holds files it did not write. The message says ``force=True``
    (Python's words); :meth:`worded` says the option as a caller names it (``--force``)."""

    def __init__(self, directory, names: list[str], shown: int = 5):
        self.directory, self.names, self.shown = directory, list(names), shown
        super().__init__(self.worded("force=True"))

    def worded(self, force: str) -> str:
        listed = ", ".join(self.names[:self.shown])
        more = len(self.names) - self.shown
        return (f"{self.directory} is not empty and was not written by export-c (it holds "
                f"{listed}{f' and {more} more' if more > 0 else ''}); choose a new or empty "
                f"folder, or pass {force} to write into it: files of the export's names are "
                "replaced, the others are left alone")

    def __reduce__(self):
        return type(self), (self.directory, self.names, self.shown)


class UnknownFunction(WmrgenError, KeyError):
    """A generated function a library does not have; the message lists those it has."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


# -- runs and their files ---------------------------------------------------------------
class MissingExtra(WmrgenError, ImportError):
    """An optional part is asked for and its extra is not installed; the message names it."""


class SimulationDiverged(WmrgenError, RuntimeError):
    """The run diverged (see :mod:`wmrgen._metrics`); the message names the time and
    the signal, ``result`` holds the run for inspection."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class OutputError(WmrgenError, RuntimeError):
    """Outputs that cannot be written (not enough disk space); nothing was written."""


class RunError(WmrgenError, ValueError):
    """A run folder that cannot be read; the message names the file."""


class AnimationError(WmrgenError, ValueError):
    """An animation that cannot be written (format, frame rate, missing ffmpeg)."""


class ReadmeError(WmrgenError, ValueError):
    """A README whose generated tables cannot be updated (no such file, or its markers
    are missing); nothing was written."""


# -- arguments of a call ------------------------------------------------------------------
class ArgumentError(WmrgenError, ValueError):
    """An argument wrong on its own, whatever the scenario: a range that is not finite
    LO <= HI, text that is not ``KEY=LO:HI``, a count below its least value, a sweep with
    nothing to vary. ``reason`` is what is wrong without its subject and ``argument`` the
    parameter it concerns (when one does), so the command line can name its own option
    where it shows the error as a usage mistake.

    A rule between arguments is made with :meth:`between`: its ``template`` names each
    argument as ``{name}``, or as ``{name=}`` with the value given, and :meth:`worded`
    says it in a caller's words (Python's ``n=3``, the command line's ``--n 3``)."""

    def __init__(self, message: str, reason: str | None = None, argument: str | None = None,
                 template: str | None = None, values: dict | None = None):
        super().__init__(message, reason, argument, template, values)  # so it pickles
        self.message, self.reason, self.argument = message, reason or message, argument
        self.template, self.values = template, dict(values or {})

    @classmethod
    def between(cls, where: str, template: str, **values) -> ArgumentError:
        """The error of the call ``where`` whose reason is ``template`` in Python's words;
        ``values`` holds every argument it names (None for one named without a value)."""
        reason = _worded(template, values, _python_term)
        return cls(f"{where}: {reason}", reason, None, template, values)

    def worded(self, term) -> str:
        """The reason with each argument of the template said by ``term(name, value)``
        (``value`` None where the template names the argument alone)."""
        return self.reason if self.template is None else _worded(self.template, self.values, term)

    def __str__(self) -> str:
        return self.message


def _python_term(name: str, value) -> str:
    return name if value is None else f"{name}={value!r}"


def _worded(template: str, values: dict, term) -> str:
    """``template`` with ``{name}`` and ``{name=}`` of the arguments in ``values`` said by
    ``term``; other braces are text."""
    out, rest = [], template
    while "{" in rest:
        head, _, tail = rest.partition("{")
        field, close, after = tail.partition("}")
        name = field[:-1] if field.endswith("=") else field
        if close and name in values:
            out.append(head + term(name, values[name] if field.endswith("=") else None))
            rest = after
        else:
            out.append(head + "{")
            rest = tail
    return "".join(out) + rest


class ArgumentTypeError(WmrgenError, TypeError):
    """An argument of a Python call of the wrong type or count (a scenario that is not a
    Scenario, a generated function given inputs it does not take)."""


# -- the command line ---------------------------------------------------------------------
class UsageError(WmrgenError):
    """A command-line mistake: printed with the command's usage, exit status 2."""


# -- stops, not errors --------------------------------------------------------------
class Terminated(BaseException):
    """SIGTERM reached the command (``wmrgen._children``). A BaseException, as
    KeyboardInterrupt is, and no WmrgenError: no ``except`` of an error may take it
    for a failure to recover from; ``finally`` blocks still remove staging files."""
