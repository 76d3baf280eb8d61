"""Posture error in the robot frame (Kanayama) and the wrap of e_theta."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen import Scenario
from wmrgen.model._tracking import posture_error, posture_error_along, wrap_angle

EXACT = 1e-12  # closed form evaluated in double precision
WRAP = 1e-13  # range reduction of angles up to 100 rad costs ~100 ulps of pi
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations

PI = math.pi  # the double nearest pi; it is below the true pi, so -PI lies in (-pi, pi]


@pytest.mark.parametrize("pose, desired, expected", [
    ((0, 0, 0), (1, 2, 0), (1, 2, 0)),  # robot frame = world frame
    ((0, 0, PI / 2), (1, 2, PI / 2), (2, -1, 0)),  # heading north: ahead is +y
    ((0, 0, PI), (1, 2, PI), (-1, -2, 0)),  # heading west: both flip
    ((0, 0, -PI / 2), (1, 2, -PI / 2), (-2, 1, 0)),  # heading south
    ((1, 1, 0), (1, 1, 0.3), (0, 0, 0.3)),  # only heading error
    ((2, 3, PI / 4), (3, 4, PI / 4), (math.sqrt(2), 0, 0)),  # straight ahead by sqrt 2
    ((2, 3, PI / 4), (1, 4, PI / 4), (0, math.sqrt(2), 0)),  # to the left by sqrt 2
])
def test_kanayama_errors_for_simple_poses(library, pose, desired, expected):
    assert library.posture_error(pose, desired) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("difference, wrapped", [
    (0.0, 0.0),
    (PI, PI),  # atan2(+1.2e-16, -1) = +PI
    (-PI, -PI),  # atan2(-1.2e-16, -1) = -PI, which is > -pi since PI < pi
    (PI + 0.1, -PI + 0.1),
    (-PI - 0.1, PI - 0.1),
    (2 * PI + 0.3, 0.3),
    (-2 * PI - 0.3, -0.3),
    (7 * PI / 2, -PI / 2),
    (100.0, 100.0 - 32 * PI),
])
def test_heading_error_wrap(library, difference, wrapped):
    """theta = 0 so that theta_d - theta is exactly ``difference`` (no rounding at +-PI)."""
    e_theta = library.posture_error([0, 0, 0], [0, 0, difference])[2]
    assert e_theta == pytest.approx(wrapped, abs=WRAP)


def test_wrap_range_and_angle_preserved(rng):
    """wrap(a) is in [-PI, PI] (the doubles of (-pi, pi]) and has the same sin and cos."""
    a = ca.SX.sym("a")
    f = ca.Function("wrap", [a], [wrap_angle(a)])
    angles = np.concatenate([rng.uniform(-50, 50, 200), [k * PI for k in range(-5, 6)]])
    wrapped = np.asarray(f.map(angles.size)(angles)).ravel()
    assert np.all(np.abs(wrapped) <= PI)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=WRAP)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=WRAP)


def test_error_is_the_world_difference_rotated_into_the_robot_frame(library, rng):
    """R(theta) (e_D, e_L) = (x_d - x, y_d - y), so |(e_D, e_L)| is the distance."""
    pose, desired = rng.uniform(-10, 10, 3), rng.uniform(-10, 10, 3)
    e_D, e_L, _ = library.posture_error(pose, desired)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = (c * e_D - s * e_L, s * e_D + c * e_L)
    assert world == pytest.approx(tuple(desired[:2] - pose[:2]), abs=EXACT)


def test_compiled_matches_symbolic(library, rng):
    pose, desired = rng.uniform(-10, 10, 3), rng.uniform(-10, 10, 3)
    symbolic = np.asarray(library.symbolic("posture_error")(pose, desired)).ravel()
    np.testing.assert_allclose(library.posture_error(pose, desired), symbolic,
                               rtol=CODEGEN, atol=CODEGEN)


#: posture_error_along against posture_error: same quantities by other formulas
#: (atan2 of the rotated heading vs wrap of a difference), a few ulp apart.
ALONG_ATOL = 1e-12


def test_posture_error_along_the_heading_equals_posture_error(rng):
    state, pos, heading = ca.SX.sym("s", 3), ca.SX.sym("p", 2), ca.SX.sym("h", 2)
    e, cos_e, sin_e = posture_error_along(state, pos, heading)
    theta_d = ca.atan2(heading[1], heading[0])
    reference_e = posture_error(state, ca.vertcat(pos, theta_d))
    f = ca.Function("both", [state, pos, heading],
                    [e - reference_e, cos_e - ca.cos(reference_e[2]), sin_e - ca.sin(reference_e[2])])
    for _ in range(200):
        args = (rng.uniform(-20, 20, 3) * [1, 1, 0.5], rng.uniform(-20, 20, 2),
                rng.uniform(-3, 3, 2) * rng.choice([1e-3, 1.0, 50.0]))
        for difference in f(*args):
            np.testing.assert_allclose(np.asarray(difference, dtype=float), 0.0, atol=ALONG_ATOL)


@pytest.mark.parametrize("t", [0.0, 3.3, 17.0])
def test_loop_errors_are_the_posture_error_of_the_reference(library, rng, t):
    """The errors the compiled loop's control reports (posture_error_along the reference
    velocity) against the posture_error block at the reference's (x_d, y_d, theta_d)."""
    p = Scenario().parameter_vector()
    pose = np.concatenate([rng.uniform(10, 20, 2), rng.uniform(-PI, PI, 1)])
    _, e, _ = library.control(t, pose, [0.0, 0.0], p)
    x_d, y_d, theta_d, _, _ = library.reference(t, p)
    expected = library.posture_error(pose, [x_d, y_d, theta_d])
    np.testing.assert_allclose(e[:2], expected[:2], atol=ALONG_ATOL)
    assert math.remainder(e[2] - expected[2], 2 * PI) == pytest.approx(0.0, abs=ALONG_ATOL)
