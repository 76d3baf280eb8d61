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
    scenarios = [load_scenario(path) for path in expand(paths)]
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
