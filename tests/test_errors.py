"""One exception root: every error class of the package is defined in wmrgen.errors,
derives from WmrgenError, and the command turns any of them into one line, exit 1."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import wmrgen
from wmrgen.cli import main
from wmrgen.errors import WmrgenError

#: Modules that need an optional extra or import the CLI's process-level set-up.
OPTIONAL = ("wmrgen.sim._sweep_dask",)


def _modules():
    for info in pkgutil.walk_packages(wmrgen.__path__, "wmrgen."):
        if info.name not in OPTIONAL:
            yield importlib.import_module(info.name)


def test_every_exception_class_lives_in_errors_under_the_root():
    found = {}
    for module in _modules():
        for name, value in vars(module).items():
            if inspect.isclass(value) and issubclass(value, BaseException) and \
                    value.__module__.startswith("wmrgen"):
                found[name] = value
    assert found, "no exception classes found: the walk is broken"
    for name, cls in found.items():
        assert cls.__module__ == "wmrgen.errors", f"{name} is defined in {cls.__module__}"
        assert issubclass(cls, WmrgenError), f"{name} does not derive from WmrgenError"


def test_a_damaged_run_folder_is_one_line_naming_the_file(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "trajectory.csv").write_text("not,a,run\n")
    assert main(["plot", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wmrgen: error: ") and "run" in err[0]
