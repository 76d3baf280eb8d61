"""The Python API of a run: simulate(), its result, metrics and files, and the
library it runs on (one build per structure, reused whatever the numbers)."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.codegen import ensure_build, load_library
from wmrgen.errors import RunError
from wmrgen.model._closed_loop import chunk_plan
from wmrgen.sim import (METRIC_DEFINITIONS, compute_metrics, read_run, run_to_folder,
                        write_run)
from wmrgen.sim._run_folder import FILES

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
#: A BC run records no normalised error: its law has no such signal (18 columns).
BC_CSV_HEADER = CSV_HEADER.replace("e_D_norm,", "")
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PAPER = wmrgen.Scenario()
CONVENTIONAL = PAPER.with_values({"controller.law": "bc", "controller.ndob": False})


@pytest.fixture(scope="module")
def paper_run(library):
    return wmrgen.simulate(PAPER, library)


@pytest.fixture(scope="module")
def conventional_run():
    return wmrgen.simulate(CONVENTIONAL)


@pytest.mark.parametrize("n_points, plan", [(1, [1]), (4001, [1000] * 4 + [1]),
                                            (1234, [1000, 100, 100, 10, 10, 10, 1, 1, 1, 1])])
def test_chunk_plan_covers_the_horizon(n_points, plan):
    assert chunk_plan(n_points) == plan


def test_result_has_every_grid_point_named_like_the_csv(paper_run):
    assert paper_run.signals.shape == (4001, len(paper_run.names))
    assert ",".join(paper_run.names) == CSV_HEADER
    assert paper_run.t[0] == 0.0 and paper_run.t[-1] == pytest.approx(40.0, abs=GRID_ATOL)
    np.testing.assert_array_equal(paper_run.x, paper_run.signals[:, 1])
    assert paper_run.backend == "compiled"
    with pytest.raises(AttributeError, match="no signal 'nope'"):
        paper_run.nope


def test_conventional_run_has_no_normalised_error(conventional_run):
    """Signals follow the structure: BC records 18 columns, no e_D_norm."""
    assert conventional_run.signals.shape == (4001, 18)
    assert ",".join(conventional_run.names) == BC_CSV_HEADER
    with pytest.raises(AttributeError, match="no signal 'e_D_norm'"):
        conventional_run.e_D_norm


def test_initial_row_is_the_initial_state(paper_run):
    x, y, theta = PAPER.initial_pose
    assert (paper_run.x[0], paper_run.y[0], paper_run.theta[0]) == (x, y, theta)
    assert paper_run.d_hat_x[0] == 0.0 and paper_run.d_hat_y[0] == 0.0  # R2: d_hat(0) = 0


@pytest.mark.parametrize("control", ["continuous", "zoh"])
def test_compiled_and_virtual_machine_agree(control):
    scenario = PAPER.with_values({"time.t_end": 5.0, "time.control": control})
    compiled = wmrgen.simulate(scenario, load_library(scenario))
    virtual = wmrgen.simulate(scenario, load_library(scenario, backend="casadi-vm"))
    assert compiled.backend == "compiled" and virtual.backend == "casadi-vm"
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
    scenario = PAPER.with_values({"time.t_end": 2.0})
    assert compute_metrics(wmrgen.simulate(scenario, library).as_dict())["max_dhat_err_after10s"] is None


@pytest.mark.parametrize("run, header", [("paper_run", CSV_HEADER),
                                         ("conventional_run", BC_CSV_HEADER)],
                         ids=["bflbc", "bc"])
def test_written_files_agree(request, run, header, tmp_path):
    result = request.getfixturevalue(run)
    metrics = write_run(result, tmp_path / "run")
    with open(tmp_path / "run" / "trajectory.csv") as handle:
        rows = list(csv.reader(handle))
    assert ",".join(rows[0]) == header and len(rows) == 4002
    np.testing.assert_array_equal(np.array(rows[1:], dtype=float), result.signals)  # %.17g round-trips
    saved = read_run(tmp_path / "run").signals
    assert list(saved) == list(result.names)
    np.testing.assert_array_equal(saved["e_L"], result.e_L)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == {
        **metrics, "status": result.status}
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        "metrics.json", "scenario.json", "trajectory.csv", "trajectory.npz"]


@pytest.mark.parametrize("run", ["paper_run", "conventional_run"], ids=["bflbc", "bc"])
def test_a_written_run_reads_back_its_signal_declarations_whole(request, run, tmp_path):
    """scenario.json's signals come back with every field: name, unit, meaning, label,
    source and index (the law's own e_D_norm among them for the BFLBC)."""
    result = request.getfixturevalue(run)
    write_run(result, tmp_path / "run")
    assert read_run(tmp_path / "run").declared == result.scenario.assembly.signals


def test_load_run_gives_back_the_result_that_was_written(paper_run, tmp_path):
    write_run(paper_run, tmp_path / "run")
    loaded = wmrgen.load_run(tmp_path / "run")
    assert isinstance(loaded, wmrgen.SimulationResult)
    assert loaded.scenario == paper_run.scenario and loaded.names == paper_run.names
    np.testing.assert_array_equal(loaded.signals, paper_run.signals)
    assert loaded.metrics == paper_run.metrics and loaded.status == paper_run.status
    assert (loaded.every, loaded.backend) == (1, "compiled")
    assert loaded.plot().keys() == paper_run.plot().keys()


def test_load_run_of_a_thinned_run_has_the_full_grid_metrics(paper_run, tmp_path):
    """--every 10 keeps every 10th point; the metrics are still those of every point."""
    streamed = run_to_folder(PAPER, tmp_path / "run", every=10)
    loaded = wmrgen.load_run(tmp_path / "run")
    assert loaded.every == 10 and streamed.metrics == paper_run.metrics
    np.testing.assert_array_equal(loaded.signals, paper_run.signals[::10])
    assert loaded.metrics == paper_run.metrics
    # the thinned samples alone would give other figures: the metrics are not recomputed
    assert compute_metrics(loaded.as_dict()) != paper_run.metrics


def test_write_run_and_the_streamed_run_write_the_same_bytes(tmp_path):
    """One writer: a run held in memory and a run streamed block by block."""
    scenario = PAPER.with_values({"time.t_end": 3.0})
    write_run(wmrgen.simulate(scenario), tmp_path / "memory")
    run_to_folder(scenario, tmp_path / "streamed")
    for name in FILES:
        assert (tmp_path / "memory" / name).read_bytes() == \
            (tmp_path / "streamed" / name).read_bytes(), name


@pytest.mark.parametrize("damage, file, message", [
    (lambda d: (d / "scenario.json").unlink(), "scenario.json", "no such file"),
    (lambda d: (d / "metrics.json").unlink(), "metrics.json", "no such file"),
    (lambda d: np.savez(d / "trajectory.npz", **{k: np.linspace(0.0, 40.0, 3) for k in
                                                 BC_CSV_HEADER.split(",")}),  # 0 to t_end
     "trajectory.npz", "are not those of its scenario"),
], ids=["no-scenario-json", "no-metrics-json", "other-columns"])
def test_load_run_of_an_incomplete_folder_names_the_file(paper_run, tmp_path, damage, file,
                                                         message):
    write_run(paper_run, tmp_path / "run")
    damage(tmp_path / "run")
    with pytest.raises(RunError, match=re.escape(str(tmp_path / "run" / file)) + f".*{message}"):
        wmrgen.load_run(tmp_path / "run")


def test_diverging_run_is_a_clear_error():
    # k1 dt = 1000 >> 2: the sampled conventional law overshoots e_D a thousandfold a step.
    scenario = CONVENTIONAL.with_values({"gains.k1": 1e4, "time.t_end": 40.0, "time.dt": 0.1,
                                         "time.control": "zoh"})
    with pytest.raises(wmrgen.SimulationDiverged, match=r"diverged at t = .* s"):
        wmrgen.simulate(scenario)


def test_invalid_scenario_is_rejected_before_running():
    # Changed on purpose: a Scenario validates on construction, so r = 0 with the
    # composite law is refused when the scenario is made, before any simulate().
    with pytest.raises(wmrgen.ScenarioError, match="controller.ndob.*r"):
        PAPER.with_values({"robot.r": 0.0})


def test_simulate_takes_only_a_scenario(library):
    with pytest.raises(TypeError, match="must be a wmrgen.Scenario"):
        wmrgen.simulate({"gains.kD": 3.0}, library)


def test_library_of_another_structure_is_refused(library):
    with pytest.raises(ValueError, match="library is built for bflbc\\+ndob circle continuous.*"
                                         "needs bc circle continuous"):
        wmrgen.simulate(CONVENTIONAL, library)


def test_load_scenario_and_simulate_from_the_package():
    scenario = wmrgen.load_scenario(SCENARIOS / "straight_proposed.toml")
    result = wmrgen.simulate(scenario)
    assert scenario.name == "straight_proposed" and result.x_d[0] == 10.0


# ----------------------------------------------------------------------------- builds

#: Numbers of every kind: gains, path, observer, robot, time step and horizon, pose.
NEW_NUMBERS = {"gains.kD": 2.0, "gains.T": 0.5, "path.radius": 3.0, "observer.L": 20.0,
               "observer.C[1]": 1.0, "robot.r": 0.5, "disturbance.scale": 0.5,
               "time.dt": 0.02, "time.t_end": 4.0, "robot.initial_pose[0]": 1.0}


def test_new_numbers_reuse_the_library_and_build(library):
    """Numbers enter through p at run time: same structure, same library object,
    same build key, and a second build finds it and does nothing."""
    changed = PAPER.with_values(NEW_NUMBERS)
    assert changed.structure == PAPER.structure
    assert load_library(changed) is library
    build = ensure_build(changed.structure)
    assert build.reused and build.key == library.build.key
    assert not np.array_equal(changed.parameter_vector(), PAPER.parameter_vector())
    result = wmrgen.simulate(changed)  # finds the same library by itself
    assert result.backend == "compiled" and result.signals.shape == (201, len(result.names))
    assert result.x[0] == 1.0


def test_a_new_structure_is_a_new_build(library):
    build = ensure_build(CONVENTIONAL.structure)
    assert build.key != library.build.key
    assert load_library(CONVENTIONAL) is not library
    assert load_library(CONVENTIONAL).structure == CONVENTIONAL.structure
