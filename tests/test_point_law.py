"""The point law and what ``wmrgen verify`` says beyond the paper: no input holds e = 0 on
a curved path with r != 0; the point law's V = |eps|^2 / 2 is proved for r on a box
excluding 0; its heading settles at asin(r w_r / v_r); its inputs have an a-priori
bound; counterexamples are limited to what the closed loop can reach; and on the
paper's circle and line it meets the targets the paper's law could not.
(The compiled point law against the numpy model: tests/test_closed_loop.py.)"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen import Scenario, ScenarioError, load_scenario
from wmrgen.model._closed_loop import closed_loop_jacobian_function
from wmrgen.paper._beyond import lag_share, target_findings
from wmrgen.sim import RunFolder
from wmrgen.verify import (Configuration, Reach, Setting, default_box, equilibrium,
                           heading_offset, input_bound, observed_reach, verify_configuration)
from wmrgen.verify._zero_dynamics import HEADING_TOL
from tiers import exhaustive, slow

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
POINT = Configuration(law="point", r=1.0)
POINT_NDOB = Configuration(law="point", ndob=True, r=1.0)
POINT_DISTURBED = Configuration(law="point", ndob=True, r=1.0, disturbance=True)
#: The interval bound of a length: outward rounding and the padded tanh enclosure add a
#: few ulp to the exact sup (v_r + kP E + |d_hat| at the box's corners).
BOUND_RTOL = 1e-12
#: The observer's lag explains the point law's residual on the circle: the filtered
#: estimation error has at least this share of its RMS (measured: 100.0 %).
LAG_EXPLAINS = 0.95


def _scenario(name: str) -> Scenario:
    return load_scenario(SCENARIOS / f"{name}.toml")


def test_r_zero_is_refused_naming_the_law():
    with pytest.raises(ScenarioError, match=r"controller\.law: the point law needs robot\.r != 0"):
        Scenario(values={"controller.law": "point", "controller.ndob": False, "robot.r": 0.0})


def test_the_closed_loop_jacobian_is_finite_with_point_c_on_the_path():
    """eps = 0 exactly: the guarded |eps| and n(|eps|) / |eps| keep every derivative finite."""
    scenario = Scenario(values={"controller.law": "point", "path.kind": "line",
                                "path.start": (10.0, 10.0), "path.velocity": (1.0, 0.0)})
    a = scenario.assembly
    jacobian = closed_loop_jacobian_function(a)
    X = np.array([10.0, 10.0, 0.3, -280.0, -280.0])  # point C at p_d(0), d_hat = 0
    A = np.asarray(jacobian(0.0, X, scenario.parameter_vector()))
    assert A.shape == (5, 5) and np.all(np.isfinite(A))


# -- can any input hold e = 0? ------------------------------------------------------------

@pytest.mark.parametrize("config, condition, circle, line", exhaustive({
    "unicycle": (Configuration(), None, "everywhere", "everywhere"),  # e = 0 always
    "r=1": (Configuration(r=1.0), "w_r = 0", "nowhere", "everywhere"),
    "r=1-slip": (Configuration(r=1.0, disturbance=True), "-w_r + tanh(w_r)/5 = 0", "nowhere",
                 "everywhere"),
    "unicycle-slip": (Configuration(disturbance=True), "tanh(w_r)/5 = 0", "nowhere",
                      "everywhere"),
    "point-r-box-slip": (POINT_DISTURBED, "-r*w_r + tanh(w_r)/5 = 0", "nowhere", "everywhere"),
}, fast={"unicycle", "r=1-slip"}, unpack=True))
def test_whether_any_input_holds_e_zero(config, condition, circle, line):
    box = lambda v_r, w_r: {"v_r": (v_r, v_r), "w_r": (w_r, w_r), "theta_d": (-3.2, 3.2),
                            "robot.r": (0.8, 1.2)}
    on_circle = equilibrium(config, box(2.0, 1.0))
    assert on_circle.condition == condition
    assert on_circle.on_box == circle
    assert equilibrium(config, box(1.0, 0.0)).on_box == line
    steps = on_circle.derivation
    assert steps[2] == "at e = 0: e_theta' = -w + w_r"  # the law-free error dynamics
    if condition:
        assert any(s.startswith("left without an input:") for s in steps)


def test_a_path_turning_both_ways_may_hold_e_zero_somewhere():
    wide = {"v_r": (0.5, 1.5), "w_r": (-1.5, 1.5), "theta_d": (-3.2, 3.2)}
    found = equilibrium(Configuration(r=1.0), wide)
    assert found.on_box == "somewhere" and "may be 0" in found.derivation[-1]


# -- the point law's Lyapunov function ---------------------------------------------------

def _box(config: Configuration, scenario: str = "circle_point") -> dict:
    box = default_box(_scenario(scenario), config)
    return Reach(config.disturbance).narrowed(box)


@pytest.mark.parametrize("config, condition", [
    (POINT, ""), pytest.param(POINT_NDOB, "", marks=slow),
    pytest.param(POINT_DISTURBED, "where d_hat = d", marks=slow)])  # the observer's twins
def test_the_point_law_is_proved_for_r_on_a_box_excluding_zero(config, condition):
    box = default_box(_scenario("circle_point"), config)
    assert box["robot.r"] == pytest.approx((0.8, 1.2))
    verdict = verify_configuration(config, box)
    assert (verdict.identity, verdict.certificate, verdict.condition) == (
        "proved", "proved", condition), verdict.certificate_steps
    assert verdict.lyapunov == "|eps|^2 / 2, point C"
    assert verdict.certificate_steps[0].startswith("factor |eps| n(|eps|) >= 0: f odd")
    if not condition:
        assert verdict.counterexample is None and verdict.unreachable is None


def test_a_box_of_r_that_reaches_zero_is_refused():
    box = {**default_box(_scenario("circle_point"), POINT), "robot.r": (0.0, 1.0)}
    with pytest.raises(ValueError, match=r"box robot\.r: must keep robot\.r != 0"):
        verify_configuration(POINT, box)


def test_with_the_observer_lagging_a_reachable_point_has_v_dot_positive():
    """Where d_hat != d (within the observer's bound) V_dot > 0 near eps = 0: the proof
    needs the estimate exact, and the run's residual is the lag's."""
    scenario = _scenario("circle_point")
    reach = observed_reach(scenario, wmrgen.simulate(scenario))
    assert reach.rate is not None and reach.gain == 28.0
    verdict = verify_configuration(POINT_DISTURBED, default_box(scenario, POINT_DISTURBED),
                                   reach=reach)
    hit = verdict.counterexample
    assert hit is not None and hit.vdot_interval[0] > 0
    assert reach.contains(Setting(POINT_DISTURBED), hit.point)
    assert math.hypot(hit.point["e_D"], hit.point["e_L"]) < 0.1  # near the goal


def test_a_point_outside_the_reachable_set_is_labelled_not_reported():
    """Without disturbance the loop keeps d_hat = 0, where V_dot <= 0 is proved; with
    d_hat != 0 V_dot > 0 is possible (eps . d_hat), but no run gets there."""
    from wmrgen.verify._verify import _counterexamples

    box = default_box(_scenario("circle_point"), POINT_NDOB)
    candidate = POINT_NDOB.candidates()[0]
    inside, terms, near, outside = _counterexamples(POINT_NDOB, candidate, box,
                                                    Reach(False), seed=0)
    assert inside is None and terms is None and near is None
    assert outside is not None and outside.vdot_interval[0] > 0
    assert (outside.point["d_hat_x"], outside.point["d_hat_y"]) != (0.0, 0.0)


# -- the heading on the goal set ----------------------------------------------------------

def test_the_heading_settles_at_asin_r_w_r_over_v_r():
    found = heading_offset(POINT_NDOB)
    assert found.offset == "asin(r*w_r/v_r)"
    assert found.value(2.0, 1.0, 1.0) == pytest.approx(math.pi / 6, abs=1e-15)
    scenario = _scenario("circle_point_no_disturbance")
    result = wmrgen.simulate(scenario)
    assert found.check(scenario, result) is True
    assert abs(result.e_theta[-1] - math.pi / 6) <= HEADING_TOL
    # the other root, pi - asin, is unstable: far from the run
    assert abs(result.e_theta[-1] - (math.pi - math.pi / 6)) > 1.0


def test_a_law_that_does_not_hold_point_c_has_no_zero_dynamics():
    found = heading_offset(Configuration(r=1.0))
    assert found.offset is None and "does not hold (e_D, e_L) = 0" in found.derivation[-1]


# -- the a-priori input bound -------------------------------------------------------------

@pytest.mark.parametrize("config, runs", [
    (POINT_DISTURBED, ["circle_point", "circle_point_zoh", "straight_point"]),
    (POINT_NDOB, ["circle_point_no_disturbance", "straight_point_no_disturbance"])])
def test_the_input_bound_is_v_r_plus_kP_E_plus_d_hat_and_holds_on_the_runs(config, runs):
    box = _box(config)
    bound = input_bound(config, box)
    assert bound.proved, bound.steps
    d_hat = math.hypot(max(map(abs, box["d_hat_x"])), max(map(abs, box["d_hat_y"])))
    exact = box["v_r"][1] + box["gains.kP"][1] * box["normaliser.E"][1] + d_hat
    assert bound.v_max == pytest.approx(exact, rel=BOUND_RTOL) and bound.v_max >= exact
    assert bound.w_max == pytest.approx(exact / box["robot.r"][0], rel=BOUND_RTOL)
    for name in runs:
        result = wmrgen.simulate(_scenario(name))
        assert bound.check(name, float(np.max(np.abs(result.v))), float(np.max(np.abs(result.w))))


def test_a_law_without_velocity_parts_gets_no_bound():
    assert input_bound(Configuration(), default_box(Scenario(), Configuration())) is None


# -- the targets on the paper's circle and line -------------------------------------------

def test_the_point_law_meets_the_targets_on_the_paper_paths():
    names = ("circle_point", "circle_point_zoh", "circle_point_no_disturbance", "straight_point")
    results = {n: wmrgen.simulate(_scenario(n)) for n in names}
    # as the report reads them: the samples and metrics.json's figures
    runs = {n: RunFolder(Path(n), r.as_dict(), metrics=r.metrics) for n, r in results.items()}
    findings = target_findings(runs)
    assert len(findings) == 6
    assert all(f["verdict"].startswith("met: ") for f in findings), findings


def test_the_residual_on_the_circle_is_the_observers_lag():
    scenario = _scenario("circle_point")
    share = lag_share(wmrgen.simulate(scenario).as_dict(), scenario["gains.kP"])
    assert share["share"] >= LAG_EXPLAINS
    assert share["rms_difference"] < 0.1 * share["rms_measured"]
