"""The SIMD batch simulator (wmrgen.batch) against the scalar compiled simulator.

Both are generated from the same ``step_<mode>`` graph, so every signal of a
batch run must match ``wmrgen.simulate`` of the same scenario to rounding.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen.batch import LANES, emit_simulator, load_batch, map_chunks
from wmrgen.closed_loop import N_SIGNALS, N_STATES
from wmrgen.parameters import CONTROL_MODES, N_PARAMETERS, SIGNAL_NAMES, Gains, Robot, TimeGrid

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Batch vs scalar over a whole 40 s (4000-step) run: -ffast-math may reassociate
#: sums and libmvec's sin/cos/exp/tanh/atan2 are within 4 ulp, so each step differs
#: by a few ulp; the loop contracts, so the differences stay ~1e-12 (measured
#: max 1.0e-12 on |signals| <= 40) instead of growing. 100x margin.
BATCH_ATOL = 1e-10
#: The configurations of the paper and its ablations, as scenario files.
CONFIGURATIONS = (
    "circle_proposed",  # BFLBC + NDOB on the circle (the paper's proposed controller)
    "circle_conventional",  # conventional backstepping eq (5)
    "straight_proposed",  # straight line
    "circle_bflbc_r0",  # ordinary unicycle r = 0, no NDOB
    "circle_proposed_no_disturbance",  # slip model off
)


@pytest.fixture(scope="module")
def batch_root(tmp_path_factory):
    return tmp_path_factory.mktemp("batch-build")


@pytest.fixture(scope="module")
def batch(batch_root):
    """The batch library compiled once (~7 s) into a fresh root."""
    return load_batch(root=batch_root)


def _scenario(name: str, control: str) -> wmrgen.Scenario:
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml")
    return dataclasses.replace(scenario, time=dataclasses.replace(scenario.time, control=control))


def _inputs(library, scenarios):
    """(X0 (n_runs, 5), p (n_runs, N_PARAMETERS)) of scenarios of one control mode."""
    mode = scenarios[0].time.control
    initial = library.function(f"initial_state_{mode}")
    P = np.array([s.parameter_vector() for s in scenarios])
    X0 = np.array([initial(np.array(s.robot.initial_pose), p)[0].ravel()
                   for s, p in zip(scenarios, P)])
    return X0, P


def _max_difference(batch_signals, scalar_signals):
    """Largest |batch - scalar| and the signal it occurs in."""
    difference = np.abs(batch_signals - scalar_signals)
    column = int(np.argmax(difference.max(axis=0)))
    return float(difference.max()), SIGNAL_NAMES[column]


@pytest.mark.parametrize("control", CONTROL_MODES)
@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_whole_run_matches_the_scalar_simulator(batch, library, name, control):
    scenario = _scenario(name, control)
    assert scenario.time.n_steps == 4000
    scalar = wmrgen.simulate(scenario, library).signals
    X0, P = _inputs(library, [scenario])
    y = batch.run(control, X0, P, scenario.time.n_steps + 1)
    assert y.shape == (4001, N_SIGNALS, 1)
    largest, signal = _max_difference(y[:, :, 0], scalar)
    print(f"{name} {control}: max |batch - scalar| = {largest:.2e} ({signal})")
    np.testing.assert_allclose(y[:, :, 0], scalar, rtol=0, atol=BATCH_ATOL,
                               err_msg=f"{name} {control}: every signal column")
    np.testing.assert_array_equal(y[:, 0, 0], scalar[:, 0])  # t = k dt in both: exact


def _varied_scenarios(rng, n_runs, control):
    """n_runs paper scenarios, each with its own kD, L, disturbance scale and initial pose."""
    base = _scenario("circle_proposed", control)
    scenarios = []
    poses = rng.uniform([-1.0, -1.0, -np.pi], [1.0, 2.0, np.pi], (n_runs, 3))
    for kD, L, scale, pose in zip(rng.uniform(1.0, 5.0, n_runs), rng.uniform(10.0, 40.0, n_runs),
                                  rng.uniform(0.0, 1.5, n_runs), poses):
        scenarios.append(dataclasses.replace(
            base, gains=dataclasses.replace(base.gains, kD=float(kD)),
            observer=dataclasses.replace(base.observer, L=float(L)),
            disturbance=dataclasses.replace(base.disturbance, scale=float(scale)),
            robot=dataclasses.replace(base.robot, initial_pose=tuple(map(float, pose)))))
    return scenarios


@pytest.mark.parametrize("control", CONTROL_MODES)
@pytest.mark.parametrize("n_runs", [1, 7, 9])  # fewer than, and not a multiple of, LANES
def test_each_run_of_a_mixed_batch_matches_its_own_scalar_run(batch, library, rng, n_runs, control):
    assert n_runs % LANES != 0 or n_runs < LANES
    scenarios = _varied_scenarios(rng, n_runs, control)
    X0, P = _inputs(library, scenarios)
    y = batch.run(control, X0, P, 4001)
    assert y.shape == (4001, N_SIGNALS, n_runs)
    for run, scenario in enumerate(scenarios):
        scalar = wmrgen.simulate(scenario, library).signals
        print(f"n_runs={n_runs} {control} run {run}: max |batch - scalar| = "
              f"{_max_difference(y[:, :, run], scalar)[0]:.2e}")
        np.testing.assert_allclose(y[:, :, run], scalar, rtol=0, atol=BATCH_ATOL,
                                   err_msg=f"run {run} of {n_runs} ({control})")


def _chunked(batch, control, X0, P, n_points, threads):
    """All signals (n_points, 19, n_runs) through map_chunks, one SIMD block per chunk."""
    parts = list(map_chunks(batch, control, X0, P, n_points, lambda y: y, threads, LANES))
    bounds = [ab for ab, _ in parts]
    assert bounds == [(a, min(a + LANES, len(X0))) for a in range(0, len(X0), LANES)]  # in order
    return np.concatenate([y for _, y in parts], axis=2)


@pytest.mark.parametrize("control", CONTROL_MODES)
def test_threads_do_not_change_a_bit(batch, library, rng, control):
    scenarios = _varied_scenarios(rng, 3 * LANES - 3, control)  # three chunks, the last padded
    X0, P = _inputs(library, scenarios)
    one = _chunked(batch, control, X0, P, 1001, threads=1)
    two = _chunked(batch, control, X0, P, 1001, threads=2)
    assert one.shape == two.shape == (1001, N_SIGNALS, len(scenarios))
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(one, batch.run(control, X0, P, 1001))  # chunking is invisible


def test_chunks_must_be_whole_simd_blocks(batch, library, rng):
    X0, P = _inputs(library, _varied_scenarios(rng, 2, "zoh"))
    with pytest.raises(ValueError, match=f"multiple of {LANES}"):
        list(map_chunks(batch, "zoh", X0, P, 11, lambda y: y, 1, LANES + 1))


def test_inputs_are_not_modified(batch, library, rng):
    X0, P = _inputs(library, _varied_scenarios(rng, 5, "zoh"))
    X0_before, P_before = X0.copy(), P.copy()
    batch.run("zoh", X0, P, 11)
    np.testing.assert_array_equal(X0, X0_before)
    np.testing.assert_array_equal(P, P_before)
    assert X0.shape == (5, N_STATES) and P.shape == (5, N_PARAMETERS)


def test_loading_does_not_switch_the_process_to_flush_to_zero(batch, batch_root):
    # -ffast-math on a link line adds crtfastmath.o, which sets FTZ/DAZ in the whole
    # process when the library loads: numpy's subnormals would then become 0.
    script = textwrap.dedent("""
        import sys
        from pathlib import Path
        import numpy as np
        from wmrgen.batch import load_batch
        assert np.float64(1e-310) * 1.0 != 0, "subnormals already flushed before loading"
        simulator = load_batch(root=Path(sys.argv[1]))
        assert simulator.build.reused
        print(repr(float(np.float64(1e-310) * 1.0)))
    """)
    completed = subprocess.run([sys.executable, "-c", script, str(batch_root)],
                               capture_output=True, text=True, check=False)
    assert completed.returncode == 0, completed.stderr
    assert float(completed.stdout) != 0.0, "the batch library switched on flush-to-zero"


def test_second_build_with_nothing_changed_is_reused(batch, batch_root):
    again = load_batch.__wrapped__(root=batch_root)  # past the lru_cache: a real second build
    assert not batch.build.reused and again.build.reused
    assert again.build.key == batch.build.key and again.build.library == batch.build.library
    assert [p.name for p in batch_root.iterdir()] == [batch.build.key]  # no staging left


def test_load_batch_is_cached_per_root(batch, batch_root):
    assert load_batch(root=batch_root) is batch


@pytest.mark.parametrize("operation, opcode, name", [(ca.floor, ca.OP_FLOOR, "OP_FLOOR"),
                                                     (ca.erf, ca.OP_ERF, "OP_ERF")])
def test_unsupported_opcode_is_named(operation, opcode, name):
    X, k, p = ca.SX.sym("X", N_STATES), ca.SX.sym("k"), ca.SX.sym("p", N_PARAMETERS)
    y = ca.vertcat(X, ca.SX.zeros(N_SIGNALS - N_STATES))
    step_like = ca.Function("step_bad", [X, k, p], [operation(X) + p[0], y])
    with pytest.raises(NotImplementedError, match=rf"step_bad: opcode {opcode} \({name}\) has no C template"):
        emit_simulator(step_like, "simulate_batch_bad")


def test_diverging_run_gives_non_finite_signals_not_an_error(batch, library):
    # k1 dt = 1000: as in test_simulation, the scalar simulator raises SimulationDiverged.
    scenario = dataclasses.replace(_scenario("circle_conventional", "zoh"), gains=Gains(k1=1e4),
                                   time=TimeGrid(t_end=40.0, dt=0.1, control="zoh"),
                                   robot=Robot(r=1.0))
    with pytest.raises(wmrgen.SimulationDiverged):
        wmrgen.simulate(scenario, library)
    X0, P = _inputs(library, [scenario])
    y = batch.run("zoh", X0, P, scenario.time.n_steps + 1)
    assert not np.all(np.isfinite(y))
