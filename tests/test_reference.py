"""Reference generator (reading R4): the path components and the heading and
velocities derived from them by AD, at points computed by hand, through the
model function ``reference(path, t, p)`` and the compiled ``reference(t, p)`` of
the circle and line structures."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen.codegen import load_library
from wmrgen.model import Path as PathComponent
from wmrgen.model import Values
from wmrgen.model.paths import Circle, Line
from wmrgen.model._reference import REFERENCE_NAMES, reference
from wmrgen.spec import Parameter

EXACT = 1e-12  # closed form evaluated in double precision (a few ulps of values ~15)
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: eq (21): x = 15 - 2 cos(t + pi/2), y = 15 - 2 sin(t + pi/2)
CIRCLE = wmrgen.Scenario()
#: section 4.1: x = t + 10, y = 10
LINE = wmrgen.load_scenario(SCENARIOS / "straight_proposed.toml")


@pytest.fixture(scope="module")
def line_library():
    return load_library(LINE)


def wrapped(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


def _constant(value) -> ca.SX:
    return ca.SX(ca.DM(list(value))) if isinstance(value, tuple) else ca.SX(value)


def model_reference(path, t, values=None) -> tuple:
    """(x_d, y_d, theta_d, v_r, w_r) of ``reference(path, t, p)`` with the path's
    defaults unless ``values`` changes them."""
    table = {p.key: p.default for p in path.parameters} | (values or {})
    ref = reference(path, ca.SX(t), Values({k: _constant(v) for k, v in table.items()}))
    return tuple(np.asarray(ca.evalf(ref.vector()), dtype=float).ravel())


def circle_by_hand(t):
    """Eq (21) rewritten: x_d = 15 + 2 sin t, y_d = 15 - 2 cos t, heading t, v 2, w 1."""
    return (15 + 2 * math.sin(t), 15 - 2 * math.cos(t), wrapped(t), 2.0, 1.0)


TIMES = [0.0, 0.5, 1.0, math.pi / 2, 3.0, 4.0, 10.0, 40.0]


@pytest.mark.parametrize("t", TIMES)
def test_circle_of_eq21(library, t):
    assert library.reference(t, CIRCLE.parameter_vector()) == pytest.approx(circle_by_hand(t),
                                                                            abs=EXACT)


@pytest.mark.parametrize("t", TIMES)
def test_circle_of_eq21_by_the_model_function(t):
    assert model_reference(Circle(), t) == pytest.approx(circle_by_hand(t), abs=EXACT)


def test_circle_starts_at_15_13_heading_east(library):
    x_d, y_d, theta_d, v_r, w_r = library.reference(0.0, CIRCLE.parameter_vector())
    assert (x_d, y_d) == pytest.approx((15.0, 13.0), abs=EXACT)
    assert theta_d == pytest.approx(0.0, abs=EXACT)
    assert (v_r, w_r) == pytest.approx((2.0, 1.0), abs=EXACT)


@pytest.mark.parametrize("t", [0.0, 1.0, 7.5, 40.0])
def test_straight_line_of_section_4_1(line_library, t):
    expected = (t + 10, 10.0, 0.0, 1.0, 0.0)
    assert line_library.reference(t, LINE.parameter_vector()) == pytest.approx(expected, abs=EXACT)
    assert model_reference(Line(), t) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("velocity", [(3.0, 4.0), (-1.0, 0.0), (0.0, -2.0), (-0.5, 0.5)])
def test_line_in_any_direction(line_library, velocity):
    vx, vy = velocity
    t = 2.0
    values = {"path.start": (1.0, -2.0), "path.velocity": velocity}
    expected = (1 + vx * t, -2 + vy * t, math.atan2(vy, vx), math.hypot(vx, vy), 0.0)
    p = LINE.with_values(values).parameter_vector()
    assert line_library.reference(t, p) == pytest.approx(expected, abs=EXACT)
    assert model_reference(Line(), t, values) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("radius, omega, phase", [(2.0, 1.0, math.pi / 2), (3.0, -0.5, 0.0),
                                                  (0.5, 2.0, 1.0), (1.0, -1.0, -2.0)])
def test_circle_speed_turn_rate_and_heading(library, radius, omega, phase):
    """x_d' = R w sin(w t + phi), y_d' = -R w cos(w t + phi): v_r = R |w|, w_r = w and
    theta_d = w t + phi - pi/2 (+ pi when w < 0)."""
    t = 0.7
    angle = omega * t + phase
    heading = angle - math.pi / 2 + (math.pi if omega < 0 else 0.0)
    expected = (5 - radius * math.cos(angle), 6 - radius * math.sin(angle), wrapped(heading),
                radius * abs(omega), omega)
    values = {"path.center": (5.0, 6.0), "path.radius": radius, "path.omega": omega,
              "path.phase": phase}
    compiled = library.reference(t, CIRCLE.with_values(values).parameter_vector())
    for got in (compiled, model_reference(Circle(), t, values)):
        assert got[:2] + got[3:] == pytest.approx(expected[:2] + expected[3:], abs=EXACT)
        assert wrapped(got[2] - expected[2]) == pytest.approx(0.0, abs=EXACT)


def test_path_positions_are_the_documented_formulas():
    """Line: start + velocity t (section 4.1); circle: centre - R (cos, sin)(w t + phi), eq (21).
    (The old single drifting-circle family is now two components.)"""
    t = ca.SX.sym("t")
    line = Values({"path.start": _constant((1.0, 2.0)), "path.velocity": _constant((0.3, -0.4))})
    circle = Values({"path.center": _constant((1.0, 2.0)), "path.radius": ca.SX(1.5),
                     "path.omega": ca.SX(0.8), "path.phase": ca.SX(0.2)})
    f = ca.Function("p", [t], [Line().position(t, line), Circle().position(t, circle)])
    tt = 1.7
    at_line, at_circle = (np.asarray(v).ravel() for v in f(tt))
    assert tuple(at_line) == pytest.approx((1 + 0.3 * tt, 2 - 0.4 * tt), abs=EXACT)
    assert tuple(at_circle) == pytest.approx((1 - 1.5 * math.cos(0.8 * tt + 0.2),
                                              2 - 1.5 * math.sin(0.8 * tt + 0.2)), abs=EXACT)


class Trochoid(PathComponent):
    """A drifting circle (drift plus rotation): its curvature varies along the path."""

    name = "trochoid"
    parameters = (Parameter("path.drift", (1.0, 0.5), "m/s"), Parameter("path.radius", 2.0, "m"),
                  Parameter("path.omega", 1.5, "rad/s"), Parameter("path.phase", 0.3, "rad"))

    def position(self, t, p):
        angle = p["path.omega"] * t + p["path.phase"]
        return p["path.drift"] * t - p["path.radius"] * ca.vertcat(ca.cos(angle), ca.sin(angle))


def test_reference_of_a_drifting_circle_against_closed_form():
    """Any path: theta_d, v_r and w_r from the closed-form derivatives (w_r by curvature)."""
    vx, vy, radius, omega, phase = 1.0, 0.5, 2.0, 1.5, 0.3
    tt = 0.9
    a = omega * tt + phase
    dx = vx + radius * omega * math.sin(a)
    dy = vy - radius * omega * math.cos(a)
    ddx = radius * omega**2 * math.cos(a)
    ddy = radius * omega**2 * math.sin(a)
    expected = (vx * tt - radius * math.cos(a), vy * tt - radius * math.sin(a),
                math.atan2(dy, dx), math.hypot(dx, dy), (dx * ddy - dy * ddx) / (dx**2 + dy**2))
    assert model_reference(Trochoid(), tt) == pytest.approx(expected, abs=EXACT)


def test_reference_at_an_expression_of_time():
    """t may be an expression (k dt in the integrator): AD is taken in a fresh symbol."""
    k, dt = ca.SX.sym("k"), ca.SX.sym("dt")
    p = Values({key.key: _constant(key.default) for key in Circle.parameters})
    ref = reference(Circle(), k * dt, p)
    f = ca.Function("r", [k, dt], [ref.vector()])
    assert tuple(np.asarray(f(150, 0.01)).ravel()) == pytest.approx(circle_by_hand(1.5), abs=EXACT)


@pytest.mark.parametrize("scenario", [CIRCLE, LINE], ids=["circle", "line"])
def test_compiled_matches_symbolic(library, line_library, scenario, rng):
    lib = library if scenario.structure.path == "circle" else line_library
    symbolic = lib.symbolic("reference")
    assert symbolic.name_out() == list(REFERENCE_NAMES)
    entries = scenario.assembly.entries
    on_path = [i for i, e in enumerate(entries) if e.name.startswith("path.")]
    for t in rng.uniform(0, 40, 5):
        p = scenario.parameter_vector()
        p[on_path] = rng.uniform(0.5, 3, len(on_path))
        expected = [float(v) for v in symbolic(t, p)]
        np.testing.assert_allclose(lib.reference(t, p), expected, rtol=CODEGEN, atol=CODEGEN)
