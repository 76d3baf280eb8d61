"""References that are finite but wrong (the hostile-inputs issue, class 3): refused
before the run, naming the key or the path and the time, or, where the check before
the run does not read the step, a divergence that names the path.

Three rules: a phase that rounds the time away (``path.phase``, the angle w t + phi),
a reference whose position does not move as its velocity says over a half step (any
path: the time rounded away in an expression, a pole between grid points), and an
open waypoint path whose times do not cover the run. Each case is paired with a
legitimate path near the same rule that still runs."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen import Scenario, ScenarioError, SimulationDiverged
from wmrgen.cli import main
from wmrgen.model._closed_loop import reference_function
from wmrgen.model._reference import MOTION_TOLERANCE
from wmrgen.sim._reference_check import CHECK_POINTS, check_reference
from wmrgen.sim._reference_faults import rk4_times

HOSTILE = Path(__file__).resolve().parent / "hostile"
CIRCLE = "15 - 2*cos(t + pi/2)", "15 - 2*sin(t + pi/2)"  # eq (21) as expressions
#: Relative spacing of doubles: those near x are at most this times |x| apart.
EPS = 2.0 ** -52
#: A periodic path against itself one period later: the spline evaluated at t and at
#: t + period, a few roundings of knot times ~40 s apart.
PERIODIC_ATOL = 1e-9
#: Below and above the phase rule's limit, by this fraction of it.
MARGIN = 0.01


def expression(x: str, y: str, **values) -> Scenario:
    return Scenario(name="wrong", values={"path.kind": "expression", "path.x": x, "path.y": y,
                                          **values})


def _window(message: str) -> tuple[float, float]:
    """The interval "between t = A s and B s" a message names."""
    match = re.search(r"between t = (\S+) s and (\S+) s", message)
    assert match, message
    return float(match[1]), float(match[2])


# -- the phase: doubles near a large angle are too far apart for the time ----------------

def _phase_limit(omega: float = 1.0, dt: float = 0.01, t_end: float = 40.0) -> float:
    """The largest phase whose angle keeps the time: (|phi| + |w| t_end) eps = the
    tolerated fraction of the angle's change over a half step."""
    return MOTION_TOLERANCE * abs(omega) * dt / 2 / EPS - abs(omega) * t_end


@pytest.mark.parametrize("values", [
    {"path.phase": 1e300},  # never moves: the case
    {"path.phase": 1e20},  # doubles 16384 rad apart
    {"path.phase": 1e13},  # doubles 2e-3 rad apart, the step 5e-3 rad: a staircase
    {"path.phase": -1e20},
    {"path.phase": 1e11, "path.omega": 0.1, "time.dt": 0.001},  # the limit scales with w dt
    {"path.phase": 1e20, "path.speed": 3.0},  # omega from the speed
    {"path.kind": "lemniscate", "path.phase": 1e20},
], ids=str)
def test_a_phase_that_rounds_the_time_away_is_refused_at_its_key(values):
    with pytest.raises(ScenarioError, match=r"path\.phase: \S+ rounds the time away.*"
                                            r"reduce the phase modulo 2 pi"):
        Scenario(name="phase", values=values)


@pytest.mark.parametrize("side", [-1, 1])
def test_the_phase_rule_s_limit_both_sides(side):
    """Just inside the limit the reference passes the motion check too (the two rules
    agree), and runs; just outside it the phase is refused."""
    phase = _phase_limit() * (1 + side * MARGIN)
    values = {"path.phase": phase, "time.t_end": 40.0}
    if side > 0:
        with pytest.raises(ScenarioError, match=r"path\.phase: .*rounds the time away"):
            Scenario(name="phase", values=values)
        return
    scenario = Scenario(name="phase", values=values)
    check_reference(scenario)
    start = scenario.with_values({"robot.initial_pose": [
        15 - 2 * math.cos(phase), 15 - 2 * math.sin(phase),
        math.atan2(-math.cos(phase), math.sin(phase))], "time.t_end": 6.0})
    assert wmrgen.simulate(start).status == "ok"


# -- the motion: the position must move as v_r along theta_d says ----------------------

@pytest.mark.parametrize("scenario, where", [
    # the time rounded away: the point stands still (cos(t + 1e300)) or moves in steps
    (lambda: expression("15 - 2*cos(t + 1e300)", "15 - 2*sin(t + 1e300)"), 0.0),
    (lambda: expression("15 - 2*cos(t + 1e15)", "15 - 2*sin(t + 1e15)"), 0.0),
    (lambda: expression("10 + 3*sin(2*t + 1e17)", "10 + t"), 0.0),
    # the doubles of the position cannot show the motion: 0.125 m apart at 1e15 m
    (lambda: Scenario(name="far", values={"path.kind": "line", "path.start": [1e15, 10.0],
                                          "robot.initial_pose": [1e15, 10.0, 0.0]}), 0.0),
    # poles between grid points: one double after a half step, between a grid point and
    # the half step, and tan's at t = 2 pi
    (lambda: expression(CIRCLE[0], CIRCLE[1] + " + 1e-12/(t - 5.005000000000001)"), 5.005),
    (lambda: expression(CIRCLE[0] + " + 1/(t - 5.0025)", CIRCLE[1]), 5.0025),
    (lambda: expression("10 + tan(t/4)", "10 + t"), 2 * math.pi),
], ids=["cos_t_1e300", "cos_t_1e15", "sin_2t_1e17", "line_from_1e15", "pole_after_half_step",
        "pole_before_half_step", "tan_pole"])
def test_a_reference_that_does_not_move_as_its_velocity_says_is_refused(scenario, where):
    s = scenario()
    with pytest.raises(ScenarioError, match=r"path: the reference does not move as its velocity "
                                            r"says between t = .*change the path") as caught:
        wmrgen.simulate(s)
    first, last = _window(str(caught.value))
    half = s["time.dt"] / 2
    assert last - first == pytest.approx(half)  # a half step, RK4's own
    assert first - half <= where <= last + half  # at the fault, or the half step beside it


def test_a_pole_on_a_half_step_is_refused_before_the_run():
    """The grid k dt never reaches 5.005 s; RK4's half step of step 500 does (the run
    diverged there, with advice about dt and the gains)."""
    s = expression(CIRCLE[0] + " + 1e-12/(t - 5.005)", CIRCLE[1])
    with pytest.raises(ScenarioError, match=r"path: the reference is not finite at "
                                            r"t = 5\.005 s \(x_d is inf\)"):
        wmrgen.simulate(s)


@pytest.mark.parametrize("scenario", [
    # a 2 cm step 10 ms wide, resolved by the half steps
    lambda: expression("10 + t + 0.01*tanh(100*(t - 5.005))", "10",
                       **{"time.t_end": 10.0, "robot.initial_pose": [10.0, 10.0, 0.0]}),
    # far out, the doubles still show the motion (1.2e-7 m apart at 1e9 m)
    lambda: Scenario(name="far", values={"path.kind": "line", "path.start": [1e9, 10.0],
                                         "time.t_end": 10.0,
                                         "robot.initial_pose": [1e9, 10.0, 0.0]}),
    # a large offset that keeps the time (doubles 1e-10 rad apart near 1e6)
    lambda: expression("15 - 2*cos(t + 1e6)", "15 - 2*sin(t + 1e6)",
                       **{"time.t_end": 6.0,
                          "robot.initial_pose": [15 - 2 * math.cos(1e6), 15 - 2 * math.sin(1e6),
                                                 math.atan2(-math.cos(1e6), math.sin(1e6))]}),
], ids=["tanh_step", "line_from_1e9", "cos_t_1e6"])
def test_legitimate_paths_near_the_motion_rule_run(scenario):
    assert wmrgen.simulate(scenario()).status == "ok"


def test_a_fast_turn_is_not_off_course():
    """A circle at 100 rad/s turns 0.5 rad per half step: the trapezoid misses it by 2 %,
    within the rule; beyond RESOLVED_TURN per half step the motion is not compared."""
    for omega in (100.0, 400.0):
        check_reference(Scenario(values={"path.omega": omega, "path.radius": 0.1,
                                         "time.t_end": 5.0}))


def test_a_sweep_refuses_a_drawn_value_whose_reference_does_not_move(tmp_path):
    line = Scenario(name="line", values={"path.kind": "line", "time.t_end": 5.0,
                                         "robot.initial_pose": [10.0, 10.0, 0.0]})
    with pytest.raises(ScenarioError, match=r"sweep run 0 \(path\.start\[0\]=\S+\): path: the "
                                            r"reference does not move as its velocity says"):
        wmrgen.sweep(line, vary={"path.start[0]": (1e15, 2e15)}, n=4, out=tmp_path)
    circle = Scenario(name="circle", values={"time.t_end": 5.0})
    with pytest.raises(ScenarioError, match=r"sweep run 0 \(path\.phase=\S+\): path\.phase: "
                                            r".*rounds the time away"):
        wmrgen.sweep(circle, vary={"path.phase": (1e20, 1e21)}, n=4, out=tmp_path)
    assert not any(tmp_path.iterdir())


# -- a timed open path covers the run --------------------------------------------------

SQUARE = [[10.0, 10.0], [14.0, 10.0], [14.0, 14.0], [10.0, 14.0]]


@pytest.mark.parametrize("times", [[30.0, 35.0, 40.0, 45.0], [0.5, 10.0, 20.0, 40.0]])
def test_an_open_path_timed_after_0_is_refused(times):
    with pytest.raises(ScenarioError, match=rf"path\.times: the open path starts at "
                                            rf"t = {times[0]:g} s, after t = 0: .*extrapolated"):
        Scenario(values={"path.kind": "waypoints", "path.closed": False, "path.points": SQUARE,
                         "path.times": times})


def test_an_open_path_timed_from_0_to_t_end_runs():
    s = wmrgen.load_scenario(HOSTILE / "accepted_waypoints_open_from_0.toml")
    assert s["path.times"][0] == 0.0 and s["path.times"][-1] == s["time.t_end"]
    assert wmrgen.simulate(s).status == "ok"


def test_a_closed_path_timed_after_0_is_periodic_before_its_first_time():
    """fmod kept the sign of t - t_0: before its first time the path was its first cubic
    extrapolated, x_d(0) = (12, 16) m outside the square; now it is where the path is
    one period later."""
    s = Scenario(values={"path.kind": "waypoints", "path.closed": True, "path.points": SQUARE,
                         "path.times": [5.0, 10.0, 15.0, 20.0, 25.0]})
    period = 20.0
    reference = reference_function(s.assembly)
    t = np.linspace(0.0, 5.0, 11)
    before = np.array([np.ravel(reference(x, s.parameter_vector())) for x in t])
    later = np.array([np.ravel(reference(x + period, s.parameter_vector())) for x in t])
    np.testing.assert_allclose(before[:, :2], later[:, :2], atol=PERIODIC_ATOL)
    # t = 0 is t = 20 s one period on, the time of the fourth point
    np.testing.assert_allclose(before[0, :2], SQUARE[3], atol=PERIODIC_ATOL)


# -- a divergence the path caused ----------------------------------------------------------

def test_a_divergence_the_path_caused_names_the_path():
    """A run of 30 000 steps is checked at every second step; a pole at the half step of
    step 1001 is not read before the run, and the run diverges there."""
    s = wmrgen.load_scenario(HOSTILE / "blowup_path_pole_unchecked_step.toml")
    t, _ = rk4_times(s.n_steps, s["time.dt"], CHECK_POINTS)
    assert not np.any(t == 1001 * s["time.dt"] + s["time.dt"] / 2)  # the check misses it
    check_reference(s)
    with pytest.raises(SimulationDiverged) as caught:
        wmrgen.simulate(s)
    message = str(caught.value)
    assert re.search(r"the run diverged at t = 10\.0\d s, .*; the path caused it: its reference "
                     r"is not finite at t = 10\.015 s", message), message
    assert "time.dt" not in message and "gains" not in message


def test_a_divergence_of_the_step_keeps_its_advice():
    s = wmrgen.load_scenario(HOSTILE / "blowup_zoh_dt_02.toml")
    with pytest.raises(SimulationDiverged, match="try a smaller time.dt") as caught:
        wmrgen.simulate(s)
    assert "path caused" not in str(caught.value)


# -- the command line: one line, the key, nothing written ---------------------------------

@pytest.mark.parametrize("setting, named", [
    ("path.phase=1e300", "path.phase: 1e+300 rounds the time away"),
    ("path.center=[1e15, 15.0]", "path: the reference does not move as its velocity says"),
])
def test_sim_names_the_wrong_reference_in_one_line(setting, named, tmp_path, capsys):
    scenario = tmp_path / "circle.toml"
    scenario.write_text("[time]\nt_end = 5.0\n")
    out = tmp_path / "out"
    assert main(["sim", str(scenario), "--set", setting, "--out", str(out)]) == 1
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"wmrgen: error: {scenario}")
    assert named in lines[0], lines[0]
    assert captured.out == "" and not out.exists()
