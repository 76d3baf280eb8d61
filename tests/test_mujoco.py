"""MuJoCo as the plant (plant.kind = "mujoco"): the MJCF model written from the keys,
the loop with the generated controller, its determinism, its limits against the
kinematic plant, the paper's settings on it, and sweeps of it."""

from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.errors import MissingExtra, ScenarioError
from wmrgen.model.plants import Mujoco
from sweep_helpers import sweep_files_everywhere
from tiers import slow
from wmrgen.sim._mujoco_model import mjcf

mujoco = pytest.importorskip("mujoco")

MUJOCO = wmrgen.Scenario(name="mujoco_circle", values={
    "time.control": "zoh", "disturbance.model": "none", "plant.kind": "mujoco"})
#: The issue's bound: MuJoCo's robot with stiff servos and a grippy floor tracks as the
#: kinematic robot does, to 10 % in the RMS position error of the last 10 s.
STIFF_RMS_RTOL = 0.10
#: Stiff servos, a floor with mu = 10 and no speed limit that binds.
STIFF = {"plant.friction": 10.0, "plant.servo_gain": 50.0, "plant.torque_max": 200.0,
         "plant.wheel_speed_max": 1000.0}


def _on_the_path(scenario):
    """``scenario`` started at rest on its reference at t = 0 (pose (x_d, y_d, theta_d))."""
    library = wmrgen.load_library(scenario.with_values({"plant.kind": "kinematic"}))
    x, y, theta = (float(np.ravel(v)[0]) for v in library.function("reference")(
        np.array([0.0]), scenario.with_values({"plant.kind": "kinematic"}).parameter_vector())[:3])
    return scenario.with_values({"robot.initial_pose": (x, y, theta)})


# -- the model -------------------------------------------------------------------------------

def _random_keys(rng):
    """Valid plant keys over wide ranges (log-uniform)."""
    log = lambda low, high: float(np.exp(rng.uniform(np.log(low), np.log(high))))
    dt = float(rng.choice([0.002, 0.005, 0.01, 0.02]))
    return dt, {"plant.wheel_radius": log(0.02, 1.0), "plant.track": log(0.05, 3.0),
                "plant.mass": log(0.1, 500.0), "plant.friction": log(0.05, 20.0),
                "plant.servo_gain": log(0.01, 500.0), "plant.torque_max": log(0.01, 1000.0),
                "plant.wheel_speed_max": log(0.1, 1000.0),
                "plant.physics_step": dt / int(rng.integers(1, 20))}


def test_every_valid_set_of_keys_writes_a_model_that_loads_and_stands(rng=np.random.default_rng(3)):
    for _ in range(40):
        dt, keys = _random_keys(rng)
        scenario = MUJOCO.with_values({"time.dt": dt, **keys})  # valid: the keys pass their rules
        pose = tuple(float(v) for v in rng.uniform(-5, 5, 3))
        model = mujoco.MjModel.from_xml_string(mjcf(
            {k: scenario[k] for k in keys}, pose))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        assert data.qpos[0:2] == pytest.approx(pose[0:2])
        assert math.isclose(model.opt.timestep, keys["plant.physics_step"])
        # standing on its wheels and caster: nothing else touches the floor
        touching = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, data.contact[i].geom[1])
                    for i in range(data.ncon) if data.contact[i].dist < 1e-9}
        assert touching <= {"right_contact", "left_contact", "caster"}, keys


def test_a_physics_step_that_does_not_divide_dt_is_refused():
    with pytest.raises(ScenarioError, match=r"plant\.physics_step: must divide time\.dt"):
        MUJOCO.with_values({"plant.physics_step": 0.003})


def test_the_slip_model_on_top_of_mujoco_is_refused():
    with pytest.raises(ScenarioError, match=r"disturbance\.model: the mujoco plant has its own"):
        MUJOCO.with_values({"disturbance.model": "paper"})


def test_without_mujoco_one_line_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    with pytest.raises(MissingExtra, match=r"pip install 'wmrgen\[mujoco\]'"):
        wmrgen.simulate(MUJOCO)
    scenario = tmp_path / "m.toml"
    scenario.write_text('[time]\ncontrol = "zoh"\n[disturbance]\nmodel = "none"\n'
                        '[plant]\nkind = "mujoco"\n')
    assert main(["sim", str(scenario), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["wmrgen: error: plant.kind = \"mujoco\" needs MuJoCo: pip install "
                   "'wmrgen[mujoco]'"]


# -- runs ----------------------------------------------------------------------------------

def test_the_same_mujoco_scenario_twice_gives_the_same_bytes(tmp_path):
    scenario = tmp_path / "m.toml"
    scenario.write_text('name = "m"\n[time]\ncontrol = "zoh"\nt_end = 5.0\n[controller]\n'
                        'ndob = false\n[disturbance]\nmodel = "none"\n[plant]\nkind = "mujoco"\n')
    for out in ("a", "b"):
        assert main(["sim", str(scenario), "--out", str(tmp_path / out)]) == 0
    for name in ("trajectory.csv", "trajectory.npz", "metrics.json"):
        assert (tmp_path / "a" / "m" / name).read_bytes() == (tmp_path / "b" / "m" / name).read_bytes()


@slow  # draws and animates every figure
def test_a_mujoco_run_folder_is_plotted_animated_and_compared_like_any_run(tmp_path):
    scenario = tmp_path / "m.toml"
    scenario.write_text('name = "m"\n[time]\ncontrol = "zoh"\nt_end = 4.0\n[controller]\n'
                        'ndob = false\n[disturbance]\nmodel = "none"\n[plant]\nkind = "mujoco"\n')
    run = tmp_path / "out" / "m"
    assert main(["sim", str(scenario), "--out", str(tmp_path / "out")]) == 0
    assert main(["plot", str(run)]) == 0 and (run / "figures" / "trajectory.png").is_file()
    assert main(["animate", str(run), "--out", str(tmp_path / "m.gif"), "--fps", "2"]) == 0
    assert main(["compare", str(run), str(run), "--out", str(tmp_path / "cmp")]) == 0
    assert (tmp_path / "cmp" / "compare.csv").is_file()
    loaded = wmrgen.load_run(run)
    assert "wheel_speed_R" in loaded.names and loaded.status == "not converged"  # in 4 s


@pytest.mark.parametrize("law", ["bflbc", "bc"])
def test_stiff_servos_on_a_grippy_floor_track_as_the_kinematic_robot(law):
    """From rest on the path (from the paper's start a stiff robot tips over: see below)."""
    start = _on_the_path(MUJOCO.with_values({"controller.law": law, "controller.ndob": False}))
    kinematic = wmrgen.simulate(start.with_values({"plant.kind": "kinematic"}))
    physical = wmrgen.simulate(start.with_values(STIFF))
    a, b = (r.metrics["rms_pos_err_last10s"] for r in (kinematic, physical))
    print(f"{law}: RMS last 10 s kinematic {a:.4f} m, MuJoCo stiff {b:.4f} m ({b / a - 1:+.1%})")
    assert a > 0.1 and abs(b / a - 1) <= STIFF_RMS_RTOL


def test_the_papers_settings_on_mujoco_diverge_at_once():
    """The real-plants issue's finding, from the paper's start with compensation on."""
    result = wmrgen.simulate(MUJOCO, allow_divergence=True)
    d = result.divergence
    print(f"paper's settings on MuJoCo: diverged at t = {d.t} s, {d.signal} = {d.value:.4g}")
    assert result.status == "diverged" and d.t < 0.1 and d.signal in ("v", "w")
    tracked = wmrgen.simulate(MUJOCO.with_values({"controller.ndob": False}))
    assert tracked.status == "ok"


def test_a_robot_that_tips_over_is_diverged_with_its_tilt():
    result = wmrgen.simulate(MUJOCO.with_values({"controller.law": "bc", "controller.ndob": False,
                                                 **STIFF}), allow_divergence=True)
    assert result.status == "diverged" and result.divergence.signal == "mujoco"
    assert "tipped over" in result.divergence.reason and result.divergence.value > 45
    k = int(round(result.divergence.t / MUJOCO.dt))
    assert np.all(np.isnan(result.x[k:])) and np.all(np.isfinite(result.x[:k]))
    np.testing.assert_array_equal(result.t, np.arange(len(result.t)) * MUJOCO.dt)


def test_the_plant_records_what_mujoco_measures():
    result = wmrgen.simulate(MUJOCO.with_values({"controller.ndob": False, "time.t_end": 10.0}))
    d = result.as_dict()
    rho = Mujoco.parameters[0].default  # the wheel radius
    # rolling without slip once moving: the wheels' speeds give the chassis's velocity
    late = slice(500, None)
    v_wheels = rho * (d["wheel_speed_R"][late] + d["wheel_speed_L"][late]) / 2
    assert np.max(np.abs(v_wheels - d["v_achieved"][late])) < 0.05
    assert np.max(np.abs(d["torque_R"])) <= 10.0 + 1e-9
    assert d["v_achieved"][0] == pytest.approx(0.0, abs=1e-3)  # it starts at rest


# -- sweeps ----------------------------------------------------------------------------------

SWEEP = MUJOCO.with_values({"controller.ndob": False, "time.t_end": 4.0})
SWEEP_VARY = {"plant.friction": (0.5, 2.0), "robot.initial_pose[0]": (-0.5, 0.5)}


@slow
def test_a_sweep_of_64_mujoco_runs_gives_the_same_files_on_1_and_2_threads_and_on_dask(tmp_path):
    found = sweep_files_everywhere(SWEEP, SWEEP_VARY, 64, 5, tmp_path)
    assert found["1 threads"] == found["2 threads"] == found["dask"]
    assert b"diverged" not in found["1 threads"]["runs.csv"]


def test_a_sweep_run_equals_its_single_run():
    result = wmrgen.sweep(SWEEP, {"plant.friction": (0.5, 2.0)}, 2, seed=1, threads=1)
    friction = float(result.values[1, 0])
    single = wmrgen.simulate(SWEEP.with_values({"plant.friction": friction}))
    assert result.metrics["rms_pos_err_last10s"][1] == single.metrics["rms_pos_err_last10s"]


def test_the_encoders_feed_the_observer_and_not_the_control_when_the_compensation_is_off():
    base = MUJOCO.with_values({"controller.ndob": False, "time.t_end": 5.0})
    commanded = wmrgen.simulate(base)
    achieved = wmrgen.simulate(base.with_values({"observer.input": "achieved"}))
    np.testing.assert_array_equal(commanded.x, achieved.x)  # the observer does not steer
    assert not np.array_equal(commanded.d_hat_x, achieved.d_hat_x)


@slow  # a long MuJoCo run; the bounded estimate's runs in the fast tier
def test_the_papers_law_with_the_achieved_input_and_the_bound_tracks_on_mujoco():
    """Both remedies of the control-that-survives issue from the paper's start: the
    observer reads the encoders, the compensation is bounded; RMS against 1.5 x the
    same law on the kinematic plant (that issue's target)."""
    bounded = wmrgen.load_scenario(
        Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed_bounded.toml")
    kinematic = wmrgen.simulate(bounded.with_values({"time.control": "zoh"}))
    both = wmrgen.simulate(bounded.with_values({"time.control": "zoh", "plant.kind": "mujoco",
                                                "disturbance.model": "none",
                                                "observer.input": "achieved"}))
    alone = wmrgen.simulate(MUJOCO.with_values({"observer.input": "achieved"}),
                            allow_divergence=True)
    a, b = (r.metrics["rms_pos_err_last10s"] for r in (kinematic, both))
    print(f"MuJoCo: achieved input alone {alone.status}; with the bound RMS {b:.4f} m against "
          f"{a:.4f} m kinematic ({b / a:.2f} x)")
    assert both.status == "ok" and b <= 1.5 * a


def test_the_papers_law_with_its_estimate_bounded_does_not_diverge_on_mujoco():
    """The bounded estimate alone keeps the paper's law from diverging; its RMS against
    the kinematic plant's is printed (the 1.5 x target of the control-that-survives
    issue needs the command shaping too)."""
    bounded = wmrgen.load_scenario(
        Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed_bounded.toml")
    kinematic = wmrgen.simulate(bounded.with_values({"time.control": "zoh"}))
    physical = wmrgen.simulate(bounded.with_values(
        {"time.control": "zoh", "plant.kind": "mujoco", "disturbance.model": "none"}))
    a, b = (r.metrics["rms_pos_err_last10s"] for r in (kinematic, physical))
    print(f"bounded estimate: RMS kinematic {a:.4f} m, MuJoCo {b:.4f} m ({b / a:.2f} x)")
    assert physical.status == "ok" and physical.divergence is None
    assert max(np.max(np.abs(physical.wheel_speed_R)), np.max(np.abs(physical.wheel_speed_L))) \
        <= 40.0 * 1.05  # the servo's command is clamped; the wheel may overshoot a little
