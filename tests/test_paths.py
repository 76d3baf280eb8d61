"""Path kinds: the lemniscate, splines through waypoints, expressions, the circle by its
speed; their references by AD against independent derivatives, and the checks made
before a run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen import Scenario, ScenarioError
from wmrgen.sim._reference_check import reference_profile

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: AD of the graph against closed-form derivatives: a few double operations each.
DERIVATIVE_RTOL = 1e-12
#: Left and right limits at a knot, a step of EPS_T [s] apart: a C^2 spline's position,
#: velocity and acceleration change by O(EPS_T) across it, a kink by O(1).
EPS_T = 1e-7
CONTINUITY_ATOL = 1e-5
#: A spline's value at its knot: solved from a small linear system.
KNOT_ATOL = 1e-9


def reference(scenario: Scenario, t) -> dict[str, np.ndarray]:
    """(x_d, y_d, theta_d, v_r, w_r) of the scenario's compiled library at times t."""
    lib = wmrgen.load_library(scenario)
    p = scenario.parameter_vector()
    rows = np.array([lib.reference(float(x), p) for x in np.atleast_1d(t)])
    return dict(zip(("x_d", "y_d", "theta_d", "v_r", "w_r"), rows.T))


def from_derivatives(dx, dy, ddx, ddy) -> dict[str, np.ndarray]:
    speed_sq = dx**2 + dy**2
    return {"theta_d": np.arctan2(dy, dx), "v_r": np.sqrt(speed_sq),
            "w_r": (dx * ddy - dy * ddx) / speed_sq}


# -- lemniscate -------------------------------------------------------------------------

def test_lemniscate_reference_is_its_analytic_derivatives(rng):
    cx, cy, a, w, phi = 15.0, 14.0, 3.0, 0.7, 0.3
    scenario = Scenario(values={"path.kind": "lemniscate", "path.center": [cx, cy],
                                "path.half_width": a, "path.omega": w, "path.phase": phi})
    t = rng.uniform(0, 40, 20)
    u = w * t + phi
    expected = {"x_d": cx + a * np.sin(u), "y_d": cy + a * np.sin(u) * np.cos(u),
                **from_derivatives(a * w * np.cos(u), a * w * np.cos(2 * u),
                                   -a * w**2 * np.sin(u), -2 * a * w**2 * np.sin(2 * u))}
    got = reference(scenario, t)
    for name, values in expected.items():
        np.testing.assert_allclose(got[name], values, rtol=DERIVATIVE_RTOL, atol=1e-13,
                                   err_msg=name)


def test_the_lemniscate_never_stands_still():
    profile = reference_profile(Scenario(values={"path.kind": "lemniscate"}))
    assert profile["v_r"].min() > 0.4 * profile["v_r"].max()  # sqrt(cos^2 u + cos^2 2u) >= 0.46


# -- waypoints --------------------------------------------------------------------------

OPEN = {"path.kind": "waypoints", "path.closed": False, "time.t_end": 20.0,
        "path.points": [[0.0, 0.0], [4.0, 1.0], [7.0, 5.0], [6.0, 9.0], [2.0, 11.0]],
        "path.times": [0.0, 4.0, 9.0, 13.0, 20.0]}
CLOSED = {"path.kind": "waypoints", "path.speed": 1.5,
          "path.points": [[10.0, 10.0], [16.0, 9.0], [20.0, 13.0], [17.0, 18.0], [12.0, 17.0]]}


@pytest.mark.parametrize("values", [OPEN, CLOSED], ids=["open", "closed"])
def test_a_waypoint_path_passes_through_its_points(values):
    scenario = Scenario(values=values)
    points, knots, _ = scenario.structure.path_shape
    got = reference(scenario, knots[:len(points)])
    np.testing.assert_allclose(np.c_[got["x_d"], got["y_d"]], points, rtol=0, atol=KNOT_ATOL)
    if values is CLOSED:  # chord length / speed
        chords = [math.dist(a, b) for a, b in zip(points, [*points[1:], points[0]])]
        np.testing.assert_allclose(np.diff(knots), np.array(chords) / 1.5, rtol=1e-12)
        back = reference(scenario, [knots[-1]])
        np.testing.assert_allclose([back["x_d"][0], back["y_d"][0]], points[0], atol=KNOT_ATOL)


@pytest.mark.parametrize("values", [OPEN, CLOSED], ids=["open", "closed"])
def test_a_waypoint_path_is_c2_so_its_heading_and_speeds_are_continuous(values):
    scenario = Scenario(values=values)
    _, knots, closed = scenario.structure.path_shape
    inner = list(knots[1:-1]) + ([knots[-1]] if closed else [])
    before = reference(scenario, np.array(inner) - EPS_T)
    after = reference(scenario, np.array(inner) + EPS_T)
    for name in ("x_d", "y_d", "v_r", "w_r"):
        np.testing.assert_allclose(after[name], before[name], rtol=0, atol=CONTINUITY_ATOL,
                                   err_msg=name)
    jump = np.angle(np.exp(1j * (after["theta_d"] - before["theta_d"])))
    assert np.max(np.abs(jump)) < CONTINUITY_ATOL


def test_each_segment_is_one_cubic_and_the_open_ends_are_natural():
    """Within a segment the third difference of x_d is constant (a cubic); at the open
    ends the curvature of each coordinate is zero (the natural spline)."""
    scenario = Scenario(values=OPEN)
    _, knots, _ = scenario.structure.path_shape
    h = 0.05
    for a, b in zip(knots, knots[1:]):
        t = np.linspace(a + 0.05, b - 0.2, 9)  # t + 3 h stays in the segment
        x = np.array([reference(scenario, t + k * h)["x_d"] for k in range(4)])
        third = x[3] - 3 * x[2] + 3 * x[1] - x[0]
        np.testing.assert_allclose(third, third[0], rtol=0, atol=1e-9)
    for end in (knots[0], knots[-1]):
        x = [reference(scenario, [end + k * 1e-3 * (1 if end == knots[0] else -1)])["x_d"][0]
             for k in range(3)]
        assert abs(x[2] - 2 * x[1] + x[0]) / 1e-6 < 1e-3  # x'' = 0 at the end


def test_waypoints_are_structure_and_the_same_points_reuse_the_build():
    a, b = Scenario(values=CLOSED), Scenario(values={**CLOSED, "gains.kD": 2.0})
    c = Scenario(values={**CLOSED, "path.points": [[10.0, 10.0], [16.0, 9.0], [20.0, 14.0],
                                                   [17.0, 18.0], [12.0, 17.0]]})
    assert a.structure == b.structure != c.structure
    assert wmrgen.load_library(a) is wmrgen.load_library(b)


@pytest.mark.parametrize("values, key, match", [
    ({**OPEN, "time.t_end": 25.0}, "path.times", r"ends at t = 20 s, before time.t_end = 25 s"),
    ({**OPEN, "path.times": [0.0, 4.0, 3.0, 13.0, 20.0]}, "path.times", "strictly increasing"),
    ({**CLOSED, "path.points": [[0.0, 0.0], [1.0, 0.0]]}, "path.points", "3 points or more"),
    ({**CLOSED, "path.times": [0.0, 1.0]}, "path.times", "not both"),
])
def test_waypoint_errors_name_the_keys(values, key, match):
    with pytest.raises(ScenarioError, match=f"{key}: .*{match}"):
        Scenario(values=values)


# -- expressions ------------------------------------------------------------------------

def test_an_expression_of_the_paper_circle_reproduces_the_circle_run():
    """The defaults of the expression kind are eq (21) written out."""
    circle = wmrgen.load_scenario(SCENARIOS / "circle_proposed.toml")
    values = {k: v for k, v in circle.values.items() if not k.startswith("path.")}
    written = Scenario(name="written", values={**values, "path.kind": "expression",
                                               "path.x": "15 - 2*cos(t + pi/2)",
                                               "path.y": "15 - 2*sin(t + pi/2)"})
    a, b = wmrgen.simulate(circle).signals, wmrgen.simulate(written).signals
    assert np.max(np.abs(a - b)) <= 1e-12


def test_an_expression_path_differentiates_exactly(rng):
    scenario = Scenario(values={"path.kind": "expression", "path.x": "5 + t",
                                "path.y": "10 + 2*sin(0.5*t)"})
    t = rng.uniform(0, 40, 20)
    expected = {"y_d": 10 + 2 * np.sin(0.5 * t),
                **from_derivatives(np.ones_like(t), np.cos(0.5 * t), 0 * t,
                                   -0.5 * np.sin(0.5 * t))}
    got = reference(scenario, t)
    for name, values in expected.items():
        np.testing.assert_allclose(got[name], values, rtol=DERIVATIVE_RTOL, atol=1e-13)


@pytest.mark.parametrize("text, match", [
    ("__import__('os')", r"path\.x: column 1: unknown name '__import__'"),
    ("t.real", r"path\.x: column 2: .*attribute"),
    ("x + t", r"path\.x: column 1: unknown name 'x'"),
    ("t" + "+t" * 600, r"path\.x: .*1000"),
])
def test_a_bad_expression_names_the_key_and_the_column(text, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario(values={"path.kind": "expression", "path.x": text})


# -- circle by its speed, and the check before any run ------------------------------------

def test_a_circle_may_be_given_by_its_speed():
    by_speed = Scenario(values={"path.speed": 3.0, "path.radius": 1.5})
    assert by_speed["path.omega"] == 2.0
    assert Scenario()["path.speed"] == 2.0  # |omega| R, reported for the paper's circle
    with pytest.raises(ScenarioError, match="path.speed: give path.omega or path.speed"):
        Scenario(values={"path.speed": 3.0, "path.omega": 1.0})


@pytest.mark.parametrize("x, y, match", [
    ("t**2", "0", r"stands still at t = 0 s"),
    ("log(t)", "t", r"is not finite at t = 0 s"),
    ("sin(t)", "0*t", r"stands still between t = 1.57"),  # x' = cos t: 0 at pi/2, between samples
])
def test_a_reference_that_stands_still_is_refused_before_the_run(x, y, match, tmp_path):
    scenario = Scenario(name="still", values={"path.kind": "expression", "path.x": x,
                                              "path.y": y, "time.t_end": 5.0})
    with pytest.raises(ScenarioError, match=f"path: the reference {match}"):
        wmrgen.simulate(scenario)
    with pytest.raises(ScenarioError):
        wmrgen.sim.run_to_folder(scenario, tmp_path / "still")
    assert not (tmp_path / "still").exists()


def test_a_fast_turn_sampled_coarsely_is_not_a_standstill():
    """A long run is profiled on PROFILE_POINTS points, a sweep on SWEEP_PROFILE_POINTS:
    a circle at 10 rad/s then turns ~2 rad between samples, which its own w_r explains;
    it is not a reversal."""
    from wmrgen.sim._reference_check import (PROFILE_POINTS, SWEEP_PROFILE_POINTS,
                                             check_reference, first_bad_reference)

    long_run = Scenario(values={"path.omega": 10.0, "time.t_end": 4000.0})
    assert long_run.n_steps + 1 > PROFILE_POINTS
    profile = check_reference(long_run)
    step = np.abs(np.angle(np.exp(1j * np.diff(profile["theta_d"]))))
    assert step.max() > math.pi / 2  # the coarse samples do jump; the check knows why
    sweep = Scenario(values={"time.t_end": 40.0})
    P = np.array([sweep.with_values({"path.omega": w}).parameter_vector() for w in (8.0, 12.0)])
    assert sweep.n_steps + 1 > SWEEP_PROFILE_POINTS
    assert first_bad_reference(sweep, P) is None


def test_a_sweep_checks_for_a_reversal_between_its_samples():
    from wmrgen.sim._reference_check import first_bad_reference

    scenario = Scenario(values={"path.kind": "expression", "path.x": "sin(t)", "path.y": "0*t",
                                "time.t_end": 5.0})
    P = np.tile(scenario.parameter_vector(), (3, 1))
    run, reason = first_bad_reference(scenario, P)
    assert run == 0 and reason.startswith("the reference stands still (v_r = 0) at t = 1.5")


def test_a_bad_run_after_the_first_block_of_checks_is_named_by_its_own_index():
    """The sweep's reference check runs CHECK_RUNS runs at a time (its memory): a
    standing path in a later block is still found, and named by its index in the sweep."""
    from wmrgen.sim._reference_check import CHECK_RUNS, first_bad_reference

    scenario = Scenario(values={"time.t_end": 5.0})
    P = np.tile(scenario.parameter_vector(), (2 * CHECK_RUNS, 1))
    omega = [e.name for e in scenario.assembly.entries].index("path.omega")
    radius = [e.name for e in scenario.assembly.entries].index("path.radius")
    P[CHECK_RUNS + 3, [omega, radius]] = 0.0  # a circle of radius 0: it never moves
    run, reason = first_bad_reference(scenario, P)
    assert run == CHECK_RUNS + 3 and reason.startswith("the reference")
