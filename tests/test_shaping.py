"""Command shaping (wmrgen.model._shaping, eq (S1)-(S3)): the sent command against an
independent numpy shaper, its bounds, the divergence rule that knows the law's demand,
the SIMD batch and the exported C, and the errors of its keys."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import wmrgen
from sweep_helpers import batch_and_scalar
from wmrgen._metrics import Tracker
from wmrgen.errors import ScenarioError
from tiers import slow

SHAPED = wmrgen.Scenario(values={"controller.law": "point", "time.control": "zoh",
                                 "time.t_end": 5.0, "command.shaping": True,
                                 "plant.kind": "actuated"})
#: Recorded (v, w) against the numpy shaper: both compute the same few operations in
#: doubles in a different order; 1e-12 is a few hundred ulps of the values (|w| <= 10).
SHAPER_ATOL = 1e-12
#: The batch against the scalar simulator: tests/test_batch.py's bound and reason.
BATCH_ATOL = 1e-10


def numpy_shaper(v_d, w_d, last, rho, track, speed_max, accel_max, dt):
    """Eq (S1)-(S3) in plain numpy: (v, w) sent and the wheel speeds asked for."""
    wheels = np.array([v_d + track / 2 * w_d, v_d - track / 2 * w_d]) / rho
    wheels = wheels * min(1.0, speed_max / max(np.max(np.abs(wheels)), 1e-300))
    step = wheels - last
    largest = np.max(np.abs(step))
    sent = last + (step if largest <= accel_max * dt else step * (accel_max * dt / largest))
    return rho * (sent[0] + sent[1]) / 2, rho * (sent[0] - sent[1]) / track, sent


@pytest.fixture(scope="module")
def shaped_run():
    return wmrgen.simulate(SHAPED)


def test_the_sent_command_is_the_numpy_shapers(shaped_run):
    run, s = shaped_run, SHAPED
    limits = (s["plant.wheel_radius"], s["plant.track"], s["command.wheel_speed_max"],
              s["command.wheel_accel_max"], s.dt)
    limited = 0
    for k in range(len(run.t) - 1):
        last = np.array([run.command_wheel_R[k], run.command_wheel_L[k]])
        v, w, sent = numpy_shaper(run.v_demand[k], run.w_demand[k], last, *limits)
        assert abs(run.v[k] - v) <= SHAPER_ATOL and abs(run.w[k] - w) <= SHAPER_ATOL, k
        np.testing.assert_allclose([run.command_wheel_R[k + 1], run.command_wheel_L[k + 1]],
                                   sent, rtol=0, atol=SHAPER_ATOL)
        limited += abs(run.w[k] - run.w_demand[k]) > 1e-9
    assert limited > 10  # the shaper acted: the point law asks for more at the start


def test_no_wheel_is_asked_beyond_its_limits(shaped_run):
    run, s = shaped_run, SHAPED
    wheels = np.stack([run.command_wheel_R, run.command_wheel_L])
    speed, step = s["command.wheel_speed_max"], s["command.wheel_accel_max"] * s.dt
    assert np.max(np.abs(wheels)) <= speed * (1 + 1e-12)
    assert np.max(np.abs(np.diff(wheels, axis=1))) <= step * (1 + 1e-12)
    assert wheels[:, 0].tolist() == [0.0, 0.0]  # it starts at rest
    assert np.max(np.abs(run.wheel_speed_R)) <= speed * (1 + 1e-9)  # the servo follows


def test_the_divergence_rule_reads_the_laws_demand():
    """A shaped w that ramps to 15 rad/s from w(0) = 0.1 is explained by the law's demand
    of 25 rad/s at t = 0; without the demand it is 10 x beyond its scale."""
    t = np.arange(0, 20.0, 0.01)
    w = np.minimum(0.1 + 5 * t, 15.0)
    signals = {"t": t, "v": np.ones_like(t), "w": w, "e_D": np.zeros_like(t),
               "e_L": np.zeros_like(t), "e_theta": np.zeros_like(t),
               **{k: np.zeros_like(t) for k in ("d_x", "d_y", "d_hat_x", "d_hat_y", "v_r", "w_r")}}
    plain = Tracker(20.0)
    plain.update(signals)
    assert plain.divergences() is not None and plain.divergences().signal == "w"
    shaped = Tracker(20.0)
    shaped.update({**signals, "v_demand": np.ones_like(t), "w_demand": np.full_like(t, 25.0)})
    assert shaped.divergences() is None


def test_the_simd_batch_shapes_as_the_scalar_simulator(tmp_path):
    batch, scalar = batch_and_scalar(SHAPED.with_values({"plant.kind": "kinematic"}), tmp_path)
    assert np.max(np.abs(batch - scalar)) <= BATCH_ATOL


@slow  # an export build; the batch's shaping runs in the fast tier
def test_the_exported_controller_shapes_as_the_simulator(tmp_path):
    from wmrgen.codegen._export import export_c
    scenario = SHAPED.with_values({"plant.kind": "kinematic"})
    export_c(scenario, tmp_path / "c")
    subprocess.run(["make", "-C", str(tmp_path / "c"), "run"], check=True, capture_output=True)
    exported = np.loadtxt(tmp_path / "c" / "trajectory.csv", delimiter=",", skiprows=1)
    run = wmrgen.simulate(scenario)
    assert (tmp_path / "c" / "trajectory.csv").read_text().splitlines()[0] == ",".join(run.names)
    assert np.max(np.abs(exported - run.signals)) <= 1e-12  # the law-states test's bound
    assert "double z[4];" in (tmp_path / "c" / "wmr.h").read_text()  # 2 observer + 2 shaper


def test_shaping_off_changes_nothing():
    plain = SHAPED.with_values({"command.shaping": False, "plant.kind": "kinematic"})
    assert plain.structure == plain.with_values({"command.wheel_speed_max": 1.0}).structure
    assert "v_demand" not in wmrgen.simulate(plain).names


@pytest.mark.parametrize("values, key", [
    ({"time.control": "continuous"}, "command.shaping"),
    ({"command.wheel_speed_max": 0.0}, "command.wheel_speed_max"),
    ({"command.wheel_accel_max": -1.0}, "command.wheel_accel_max"),
])
def test_bad_shaping_values_name_their_key(values, key):
    with pytest.raises(ScenarioError, match=f": {key}: ") as caught:
        SHAPED.with_values(values)
    assert "\n" not in str(caught.value)


@slow  # the exported C's test above checks the same graphs
def test_the_closed_loop_fmu_shapes_as_the_simulator(tmp_path):
    fmpy = pytest.importorskip("fmpy")
    from wmrgen.codegen._fmu import export_fmu
    scenario = SHAPED.with_values({"plant.kind": "kinematic"})
    fmu = export_fmu(scenario, tmp_path / "loop.fmu", closed_loop=True)
    got = fmpy.simulate_fmu(str(fmu), stop_time=scenario["time.t_end"],
                            output_interval=scenario.dt)
    run = wmrgen.simulate(scenario)
    for name in ("x", "y", "v", "w"):  # the law-states test's bound
        assert np.max(np.abs(got[name] - getattr(run, name))) <= 1e-12, name


def test_the_defaults_are_the_ones_docs_plants_md_explains():
    """Half the servo's speed limit, and the actuated plant's acceleration limit."""
    from wmrgen.model._shaping import WHEEL_ACCEL_MAX, WHEEL_SPEED_MAX
    from wmrgen.model.plants._actuated import ACCEL_MAX, SPEED_MAX
    assert (WHEEL_SPEED_MAX.default, SPEED_MAX.default) == (20.0, 40.0)
    assert WHEEL_ACCEL_MAX.default == ACCEL_MAX.default == 60.0
