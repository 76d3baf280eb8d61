"""Plant eq (1)-(4): kinematics with slip, at theta = 0 and pi/2 by hand and
against an independent numpy model; without the slip model no slip term is in the graph."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.model import Structure
from wmrgen.model._plant import (DISTURBANCE_MODEL, DISTURBANCE_SCALE, INITIAL_POSE, R,
                                disturbance, input_matrix, plant_rhs)

EXACT = 1e-12  # closed form evaluated in double precision
TRIG = 1e-15  # cos(pi/2) = 6e-17 in double, times inputs of order 1
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations


def numpy_plant(s, u, r, scale):
    """Eq (1)-(4) written independently of CasADi."""
    x, y, theta = s
    v, w = u
    dv, dw = scale * np.tanh(v), scale * 0.2 * np.tanh(w)
    dx = dv * np.cos(theta) + dw * np.sin(theta)
    dy = dv * np.sin(theta) - dw * np.cos(theta)
    return np.array([np.cos(theta) * v - r * np.sin(theta) * w + dx,
                     np.sin(theta) * v + r * np.cos(theta) * w + dy,
                     w])


@pytest.mark.parametrize("v, w", [(1.0, 0.0), (0.0, 1.0), (2.0, -0.5), (-1.5, 3.0)])
@pytest.mark.parametrize("r", [1.0, 0.0, 0.4])
def test_theta_zero(library, v, w, r):
    """theta = 0: x' = v + tanh v, y' = r w - 0.2 tanh w, theta' = w."""
    expected = (v + math.tanh(v), r * w - 0.2 * math.tanh(w), w)
    assert library.plant([3.0, -1.0, 0.0], [v, w], r, 1.0) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("v, w", [(1.0, 0.0), (0.0, 1.0), (2.0, -0.5), (-1.5, 3.0)])
@pytest.mark.parametrize("r", [1.0, 0.0, 0.4])
def test_theta_half_pi(library, v, w, r):
    """theta = pi/2: x' = -r w + 0.2 tanh w, y' = v + tanh v, theta' = w."""
    expected = (-r * w + 0.2 * math.tanh(w), v + math.tanh(v), w)
    got = library.plant([0.0, 0.0, math.pi / 2], [v, w], r, 1.0)
    assert got == pytest.approx(expected, abs=10 * TRIG)


@pytest.mark.parametrize("theta", [0.0, math.pi / 2, 1.0, -2.5])
def test_zero_scale_is_the_ideal_kinematics(library, theta):
    v, w, r = 1.2, -0.7, 1.0
    expected = (math.cos(theta) * v - r * math.sin(theta) * w,
                math.sin(theta) * v + r * math.cos(theta) * w, w)
    assert library.plant([0.0, 0.0, theta], [v, w], r, 0.0) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("scale", [0.0, 1.0, 2.5])
def test_disturbance_eq_2_to_4(library, scale):
    """theta = 0: d = scale (tanh v, -0.2 tanh w); theta = pi/2: scale (0.2 tanh w, tanh v)."""
    v, w = 0.8, -1.3
    at_zero = (scale * math.tanh(v), -scale * 0.2 * math.tanh(w))
    at_half_pi = (scale * 0.2 * math.tanh(w), scale * math.tanh(v))
    assert library.disturbance(0.0, [v, w], scale) == pytest.approx(at_zero, abs=EXACT)
    assert library.disturbance(math.pi / 2, [v, w], scale) == pytest.approx(at_half_pi, abs=TRIG)


def test_disturbance_is_bounded_by_its_saturation(library):
    """|d| = scale sqrt(tanh^2 v + 0.04 tanh^2 w) < scale sqrt(1.04) for any input."""
    d = library.disturbance(0.3, [1e6, -1e6], 1.0)
    assert np.hypot(*d) == pytest.approx(math.sqrt(1.04), abs=EXACT)


def test_plant_matches_independent_numpy_model(library, rng):
    states = rng.uniform(-5, 5, (6, 3))
    inputs = rng.uniform(-3, 3, (6, 2))
    r, scale = rng.uniform(0, 2, 6), rng.uniform(0, 2, 6)
    got = np.array([library.plant(*args) for args in zip(states, inputs, r, scale)])
    expected = np.array([numpy_plant(*args) for args in zip(states, inputs, r, scale)])
    np.testing.assert_allclose(got, expected, rtol=EXACT, atol=EXACT)


def test_compiled_matches_symbolic(library, rng):
    s, u, r, scale = rng.normal(size=3), rng.normal(size=2), 0.7, 1.3
    symbolic = np.asarray(library.symbolic("plant")(s, u, r, scale)).ravel()
    np.testing.assert_allclose(library.plant(s, u, r, scale), symbolic, rtol=CODEGEN, atol=CODEGEN)


@pytest.mark.parametrize("r", [1.0, 0.0, 0.3])
def test_input_matrix_determinant_is_r(r):
    theta = ca.SX.sym("theta")
    det = ca.Function("det", [theta], [ca.det(input_matrix(theta, r))])
    assert float(det(0.9)) == pytest.approx(r, abs=EXACT)


def test_jacobian_at_theta_zero(library):
    """A = df/ds has only the theta column: (-r w + dw, v + dv, 0);
    B = [[1 + sech^2 v, 0], [0, r - 0.2 sech^2 w], [0, 1]] (scale 1)."""
    v, w, r = 0.6, -0.9, 1.0
    A, B = library.plant_jacobian([1.0, 2.0, 0.0], [v, w], r, 1.0)
    sech2 = lambda a: 1 / math.cosh(a) ** 2
    A_hand = np.array([[0, 0, -r * w + 0.2 * math.tanh(w)],
                       [0, 0, v + math.tanh(v)],
                       [0, 0, 0]])
    B_hand = np.array([[1 + sech2(v), 0], [0, r - 0.2 * sech2(w)], [0, 1]])
    np.testing.assert_allclose(A, A_hand, atol=EXACT)
    np.testing.assert_allclose(B, B_hand, atol=EXACT)


def test_plant_rhs_is_the_plant_block(rng):
    """plant_rhs, the model function the closed loop uses, against the numpy model."""
    s, u = ca.SX.sym("s", 3), ca.SX.sym("u", 2)
    r, scale = ca.SX.sym("r"), ca.SX.sym("scale")
    f = ca.Function("f", [s, u, r, scale], [plant_rhs(s, u, r, scale)])
    state, inputs = rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 2)
    np.testing.assert_allclose(np.asarray(f(state, inputs, 0.7, 1.3)).ravel(),
                               numpy_plant(state, inputs, 0.7, 1.3), rtol=EXACT, atol=EXACT)


def test_without_slip_the_disturbance_is_not_in_the_graph(rng):
    """slip=False: the pose rate is g u with theta' = w, and does not read scale at all."""
    s, u = ca.SX.sym("s", 3), ca.SX.sym("u", 2)
    r, scale = ca.SX.sym("r"), ca.SX.sym("scale")
    no_slip = plant_rhs(s, u, r, scale, slip=False)
    assert not ca.depends_on(no_slip, scale)
    assert ca.depends_on(plant_rhs(s, u, r, scale), scale)
    assert "tanh" not in str(no_slip)
    f = ca.Function("f", [s, u, r], [no_slip])
    state, inputs = rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 2)
    np.testing.assert_allclose(np.asarray(f(state, inputs, 0.7)).ravel(),
                               numpy_plant(state, inputs, 0.7, 0.0), rtol=EXACT, atol=EXACT)


def test_no_slip_structure_has_no_disturbance_scale():
    """disturbance.model = "none": disturbance.scale is not a runtime parameter of the build."""
    keys = lambda structure: [p.key for p in structure.assemble().parameters]
    assert keys(Structure())[:2] == [R.key, DISTURBANCE_SCALE.key]
    assert DISTURBANCE_SCALE.key not in keys(Structure(disturbance="none"))
    assert R.key in keys(Structure(disturbance="none"))


def test_declarations_are_the_papers():
    """r = 1 m (>= 0), the slip of eq (2)-(4) at scale 1, start pose (0, 0.6, 0) (reading R8)."""
    assert (R.default, R.rule.text) == (1.0, ">= 0")
    assert DISTURBANCE_MODEL.allowed() == ("paper", "none") and DISTURBANCE_MODEL.default == "paper"
    assert DISTURBANCE_SCALE.default == 1.0
    assert INITIAL_POSE.default == (0.0, 0.6, 0.0) and INITIAL_POSE.role == "setting"


def test_disturbance_function_matches_the_block(library, rng):
    theta, u, scale = 0.4, rng.uniform(-3, 3, 2), 1.7
    d = np.asarray(ca.evalf(disturbance(theta, ca.DM(u), scale))).ravel()
    np.testing.assert_allclose(library.disturbance(theta, u, scale), d, rtol=CODEGEN, atol=CODEGEN)
