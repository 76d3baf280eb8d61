"""The parameter specification (wmrgen.spec): type and range checks of a declaration,
the names of its runtime entries, cross-key constraints, and the generated
scenario reference docs/SCENARIOS.md."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from wmrgen.scenario import scenario_reference
from wmrgen.spec import (
    FINITE,
    NONNEGATIVE,
    NONZERO,
    POSITIVE,
    Constraint,
    Entry,
    Parameter,
    SCALAR_SOURCES,
    SOURCES,
    Rejected,
    Signal,
    choice,
    core_signals,
    elements,
    entries_of,
    shown,
)

NUMBER = Parameter("gains.kD", 3.0, "1/s", "forward gain", "eq (6)", NONNEGATIVE)
PAIR = Parameter("observer.C", (1.3, 1.3), rule=NONNEGATIVE)
FLAG = Parameter("controller.ndob", True, role="structural")
MODE = choice("time.control", "continuous", ("continuous", "zoh"), "how the controller runs")
TEXT = Parameter("run.label", "", role="setting")
POSE = Parameter("robot.initial_pose", (0.0, 0.6, 0.0), role="setting")

DOCS = Path(__file__).resolve().parents[1] / "docs" / "SCENARIOS.md"


# -- type checks ---------------------------------------------------------------

@pytest.mark.parametrize("parameter, value, expected", [
    pytest.param(NUMBER, 2, 2.0, id="integer-for-number"),
    pytest.param(NUMBER, 0.0, 0.0, id="zero-is-nonnegative"),
    pytest.param(PAIR, [1, 2.5], (1.0, 2.5), id="list-becomes-tuple"),
    pytest.param(PAIR, (0.0, 0.0), (0.0, 0.0), id="tuple-accepted"),
    pytest.param(FLAG, False, False, id="flag"),
    pytest.param(MODE, "zoh", "zoh", id="choice"),
    pytest.param(TEXT, "anything", "anything", id="text"),
])
def test_convert_accepts_valid_values(parameter, value, expected):
    converted = parameter.convert(value)
    assert converted == expected and type(converted) is type(expected)
    if isinstance(converted, tuple):
        assert all(type(v) is float for v in converted)


@pytest.mark.parametrize("parameter, value, match", [
    pytest.param(NUMBER, "3.0", r"^must be a number, got '3\.0'$", id="string-for-number"),
    pytest.param(NUMBER, True, r"^must be a number, got True$", id="bool-for-number"),
    pytest.param(NUMBER, [3.0], r"^must be a number", id="list-for-number"),
    pytest.param(NUMBER, None, r"^must be a number", id="none-for-number"),
    pytest.param(NUMBER, math.inf, r"^must be a finite double-precision number", id="inf"),
    pytest.param(NUMBER, math.nan, r"^must be a finite double-precision number", id="nan"),
    pytest.param(NUMBER, 10**400, r"^must be a finite double-precision number",
                 id="integer-beyond-float"),
    pytest.param(NUMBER, -1.0, r"^must be >= 0, got -1\.0$", id="out-of-range"),
    pytest.param(PAIR, 1.3, r"^must be a list of 2 numbers, got 1\.3$", id="number-for-list"),
    pytest.param(PAIR, [1.3], r"^must be a list of 2 numbers", id="list-too-short"),
    pytest.param(PAIR, [1.3, 1.3, 1.3], r"^must be a list of 2 numbers", id="list-too-long"),
    pytest.param(PAIR, "ab", r"^must be a list of 2 numbers", id="string-for-list"),
    pytest.param(FLAG, 1, r"^must be true or false, got 1$", id="number-for-flag"),
    pytest.param(FLAG, "yes", r"^must be true or false", id="string-for-flag"),
    pytest.param(MODE, 1, r"^must be a string, got 1$", id="number-for-choice"),
    pytest.param(MODE, "discrete", r"^must be one of continuous, zoh, got 'discrete'$",
                 id="unknown-choice"),
    pytest.param(TEXT, 3, r"^must be a string", id="number-for-text"),
])
def test_convert_rejects_with_a_reason_and_no_index(parameter, value, match):
    with pytest.raises(Rejected, match=match) as caught:
        parameter.convert(value)
    assert caught.value.index is None
    assert caught.value.reason == str(caught.value)
    assert isinstance(caught.value, ValueError)  # callers may catch ValueError


@pytest.mark.parametrize("value, index, match", [
    pytest.param([1.0, "a", 0.0], 1, r"^must be a number, got 'a'$", id="string-element"),
    pytest.param([0.0, 0.0, True], 2, r"^must be a number, got True$", id="bool-element"),
    pytest.param([math.inf, 0.0, 0.0], 0, r"^must be a finite", id="infinite-element"),
])
def test_a_bad_list_element_is_rejected_with_its_index(value, index, match):
    with pytest.raises(Rejected, match=match) as caught:
        POSE.convert(value)
    assert caught.value.index == index


def test_the_rule_applies_to_each_element_of_a_list():
    with pytest.raises(Rejected, match=r"^must be >= 0, got -1\.3$") as caught:
        PAIR.convert([1.3, -1.3])
    assert caught.value.index == 1


def test_long_values_are_shortened_in_messages():
    with pytest.raises(Rejected, match=r"\.\.\. \(\d+ characters\)$"):
        NUMBER.convert("x" * 500)
    assert shown("short") == "'short'"


def test_choices_may_be_a_callable():
    """Registries pass their names lazily, so a plug-in registered later counts."""
    known = ["a"]
    parameter = choice("x.kind", "a", lambda: tuple(known), "shape")
    with pytest.raises(Rejected, match="must be one of a, got 'b'"):
        parameter.convert("b")
    known.append("b")
    assert parameter.convert("b") == "b" and parameter.allowed() == ("a", "b")


def test_a_default_among_late_choices_is_checked_when_used():
    """Callable choices are read on use (a registry loads its plug-ins lazily), so the
    declaration does not call them; the default is checked when a value is converted."""
    calls = []
    parameter = choice("x.kind", "c", lambda: calls.append(1) or ("a", "b"), "shape")
    assert calls == []
    with pytest.raises(Rejected, match=r"must be one of a, b, got 'c'"):
        parameter.convert(parameter.default)


# -- rules ---------------------------------------------------------------------

@pytest.mark.parametrize("rule, accepted, refused", [
    pytest.param(POSITIVE, [1e-300, 1.0], [0.0, -1.0], id="positive"),
    pytest.param(NONNEGATIVE, [0.0, 1.0], [-1e-300, -1.0], id="nonnegative"),
    pytest.param(NONZERO, [-1.0, 1e-300], [0.0, -0.0], id="nonzero"),
    pytest.param(FINITE, [-1e308, 0.0, 1e308], [math.nan, math.inf, -math.inf], id="finite"),
])
def test_rules_on_floats_and_arrays(rule, accepted, refused):
    """One expression serves a scenario file (float) and a sweep (array of runs)."""
    assert all(rule.holds(x) for x in accepted)
    assert not any(rule.holds(x) for x in refused)
    values = np.array(accepted + refused)
    np.testing.assert_array_equal(rule.test(values), [True] * len(accepted) + [False] * len(refused))


@pytest.mark.parametrize("rule, inside, outside", [
    (POSITIVE, 2.0, 0.0), (NONNEGATIVE, 0.0, -2.0), (NONZERO, -2.0, 0.0),
    (FINITE, -1e308, math.inf), (FINITE, 1e308, math.nan)])
def test_rules_on_casadi_symbols(rule, inside, outside):
    """The same rule becomes the range check compiled into exported C."""
    x = ca.SX.sym("x")
    check = ca.Function("check", [x], [rule.test(x)])
    assert float(check(inside)) == 1.0 and float(check(outside)) == 0.0


def test_rule_text_is_what_the_documentation_shows():
    assert [r.text for r in (POSITIVE, NONNEGATIVE, NONZERO, FINITE)] == ["> 0", ">= 0", "!= 0",
                                                                         "finite"]
    assert NUMBER.type_text() == "number" and PAIR.type_text() == "list of 2 numbers"
    assert FLAG.type_text() == "true or false" and TEXT.type_text() == "text"
    assert MODE.type_text() == 'one of "continuous", "zoh"'


def test_constraint_reports_at_its_last_key_unless_told():
    product = Constraint(("normaliser.E", "normaliser.slope"), lambda E, s: E * s >= 2,
                         lambda E, s: "too small", "E * slope >= 2")
    assert product.reported == "normaliser.slope"
    assert product.test(1.0, 2.0) and not product.test(1.0, 1.9)
    np.testing.assert_array_equal(product.test(np.array([1.0, 1.0]), np.array([2.0, 1.9])),
                                  [True, False])
    elsewhere = Constraint(("robot.r",), lambda r: r != 0, lambda r: "", "r != 0",
                           reported="controller.ndob")
    assert elsewhere.reported == "controller.ndob"


# -- declarations --------------------------------------------------------------

@pytest.mark.parametrize("default, rule, match", [
    pytest.param(-1.0, POSITIVE, r"^gains\.bad: the declared default must be > 0, got -1\.0$",
                 id="number-out-of-range"),
    pytest.param(0.0, NONZERO, r"^gains\.bad: the declared default must be != 0",
                 id="zero-for-nonzero"),
    pytest.param((1.0, -1.0), NONNEGATIVE,
                 r"^gains\.bad\[1\]: the declared default must be >= 0, got -1\.0$", id="list-element"),
    pytest.param(math.inf, FINITE, r"^gains\.bad: the declared default must be a finite",
                 id="infinite"),
])
def test_a_declaration_with_an_invalid_default_raises(default, rule, match):
    """A plug-in's mistake names the key it declared."""
    with pytest.raises(Rejected, match=match):
        Parameter("gains.bad", default, rule=rule)


def test_a_choice_whose_default_is_not_a_choice_raises():
    with pytest.raises(Rejected, match=r"^x\.kind: the declared default must be one of a, b, "
                                       r"got 'c'"):
        choice("x.kind", "c", ("a", "b"), "shape")


@pytest.mark.parametrize("key", ["kD", "gains.", ".kD", "gains.k D", "gains.kD.x", "1gains.kD"])
def test_a_key_must_be_section_dot_name(key):
    with pytest.raises(ValueError, match=r"must be 'section\.name'"):
        Parameter(key, 1.0)


def test_a_role_must_be_known():
    with pytest.raises(ValueError, match=r"gains\.kD: role must be one of"):
        Parameter("gains.kD", 1.0, role="tunable")


def test_an_integer_default_is_taken_as_a_float():
    """A plug-in author's ``3`` means 3.0 (and a list of ints a list of floats); a bool
    stays a flag."""
    assert Parameter("gains.kD", 3).default == 3.0 and Parameter("gains.kD", 3).kind == "number"
    assert Parameter("path.center", (1, 2)).default == (1.0, 2.0)
    assert Parameter("controller.ndob", True, role="structural").kind == "flag"


def test_section_name_symbol_and_kind():
    assert (NUMBER.section, NUMBER.name, NUMBER.symbol) == ("gains", "kD", "kD")
    assert Parameter("normaliser.slope", 4.0, symbol="a").symbol == "a"
    assert [p.kind for p in (NUMBER, PAIR, FLAG, MODE, TEXT)] == ["number", "list", "flag",
                                                                "choice", "text"]


# -- entries of the runtime vector -------------------------------------------

def test_entries_of_a_number_and_of_a_list():
    (kd,) = NUMBER.entries()
    assert (kd.name, kd.symbol, kd.c_name) == ("gains.kD", "kD", "gains_kD")
    assert [(e.name, e.symbol, e.c_name) for e in PAIR.entries()] == [
        ("observer.C[0]", "C_0", "observer_C_0"), ("observer.C[1]", "C_1", "observer_C_1")]
    assert Entry(NUMBER) == kd and Entry(PAIR, 1) == PAIR.entries()[1]


def test_only_runtime_parameters_have_entries():
    assert FLAG.entries() == [] and MODE.entries() == [] and POSE.entries() == []
    assert [e.name for e in entries_of([NUMBER, FLAG, PAIR, POSE])] == [
        "gains.kD", "observer.C[0]", "observer.C[1]"]


def test_entry_c_names_are_c_identifiers():
    names = [e.c_name for e in entries_of([NUMBER, PAIR, Parameter("time.dt", 0.01)])]
    assert all(name.isidentifier() for name in names) and len(set(names)) == len(names)


# -- signals -------------------------------------------------------------------

def test_a_signal_name_must_be_an_identifier_and_its_label_defaults_to_it():
    assert Signal("e_D_norm", "m", "normalised error").label == "e_D_norm"
    with pytest.raises(ValueError, match=r"signal name 'e D' must be an identifier"):
        Signal("e D", "m", "error")


def test_a_signal_names_its_source_and_takes_the_index_its_source_needs():
    own = Signal("e_D_norm", "m", "normalised error")
    assert (own.source, own.index) == ("law", None)  # a law's own, recorded by name
    with pytest.raises(ValueError, match=r"signal x: source must be one of t, pose, u, .*, "
                                         r"got 'robot'"):
        Signal("x", "m", "", source="robot")
    assert Signal("wheel", "rad/s", "", source="plant").index is None  # a plant's, by name
    with pytest.raises(ValueError, match=r"signal v_r: source 'ref' takes an index >= 0, got None"):
        Signal("v_r", "m/s", "", source="ref")
    with pytest.raises(ValueError, match=r"signal t: source 't' takes no index, got 0"):
        Signal("t", "s", "", source="t", index=0)


def test_the_core_signals_are_every_element_of_their_sources_once():
    signals = core_signals()
    assert {s.source for s in signals} == set(SOURCES) - {"law", "plant", "sensor"}
    for source in set(SOURCES) - set(SCALAR_SOURCES):
        assert [s.index for s in elements(signals, source)] == list(range(len(
            elements(signals, source))))
    assert [s.name for s in elements(signals, "ref")] == ["x_d", "y_d", "theta_d", "v_r", "w_r"]
    gap = [Signal("a", "m", "", source="ref", index=0), Signal("b", "m", "", source="ref", index=2)]
    with pytest.raises(ValueError, match=r"the signals of ref are elements \[0, 2\], not 0, 1"):
        elements(gap, "ref")


# -- the generated reference -------------------------------------------------

def test_docs_scenarios_md_is_up_to_date():
    """docs/SCENARIOS.md is written from the built-in declarations by `make docs`."""
    expected = scenario_reference(builtin_only=True)
    actual = DOCS.read_text(encoding="utf-8")
    assert actual == expected, ("docs/SCENARIOS.md is out of date with the parameter "
                                "declarations: run `make docs`")


# -- one declaration of each signal ------------------------------------------------

PACKAGE = Path(__file__).resolve().parents[1] / "wmrgen"


def _declared_signals() -> list[Signal]:
    from wmrgen.model import LAWS

    from wmrgen.model import PLANTS
    from wmrgen.model._sensor import SIGNALS as SENSOR_SIGNALS
    plants = {s.name: s for name in PLANTS.names() for s in PLANTS.get(name).signals}
    return [*core_signals(), *(s for name in LAWS.names() for s in LAWS.get(name).signals),
            *plants.values(), *SENSOR_SIGNALS]


@pytest.mark.parametrize("signal", _declared_signals(), ids=lambda s: s.name)
def test_each_signal_meaning_is_written_once_in_the_package(signal):
    """The C export, the FMU, the README tables and the figures derive a signal's
    meaning from its declaration: the text is in one source file of wmrgen only."""
    holders = [path.relative_to(PACKAGE).as_posix() for path in sorted(PACKAGE.rglob("*"))
               if path.suffix in (".py", ".in", ".h", ".c", ".md", ".toml")
               and signal.meaning in path.read_text(encoding="utf-8")]
    assert len(holders) == 1, holders
