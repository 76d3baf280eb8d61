"""A structure's library is two units compiled side by side: the run's loop and the
functions it calls with the build's flags, the rest (called one at a time from Python)
at -O0, which compiles in a third of the time and gives the same IEEE results."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.codegen import _build, load_library
from wmrgen.codegen._simulate_loop import LOOP_FUNCTIONS
from tiers import exhaustive


def _defined(source) -> set[str]:
    """The functions a CasADi unit defines (its exported entry points)."""
    return set(re.findall(r"^CASADI_SYMBOL_EXPORT int (\w+)\(const casadi_real\*\* arg",
                          source.read_text(), re.M))


def test_the_loop_and_its_functions_are_one_unit_the_rest_another(tmp_path):
    lib = load_library(wmrgen.Scenario(), root=tmp_path)
    folder = lib.build.directory
    hot, rest = folder / f"{_build.SOURCE_NAME}.c", folder / f"{_build.REST_NAME}.c"
    assert _defined(hot) == set(LOOP_FUNCTIONS)
    assert "wmrgen_simulate" in hot.read_text()
    assert _defined(rest) == set(lib.names) - set(LOOP_FUNCTIONS)
    assert _build.REST_FLAGS == ("-O0",) and "rest=-O0" in _build.CASADI_GENERATOR.identity


def test_both_units_give_what_casadi_gives(tmp_path):
    """A function of the -O0 unit and the run of the -O3 one against CasADi's VM."""
    scenario = wmrgen.Scenario()
    compiled = load_library(scenario, root=tmp_path)
    vm = load_library(scenario, backend="casadi-vm")
    state, command = [0.1, -0.2, 0.3], [1.0, 0.5]
    np.testing.assert_array_equal(compiled.plant(state, command, 1.0, 1.0),
                                  vm.plant(state, command, 1.0, 1.0))
    ran = wmrgen.simulate(scenario, compiled)
    assert ran.status == "ok" and np.all(np.isfinite(ran.signals))


def test_a_long_compiler_output_is_shortened_and_kept_whole_in_a_log(tmp_path, monkeypatch):
    """Strict CFLAGS made the error 280 lines of the compiler's output (the hostile-inputs
    issue, class 8): now its first lines, and a log file that holds all of it."""
    from wmrgen.codegen._compiler import SHOWN_LINES
    from wmrgen.errors import BuildError

    monkeypatch.setenv("CFLAGS", "-Wall -Wextra -Werror -pedantic -Wconversion")
    with pytest.raises(BuildError) as error:
        load_library(wmrgen.Scenario(), root=tmp_path)
    message = str(error.value)
    lines = message.splitlines()
    assert len(lines) <= 1 + SHOWN_LINES + 1 and "error:" in message
    log = Path(re.search(r"the whole output is in (\S+\.log)$", lines[-1]).group(1))
    assert len(log.read_text().splitlines()) > SHOWN_LINES + 10
    log.unlink()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".build-")]  # no staging left


#: CFLAGS that redefine C, each with what its library does when called: the load test,
#: in a process of its own, sees it before the library is cached or used.
REDEFINING = {"-Dreturn=": "reported an error",  # every function's status is garbage
              "-Dcasadi_real=int": "killed by SIGFPE",  # integer division by zero
              "-Dsin=cos": "where the symbolic function gives"}  # compiles, wrong values


@pytest.mark.parametrize("cflags, said", exhaustive(
    {flags: (flags, said) for flags, said in REDEFINING.items()},
    fast={"-Dcasadi_real=int"}, unpack=True))
def test_a_library_that_computes_wrong_values_is_refused_and_not_cached(tmp_path, monkeypatch,
                                                                         capsys, cflags, said):
    """The hostile-inputs issue, class 8: a new library is evaluated against CasADi's VM
    at one point before it is cached; before, -Dreturn= loaded a broken library (a
    TypeError traceback later), -Dcasadi_real=int killed wmrgen with SIGFPE."""
    from wmrgen.cli import main

    monkeypatch.setenv("CFLAGS", cflags)
    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed.toml"
    assert main(["codegen", "--build-root", str(tmp_path), str(scenario)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("wmrgen: error: the new libwmrgen_generated.so does not load")
    assert said in err[-1] and "Traceback" not in "\n".join(err)
    assert not [p for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith(".")]


@pytest.mark.slow  # a build of its own; the fast tier builds with CFLAGS elsewhere
def test_flags_that_change_no_value_build_and_are_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("CFLAGS", "-DNDEBUG -fno-strict-aliasing")
    library = load_library(wmrgen.Scenario(), root=tmp_path)
    assert library.backend == "compiled"
