"""The Python API of a run: simulate(), its result, metrics and files."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

import wmrgen
from wmrgen.metrics import METRIC_DEFINITIONS, compute_metrics
from wmrgen.parameters import SIGNAL_NAMES, Gains, Scenario, TimeGrid
from wmrgen.results import read_trajectory, write_run
from wmrgen.simulation import chunk_plan

#: The compiled library against CasADi's VM on a whole run: same operations,
#: double precision, 4000 steps of a contracting loop.
BACKEND_ATOL = 1e-10
#: t = 4000 * 0.01 computed as k * dt: one rounding of a product.
GRID_ATOL = 1e-12
#: The RMS recomputed with numpy: same sums, possibly another summation order.
SUM_RTOL = 1e-14
#: Window edges as metrics.py takes them (grid times carry rounding).
EDGE = 1e-9
CSV_HEADER = ("t,x,y,theta,v,w,x_d,y_d,theta_d,v_r,w_r,e_D,e_L,e_theta,e_D_norm,"
              "d_x,d_y,d_hat_x,d_hat_y")


@pytest.fixture(scope="module")
def paper_run(library):
    return wmrgen.simulate(Scenario(), library)


@pytest.mark.parametrize("n_points, plan", [(1, [1]), (4001, [1000] * 4 + [1]),
                                            (1234, [1000, 100, 100, 10, 10, 10, 1, 1, 1, 1])])
def test_chunk_plan_covers_the_horizon(n_points, plan):
    assert chunk_plan(n_points) == plan


def test_result_has_every_grid_point_named_like_the_csv(paper_run):
    assert paper_run.signals.shape == (4001, len(SIGNAL_NAMES))
    assert ",".join(SIGNAL_NAMES) == CSV_HEADER
    assert paper_run.t[0] == 0.0 and paper_run.t[-1] == pytest.approx(40.0, abs=GRID_ATOL)
    np.testing.assert_array_equal(paper_run.x, paper_run.signals[:, 1])
    assert paper_run.backend == "compiled"
    with pytest.raises(AttributeError, match="no signal 'nope'"):
        paper_run.nope


def test_initial_row_is_the_initial_state(paper_run):
    x, y, theta = Scenario().robot.initial_pose
    assert (paper_run.x[0], paper_run.y[0], paper_run.theta[0]) == (x, y, theta)
    assert paper_run.d_hat_x[0] == 0.0 and paper_run.d_hat_y[0] == 0.0  # R2: d_hat(0) = 0


@pytest.mark.parametrize("control", ["continuous", "zoh"])
def test_compiled_and_virtual_machine_agree(library, vm_library, control):
    scenario = dataclasses.replace(Scenario(), time=TimeGrid(t_end=5.0, control=control))
    compiled = wmrgen.simulate(scenario, library)
    virtual = wmrgen.simulate(scenario, vm_library)
    assert virtual.backend == "casadi-vm"
    np.testing.assert_allclose(compiled.signals, virtual.signals, rtol=0, atol=BACKEND_ATOL)


def test_metrics_follow_their_definitions(paper_run):
    m = compute_metrics(paper_run.as_dict())
    assert set(m) == set(METRIC_DEFINITIONS)
    assert m["peak_abs_v"] == np.max(np.abs(paper_run.v))
    assert m["v0"] == paper_run.v[0] and m["w0"] == paper_run.w[0]
    assert m["final_abs_e_theta"] == abs(paper_run.e_theta[-1])
    last = paper_run.t >= 30.0 - EDGE
    assert last.sum() == 1001
    assert m["rms_pos_err_last10s"] == pytest.approx(
        np.sqrt(np.mean(paper_run.e_D[last] ** 2 + paper_run.e_L[last] ** 2)), rel=SUM_RTOL)
    after = paper_run.t >= 10.0 - EDGE
    err = np.hypot(paper_run.d_hat_x - paper_run.d_x, paper_run.d_hat_y - paper_run.d_y)
    assert m["max_dhat_err_after10s"] == np.max(err[after])


def test_short_run_has_no_observer_metric(library):
    scenario = dataclasses.replace(Scenario(), time=TimeGrid(t_end=2.0))
    assert compute_metrics(wmrgen.simulate(scenario, library).as_dict())["max_dhat_err_after10s"] is None


def test_written_files_agree(paper_run, tmp_path):
    metrics = write_run(paper_run, tmp_path / "run")
    with open(tmp_path / "run" / "trajectory.csv") as handle:
        rows = list(csv.reader(handle))
    assert ",".join(rows[0]) == CSV_HEADER and len(rows) == 4002
    np.testing.assert_array_equal(np.array(rows[1:], dtype=float), paper_run.signals)  # %.17g round-trips
    saved = read_trajectory(tmp_path / "run")
    np.testing.assert_array_equal(saved["e_L"], paper_run.e_L)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == metrics
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        "metrics.json", "trajectory.csv", "trajectory.npz"]


def test_diverging_run_is_a_clear_error(library):
    # k1 dt = 1000 >> 2: the sampled conventional law overshoots e_D a thousandfold a step.
    scenario = dataclasses.replace(Scenario(), gains=Gains(k1=1e4),
                                   controller=wmrgen.parameters.Controller(law="bc", ndob=False),
                                   time=TimeGrid(t_end=40.0, dt=0.1, control="zoh"))
    with pytest.raises(wmrgen.SimulationDiverged, match=r"diverged at t = .* s"):
        wmrgen.simulate(scenario, library)


def test_invalid_scenario_object_is_rejected_before_running(library):
    scenario = dataclasses.replace(Scenario(), robot=wmrgen.parameters.Robot(r=0.0))
    with pytest.raises(wmrgen.ScenarioError, match="controller.ndob.*r"):
        wmrgen.simulate(scenario, library)


def test_load_scenario_and_simulate_from_the_package(library):
    scenario = wmrgen.load_scenario("scenarios/straight_proposed.toml")
    result = wmrgen.simulate(scenario, library)
    assert scenario.name == "straight_proposed" and result.x_d[0] == 10.0
