"""The generated, compiled closed loop against an independent numpy model.

``tests/reference_model.py`` re-implements the model in plain numpy; here
whole runs of the compiled simulator are compared with it column by column,
and the integrator and the two observers are checked for the properties they
claim: RK4 order 4, time that advances, d_hat -> d at rate L (continuous) and
by a factor exp(-L dt) per sample (discrete, unbiased).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from reference_model import COLUMNS, model_from_scenario, path_position, simulate_numpy
from wmrgen.parameters import (SIGNAL_NAMES, Controller, Disturbance, LinePath, Robot, Scenario,
                               TimeGrid)
from wmrgen.simulation import simulate

# ----------------------------------------------------------------------------- tolerances

#: Compiled vs numpy, per column, relative to max(1, largest |value| of the column):
#: both sum the same RK4 stages in a different order, so they differ by rounding only
#: (~1e-16 per operation, ~1e-13 per step once d_hat = z + L xi cancels |z| ~ L |xi|
#: ~ 400); over 4000 steps of a contracting loop that stays below ~4e-10, and any
#: modelling difference (a sign, a stage time, O(dt) sampling) is above 1e-4.
RUN_TOLERANCE = 1e-9
#: The t column must be k * dt bit for bit (time is k dt with an integer counter k).
TIME_TOLERANCE = 0.0
#: x_d, y_d against the path formula evaluated in Python: C and Python sin/cos may differ
#: by an ulp or two of the ~30 m positions.
PATH_TOLERANCE = 1e-12
#: Fitted global order of continuous-mode RK4 from dt = 0.02, 0.01, 0.005 (measured 4.02
#: without, 4.33 with disturbance: the observer transient at L dt up to 0.56 is still
#: pre-asymptotic); an order-3 or order-5 scheme would fall outside.
RK4_ORDER_BAND = (3.7, 4.5)
#: Fitted order of the one-step (local) error of the held-input plant RK4: 5 for RK4
#: (global 4); measured 4.99 at w ~ 7 rad/s, dt = 0.04 ... 0.01.
LOCAL_ORDER_BAND = (4.7, 5.3)
#: Continuous observer: fitted log-slope of |d_hat - d| relative to -L. RK4's factor per
#: step differs from exp(-L dt) by (L dt)^4 / 120 ~ 5e-9 relative; rounding of errors
#: fitted down to ~1e-7 |d| adds less than 1e-7.
OBSERVER_RATE_RTOL = 1e-6
#: Discrete observer: |e_{k+1} - a e_k| and the final |d_hat - d| [m/s]; the update is
#: exact for a constant d, so only rounding of z ~ beta |xi| ~ 200 (~1e-13) remains.
DISCRETE_OBSERVER_TOLERANCE = 1e-12

# ----------------------------------------------------------------------------- scenarios

PAPER = Scenario()
LINE = replace(PAPER, name="straight", path=LinePath(start=(10.0, 10.0), velocity=(1.0, 0.0)),
               robot=Robot(initial_pose=(0.0, 0.0, 0.0)))
BC = Controller(law="bc", ndob=False)
NO_DISTURBANCE = Disturbance(model="none")
UNICYCLE = Robot(r=0.0, initial_pose=PAPER.robot.initial_pose)
ZOH = TimeGrid(control="zoh")

RUNS = {
    "circle_bflbc_ndob": PAPER,
    "circle_bc": replace(PAPER, controller=BC),
    "line_bflbc_ndob": LINE,
    "circle_bflbc_ndob_zoh": replace(PAPER, time=ZOH),
    "circle_bc_zoh": replace(PAPER, controller=BC, time=ZOH),
    "line_bflbc_ndob_zoh": replace(LINE, time=ZOH),
    "circle_bflbc_ndob_no_disturbance": replace(PAPER, disturbance=NO_DISTURBANCE),
    "circle_bc_no_disturbance_zoh": replace(PAPER, controller=BC, disturbance=NO_DISTURBANCE,
                                            time=ZOH),
    "circle_bflbc_r0": replace(PAPER, robot=UNICYCLE, controller=Controller(ndob=False)),
    "circle_bc_r0_zoh": replace(PAPER, robot=UNICYCLE, controller=BC, time=ZOH),
}


def column_errors(compiled: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-column max |difference| / max(1, max |reference|)."""
    scale = np.maximum(1.0, np.abs(reference).max(axis=0))
    return np.abs(compiled - reference).max(axis=0) / scale


def test_reference_model_columns_are_the_signal_order():
    assert COLUMNS == SIGNAL_NAMES


@pytest.mark.parametrize("scenario", RUNS.values(), ids=RUNS.keys())
def test_compiled_run_matches_numpy_model(library, scenario):
    compiled = simulate(scenario, library).signals
    reference = simulate_numpy(scenario)
    assert compiled.shape == reference.shape == (scenario.time.n_steps + 1, len(SIGNAL_NAMES))
    errors = column_errors(compiled, reference)
    worst = {name: f"{e:.2e}" for name, e in zip(SIGNAL_NAMES, errors) if e > RUN_TOLERANCE}
    assert not worst, f"columns differing beyond {RUN_TOLERANCE:g}: {worst}"


def test_run_tolerance_separates_control_modes(library):
    """The comparison is not vacuous: zoh and continuous differ far beyond it."""
    continuous = simulate(PAPER, library).signals
    sampled = simulate(replace(PAPER, time=ZOH), library).signals
    assert column_errors(sampled, continuous).max() > 1e4 * RUN_TOLERANCE


# ----------------------------------------------------------------------------- time grid

#: 11.12 s at dt = 0.01 is 1113 points: every chunk length 1000, 100, 10, 1 is used.
@pytest.mark.parametrize("control", ["continuous", "zoh"])
@pytest.mark.parametrize("base", [PAPER, LINE], ids=["circle", "line"])
def test_time_advances_and_reference_follows_path(library, base, control):
    scenario = replace(base, time=TimeGrid(t_end=11.12, dt=0.01, control=control))
    result = simulate(scenario, library)
    k = np.arange(scenario.time.n_steps + 1, dtype=float)
    np.testing.assert_allclose(result.t, k * scenario.time.dt, rtol=0, atol=TIME_TOLERANCE)
    path = model_from_scenario(scenario).path
    expected = np.array([path_position(t, path) for t in result.t])
    np.testing.assert_allclose(result.x_d, expected[:, 0], rtol=0, atol=PATH_TOLERANCE)
    np.testing.assert_allclose(result.y_d, expected[:, 1], rtol=0, atol=PATH_TOLERANCE)
    # the reference moves: consecutive desired positions differ at every step
    assert np.all(np.hypot(np.diff(result.x_d), np.diff(result.y_d)) > 0.5 * scenario.time.dt)


# ----------------------------------------------------------------------------- RK4 order

NEAR_PATH = Robot(initial_pose=(14.0, 12.5, 0.3))  # 1 m off the circle's start (15, 13, 0)
SMOOTH = {
    "near_no_disturbance": replace(PAPER, robot=NEAR_PATH, disturbance=NO_DISTURBANCE),
    "near_disturbance_ndob": replace(PAPER, robot=NEAR_PATH),
}
ORDER_STEPS = (0.02, 0.01, 0.005)
FINAL_STATE = [SIGNAL_NAMES.index(n) for n in ("x", "y", "theta", "d_hat_x", "d_hat_y")]


def fitted_order(values_by_step: list[np.ndarray]) -> float:
    """Order p from solutions at steps h, h/2, h/4: log2 of the ratio of successive differences."""
    d = [np.max(np.abs(a - b)) for a, b in zip(values_by_step, values_by_step[1:])]
    return math.log2(d[0] / d[1])


@pytest.mark.parametrize("scenario", SMOOTH.values(), ids=SMOOTH.keys())
def test_continuous_mode_is_fourth_order(library, scenario):
    finals = [simulate(replace(scenario, time=TimeGrid(t_end=2.0, dt=dt)), library)
              .signals[-1, FINAL_STATE] for dt in ORDER_STEPS]
    order = fitted_order(finals)
    assert RK4_ORDER_BAND[0] < order < RK4_ORDER_BAND[1], f"fitted order {order:.3f}"


def exact_held_motion(pose, v: float, w: float, r: float, h: float) -> np.ndarray:
    """Exact pose after time h of eq (1) without slip for a constant input (v, w != 0)."""
    x, y, theta = pose
    end = theta + w * h
    sin_gain, cos_gain = math.sin(end) - math.sin(theta), math.cos(end) - math.cos(theta)
    return np.array([x + v / w * sin_gain + r * cos_gain,
                     y - v / w * cos_gain + r * sin_gain, end])


def test_zoh_held_step_is_rk4(library):
    """One step of step_zoh against the exact held-input solution: local error O(h^5).

    The sampled controller itself changes with dt, so a global order is not defined
    for zoh; what must be fourth order is the plant integration over one held step.
    The step starts at the same t = 2 s and pose for every h, with d_hat = 0, so the
    held u is the same and only h changes.
    """
    pose, t0, steps = (14.0, 12.5, 0.3), 2.0, (0.04, 0.02, 0.01)
    errors = []
    for h in steps:
        scenario = replace(PAPER, disturbance=NO_DISTURBANCE,
                           time=TimeGrid(t_end=40.0, dt=h, control="zoh"))
        beta = (1 - math.exp(-scenario.observer.L * h)) / h
        X = np.array([*pose, -beta * pose[0], -beta * pose[1]])  # d_hat = 0
        X_next, y = library.step_zoh(X, float(round(t0 / h)), scenario.parameter_vector())
        v, w = y[SIGNAL_NAMES.index("v")], y[SIGNAL_NAMES.index("w")]
        errors.append(np.max(np.abs(X_next[:3] - exact_held_motion(pose, v, w, 1.0, h))))
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert LOCAL_ORDER_BAND[0] < order < LOCAL_ORDER_BAND[1], f"local order {order:.3f}"


# ----------------------------------------------------------------------------- observers

CONSTANT_D = np.array([0.3, -0.2])  # world-frame disturbance [m/s]
HELD_U = np.array([1.5, 2.0])  # (v [m/s], w [rad/s])
OBSERVER_R = 0.7


def input_matrix(theta: float, r: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -r * s], [s, r * c]])


@pytest.mark.parametrize("L", [5.0, 28.0])
def test_continuous_observer_converges_at_rate_L(library, L):
    """RK4 of xi' = g u + d (d constant), theta' = w, z' = ndob_rate: |d_hat - d| ~ exp(-L t)."""
    dt, n = 1e-3, int(round(14.0 / L / 1e-3))  # down to exp(-14) ~ 1e-6 of the start

    def rate(X):
        xi, theta, z = X[0:2], X[2], X[3:5]
        z_dot, _ = library.ndob_rate(z, xi, theta, HELD_U, OBSERVER_R, L)
        return np.concatenate([input_matrix(theta, OBSERVER_R) @ HELD_U + CONSTANT_D,
                               [HELD_U[1]], z_dot])

    xi0 = np.array([3.0, -2.0])
    X = np.concatenate([xi0, [0.4], -L * xi0])  # d_hat(0) = 0
    errors = []
    for _ in range(n + 1):
        _, d_hat = library.ndob_rate(X[3:5], X[0:2], X[2], HELD_U, OBSERVER_R, L)
        errors.append(np.linalg.norm(d_hat - CONSTANT_D))
        k1 = rate(X)
        k2 = rate(X + dt / 2 * k1)
        k3 = rate(X + dt / 2 * k2)
        k4 = rate(X + dt * k3)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    slope = np.polyfit(dt * np.arange(n + 1), np.log(errors), 1)[0]
    assert errors[0] == pytest.approx(np.linalg.norm(CONSTANT_D), rel=OBSERVER_RATE_RTOL)  # d_hat(0) = 0
    assert abs(slope + L) < OBSERVER_RATE_RTOL * L, f"fitted rate {slope:.9g}, L = {L}"


#: w dt / 2 = 1e-2 and 5e-4: a fast and a slow turn.
@pytest.mark.parametrize("w", [2.0, 0.1])
def test_discrete_observer_is_unbiased(library, w):
    """Exact motion, held u with w != 0, constant d: e_{k+1} = exp(-L dt) e_k and d_hat -> d."""
    L, dt, n = 28.0, 0.01, 150  # exp(-L dt n) = exp(-42): the error reaches rounding
    u = np.array([HELD_U[0], w])
    a = math.exp(-L * dt)
    xi, theta = np.array([3.0, -2.0]), 0.4
    z = -(1 - a) / dt * xi  # d_hat(0) = 0
    errors = []
    for _ in range(n):
        z_next, d_hat = library.ndob_discrete(z, xi, theta, u, OBSERVER_R, L, dt)
        errors.append(d_hat - CONSTANT_D)
        moved = exact_held_motion((*xi, theta), u[0], u[1], OBSERVER_R, dt)
        xi, theta, z = moved[:2] + CONSTANT_D * dt, moved[2], z_next
    errors = np.array(errors)
    np.testing.assert_allclose(errors[0], -CONSTANT_D, rtol=0, atol=DISCRETE_OBSERVER_TOLERANCE)
    np.testing.assert_allclose(errors[1:], a * errors[:-1], rtol=0,
                               atol=DISCRETE_OBSERVER_TOLERANCE)
    assert np.max(np.abs(errors[-1])) < DISCRETE_OBSERVER_TOLERANCE
