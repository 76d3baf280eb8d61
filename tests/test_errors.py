"""One exception root: every error class of the package is defined in wmrgen.errors,
derives from WmrgenError, and the command turns any of them into one line, exit 1."""

from __future__ import annotations

import importlib
import inspect
import pickle
import pkgutil
from types import SimpleNamespace

import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.codegen import Library
from wmrgen.codegen._library import structure_of
from wmrgen.errors import ArgumentError, ArgumentTypeError, UnknownFunction, WmrgenError
from wmrgen.sim import GridAxis, SweepSpec, run_to_folder
from wmrgen.verify import Configuration, Setting, own_candidate

#: Modules that need an optional extra or import the CLI's process-level set-up.
OPTIONAL = ("wmrgen.sim._sweep_dask",)


def _modules():
    for info in pkgutil.walk_packages(wmrgen.__path__, "wmrgen."):
        if info.name not in OPTIONAL:
            yield importlib.import_module(info.name)


#: Exceptions that stop a command rather than report a fault (a signal).
STOPS = {"Terminated"}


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
        if name in STOPS:  # like KeyboardInterrupt: no handler of errors may take it
            assert not issubclass(cls, Exception), f"{name} is caught as an error"
        else:
            assert issubclass(cls, WmrgenError), f"{name} does not derive from WmrgenError"


@pytest.mark.parametrize("npz", [None, b"not an npz archive"], ids=["missing", "damaged"])
def test_a_damaged_run_folder_is_one_line_naming_the_file(tmp_path, capsys, npz):
    """The run folder's own error, said once: the file and why it cannot be read, not
    relabelled (it is no scenario error)."""
    folder = tmp_path / "saved"
    folder.mkdir()
    (folder / "trajectory.csv").write_text("not,a,run\n")
    if npz is not None:
        (folder / "trajectory.npz").write_bytes(npz)
    assert main(["plot", str(folder)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"wmrgen: error: {folder / 'trajectory.npz'}: cannot read")
    assert "scenario" not in err[0]


# -- a rule between arguments, said in the caller's words ---------------------------------

def test_a_rule_between_arguments_is_said_in_python_words_and_pickles():
    error = ArgumentError.between("sweep", "{n=} without {vary}: leave {n} out; {'x': 1} stays",
                                  n=3, vary=None)
    assert str(error) == "sweep: n=3 without vary: leave n out; {'x': 1} stays"
    assert error.reason == "n=3 without vary: leave n out; {'x': 1} stays"
    option = lambda name, value: f"--{name}" + ("" if value is None else f" {value}")
    assert error.worded(option) == "--n 3 without --vary: leave --n out; {'x': 1} stays"
    again = pickle.loads(pickle.dumps(error))
    assert (str(again), again.worded(option)) == (str(error), error.worded(option))


def test_the_library_speaks_python_and_the_command_its_options(tmp_path, capsys):
    """SweepSpec words its rule by argument; `wmrgen sweep` says the same rule with its
    options (and its usage)."""
    grid = (GridAxis("gains.kD", (2.0, 3.0)),)
    with pytest.raises(ArgumentError) as caught:
        SweepSpec(grid, n=4)
    assert str(caught.value) == ("sweep: n=4 without vary would repeat identical runs; give "
                                 "vary for random draws, or leave n out for one run per cell")
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "s"\n')
    assert main(["sweep", str(scenario), "--grid", "gains.kD=2,3", "--n", "4"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wmrgen sweep")
    assert err.splitlines()[-1] == (
        "wmrgen sweep: error: --n 4 without --vary would repeat identical runs; give --vary "
        "for random draws, or leave --n out for one run per cell")


# -- the Python API refuses with the package's classes, keeping their built-in kinds ------

def test_simulate_refuses_its_arguments_with_the_package_s_classes(library, tmp_path):
    scenario = wmrgen.Scenario()
    with pytest.raises(ArgumentTypeError, match="^simulate: scenario must be a wmrgen.Scenario"):
        wmrgen.simulate({"gains.kD": 3.0}, library)
    for every in (0, 1.0, True):
        with pytest.raises(ArgumentError, match=r"^simulate: every must be a whole number >= 1"):
            wmrgen.simulate(scenario, library, every=every)
        with pytest.raises(ArgumentError, match=r"^run_to_folder: every must be a whole number"):
            run_to_folder(scenario, tmp_path / "run", library, every)
    assert not (tmp_path / "run").exists()
    other = scenario.with_values({"controller.law": "bc", "controller.ndob": False})
    with pytest.raises(ArgumentError, match="^simulate: the library is built for bflbc") as caught:
        wmrgen.simulate(other, library)
    assert caught.value.argument == "library"


def test_a_library_refuses_with_the_package_s_classes(library):
    with pytest.raises(ArgumentError, match="unknown backend 'gpu'; expected one of compiled"):
        Library(library.structure, "gpu")
    with pytest.raises(UnknownFunction) as caught:
        library.function("nope")
    assert isinstance(caught.value, KeyError)
    assert str(caught.value).startswith("no generated function named 'nope'; available: ")
    with pytest.raises(ArgumentTypeError, match=r"^plant takes 4 inputs \(s, u, r, scale\)"):
        library.plant([0, 0, 0], [1, 0], 1.0, 1.0, extra=2.0)
    with pytest.raises(ArgumentTypeError, match="expected a Scenario or a Structure, got int"):
        structure_of(3)


def test_verify_s_settings_refuse_with_argument_errors():
    with pytest.raises(ArgumentError, match=r"^verify: the composite law needs r != 0"):
        Setting(Configuration(ndob=True, r=0.0))
    lawless = SimpleNamespace(law="mine", component=SimpleNamespace(candidates=()))
    with pytest.raises(ArgumentError, match="^verify: law 'mine' declares no Lyapunov candidate"):
        own_candidate(lawless)
