"""Path coordinates as text (``wmrgen.model.paths._expression``): the paper's
circle written as expressions against its closed form and the circle
component, precedence against Python's own, every function against numpy, and
each refusal with its column and reason."""

from __future__ import annotations

import math
import pickle
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from wmrgen.model import Values
from wmrgen.model.paths import Circle, _expression
from wmrgen.model.paths._expression import (
    FUNCTIONS,
    MAX_DEPTH,
    MAX_LENGTH,
    ExpressionError,
    parse,
)

EXACT = 1e-12  # same formula in double precision: a few ulps of values ~15, and of t + pi/2
LIBM = 1e-14  # relative: CasADi calls the C library, numpy its own kernels (a few ulps apart)

#: eq (21) with the paper's values: centre (15, 15), R = 2, w = 1, phi = pi/2
CIRCLE_X = "15 - 2*cos(t + pi/2)"
CIRCLE_Y = "15 - 2*sin(t + pi/2)"
TIMES = np.random.default_rng(20240521).uniform(-40.0, 40.0, 8)
T = 1.7  # the time at which precedence cases are evaluated


def derivatives(x: ca.SX, y: ca.SX, t: ca.SX) -> np.ndarray:
    """Rows: position, velocity, acceleration of (x, y) at TIMES, shape (3, 2, len(TIMES))."""
    position = ca.vertcat(x, y)
    velocity = ca.jacobian(position, t)
    acceleration = ca.jacobian(velocity, t)
    f = ca.Function("circle", [t], [position, velocity, acceleration], ["t"], ["p", "v", "a"])
    return np.array([[np.asarray(f(time)[i], dtype=float).ravel() for time in TIMES]
                     for i in range(3)]).transpose(0, 2, 1)


def circle_from_text() -> np.ndarray:
    t = ca.SX.sym("t")
    return derivatives(parse(CIRCLE_X, "path.x").build(t), parse(CIRCLE_Y, "path.y").build(t), t)


def value(text: str, *times: float) -> np.ndarray:
    t = ca.SX.sym("t")
    f = ca.Function("f", [t], [parse(text, "path.x").build(t)], ["t"], ["x"])
    return np.array([float(f(time)) for time in times])


def test_circle_matches_its_closed_form():
    """x = 15 + 2 sin t, y = 15 - 2 cos t; velocity (2 cos t, 2 sin t); acceleration
    (-2 sin t, 2 cos t)."""
    s, c = np.sin(TIMES), np.cos(TIMES)
    by_hand = np.array([[15 + 2 * s, 15 - 2 * c], [2 * c, 2 * s], [-2 * s, 2 * c]])
    np.testing.assert_allclose(circle_from_text(), by_hand, rtol=0, atol=EXACT)


def test_circle_matches_the_circle_component():
    t = ca.SX.sym("t")
    defaults = {p.key: ca.SX(ca.DM(list(p.default)) if isinstance(p.default, tuple)
                             else p.default) for p in Circle.parameters}
    position = Circle().position(t, Values(defaults))
    np.testing.assert_allclose(circle_from_text(), derivatives(position[0], position[1], t),
                               rtol=0, atol=EXACT)


@pytest.mark.parametrize("text, expected", [
    ("-t**2", -T**2), ("2**3**2", 2**3**2), ("1-2-3", 1 - 2 - 3), ("8/4/2", 8 / 4 / 2),
    ("2*-t", 2 * -T), ("2**-1", 2**-1), ("2**-2**3", 2**-2**3), ("-2**2", -2**2),
    ("(-2)**2", (-2)**2), ("1+2*3", 1 + 2 * 3), ("(1+2)*3", (1 + 2) * 3), ("+t", +T),
    ("- -t", T), ("t/2*3", T / 2 * 3), ("1e-3*t", 1e-3 * T), (".5 + 1.", .5 + 1.),
    ("2.5E+2", 2.5E+2), ("pi", math.pi), ("\tt  *  t ", T * T), ("15", 15.0),
])
def test_precedence_is_pythons(text, expected):
    assert value(text, T)[0] == expected


@pytest.mark.parametrize("text, reference", [
    ("sin(t)", np.sin), ("cos(t)", np.cos), ("tan(t)", np.tan), ("exp(t)", np.exp),
    ("log(t)", np.log), ("sqrt(t)", np.sqrt), ("tanh(t)", np.tanh), ("sinh(t)", np.sinh),
    ("cosh(t)", np.cosh), ("atan(t)", np.arctan),
    ("atan2(t, 1 - t)", lambda t: np.arctan2(t, 1 - t)),
])
def test_functions_match_numpy(text, reference):
    times = np.random.default_rng(7).uniform(0.05, 1.5, 16)  # inside every domain, below tan's pole
    np.testing.assert_allclose(value(text, *times), reference(times), rtol=LIBM, atol=0)


def test_every_function_is_tested():
    tested = {"sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan", "atan2"}
    assert set(FUNCTIONS) == tested


def test_a_constant_power_stays_differentiable_at_negative_t():
    """t**2 differentiates as 2 t (no log(t) term that would be NaN for t < 0)."""
    t = ca.SX.sym("t")
    x = parse("t**2 + t**-1", "path.x").build(t)
    slope = ca.Function("slope", [t], [ca.jacobian(x, t)])
    assert float(slope(-1.5)) == pytest.approx(2 * -1.5 - 1 / 1.5**2, rel=1e-15)


@pytest.mark.parametrize("text, column, reason", [
    ("__import__('os')", 1, "unknown name '__import__'"),
    ("t.real", 2, "'.' is allowed only inside a number such as 0.5: no attribute access"),
    ("os.system", 3, "'.' is allowed only .*: no attribute access"),
    ("x", 1, "unknown name 'x': the names are t, pi and the functions sin, cos"),
    ("e", 1, r"unknown name 'e' \(Euler's number is exp\(1\)\)"),
    ("sin(t,1)", 7, "too many arguments: sin takes exactly 1"),
    ("atan2(t)", 8, "too few arguments: atan2 takes exactly 2, got 1"),
    ("'t'", 1, "quotes are not allowed"),
    ('"t"', 1, "quotes are not allowed"),
    ("t[0]", 2, r"subscripts \('\['\) are not allowed"),
    ("(t", 3, r"expected '\)' to close the '\(' at column 1, found the end of the expression"),
    ("t)", 2, r"unbalanced '\)': there is no '\(' to close"),
    ("t +", 4, r"expected a number, t, pi, a function call or '\(' after '\+', found the end"),
    ("* t", 1, r"expected a number, .* at the start, found '\*'"),
    ("t * * t", 5, r"expected a number, .* after '\*', found '\*'"),
    ("", 1, "the expression is empty"),
    (" \t ", 1, "the expression is empty"),
    ("sin(x=t)", 6, "'=' is not allowed: no keyword arguments"),
    ("sin()", 5, "too few arguments: sin takes exactly 1, got 0"),
    ("sin(t t)", 7, r"expected ',' or '\)' in the call of sin at column 1, found 't'"),
    ("sin + t", 1, r"'sin' is a function: call it as sin\(\.\.\.\)"),
    ("t(1)", 2, r"unexpected '\(' after a complete expression"),
    ("2 3", 3, "unexpected number 3 after a complete expression"),
    ("2t", 1, "malformed number '2t'"),
    ("0x1F", 1, "malformed number '0x1F'.*no hex"),
    ("1_000", 1, "malformed number '1_000'"),
    ("1e999", 1, "the number 1e999 overflows a double"),
    ("t ^ 2", 3, r"'\^' is not allowed: write powers as \*\*"),
    ("t\n+ 1", 2, r"character '\\n' is not allowed"),
    ("t" + "+t" * 500, MAX_LENGTH + 1, "the expression is 1001 characters long; MAX_LENGTH = 1000"),
    ("(" * 51 + "t" + ")" * 51, 51, "nested deeper than MAX_DEPTH = 50 levels"),
    ("sin(" * 51 + "t" + ")" * 51, 204, "nested deeper than MAX_DEPTH = 50 levels"),
])
def test_refusals_name_column_and_reason(text, column, reason):
    with pytest.raises(ExpressionError, match=f"^column {column}: {reason}") as caught:
        parse(text, "path.x")
    assert (caught.value.key, caught.value.column) == ("path.x", column)
    assert str(caught.value) == f"column {column}: {caught.value.reason}"


@pytest.mark.parametrize("text", [
    "t" + "+t" * 499 + " ",  # MAX_LENGTH characters exactly
    "(" * MAX_DEPTH + "t" + ")" * MAX_DEPTH,
    "sin(" * (MAX_DEPTH - 1) + "(t)" + ")" * (MAX_DEPTH - 1),
    "-" * (MAX_LENGTH - 1) + "t",  # long chains parse and build without deep recursion
    "t" + "**1" * 333,
    "t" + "-1" * 499,
])
def test_the_limits_themselves_are_accepted(text):
    assert len(text) <= MAX_LENGTH
    t = ca.SX.sym("t")
    assert parse(text, "path.x").build(t).shape == (1, 1)


def test_error_pickles_and_expression_is_frozen():
    error = pickle.loads(pickle.dumps(ExpressionError("path.y", 3, "unexpected 't'")))
    assert (error.key, error.column, str(error)) == ("path.y", 3, "column 3: unexpected 't'")
    expression = parse(CIRCLE_X, "path.x")
    assert expression.text == CIRCLE_X and expression == parse(CIRCLE_X, "path.y")
    assert pickle.loads(pickle.dumps(expression)) == expression  # plain data, no SX inside
    with pytest.raises(AttributeError):
        expression.text = "t"


def test_source_never_evaluates_text():
    source = Path(_expression.__file__).read_text()
    for forbidden in ("eval(", "exec(", "compile("):
        assert forbidden not in source
    assert not re.search(r"^\s*(import ast|from ast )", source, re.MULTILINE)
