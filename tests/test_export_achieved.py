"""The exported controller with the observer reading the achieved velocity
(observer.input = "achieved"): wmr_step_achieved fed the example plant's mean
velocity over each sample runs the loop `wmrgen sim` runs, on the actuated and
dynamic plants; without wheel measurements the export says so by key."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import wmrgen
from wmrgen._locations import bundled_scenarios
from wmrgen.codegen._export import export_c
from wmrgen.errors import ExportError
from wmrgen.scenario import load_scenario
from tiers import exhaustive, slow

#: The export's trajectory against the simulator's: the law-states test's bound (the
#: same graphs, evaluated by the same generated C).
EXPORT_ATOL = 1e-12


def _scenario(plant: str, source: str = "achieved"):
    scenario = load_scenario(bundled_scenarios() / "circle_proposed_anti_windup.toml")
    return scenario.with_values({"time.control": "zoh", "plant.kind": plant, "time.t_end": 8.0,
                                 "observer.input": source})


def _exported(scenario, folder):
    export_c(scenario, folder)
    subprocess.run(["make", "-C", str(folder), "run"], check=True, capture_output=True)
    return np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)


@pytest.mark.parametrize("plant", exhaustive(["actuated", "dynamic"], fast=set()))  # builds;
# the encoder-fed controller FMU below runs in the fast tier
def test_the_encoder_fed_controller_runs_the_simulators_loop(plant, tmp_path):
    scenario = _scenario(plant)
    exported = _exported(scenario, tmp_path / "c")
    run = wmrgen.simulate(scenario)
    assert np.max(np.abs(exported - run.signals)) <= EXPORT_ATOL
    commanded = wmrgen.simulate(_scenario(plant, "commanded"), allow_divergence=True)
    assert not np.allclose(commanded.d_hat_x[:100], run.d_hat_x[:100])  # the input matters
    assert "wmr_step_achieved(&obs" in (tmp_path / "c" / "main.c").read_text()


def test_a_plant_without_wheel_measurements_is_refused_by_key(tmp_path):
    with pytest.raises(ExportError, match=r"observer.input: \"achieved\" needs .*'kinematic' "
                                          r"measures no wheels") as caught:
        export_c(_scenario("kinematic"), tmp_path / "c")
    assert "\n" not in str(caught.value) and not (tmp_path / "c").exists()


@slow  # builds an FMU; the controller FMU's test below runs in every tier
def test_the_closed_loop_fmu_feeds_its_observer_the_plants_mean(tmp_path):
    fmpy = pytest.importorskip("fmpy")
    from wmrgen.codegen._fmu import export_fmu
    scenario = _scenario("actuated")
    fmu = export_fmu(scenario, tmp_path / "loop.fmu", closed_loop=True)
    got = fmpy.simulate_fmu(str(fmu), stop_time=scenario["time.t_end"],
                            output_interval=scenario.dt)
    run = wmrgen.simulate(scenario)
    worst = max(float(np.max(np.abs(got[n] - getattr(run, n)))) for n in run.names if n != "t")
    assert worst <= EXPORT_ATOL


def test_the_controller_fmu_reads_the_encoders_as_inputs(tmp_path):
    """The controller FMU driven with the simulator's poses and, from the second sample
    on, the mean velocity the plant achieved over the sample before: its commands are
    the simulator's."""
    pytest.importorskip("fmpy")
    from test_fmu import _Controller
    from wmrgen.codegen._fmu import export_fmu
    scenario = _scenario("actuated")
    fmu = export_fmu(scenario, tmp_path / "controller.fmu")
    controller = _Controller(fmu, tmp_path)
    assert {"v_achieved", "w_achieved"} <= set(controller.vr)
    run = wmrgen.simulate(scenario)
    controller.start(run.signals[0, 1:4])
    commands = []
    for k in range(len(run.t)):
        controller.set_pose((run.x[k], run.y[k], run.theta[k]))
        if k > 0:
            controller.set("v_achieved", run.v_achieved[k - 1])
            controller.set("w_achieved", run.w_achieved[k - 1])
        commands.append(controller.get("v", "w"))
        controller.fmu.doStep(currentCommunicationPoint=k * scenario.dt,
                              communicationStepSize=scenario.dt)
    controller.close()
    np.testing.assert_allclose(np.array(commands), np.column_stack([run.v, run.w]), rtol=0,
                               atol=EXPORT_ATOL)
