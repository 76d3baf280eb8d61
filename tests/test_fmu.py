"""``wmrgen export-fmu`` (wmrgen.codegen._fmu) through a real FMI importer, fmpy:
validation, the closed-loop FMU against ``wmrgen sim`` (zoh), the controller FMU
against a plant written in Python, two instances in one process, and bad input."""

from __future__ import annotations

import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

import reference_model as rm
import wmrgen
from wmrgen.cli import main
from wmrgen.codegen._fmu import export_fmu
from wmrgen.codegen._plan import export_plan
from tiers import exhaustive
from wmrgen.spec import elements

fmpy = pytest.importorskip("fmpy")
from fmpy import calloc, extract, free, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402  (fmpy's error of a failed call, FMI 1 and 2)
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,  # noqa: E402
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.validation import validate_fmu  # noqa: E402

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: The FMU's C is export-c's, compiled at -O2 without -march: the same operations as
#: the library's, so its runs agree with `wmrgen sim` to rounding (0.0 seen here).
FMU_ATOL = 1e-12
#: The controller FMU against a plant integrated in numpy (reference_model): two
#: implementations of the plant's RK4 part by rounding over 4000 samples.
PLANT_ATOL = 1e-9
#: Paper's circle and line (proposed law and BC) and a path of issue 9.
CASES = ["circle_proposed", "circle_conventional", "straight_proposed", "straight_conventional",
         "lemniscate_proposed"]


def _zoh(name: str, t_end: float | None = None):
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml").with_values({"time.control": "zoh"})
    return scenario.with_values({"time.t_end": t_end}) if t_end else scenario


class _FMUs(dict):
    """name -> (controller FMU, closed-loop FMU) of a case, exported when first asked for."""

    def __init__(self, root: Path):
        super().__init__()
        self.root = root

    def __missing__(self, name: str):
        scenario = _zoh(name)
        self[name] = tuple(export_fmu(scenario, self.root / f"{name}-{kind}.fmu",
                                      closed_loop=kind == "loop")
                           for kind in ("controller", "loop"))
        return self[name]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> _FMUs:
    return _FMUs(tmp_path_factory.mktemp("fmus"))


#: The paper's circle in every tier, the other cases in the slow tier.
TIERED_CASES = exhaustive(CASES, fast={"circle_proposed"})


@pytest.mark.parametrize("name", TIERED_CASES)
def test_fmpy_validates_both_fmus(fmus, name):
    for fmu in fmus[name]:
        assert validate_fmu(str(fmu)) == [], fmu.name


@pytest.mark.parametrize("name", TIERED_CASES)
def test_the_closed_loop_fmu_reproduces_wmrgen_sim(fmus, name):
    scenario = _zoh(name)
    result = fmpy.simulate_fmu(str(fmus[name][1]), stop_time=scenario["time.t_end"],
                               step_size=scenario.dt, output_interval=scenario.dt)
    run = wmrgen.simulate(scenario)
    assert len(result) == len(run.t)
    np.testing.assert_allclose(result["time"], run.t, rtol=0, atol=FMU_ATOL)
    worst = max(float(np.max(np.abs(result[n] - getattr(run, n)))) for n in run.names if n != "t")
    print(f"{name}: closed-loop FMU vs wmrgen sim, largest difference {worst:.2e}")
    assert worst <= FMU_ATOL


def test_the_closed_loop_fmu_of_a_plant_with_states_reproduces_wmrgen_sim(tmp_path):
    scenario = _zoh("circle_bflbc_no_ndob", t_end=5.0).with_values({"plant.kind": "actuated"})
    fmu = export_fmu(scenario, tmp_path / "actuated.fmu", closed_loop=True)
    assert validate_fmu(str(fmu)) == []
    result = fmpy.simulate_fmu(str(fmu), stop_time=5.0, step_size=scenario.dt,
                               output_interval=scenario.dt)
    run = wmrgen.simulate(scenario)
    assert "wheel_speed_R" in result.dtype.names
    worst = max(float(np.max(np.abs(result[n] - getattr(run, n)))) for n in run.names if n != "t")
    assert worst <= FMU_ATOL


class _Controller:
    """One instance of a controller FMU, driven by hand, with its log."""

    def __init__(self, fmu: Path, directory: Path, name: str = "controller"):
        self.description = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        unzipped = extract(str(fmu), unzipdir=str(directory / name))
        self.fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=unzipped,
                             modelIdentifier=self.description.coSimulation.modelIdentifier,
                             instanceName=name)
        self.log = []
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, instance, status, category, message: self.log.append(message.decode()))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks  # kept alive as long as the instance
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)

    def start(self, pose, parameters=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in (parameters or {}).items():
            self.set(key, value)
        self.set_pose(pose)
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        self.fmu.setReal([self.vr[name]], [value])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def set_pose(self, pose):
        self.fmu.setReal([self.vr["x"], self.vr["y"], self.vr["theta"]], list(pose))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def _drive(controller: _Controller, scenario):
    """The loop against reference_model's plant: (rows of v, w, e_D per sample)."""
    model = rm.model_from_scenario(scenario)
    pose = np.array(scenario.initial_pose, dtype=float)
    controller.start(pose)
    dt, rows = scenario.dt, []
    for k in range(scenario.n_steps + 1):
        controller.set_pose(pose)
        v, w, e_D = controller.get("v", "w", "e_D")
        rows.append((v, w, e_D))
        if k < scenario.n_steps:
            controller.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            u = np.array([v, w])
            pose = rm.rk4_step(lambda t, s: rm.plant_rate(s, u, model), 0.0, pose, dt)
    return np.array(rows)


def test_the_controller_fmu_against_a_python_plant(fmus, tmp_path):
    scenario = _zoh("circle_proposed")
    controller = _Controller(fmus["circle_proposed"][0], tmp_path)
    rows = _drive(controller, scenario)
    controller.close()
    run = wmrgen.simulate(scenario)
    np.testing.assert_allclose(rows, np.column_stack([run.v, run.w, run.e_D]), rtol=0,
                               atol=PLANT_ATOL)


def test_two_instances_with_different_gains_give_their_own_runs(fmus, tmp_path):
    scenario = _zoh("circle_proposed", t_end=12.0)
    first = _Controller(fmus["circle_proposed"][0], tmp_path, "first")
    second = _Controller(fmus["circle_proposed"][0], tmp_path, "second")
    model = rm.model_from_scenario(scenario)
    poses = [np.array(scenario.initial_pose, dtype=float)] * 2
    first.start(poses[0])
    second.start(poses[1], {"gains.kD": 1.5})
    rows = [[], []]
    for k in range(scenario.n_steps + 1):  # interleaved: one process, two states
        for i, c in enumerate((first, second)):
            c.set_pose(poses[i])
            v, w = c.get("v", "w")
            rows[i].append((v, w))
            c.fmu.doStep(currentCommunicationPoint=k * scenario.dt,
                         communicationStepSize=scenario.dt)
            u = np.array([v, w])
            poses[i] = rm.rk4_step(lambda t, s: rm.plant_rate(s, u, model), 0.0, poses[i],
                                   scenario.dt)
    for i, kD in enumerate((scenario["gains.kD"], 1.5)):
        run = wmrgen.simulate(scenario.with_values({"gains.kD": kD}))
        np.testing.assert_allclose(np.array(rows[i]), np.column_stack([run.v, run.w]), rtol=0,
                                   atol=PLANT_ATOL, err_msg=f"instance {i}")
    assert not np.allclose(np.array(rows[0]), np.array(rows[1]))
    first.close()
    second.close()


def test_an_invalid_parameter_is_refused_logged_and_changes_nothing(fmus, tmp_path):
    controller = _Controller(fmus["circle_proposed"][0], tmp_path)
    controller.start(_zoh("circle_proposed").initial_pose)
    kD = controller.get("gains.kD")[0]
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(FMICallException):
            controller.set("gains.kD", bad)
        assert controller.get("gains.kD") == [kD]
    assert any("gains.kD = -1 rejected" in m and "nothing changed" in m
               for m in controller.log), controller.log
    with pytest.raises(FMICallException):
        controller.set("time.dt", 0.02)  # fixed once the run has started
    controller.close()


def test_a_step_with_a_non_finite_pose_fails_and_leaves_the_state(fmus, tmp_path):
    scenario = _zoh("circle_proposed", t_end=2.0)
    clean = _Controller(fmus["circle_proposed"][0], tmp_path, "clean")
    hit = _Controller(fmus["circle_proposed"][0], tmp_path, "hit")
    pose = scenario.initial_pose
    for c in (clean, hit):
        c.start(pose)
    hit.set_pose((math.nan, 0.6, 0.0))
    with pytest.raises(FMICallException):
        hit.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=scenario.dt)
    assert any("WMR_ERR_INPUT" in m for m in hit.log), hit.log
    for k in range(5):  # the failed step left hit exactly where clean is
        for c in (clean, hit):
            c.set_pose(pose)
            c.fmu.doStep(currentCommunicationPoint=k * scenario.dt,
                         communicationStepSize=scenario.dt)
        assert hit.get("v", "w", "d_hat_x") == clean.get("v", "w", "d_hat_x")
    with pytest.raises(FMICallException):  # a step the FMU was not asked to take
        hit.fmu.doStep(currentCommunicationPoint=1.0, communicationStepSize=scenario.dt)
    for c in (clean, hit):
        c.close()


def test_the_description_lists_every_parameter_with_its_unit(fmus):
    scenario = _zoh("circle_proposed")
    description = read_model_description(str(fmus["circle_proposed"][0]))
    variables = {v.name: v for v in description.modelVariables}
    values = scenario.assembly.vector(scenario.__getitem__)
    for entry, value in zip(scenario.assembly.entries, values):
        v = variables[entry.name]
        assert v.causality == "parameter" and float(v.start) == value, entry.name
        assert v.variability == ("fixed" if entry.name == "time.dt" else "tunable")
        assert (v.unit or "") == ("" if entry.parameter.unit == "-" else entry.parameter.unit)
        assert entry.parameter.meaning in v.description
    assert [variables[n].causality for n in ("x", "y", "theta")] == ["input"] * 3
    assert variables["v"].causality == "output"
    assert description.defaultExperiment.stepSize == str(scenario.dt) or \
        float(description.defaultExperiment.stepSize) == scenario.dt


def test_the_same_scenario_gives_the_same_fmu(tmp_path):
    scenario = _zoh("circle_proposed")
    a = export_fmu(scenario, tmp_path / "a.fmu")
    b = export_fmu(scenario, tmp_path / "b.fmu")
    assert a.read_bytes() == b.read_bytes()
    other = export_fmu(scenario.with_values({"gains.kD": 2.0}),
                                           tmp_path / "c.fmu")
    guid = lambda p: read_model_description(str(p)).guid
    assert guid(a) != guid(other)


def test_cli_export_fmu(tmp_path, capsys):
    out = tmp_path / "c.fmu"
    assert main(["export-fmu", str(SCENARIOS / "circle_proposed.toml"), "--out", str(out),
                 "--closed-loop"]) == 0
    assert "FMI 2.0 co-simulation FMU of the controller and example plant" in capsys.readouterr().out
    assert validate_fmu(str(out)) == []
    assert main(["export-fmu", str(SCENARIOS / "circle_proposed.toml"), "--out",
                 str(tmp_path / "c.zip")]) == 1
    assert "the file must end in .fmu" in capsys.readouterr().err


@pytest.mark.parametrize("closed_loop", [False, True], ids=["controller", "loop"])
def test_inputs_and_outputs_are_the_signal_declarations(fmus, closed_loop):
    """Names, units and descriptions come from the signals, typed nowhere else: the
    controller's outputs are wmr_output's members, the closed loop's those of sim."""
    scenario = _zoh("circle_proposed")
    plan = export_plan(scenario)
    description = read_model_description(str(fmus["circle_proposed"][int(closed_loop)]))
    variables = {v.name: v for v in description.modelVariables}
    by_causality = lambda kind: [v.name for v in description.modelVariables
                                 if v.causality == kind]
    expected = ([s for s in scenario.assembly.signals if s.name != "t"] if closed_loop
                else list(plan.outputs))
    assert by_causality("output") == [s.name for s in expected]
    assert [u.variable.name for u in description.outputs] == [s.name for s in expected]
    for s in expected:
        assert variables[s.name].description == f"{s.meaning} (at the current sample)"
        assert (variables[s.name].unit or "-") == s.unit
    pose = elements(scenario.assembly.signals, "pose")
    assert by_causality("input") == ([] if closed_loop else [s.name for s in pose])
    for s in pose:
        if closed_loop:
            v = variables[f"robot.initial_pose[{s.index}]"]
            assert v.description == f"initial {s.meaning}" and v.unit == s.unit
        else:
            v = variables[s.name]
            assert v.description == f"measured {s.meaning} (read at each sample)"
            assert v.unit == s.unit
    e_D = next(s for s in expected if s.name == "e_D")
    assert variables["e_D"].description.startswith(e_D.meaning)  # the drift the issue saw


@pytest.mark.parametrize("closed_loop", [False, True], ids=["controller", "loop"])
def test_the_value_references_of_the_c_are_those_of_the_description(fmus, closed_loop):
    """fmu.c's VR_* and the description's valueReference are one layout: the struct's
    fields from 0, the initial pose (closed loop), the inputs, the outputs in order."""
    fmu = fmus["circle_proposed"][int(closed_loop)]
    with zipfile.ZipFile(fmu) as archive:
        source = archive.read("sources/fmu.c").decode()
    vr = {name: int(value) for name, value in
          re.findall(r"^#define (VR_POSE0|VR_INPUT|VR_OUTPUT) (\d+)$", source, re.MULTILINE)}
    plan = export_plan(_zoh("circle_proposed"))
    n_pose = len(elements(plan.signals, "pose"))
    assert vr == {"VR_POSE0": len(plan.entries), "VR_INPUT": len(plan.entries) + n_pose,
                  "VR_OUTPUT": len(plan.entries) + 2 * n_pose}
    variables = read_model_description(str(fmu)).modelVariables
    refs = lambda kind: [v.valueReference for v in variables if v.causality == kind]
    first_output = vr["VR_OUTPUT"]
    assert refs("parameter") == list(range(vr["VR_POSE0"] + (n_pose if closed_loop else 0)))
    assert refs("input") == ([] if closed_loop else list(range(vr["VR_INPUT"], first_output)))
    assert refs("output") == list(range(first_output, first_output + len(refs("output"))))
