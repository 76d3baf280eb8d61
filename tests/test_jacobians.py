"""The generated Jacobians, plant_jacobian (A = df/ds, B = df/du) and
closed_loop_jacobian (d X_dot / d X), compiled, against CasADi AD of the
symbolic functions and against central differences of the compiled functions.
The closed loop is generated per structure, so its Jacobian is checked on the
library of each structure below."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.codegen import load_library
from wmrgen.scenario import Scenario

#: Compiled generated Jacobian vs CasADi's MX AD through the symbolic function:
#: the same derivative, evaluated in a different operation order (C vs VM).
AD_RTOL = 1e-12
#: Central-difference step, absolute in every coordinate (m, rad, observer state):
#: the closed loop's sensitivity scale is set by d_hat = z + L xi, not by |x_j|.
FD_STEP = 1e-5
#: Central differences, relative to max(1, |f|, |J|): truncation h^2 |f'''| / 6
#: (|f'''| grows like L^3 ~ 2e4 through d_hat = z + L xi: ~3e-7) plus rounding eps S / h
#: (z' cancels terms of size S ~ L^2 |xi| ~ 1e4: ~2e-7), against |J| of a few hundred;
#: the worst seen is 5e-9 relative.
FD_RTOL = 1e-7
N_POINTS = 8

CLOSED_LOOP_SCENARIOS = {
    "proposed": Scenario(),
    "conventional": Scenario().with_values({"controller.law": "bc", "controller.ndob": False}),
    "proposed_line": Scenario().with_values({"path.kind": "line"}),
    "conventional_ndob_no_slip": Scenario().with_values({"controller.law": "bc",
                                                         "disturbance.model": "none"}),
}


def ad_jacobians(function: ca.Function, wrt: list[int]) -> ca.Function:
    """MX AD of output 0 of ``function`` with respect to the inputs ``wrt``."""
    inputs = [ca.MX.sym(function.name_in(i), *function.size_in(i)) for i in range(function.n_in())]
    (output,) = function.call(inputs)[:1]
    return ca.Function(f"ad_{function.name()}", inputs,
                       [ca.densify(ca.jacobian(output, inputs[i])) for i in wrt])


def central_difference(f, x: np.ndarray) -> np.ndarray:
    """d f / d x by central differences, f: R^n -> R^m, shape (m, n)."""
    columns = []
    for j in range(x.size):
        h = FD_STEP
        step = np.zeros_like(x)
        step[j] = h
        columns.append((np.asarray(f(x + step)) - np.asarray(f(x - step))) / (2 * h))
    return np.column_stack(columns)


def plant_points(rng, n: int):
    """(s, u, r, scale): poses, inputs of both signs, the unicycle and offsets, slip on/off."""
    return [(rng.uniform([-20, -20, -math.pi], [20, 20, math.pi]), rng.uniform(-3, 3, 2),
             float(r), float(scale))
            for r, scale in zip(rng.choice([0.0, 0.5, 1.0], n), rng.choice([0.0, 1.0], n))]


def closed_loop_points(rng, n: int, L: float):
    """(t, X): poses around the circle of eq (21) and z with a small estimate d_hat = z + L xi."""
    points = []
    for _ in range(n):
        pose = rng.uniform([10, 10, -math.pi], [20, 20, math.pi])
        z = -L * pose[:2] + rng.uniform(-1, 1, 2)
        points.append((float(rng.uniform(0, 40)), np.concatenate([pose, z])))
    return points


@pytest.mark.parametrize("point", range(N_POINTS))
def test_plant_jacobian_against_ad(library, rng, point):
    s, u, r, scale = plant_points(rng, N_POINTS)[point]
    A, B = library.plant_jacobian(s, u, r, scale)
    A_ad, B_ad = (np.array(m) for m in ad_jacobians(library.symbolic("plant"), [0, 1])(s, u, r, scale))
    assert A.shape == (3, 3) and B.shape == (3, 2)
    np.testing.assert_allclose(A, A_ad, rtol=AD_RTOL, atol=AD_RTOL)
    np.testing.assert_allclose(B, B_ad, rtol=AD_RTOL, atol=AD_RTOL)


@pytest.mark.parametrize("point", range(N_POINTS))
def test_plant_jacobian_against_central_differences(library, rng, point):
    s, u, r, scale = plant_points(rng, N_POINTS)[point]
    A, B = library.plant_jacobian(s, u, r, scale)
    A_fd = central_difference(lambda x: library.plant(x, u, r, scale), s)
    B_fd = central_difference(lambda x: library.plant(s, x, r, scale), u)
    size = max(1.0, np.abs(library.plant(s, u, r, scale)).max(), np.abs(A).max(), np.abs(B).max())
    np.testing.assert_allclose(A, A_fd, rtol=0, atol=FD_RTOL * size)
    np.testing.assert_allclose(B, B_fd, rtol=0, atol=FD_RTOL * size)


def test_plant_jacobian_is_eq1_at_rest(library):
    """At u = 0, no slip: A = 0 and B = [g(theta); 0 1], the input matrix of eq (1)."""
    theta, r = 0.7, 0.5
    A, B = library.plant_jacobian(np.array([1.0, 2.0, theta]), np.zeros(2), r, 0.0)
    c, s = math.cos(theta), math.sin(theta)
    np.testing.assert_allclose(A, np.zeros((3, 3)), atol=AD_RTOL)
    np.testing.assert_allclose(B, [[c, -r * s], [s, r * c], [0, 1]], rtol=AD_RTOL, atol=AD_RTOL)


@pytest.mark.parametrize("name", list(CLOSED_LOOP_SCENARIOS))
@pytest.mark.parametrize("point", range(N_POINTS // 2))
def test_closed_loop_jacobian_against_ad(rng, name, point):
    scenario = CLOSED_LOOP_SCENARIOS[name]
    library, p = load_library(scenario), scenario.parameter_vector()
    t, X = closed_loop_points(rng, N_POINTS, scenario["observer.L"])[point]
    jacobian = library.closed_loop_jacobian(t, X, p)
    expected = np.array(ad_jacobians(library.symbolic("closed_loop"), [1])(t, X, p))
    assert jacobian.shape == (5, 5)
    np.testing.assert_allclose(jacobian, expected, rtol=AD_RTOL, atol=AD_RTOL * np.abs(expected).max())


@pytest.mark.parametrize("name", list(CLOSED_LOOP_SCENARIOS))
@pytest.mark.parametrize("point", range(N_POINTS // 2))
def test_closed_loop_jacobian_against_central_differences(rng, name, point):
    scenario = CLOSED_LOOP_SCENARIOS[name]
    library, p = load_library(scenario), scenario.parameter_vector()
    t, X = closed_loop_points(rng, N_POINTS, scenario["observer.L"])[point]
    jacobian = library.closed_loop_jacobian(t, X, p)
    fd = central_difference(lambda x: library.closed_loop(t, x, p), X)
    size = max(1.0, np.abs(library.closed_loop(t, X, p)).max(), np.abs(jacobian).max())
    np.testing.assert_allclose(jacobian, fd, rtol=0, atol=FD_RTOL * size)
