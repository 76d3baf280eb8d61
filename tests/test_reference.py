"""Reference generator (reading R4): paths and the heading and
velocities derived from them by AD, at points computed by hand."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.parameters import CirclePath, LinePath
from wmrgen.reference import REFERENCE_NAMES, path_position, reference

EXACT = 1e-12  # closed form evaluated in double precision (a few ulps of values ~15)
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations

CIRCLE = CirclePath().vector()  # eq (21): x = 15 - 2 cos(t + pi/2), y = 15 - 2 sin(t + pi/2)
LINE = LinePath().vector()  # section 4.1: x = t + 10, y = 10


def wrapped(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


def circle_by_hand(t):
    """Eq (21) rewritten: x_d = 15 + 2 sin t, y_d = 15 - 2 cos t, heading t, v 2, w 1."""
    return (15 + 2 * math.sin(t), 15 - 2 * math.cos(t), wrapped(t), 2.0, 1.0)


@pytest.mark.parametrize("t", [0.0, 0.5, 1.0, math.pi / 2, 3.0, 4.0, 10.0, 40.0])
def test_circle_of_eq21(library, t):
    assert library.reference(t, CIRCLE) == pytest.approx(circle_by_hand(t), abs=EXACT)


def test_circle_starts_at_15_13_heading_east(library):
    x_d, y_d, theta_d, v_r, w_r = library.reference(0.0, CIRCLE)
    assert (x_d, y_d) == pytest.approx((15.0, 13.0), abs=EXACT)
    assert theta_d == pytest.approx(0.0, abs=EXACT)
    assert (v_r, w_r) == pytest.approx((2.0, 1.0), abs=EXACT)


@pytest.mark.parametrize("t", [0.0, 1.0, 7.5, 40.0])
def test_straight_line_of_section_4_1(library, t):
    assert library.reference(t, LINE) == pytest.approx((t + 10, 10.0, 0.0, 1.0, 0.0), abs=EXACT)


@pytest.mark.parametrize("velocity", [(3.0, 4.0), (-1.0, 0.0), (0.0, -2.0), (-0.5, 0.5)])
def test_line_in_any_direction(library, velocity):
    vx, vy = velocity
    t = 2.0
    path = [1.0, -2.0, vx, vy, 0.0, 0.0, 0.0]
    expected = (1 + vx * t, -2 + vy * t, math.atan2(vy, vx), math.hypot(vx, vy), 0.0)
    assert library.reference(t, path) == pytest.approx(expected, abs=EXACT)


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
    got = library.reference(t, [5.0, 6.0, 0.0, 0.0, radius, omega, phase])
    assert got[:2] + got[3:] == pytest.approx(expected[:2] + expected[3:], abs=EXACT)
    assert wrapped(got[2] - expected[2]) == pytest.approx(0.0, abs=EXACT)


def test_path_position_is_the_documented_family():
    t = ca.SX.sym("t")
    path = [1.0, 2.0, 0.3, -0.4, 1.5, 0.8, 0.2]
    f = ca.Function("p", [t], [path_position(t, path)])
    tt = 1.7
    expected = (1 + 0.3 * tt - 1.5 * math.cos(0.8 * tt + 0.2),
                2 - 0.4 * tt - 1.5 * math.sin(0.8 * tt + 0.2))
    assert np.asarray(f(tt)).ravel() == pytest.approx(expected, abs=EXACT)


def test_reference_of_a_drifting_circle_against_closed_form():
    """Drift plus rotation (a trochoid): w_r from the closed-form derivatives."""
    t = ca.SX.sym("t")
    x0, y0, vx, vy, radius, omega, phase = 0.0, 0.0, 1.0, 0.5, 2.0, 1.5, 0.3
    f = ca.Function("r", [t], [reference(t, [x0, y0, vx, vy, radius, omega, phase])])
    tt = 0.9
    a = omega * tt + phase
    dx = vx + radius * omega * math.sin(a)
    dy = vy - radius * omega * math.cos(a)
    ddx = radius * omega**2 * math.cos(a)
    ddy = radius * omega**2 * math.sin(a)
    expected = (x0 + vx * tt - radius * math.cos(a), y0 + vy * tt - radius * math.sin(a),
                math.atan2(dy, dx), math.hypot(dx, dy), (dx * ddy - dy * ddx) / (dx**2 + dy**2))
    assert np.asarray(f(tt)).ravel() == pytest.approx(expected, abs=EXACT)


def test_compiled_matches_symbolic(library, rng):
    symbolic = library.symbolic("reference")
    assert symbolic.name_out() == list(REFERENCE_NAMES)
    times, paths = rng.uniform(0, 40, 5), rng.uniform(-3, 3, (5, 7))
    compiled = np.array([library.reference(t, p) for t, p in zip(times, paths)])
    expected = np.array([[float(v) for v in symbolic(t, p)] for t, p in zip(times, paths)])
    np.testing.assert_allclose(compiled, expected, rtol=CODEGEN, atol=CODEGEN)
