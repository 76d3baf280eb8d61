"""The pose sensor (wmrgen.model._sensor): a delay of whole samples, Gaussian noise from
the counter-based generator inside the compiled graph, the same noise wherever a run
is computed (the scalar simulator, a sweep on threads or on Dask, any SIMD lane), and
the controller reading the measurement while the metrics judge the true pose."""

from __future__ import annotations

import numpy as np
import pytest

import wmrgen
from wmrgen.codegen import load_library
from wmrgen.errors import ScenarioError
from sweep_helpers import sweep_files_everywhere
from wmrgen.testing import load_signal_batch

ZOH = wmrgen.Scenario(name="sensed", values={"time.control": "zoh", "controller.ndob": False})
NOISY = ZOH.with_values({"sensor.noise": True, "sensor.sigma": [0.1, 0.2, 0.05]})
#: Sample moments within 4 standard errors of what was asked (the issue's bound): the
#: standard error of a mean is sigma / sqrt(n), of a standard deviation sigma / sqrt(2 n).
STANDARD_ERRORS = 4.0
#: The SIMD batch's libmvec log and cos are within 4 ulp of glibc's scalar ones, so the
#: batch's noise matches the scalar simulator's to a few ulp of a 0.1 m noise (not bit
#: for bit); the loop then contracts as in tests/test_batch.py (BATCH_ATOL there).
BATCH_ATOL = 1e-10


def noise_of(result) -> dict[str, np.ndarray]:
    d = result.as_dict()
    return {c: d[f"{c}_measured"] - d[c] for c in ("x", "y", "theta")}


@pytest.mark.parametrize("delay", [1, 3])
def test_a_delay_of_k_samples_shifts_the_measurement_by_exactly_k(delay):
    d = wmrgen.simulate(ZOH.with_values({"sensor.delay": delay})).as_dict()
    for c in ("x", "y", "theta"):
        np.testing.assert_array_equal(d[f"{c}_measured"][delay:], d[c][:-delay])
        assert np.all(d[f"{c}_measured"][:delay] == d[c][0])  # it stood there before t = 0


def test_a_delay_changes_the_run_and_the_recorded_pose_is_the_true_one():
    plain, late = (wmrgen.simulate(ZOH.with_values({"sensor.delay": k})) for k in (0, 5))
    assert not np.array_equal(plain.x, late.x)
    # the recorded errors are the true pose's against the reference
    d = late.as_dict()
    c, s = np.cos(d["theta"]), np.sin(d["theta"])
    np.testing.assert_allclose(d["e_D"], c * (d["x_d"] - d["x"]) + s * (d["y_d"] - d["y"]),
                               atol=1e-12)


def test_the_noise_has_the_asked_mean_and_sigma_over_1e5_samples():
    result = wmrgen.simulate(NOISY.with_values({"time.t_end": 1000.0}))
    for (channel, noise), sigma in zip(noise_of(result).items(), (0.1, 0.2, 0.05)):
        n = len(noise)
        assert n > 100_000
        mean, sd = float(noise.mean()), float(noise.std(ddof=1))
        print(f"{channel}: mean {mean:+.2e} (se {sigma / n ** 0.5:.1e}), sd {sd:.5f} of {sigma}")
        assert abs(mean) <= STANDARD_ERRORS * sigma / n ** 0.5
        assert abs(sd - sigma) <= STANDARD_ERRORS * sigma / (2 * n) ** 0.5


def test_the_same_seed_and_stream_give_the_same_noise_and_others_do_not():
    first, again = (noise_of(wmrgen.simulate(NOISY)) for _ in range(2))
    other_seed = noise_of(wmrgen.simulate(NOISY.with_values({"sensor.seed": 1})))
    other_stream = noise_of(wmrgen.simulate(NOISY.with_values({"sensor.stream": 1})))
    for c in first:
        np.testing.assert_array_equal(first[c], again[c])
        assert not np.any(first[c] == other_seed[c]) and not np.any(first[c] == other_stream[c])


def test_every_simd_lane_draws_the_same_noise_for_one_run(tmp_path):
    scenario = NOISY.with_values({"time.t_end": 2.0})
    scalar = wmrgen.simulate(scenario)
    p = scenario.parameter_vector()
    X0 = np.ravel(load_library(scenario).function("initial_state")(
        np.array(scenario.initial_pose), p)[0])
    batch = load_signal_batch(scenario.structure, root=tmp_path)
    n_runs = 11  # a full block of 8 lanes and a part of the next
    y = batch.run(np.tile(X0, (n_runs, 1)), np.tile(p, (n_runs, 1)), scenario.n_steps + 1)
    for lane in range(1, n_runs):
        np.testing.assert_array_equal(y[:, :, lane], y[:, :, 0])
    worst = float(np.max(np.abs(y[:, :, 0] - scalar.signals)))
    print(f"noisy run: max |batch - scalar| = {worst:.2e}")
    assert worst <= BATCH_ATOL


def test_a_sweep_gives_run_i_the_noise_stream_i():
    result = wmrgen.sweep(NOISY.with_values({"time.t_end": 12.0}), {"gains.kD": (3.0, 3.0)}, 3,
                          seed=2, threads=1)
    for i in range(3):
        single = wmrgen.simulate(NOISY.with_values({"time.t_end": 12.0, "gains.kD": 3.0,
                                                    "sensor.stream": i}))
        assert result.metrics["rms_pos_err_last10s"][i] == pytest.approx(
            single.metrics["rms_pos_err_last10s"], rel=1e-9)
    assert len(set(result.metrics["rms_pos_err_last10s"])) == 3


@pytest.mark.slow
def test_a_noisy_sweep_gives_the_same_files_on_1_and_2_threads_and_on_dask(tmp_path):
    found = sweep_files_everywhere(NOISY.with_values({"time.t_end": 12.0}),
                                   {"gains.kD": (2.0, 4.0)}, 200, 4, tmp_path)
    assert found["1 threads"] == found["2 threads"] == found["dask"]


def test_noise_and_delay_need_the_sampled_controller():
    with pytest.raises(ScenarioError, match=r"sensor\.noise: noise and delay act at the "):
        wmrgen.Scenario(values={"sensor.noise": True})
    with pytest.raises(ScenarioError, match=r"sensor\.delay: noise and delay act at the "):
        wmrgen.Scenario(values={"sensor.delay": 2})


def test_the_key_is_derived_from_the_seed_and_cannot_be_given():
    with pytest.raises(ScenarioError, match=r"sensor\.key: is derived from sensor\.seed"):
        NOISY.with_values({"sensor.key": [1.0, 3.0]})
    keys = {NOISY.with_values({"sensor.seed": s})["sensor.key"] for s in range(50)}
    assert len(keys) == 50


def test_a_sensor_off_keeps_the_graph_as_before():
    a = ZOH.assembly
    assert not a.sensor.active and a.n_states == 5
    assert "x_measured" not in a.signal_names
    assert all(e.parameter.section != "sensor" for e in a.entries)
