"""What a sweep varies (wmrgen.sim._sweep_spec, on wmrgen._arguments): Variation, GridAxis
and SweepSpec check themselves when made, the same objects from the command line's text
and from Python's dicts; the command shows their ArgumentError with its usage, under its
own option."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

import wmrgen
from wmrgen._arguments import Range, whole_number
from wmrgen.cli import main
from wmrgen.errors import ArgumentError
from wmrgen.scenario import Scenario, ScenarioError
from wmrgen.sim._sweep_spec import MAX_CELLS, GridAxis, SweepSpec, Variation
from wmrgen.verify import BoxRange

#: A grid far above MAX_CELLS is refused before its values exist: well under a second.
REFUSAL_SECONDS = 1.0


# --- Variation: the text and the constructor -------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("gains.kD=2:4", Variation("gains.kD", 2.0, 4.0)),
    ("robot.initial_pose[0]=-2:2", Variation("robot.initial_pose[0]", -2.0, 2.0)),
    ("observer.L=1e1:2.5E1", Variation("observer.L", 10.0, 25.0)),
    ("gains.kL=3:3", Variation("gains.kL", 3.0, 3.0)),  # LO = HI: a constant
])
def test_parse_variation(text, expected):
    assert Variation.parse(text) == expected


@pytest.mark.parametrize("text, reason", [
    ("gains.kD", "expected KEY=LO:HI"),  # no '='
    ("gains.kD=2", "expected KEY=LO:HI"),  # no ':'
    ("=2:4", "expected KEY=LO:HI"),  # no key
    ("gains.kD=a:4", "LO and HI must be numbers"),
    ("gains.kD=2:", "LO and HI must be numbers"),
    ("gains.kD=1:2:3", "LO and HI must be numbers"),
    ("gains.kD=4:2", "need finite LO <= HI"),
    ("gains.kD=0:inf", "need finite LO <= HI"),
    ("gains.kD=-inf:0", "need finite LO <= HI"),
    ("gains.kD=1e400:1e401", "need finite LO <= HI"),  # overflows to inf
    ("gains.kD=nan:1", "need finite LO <= HI"),
])
def test_parse_variation_errors_name_the_argument(text, reason):
    # changed on purpose: a command-line mistake is a ValueError (the CLI shows it with
    # the usage), not a ScenarioError; the library names the text, the command its option
    with pytest.raises(ValueError, match=re.escape(f"{text!r}: {reason}")) as caught:
        Variation.parse(text)
    assert not isinstance(caught.value, ScenarioError)
    assert isinstance(caught.value, ArgumentError) and caught.value.reason.startswith(reason)


# --- GridAxis ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, key, values", [
    ("gains.kD=2:4:3", "gains.kD", (2.0, 3.0, 4.0)),
    ("time.dt=0.01,0.02,0.04", "time.dt", (0.01, 0.02, 0.04)),
    ("controller.law=bc,point", "controller.law", ("bc", "point")),
    ("gains.kL=3:3:1", "gains.kL", (3.0,)),
])
def test_parse_grid(text, key, values):
    axis = GridAxis.parse(text)
    assert (axis.key, axis.values) == (key, values)
    assert axis.numeric == all(isinstance(v, float) for v in values)


@pytest.mark.parametrize("text, message", [
    ("gains.kD", "expected KEY=LO:HI:N or KEY=V1,V2,..."),
    ("gains.kD=2:4", "expected KEY=LO:HI:N or KEY=V1,V2,..."),
    ("gains.kD=2:4:x", "LO and HI must be numbers and N a whole number"),
    ("gains.kD=4:2:3", "need finite LO <= HI"),
    ("gains.kD=2:4:1", "N must be >= 2 (or 1 with LO = HI)"),
    ("gains.kD=2:4:0", "N must be >= 2 (or 1 with LO = HI)"),
    ("controller.law=bc,,point", "an empty value"),
    ("controller.law=bc,bc", "a value appears twice"),
    ("gains.kD=1,inf", "inf is not a finite number"),  # changed on purpose: the value, parsed
])
def test_bad_grids_give_one_line_errors(text, message):
    # changed on purpose: the library names the text, the command its option (--grid)
    with pytest.raises(ArgumentError, match=rf"^{re.escape(repr(text))}: .*{re.escape(message)}"):
        GridAxis.parse(text)


@pytest.mark.parametrize("cls, text, key, low, high", [
    (Variation, "gains.kD=2:4", "gains.kD", 2.0, 4.0),
    (BoxRange, "e_D=-5:5", "e_D", -5.0, 5.0),
])
def test_one_parse_of_name_lo_hi_for_sweeps_and_boxes(cls, text, key, low, high):
    """--vary and --box read the same text the same way (Range.parse), each typed."""
    parsed = cls.parse(text)
    assert parsed == cls(key, low, high) and parsed.bounds == (low, high)
    assert type(parsed) is cls and isinstance(parsed, Range)
    assert parsed != Range(key, low, high)  # a varied key is not a box range


@pytest.mark.parametrize("cls, args, message", [
    (Variation, ("gains.kD", 4, 2), "sweep: vary['gains.kD']: need finite LO <= HI, got 4.0:2.0"),
    (Variation, ("gains.kD", 0, float("inf")), "need finite LO <= HI, got 0.0:inf"),
    (Variation, ("gains.kD", "2", 4), "sweep: vary['gains.kD']: LO and HI must be numbers"),
    (Variation, ("gains.kD", True, 4), "LO and HI must be numbers"),
    (Variation, ("", 1, 2), "a range needs a name"),
    (BoxRange, ("e_D", 5, 1), "box e_D: need finite LO <= HI, got 5.0:1.0"),
])
def test_a_range_checks_itself_when_made(cls, args, message):
    with pytest.raises(ArgumentError, match=re.escape(message)):
        cls(*args)


def test_a_range_holds_floats():
    v = Variation("gains.kD", np.int64(2), 4)
    assert (type(v.low), type(v.high)) == (float, float) and v == Variation("gains.kD", 2.0, 4.0)


@pytest.mark.parametrize("key, values, message", [
    ("gains.kD", [2, 2.0], "sweep: grid['gains.kD']: a value appears twice"),
    ("gains.kD", [], "needs at least one value"),
    ("gains.kD", [1.0, float("nan")], "nan is not a finite number"),
    ("controller.ndob", [True, False], "a value must be a number or a name, got True"),
    ("controller.law", ["bc", ""], "an empty value"),
    ("gains.kD", 2.0, "sweep: grid['gains.kD'] must be a list of values, got 2.0"),
    ("", [1.0], "a grid axis needs a key"),
])
def test_a_grid_axis_checks_itself_when_made(key, values, message):
    with pytest.raises(ArgumentError, match=re.escape(message)):
        GridAxis(key, values)


def test_grid_axes_from_text_and_from_python_are_the_same():
    assert GridAxis.parse("gains.kD=2:4:3") == GridAxis("gains.kD", [2, 3, 4.0]) \
        == GridAxis.spaced("gains.kD", 2, 4, 3)
    assert GridAxis.parse("controller.law=bc,point") == GridAxis("controller.law", ("bc", "point"))


def test_a_huge_grid_axis_is_refused_before_its_values_exist():
    start = time.perf_counter()
    with pytest.raises(ArgumentError, match=f"the grid has {10**12} cells, more than {MAX_CELLS}"):
        GridAxis.parse(f"gains.kD=0:1:{10**12}")
    assert time.perf_counter() - start < REFUSAL_SECONDS


# --- SweepSpec: the arguments together --------------------------------------------------

VARY = (Variation("gains.kD", 2.0, 4.0),)
GRID = (GridAxis("controller.law", ("bc", "point")),)


@pytest.mark.parametrize("kwargs, message", [
    ({}, "sweep: nothing to vary"),
    ({"axes": GRID, "n": 3}, "sweep: n=3 without vary would repeat identical runs"),
    ({"variations": VARY}, "sweep: give n, the number of draws"),
    ({"variations": VARY, "n": 0}, "sweep: n must be a whole number >= 1, got 0"),
    ({"variations": VARY, "n": 2, "seed": -1}, "sweep: seed must be a whole number >= 0, got -1"),
    ({"variations": VARY, "n": 2, "axes": (GridAxis("gains.kD", (1.0,)),)},
     "sweep: gains.kD is given twice"),
    ({"axes": (GridAxis("gains.kD", tuple(range(1000))), GridAxis("gains.kL", tuple(range(101))))},
     f"sweep: the grid has 101000 cells, more than {MAX_CELLS}"),
    ({"variations": ("gains.kD=2:4",), "n": 2}, "sweep: vary holds Variations"),
])
def test_a_sweep_spec_checks_its_arguments_together(kwargs, message):
    with pytest.raises(ArgumentError, match=re.escape(message)):
        SweepSpec(**kwargs)


def test_the_spec_of_python_arguments_equals_the_typed_one():
    typed = SweepSpec(GRID, VARY, 5, 3)
    assert SweepSpec.of({"gains.kD": (2, 4)}, {"controller.law": ["bc", "point"]}, 5, 3) == typed
    assert SweepSpec.of(list(VARY), list(GRID), 5, 3) == typed
    assert typed.keys == ["controller.law", "gains.kD"] and typed.numeric == [False, True]
    assert typed.runs_per_cell == 5 and SweepSpec(GRID).runs_per_cell == 1


def test_a_sweep_of_typed_values_equals_the_sweep_of_dicts():
    scenario = Scenario(name="typed", values={"time.t_end": 12.0})
    typed = wmrgen.sweep(scenario, [Variation("gains.kD", 2.0, 4.0)], 4, seed=7,
                         grid=[GridAxis("gains.kL", (1.0, 2.0))])
    plain = wmrgen.sweep(scenario, {"gains.kD": (2.0, 4.0)}, 4, seed=7, grid={"gains.kL": [1, 2]})
    np.testing.assert_array_equal(typed.values, plain.values)
    for name, column in typed.metrics.items():
        np.testing.assert_array_equal(column, plain.metrics[name], err_msg=name)


def test_arguments_are_checked_before_the_scenario_is_read(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(ArgumentError, match="sweep: nothing to vary"):
        wmrgen.sweep(missing)
    with pytest.raises(ArgumentError, match="sweep: chunk_runs must be a whole number >= 1"):
        wmrgen.sweep(missing, {"gains.kD": (2, 3)}, 2, chunk_runs=0)
    with pytest.raises(ScenarioError):  # the arguments are fine: now the file is read
        wmrgen.sweep(missing, {"gains.kD": (2, 3)}, 2)


def test_whole_number_names_the_argument():
    assert whole_number(np.int64(3), "n") == 3
    with pytest.raises(ArgumentError) as caught:
        whole_number(2.0, "threads", where="sample-times")
    assert str(caught.value) == "sample-times: threads must be a whole number >= 1, got 2.0"
    assert (caught.value.argument, caught.value.reason) == (
        "threads", "must be a whole number >= 1, got 2.0")


# --- the command line shows the library's errors with its usage, under its options ------

@pytest.mark.parametrize("arguments, message", [
    (["--grid", "gains.kD=1,1"], "wmrgen sweep: error: --grid 'gains.kD=1,1': a value appears twice"),
    (["--grid", "gains.kD=1,2", "--vary", "gains.kD=1:2"],
     "wmrgen sweep: error: gains.kD is given twice (grid axes and --vary keys must differ)"),
    (["--vary", "gains.kD=1:2", "--seed", "-3"],
     "wmrgen sweep: error: --seed must be a whole number >= 0, got -3"),
    (["--vary", "gains.kD=1e400:1"], "wmrgen sweep: error: --vary 'gains.kD=1e400:1': need "
                                      "finite LO <= HI, got inf:1.0"),
])
def test_cli_sweep_usage_errors_come_from_the_library(tmp_path, capsys, arguments, message):
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "s"\n')
    assert main(["sweep", str(scenario), "--out", str(tmp_path / "out"), *arguments]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wmrgen sweep") and message in err
    assert "sweep: sweep" not in err and not (tmp_path / "out").exists()


def test_cli_sample_times_threads_is_the_library_rule(tmp_path, capsys):
    assert main(["sample-times", "--out", str(tmp_path), "--threads", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wmrgen sample-times")
    assert "wmrgen sample-times: error: --threads must be a whole number >= 1, got 0" in err
