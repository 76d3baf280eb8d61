"""What every command shares: the scenario arguments, the build options, reading
the scenarios named on the command line, and the library's argument errors shown
as usage mistakes."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from .._locations import bundled_scenarios, default_build_root
from ..errors import ArgumentError, ScenarioError, UsageError
from ..scenario import load_scenario

DEFAULT_OUT = Path("out")


def build_options(sub) -> None:
    """``--build-root`` and ``--compiler``."""
    sub.add_argument("--build-root", default=str(default_build_root()),
                     help="directory of cached builds (default: the checkout's generated/, "
                          "or the user cache directory of an installed package)")
    sub.add_argument("--compiler", default=None, help="C compiler (default: cc, gcc or clang)")


def scenario_arguments(sub, default_paper: bool) -> None:
    """Scenario files or folders; ``--paper`` unless the paper's are the default."""
    sub.add_argument("scenarios", nargs="*", default=[],
                     help="scenario .toml files or directories of them")
    if not default_paper:
        sub.add_argument("--paper", action="store_true",
                         help="also the paper's scenarios that ship with wmrgen")


def set_options(sub) -> None:
    """``--set KEY=VALUE`` (repeatable) and ``--name``: a variant of the scenario without a
    file of its own."""
    sub.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="change one scenario key (repeatable), validated like the file's; "
                          "VALUE is read as TOML (4.0, true, [1, 2], \"zoh\"), else as text")
    sub.add_argument("--name", default=None,
                     help="the run's name (default with --set: the scenario's name followed by "
                          "what was set, e.g. circle_proposed_gains.kD-4)")


def parse_sets(texts: list[str]) -> dict:
    """``KEY=VALUE`` texts as {key: value}; VALUE read as a TOML value, else as text."""
    import tomllib

    updates = {}
    for text in texts:
        key, sep, raw = text.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not key or not raw:
            raise UsageError(f"--set {text!r}: expected KEY=VALUE, e.g. --set gains.kD=4")
        try:
            updates[key] = tomllib.loads(f"value = {raw}")["value"]
        except tomllib.TOMLDecodeError:
            updates[key] = raw  # a bare word: controller.law=bc
    return updates


def with_sets(scenario, args):
    """``scenario`` with the command line's ``--set`` values and ``--name`` applied: a
    validated copy whose errors name the option, named after what was set."""
    updates = parse_sets(getattr(args, "set", None) or [])
    name = getattr(args, "name", None)
    if not updates:
        return scenario if name is None else scenario.with_values({}, name=name)
    given = " ".join(f"--set {k}={_short(v)}" for k, v in updates.items())
    return scenario.with_values(updates, name=name or set_name(scenario.name, updates), by=given)


def set_name(name: str, updates: dict) -> str:
    """The name of a variant: ``circle_proposed_gains.kD-4`` (characters a name cannot hold
    become ``_``: ``robot.initial_pose[1]`` -> ``robot.initial_pose_1_``)."""
    import re

    import hashlib

    from ..scenario._scenario import MAX_NAME

    parts = [f"{key}-{_short(value)}" for key, value in updates.items()]
    named = re.sub(r"[^A-Za-z0-9_.-]", "_", "_".join([name, *parts]))
    if len(named) <= MAX_NAME:
        return named
    digest = hashlib.sha256(named.encode()).hexdigest()[:12]  # long lists of values
    return f"{named[:MAX_NAME - len(digest) - 1]}_{digest}"


def _short(value) -> str:
    """A set value as the run's name shows it: 4.0 -> 4, [1, 2] -> 1,2, text as it is."""
    if isinstance(value, (list, tuple)):
        return ",".join(_short(v) for v in value)
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    if isinstance(value, float):
        return repr(value)  # 1e+300, not its 301 digits
    return str(value).lower() if isinstance(value, bool) else str(value)


def out_option(sub, what: str = "output directory", default: Path = DEFAULT_OUT) -> None:
    """``--out``: the folder the command writes into, ``what`` it holds, its default."""
    sub.add_argument("--out", default=str(default), help=f"{what} (default: {default})")


def expand(paths: list[str]) -> list[Path]:
    """Scenario files; a directory stands for the ``*.toml`` files in it."""
    files = []
    for name in paths:
        path = Path(name)
        if path.is_dir():
            found = sorted(path.glob("*.toml"))
            if not found:
                raise ScenarioError(f"{path}: no *.toml scenario files in this directory")
            files += found
        else:
            files.append(path)
    return files


def scenarios_of(args) -> list:
    """The scenarios named on the command line (``--paper``: the bundled ones too), validated."""
    paths = list(args.scenarios)
    if getattr(args, "paper", False):
        paths.append(str(bundled_scenarios()))
    if not paths:
        raise UsageError("give scenario files or directories, or --paper for the paper's")
    scenarios = [with_sets(load_scenario(path), args) for path in expand(paths)]
    names = [s.name for s in scenarios]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ScenarioError(f"two scenario files share the name {duplicates[0]!r}; "
                            "their outputs would overwrite each other")
    return scenarios


def relative(path: Path) -> str:
    """``path`` relative to the working directory where it lies below it."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _option(name: str, value) -> str:
    """A Python argument as this command's option: ``n`` -> ``--n``, ``n=3`` -> ``--n 3``."""
    return f"--{name}" if value is None else f"--{name} {value}"


@contextmanager
def usage_errors(option: str | None = None):
    """The library's ArgumentError raised inside as this command's usage mistake: named
    by ``option`` when the text of that option was being read (``--vary 'k=4:2': need
    finite LO <= HI ...``), else with the options of the arguments it concerns (``--n``;
    a rule between arguments: ``--n 3 without --vary ...``), else said as the library
    says it without naming its call."""
    try:
        yield
    except ArgumentError as exc:
        if option:
            raise UsageError(f"{option} {exc}") from None
        if exc.template is not None:
            raise UsageError(exc.worded(_option)) from None
        if exc.argument:
            raise UsageError(f"--{exc.argument} {exc.reason}") from None
        raise UsageError(exc.reason) from None
