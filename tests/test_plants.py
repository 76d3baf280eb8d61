"""The plants (wmrgen.model.plants): the kinematic robot of eq (1)-(4), the robot
behind wheel servos (A1)-(A2) and the rigid body with traction (D1)-(D4),
checked against plain-numpy implementations written from docs/PLANTS.md, in
their limits against the kinematic plant, and in the runs they give."""

from __future__ import annotations

import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import wmrgen
from plugin_site import plugin_site
from wmrgen.errors import ScenarioError, SimulationDiverged
from wmrgen.model import PLANTS, Structure
from wmrgen.model.plants import Actuated, Dynamic
from wmrgen.model.plants._actuated import held_response
from wmrgen.model.plants._dynamic import GRAVITY
from tiers import exhaustive

PAPER = wmrgen.Scenario(values={"time.control": "zoh"})
#: The issue's bound for tau -> 0 without limits against the kinematic plant. The
#: exact step response (A2) leaves |c - mean| <= |gap| (tau + ramp) / dt ~ 1e-10
#: rad/s per sample at tau = 1e-12; measured max over every signal 2e-9.
INSTANT_SERVO_ATOL = 1e-6
#: (A2) against a fine RK4 integration of (A1): the clamp's kink costs RK4 its order
#: within one fine step of 1e-6 s, an error of about a_max x 1e-6^2 per kink.
HELD_RESPONSE_ATOL = 1e-7


# -- plain-numpy plants, from docs/PLANTS.md -------------------------------------------------

def servo_rate(omega, c, tau, accel):
    """(A1): omega' = clamp((c - omega) / tau, -a_max, a_max)."""
    return np.clip((c - omega) / tau, -accel, accel)


def fine_response(omega0, c, tau, accel, dt, n=20_000):
    """(omega(dt), mean omega) of (A1) by RK4 with n steps (trapezoid mean)."""
    h, omega, values = dt / n, float(omega0), [float(omega0)]
    for _ in range(n):
        k1 = servo_rate(omega, c, tau, accel)
        k2 = servo_rate(omega + h / 2 * k1, c, tau, accel)
        k3 = servo_rate(omega + h / 2 * k2, c, tau, accel)
        k4 = servo_rate(omega + h * k3, c, tau, accel)
        omega += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        values.append(omega)
    values = np.array(values)
    return omega, float(np.sum((values[1:] + values[:-1]) / 2) * h / dt)


def dynamic_rate(state, u, k):
    """(D1)-(D4) from scalars: (v', w', omega_R', omega_L')."""
    v, w, omega_r, omega_l = state
    rho, half = k["plant.wheel_radius"], k["plant.track"] / 2
    normal = k["plant.mass"] * GRAVITY / 2
    rates = []
    for omega, sign in ((omega_r, 1), (omega_l, -1)):
        command = (u[0] + sign * half * u[1]) / rho
        target = min(max(command, -k["plant.wheel_speed_max"]), k["plant.wheel_speed_max"])
        torque = min(max(k["plant.servo_gain"] * (target - omega), -k["plant.torque_max"]),
                     k["plant.torque_max"])
        slip = rho * omega - (v + sign * half * w)
        force = k["plant.friction"] * normal * math.tanh(slip / k["plant.slip_speed"])
        rates.append((torque, force))
    (tau_r, f_r), (tau_l, f_l) = rates
    return np.array([(f_r + f_l) / k["plant.mass"],
                     half * (f_r - f_l) / k["plant.yaw_inertia"],
                     (tau_r - rho * f_r) / k["plant.wheel_inertia"],
                     (tau_l - rho * f_l) / k["plant.wheel_inertia"]])


def _plant_function(plant, method: str):
    """``method`` of ``plant`` as a casadi Function of (s, u, values of its keys)."""
    s, u = ca.SX.sym("s", len(plant.states)), ca.SX.sym("u", 2)
    keys = [p.key for p in plant.parameters]
    symbols = ca.SX.sym("k", len(keys))
    values = wmrgen.model.Values({key: symbols[i] for i, key in enumerate(keys)})
    f = ca.Function(method, [s, u, symbols], [getattr(plant, method)(s, u, values)])
    return lambda state, command, k: np.array(f(state, command, [k[key] for key in keys])).ravel()


# -- the equations -------------------------------------------------------------------------

HELD_CASES = [  # (omega0, c, tau, a_max, dt): what each exercises
    (0.0, 40.0, 0.05, 60.0, 0.01),     # at the acceleration limit the whole sample
    (0.0, 0.5, 0.05, 60.0, 0.01),      # the lag alone (gap below a_max tau)
    (0.0, 4.0, 0.05, 60.0, 0.01),      # a ramp, then the lag, within the sample
    (10.0, -10.0, 0.02, 500.0, 0.01),  # downwards
    (3.0, 3.0, 0.05, 60.0, 0.01),      # no gap
    (1.0, 2.0, 0.001, 1e4, 0.01),      # a servo faster than the sample
]


@pytest.mark.parametrize("case", exhaustive({f"case{i}": c for i, c in enumerate(HELD_CASES)},
                                              fast={"case0", "case3"}))
def test_the_held_response_is_the_exact_solution_of_the_servo(case):
    omega0, c, tau, accel, dt = case
    end, mean = (float(ca.evalf(x)) for x in held_response(ca.DM(omega0), c, tau, accel, dt))
    fine_end, fine_mean = fine_response(omega0, c, tau, accel, dt)
    assert abs(end - fine_end) <= HELD_RESPONSE_ATOL and abs(mean - fine_mean) <= HELD_RESPONSE_ATOL


def test_the_dynamic_plant_is_the_documented_rigid_body(rng=np.random.default_rng(7)):
    k = {p.key: p.default for p in Dynamic.parameters}
    rate = _plant_function(Dynamic(), "rate")
    for _ in range(50):
        state, u = rng.normal(0, 5, 4), rng.normal(0, 3, 2)
        np.testing.assert_allclose(rate(state, u, k), dynamic_rate(state, u, k), rtol=1e-12,
                                   atol=1e-9)


def test_the_actuated_plant_achieves_what_its_wheels_do():
    k = {p.key: p.default for p in Actuated.parameters}
    achieved = _plant_function(Actuated(), "achieved")
    rho, track = k["plant.wheel_radius"], k["plant.track"]
    omega = np.array([12.0, 8.0])
    np.testing.assert_allclose(achieved(omega, [0, 0], k),
                               [rho * 10.0, rho * 4.0 / track], rtol=1e-15)


# -- limits against the kinematic plant ------------------------------------------------------

INSTANT = {"plant.kind": "actuated", "plant.tau": 1e-12, "plant.wheel_speed_max": 1e12,
           "plant.wheel_accel_max": 1e15}


def test_instant_servos_without_limits_are_the_kinematic_plant():
    kinematic = wmrgen.simulate(PAPER).as_dict()
    instant = wmrgen.simulate(PAPER.with_values(INSTANT)).as_dict()
    common = [c for c in kinematic if c in instant]
    assert len(common) == len(kinematic)
    worst = max(float(np.max(np.abs(kinematic[c] - instant[c]))) for c in common)
    print(f"actuated, tau = 1e-12, no limits: max |difference| over every signal {worst:.2e}")
    assert worst <= INSTANT_SERVO_ATOL


def test_the_kinematic_plant_keeps_the_graph_of_eq_1():
    """plant.kind = kinematic is the structure as before plants existed: no state, no signal."""
    a = Structure().assemble()
    assert a.plant.name == "kinematic" and a.n_states == 5
    assert [s.name for s in a.signals][-1] == "d_hat_y"
    assert all(e.parameter.section != "plant" for e in a.entries)


def test_the_servo_limits_hold_on_every_sample():
    result = wmrgen.simulate(PAPER.with_values({"plant.kind": "actuated",
                                                "controller.ndob": False}))
    d, dt = result.as_dict(), PAPER.dt
    for wheel in ("wheel_speed_R", "wheel_speed_L"):
        assert np.max(np.abs(d[wheel])) <= 40.0 * (1 + 1e-15)
        assert np.max(np.abs(np.diff(d[wheel]))) <= 60.0 * dt * (1 + 1e-12)
    assert np.max(np.abs(d["w"])) == pytest.approx(25.8)  # asked for, not achieved
    assert np.max(np.abs(d["w_achieved"][:10])) < 3.0


def test_the_dynamic_plant_keeps_its_torque_and_traction_limits():
    result = wmrgen.simulate(PAPER.with_values({"plant.kind": "dynamic",
                                                "controller.ndob": False}))
    d = result.as_dict()
    assert max(np.max(np.abs(d["torque_R"])), np.max(np.abs(d["torque_L"]))) <= 10.0
    # the first command asks for more than traction gives: the wheels spin
    assert np.max(np.abs(d["slip_R"][:20])) > 1.0
    assert result.status == "ok"


@pytest.mark.parametrize("plant", ["actuated", "dynamic"])
def test_the_papers_settings_diverge_on_a_plant_that_lags(plant):
    """The finding: the NDOB books the command the robot does not achieve as slip and
    the compensation feeds it back (the real-plants issue). Not a failure to hide."""
    with pytest.raises(SimulationDiverged) as caught:
        wmrgen.simulate(PAPER.with_values({"plant.kind": plant}))
    divergence = caught.value.result.divergence
    print(f"{plant}: diverged at t = {divergence.t} s, {divergence.signal} = {divergence.value:.4g}")
    assert divergence.t < 0.1 and divergence.signal in ("v", "w")
    assert "diverged at t = " in str(caught.value)


# -- bad input -----------------------------------------------------------------------------

def test_an_unknown_plant_names_its_entry_point_group():
    with pytest.raises(ScenarioError, match=r"plant\.kind.*wmrgen\.plants"):
        wmrgen.Scenario(values={"plant.kind": "hovercraft"})


@pytest.mark.parametrize("key", sorted({p.key for p in (*Actuated.parameters, *Dynamic.parameters)
                                         if p.rule.text == "> 0"}))
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_a_non_positive_plant_number_is_refused_naming_its_key(key, value):
    with pytest.raises(ScenarioError, match=rf"{key}: must be > 0"):
        PAPER.with_values({"plant.kind": "dynamic", key: value})


def test_the_dynamic_plant_needs_the_sampled_controller():
    with pytest.raises(ScenarioError, match=r"time\.control: the dynamic plant .* \"zoh\""):
        wmrgen.Scenario(values={"plant.kind": "dynamic"})


def test_a_plant_too_stiff_for_its_substeps_is_refused():
    with pytest.raises(ScenarioError, match=r"plant\.wheel_inertia: gives the wheel mode"):
        PAPER.with_values({"plant.kind": "dynamic", "plant.wheel_inertia": 1e-4})


def test_the_actuated_plant_in_the_continuous_mode_needs_a_servo_rk4_can_follow():
    with pytest.raises(ScenarioError, match=r"plant\.tau: must be at least"):
        wmrgen.Scenario(values={"plant.kind": "actuated", "plant.tau": 0.001})
    assert wmrgen.Scenario(values={"plant.kind": "actuated"}).structure.plant == "actuated"


def test_the_registry_lists_the_plants():
    assert list(PLANTS.builtin()) == ["kinematic", "actuated", "dynamic", "mujoco"]


# -- a plug-in plant -------------------------------------------------------------------------

PLANT_MODULE = '''
import casadi as ca
from wmrgen.components import POSITIVE, Parameter, Plant, Signal, State

LAG = Parameter("plant.velocity_lag", 0.1, "s", "time constant of (v, w)", rule=POSITIVE)

class LaggedVelocity(Plant):
    """(v, w) follow the command with one first-order lag."""
    name = "lagged"
    description = "velocity that follows the command with a first-order lag"
    parameters = (LAG,)
    states = (State("v_a", "m/s", "achieved forward velocity"),
              State("w_a", "rad/s", "achieved turn rate"))
    signals = (Signal("v_a", "m/s", "achieved forward velocity", source="plant"),)

    def achieved(self, s, u, p):
        return s

    def rate(self, s, u, p):
        return (u - s) / p[LAG]

    def recorded(self, s, u, u_achieved, p):
        return {"v_a": s[0]}
'''


@pytest.mark.slow
def test_a_plant_plugin_runs_in_sim(tmp_path):
    """The plant example of docs/EXTENDING.md, registered through a dist-info's entry point."""
    env = plugin_site(tmp_path, "my_plants", PLANT_MODULE,
                      "[wmrgen.plants]\nlagged = my_plants:LaggedVelocity\n")
    (tmp_path / "lag.toml").write_text('name = "lag"\n[time]\nt_end = 2.0\ncontrol = "zoh"\n'
                                       '[controller]\nndob = false\n'
                                       '[plant]\nkind = "lagged"\nvelocity_lag = 0.2\n')
    subprocess.run([sys.executable, "-m", "wmrgen", "sim", "lag.toml", "--out", "out"],
                   cwd=tmp_path, env=env, check=True, capture_output=True, text=True)
    folder = tmp_path / "out" / "lag"
    names = (folder / "trajectory.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)
    assert names[-1] == "v_a"  # the plant's signal, after the core ones
    v, v_a = data[:, names.index("v")], data[:, -1]
    assert v_a[0] == 0.0 and abs(v_a[1] - v[0] * (1 - math.exp(-0.01 / 0.2))) < 1e-3


# -- many runs at once ---------------------------------------------------------------------

#: The SIMD batch against the scalar simulator: tests/test_batch.py's bound and reason.
BATCH_ATOL = 1e-10


def test_the_simd_batch_runs_the_actuated_plant_as_the_scalar_simulator(tmp_path):
    from wmrgen.codegen import load_library
    from wmrgen.testing import load_signal_batch
    scenario = PAPER.with_values({"plant.kind": "actuated", "controller.ndob": False,
                                  "time.t_end": 4.0})
    scalar = wmrgen.simulate(scenario)
    p = scenario.parameter_vector()
    X0 = np.array(load_library(scenario.structure).function("initial_state")(
        np.array(scenario.initial_pose), p)[0]).ravel()
    batch = load_signal_batch(scenario.structure, root=tmp_path)
    y = batch.run(X0[None, :], p[None, :], scenario.n_steps + 1)
    worst = float(np.max(np.abs(y[:, :, 0] - scalar.signals)))
    print(f"actuated plant: max |batch - scalar| = {worst:.2e}")
    assert worst <= BATCH_ATOL


# -- model mismatch ------------------------------------------------------------------------

def test_the_robots_own_r_can_differ_from_the_controllers():
    """plant.r_offset moves the plant's point C; the controller keeps robot.r (eq (1))."""
    base = PAPER.with_values({"plant.kind": "actuated", "controller.ndob": False})
    same = wmrgen.simulate(base)
    assert np.array_equal(same.x, wmrgen.simulate(base.with_values({"plant.r_offset": 0.0})).x)
    off = wmrgen.simulate(base.with_values({"plant.r_offset": 0.1}))
    assert not np.array_equal(same.x, off.x)
    assert off.w[0] == same.w[0]  # the same first command: the controller's model is unchanged
    with pytest.raises(ScenarioError, match=r"plant\.r_offset: makes the robot's own r"):
        PAPER.with_values({"plant.kind": "actuated", "plant.r_offset": -1.5})


# -- the numbers docs/PLANTS.md and the bundled scenarios quote -------------------------------

def test_the_first_command_asks_the_wheels_for_what_docs_plants_md_says():
    """w(0) = 25.8 rad/s at v(0) = 2 m/s asks for -38 and 65 rad/s (docs/PLANTS.md)."""
    from wmrgen.model.plants import wheel_commands
    first = wmrgen.simulate(PAPER.with_values({"time.t_end": 0.01}))
    assert (first.v[0], first.w[0]) == pytest.approx((2.0, 25.8))
    right, left = ca.evalf(wheel_commands(ca.DM([first.v[0], first.w[0]]), 0.15, 0.6)).full().ravel()
    assert round(right) == 65 and round(left) == -38


def test_the_papers_slip_stays_below_the_bound_of_circle_proposed_bounded():
    """|d| = sqrt(tanh(v)^2 + 0.04 tanh(w)^2) <= sqrt(1.04) = 1.0198 m/s < d_max = 1.05
    (equal where tanh rounds to 1 in doubles: 1 ulp of slack)."""
    from pathlib import Path
    from wmrgen.model import disturbance
    u, theta = ca.SX.sym("u", 2), ca.SX.sym("theta")
    size = ca.Function("size", [theta, u], [ca.norm_2(disturbance(theta, u, 1.0))])
    rng = np.random.default_rng(5)
    largest = max(float(size(t, ca.DM(v))) for t, v in zip(rng.uniform(-4, 4, 500),
                                                          rng.normal(0, 30, (500, 2))))
    assert largest <= math.sqrt(1.04) * (1 + 1e-15) and math.sqrt(1.04) < 1.02
    bounded = wmrgen.load_scenario(Path(__file__).resolve().parents[1] / "scenarios"
                                   / "circle_proposed_bounded.toml")
    assert bounded["observer.d_max"] == 1.05 > math.sqrt(1.04)
