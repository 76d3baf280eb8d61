"""The SIMD batch simulator (wmrgen.codegen._batch) against the scalar compiled simulator.

Both are generated from the same ``step`` graph of a structure, so every signal
of a batch run (wmrgen.testing's simulate_batch, the same emitter) must match
``wmrgen.simulate`` of the same scenario to rounding; the product's kernel keeps
the metrics only, with the divergence rule of wmrgen._metrics emitted into it.
"""

from __future__ import annotations

import hashlib
import inspect
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen import _metrics
from sweep_helpers import map_chunks
from wmrgen.codegen import _batch, _walk, load_library
from wmrgen.codegen._templates import render, text_of
from wmrgen.codegen._batch import BATCH_GENERATOR, LANES, load_batch
from wmrgen.codegen import _build
from wmrgen.codegen._build import cache_key
from wmrgen.model import CONTROL_MODES, Structure
from wmrgen.testing import emit_simulator, load_signal_batch
from tiers import exhaustive, slow

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Batch vs scalar over a whole 40 s (4000-step) run: -ffast-math may reassociate
#: sums and libmvec's sin/cos/exp/tanh/atan2 are within 4 ulp, so each step differs
#: by a few ulp; the loop contracts, so the differences stay ~1e-12 (measured
#: max 1.0e-12 on |signals| <= 40) instead of growing. 100x margin.
BATCH_ATOL = 1e-10
#: The configurations of the paper and its ablations, as scenario files; each
#: (file, control mode) is its own structure and its own batch build.
CONFIGURATIONS = (
    "circle_proposed",  # BFLBC + NDOB on the circle (the paper's proposed controller)
    "circle_conventional",  # conventional backstepping eq (5): 18 signals, no e_D_norm
    "straight_proposed",  # straight line
    "circle_bflbc_r0",  # ordinary unicycle r = 0, no NDOB
    "circle_proposed_no_disturbance",  # slip model off: no slip terms in the graph
)
#: The structure whose batch library the cache tests build into a fresh root
#: (the conventional law: the smallest graph, the quickest build).
FRESH = Structure(law="bc", compensate=False)


@pytest.fixture(scope="module")
def batch_root(tmp_path_factory):
    return tmp_path_factory.mktemp("batch-build")


@pytest.fixture(scope="module")
def fresh_batch(batch_root):
    """FRESH's batch library compiled once into a fresh root."""
    return load_batch(FRESH, root=batch_root)


@pytest.fixture(scope="module")
def fresh_signals(tmp_path_factory):
    """FRESH's every-signal batch library (wmrgen.testing) compiled into a root of its own."""
    return load_signal_batch(FRESH, root=tmp_path_factory.mktemp("signals-build"))


def _scenario(name: str, control: str) -> wmrgen.Scenario:
    return wmrgen.load_scenario(SCENARIOS / f"{name}.toml").with_values({"time.control": control})


def _inputs(scenarios):
    """(X0 (n_runs, n_states), p (n_runs, n_p)) of scenarios of one structure."""
    (structure,) = {s.structure for s in scenarios}
    initial = load_library(structure).function("initial_state")
    P = np.array([s.parameter_vector() for s in scenarios])
    X0 = np.array([initial(np.array(s.initial_pose), p)[0].ravel()
                   for s, p in zip(scenarios, P)])
    return X0, P


def _max_difference(batch_signals, scalar_signals, names):
    """Largest |batch - scalar| and the signal it occurs in."""
    difference = np.abs(batch_signals - scalar_signals)
    column = int(np.argmax(difference.max(axis=0)))
    return float(difference.max()), names[column]


@pytest.mark.parametrize("control", CONTROL_MODES)
@pytest.mark.parametrize("name", exhaustive(CONFIGURATIONS, fast={"circle_proposed"}))
def test_whole_run_matches_the_scalar_simulator(name, control):
    scenario = _scenario(name, control)
    assert scenario.n_steps == 4000 and scenario.structure.control == control
    scalar = wmrgen.simulate(scenario)
    batch = load_signal_batch(scenario.structure)
    n_signals = len(scenario.assembly.signals)
    assert batch.n_signals == n_signals == scalar.signals.shape[1]
    X0, P = _inputs([scenario])
    y = batch.run(X0, P, scenario.n_steps + 1)
    assert y.shape == (4001, n_signals, 1)
    largest, signal = _max_difference(y[:, :, 0], scalar.signals, scalar.names)
    print(f"{name} {control}: max |batch - scalar| = {largest:.2e} ({signal})")
    np.testing.assert_allclose(y[:, :, 0], scalar.signals, rtol=0, atol=BATCH_ATOL,
                               err_msg=f"{name} {control}: every signal column")
    np.testing.assert_array_equal(y[:, 0, 0], scalar.t)  # t = k dt in both: exact


def test_the_conventional_law_has_its_own_18_signals():
    # changed on purpose: a BC structure records no e_D_norm (its law does not normalise)
    scenario = _scenario("circle_conventional", "zoh")
    assert len(scenario.assembly.signals) == 18 and "e_D_norm" not in scenario.assembly.signal_names
    assert load_signal_batch(scenario.structure).n_signals == 18
    assert load_signal_batch(_scenario("circle_proposed", "zoh").structure).n_signals == 19


def _varied_scenarios(rng, n_runs, control, name="circle_proposed"):
    """n_runs scenarios of one structure, each with its own gain, observer gain,
    disturbance scale and initial pose."""
    base = _scenario(name, control)
    gain = "gains.kD" if base.structure.law == "bflbc" else "gains.k1"
    poses = rng.uniform([-1.0, -1.0, -np.pi], [1.0, 2.0, np.pi], (n_runs, 3))
    return [base.with_values({gain: float(k), "observer.L": float(L),
                              "disturbance.scale": float(scale),
                              "robot.initial_pose": tuple(map(float, pose))})
            for k, L, scale, pose in zip(rng.uniform(1.0, 5.0, n_runs),
                                         rng.uniform(10.0, 40.0, n_runs),
                                         rng.uniform(0.0, 1.5, n_runs), poses)]


@pytest.mark.parametrize("control", CONTROL_MODES)
@pytest.mark.parametrize("name, n_runs", [
    ("circle_proposed", 1), ("circle_proposed", 7), ("circle_proposed", 9),
    ("circle_conventional", 9)])  # fewer than, and not a multiple of, LANES
def test_each_run_of_a_mixed_batch_matches_its_own_scalar_run(rng, name, n_runs, control):
    assert n_runs % LANES != 0 or n_runs < LANES
    scenarios = _varied_scenarios(rng, n_runs, control, name)
    batch = load_signal_batch(scenarios[0].structure)
    X0, P = _inputs(scenarios)
    y = batch.run(X0, P, 4001)
    assert y.shape == (4001, batch.n_signals, n_runs)
    for run, scenario in enumerate(scenarios):
        scalar = wmrgen.simulate(scenario)
        print(f"{name} n_runs={n_runs} {control} run {run}: max |batch - scalar| = "
              f"{_max_difference(y[:, :, run], scalar.signals, scalar.names)[0]:.2e}")
        np.testing.assert_allclose(y[:, :, run], scalar.signals, rtol=0, atol=BATCH_ATOL,
                                   err_msg=f"run {run} of {n_runs} ({name} {control})")


def _chunked(batch, X0, P, n_points, threads):
    """All signals (n_points, n_signals, n_runs) through map_chunks, one SIMD block per chunk."""
    chunks = [((a, min(a + LANES, len(X0))), X0[a:a + LANES], P[a:a + LANES])
              for a in range(0, len(X0), LANES)]
    parts = list(map_chunks(batch, chunks, n_points, lambda y: y, threads))
    assert [ab for ab, _ in parts] == [ab for ab, _, _ in chunks]  # in order
    return np.concatenate([y for _, y in parts], axis=2)


@pytest.mark.parametrize("control", CONTROL_MODES)
def test_threads_do_not_change_a_bit(rng, control):
    scenarios = _varied_scenarios(rng, 3 * LANES - 3, control)  # three chunks, the last padded
    batch = load_signal_batch(scenarios[0].structure)
    X0, P = _inputs(scenarios)
    one = _chunked(batch, X0, P, 1001, threads=1)
    two = _chunked(batch, X0, P, 1001, threads=2)
    assert one.shape == two.shape == (1001, batch.n_signals, len(scenarios))
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(one, batch.run(X0, P, 1001))  # chunking is invisible


def test_a_chunk_need_not_fill_its_simd_blocks(fresh_signals, rng):
    """The simulator pads a chunk to whole SIMD blocks itself: any chunk size gives the
    same signals."""
    X0, P = _inputs(_varied_scenarios(rng, 11, "continuous", "circle_conventional"))
    chunks = [((0, 5), X0[:5], P[:5]), ((5, 11), X0[5:], P[5:])]
    parts = [y for _, y in map_chunks(fresh_signals, chunks, 11, lambda y: y, 2)]
    np.testing.assert_array_equal(np.concatenate(parts, axis=2), fresh_signals.run(X0, P, 11))


def test_inputs_are_not_modified(fresh_signals, fresh_batch, rng):
    scenarios = _varied_scenarios(rng, 5, "continuous", "circle_conventional")
    X0, P = _inputs(scenarios)
    poses = np.array([s.initial_pose for s in scenarios])
    X0_before, P_before, poses_before = X0.copy(), P.copy(), poses.copy()
    fresh_signals.run(X0, P, 11)
    fresh_batch.reductions(poses, P, 11, (0, 0, 0))
    np.testing.assert_array_equal(poses, poses_before)
    np.testing.assert_array_equal(X0, X0_before)
    np.testing.assert_array_equal(P, P_before)
    assert X0.shape == (5, FRESH.assemble().n_states)
    assert P.shape == (5, len(FRESH.assemble().entries))


def test_loading_does_not_switch_the_process_to_flush_to_zero(fresh_batch, batch_root):
    # -ffast-math on a link line adds crtfastmath.o, which sets FTZ/DAZ in the whole
    # process when the library loads: numpy's subnormals would then become 0.
    script = textwrap.dedent("""
        import sys
        from pathlib import Path
        import numpy as np
        from wmrgen.codegen._batch import load_batch
        from wmrgen.model import Structure
        assert np.float64(1e-310) * 1.0 != 0, "subnormals already flushed before loading"
        simulator = load_batch(Structure(law="bc", compensate=False), root=Path(sys.argv[1]))
        assert simulator.build.reused
        print(repr(float(np.float64(1e-310) * 1.0)))
    """)
    completed = subprocess.run([sys.executable, "-c", script, str(batch_root)],
                               capture_output=True, text=True, check=False)
    assert completed.returncode == 0, completed.stderr
    assert float(completed.stdout) != 0.0, "the batch library switched on flush-to-zero"


def test_second_build_with_nothing_changed_is_reused(fresh_batch, batch_root):
    again = _batch._load.__wrapped__(FRESH, batch_root, None)  # past the lru_cache: a real build
    assert not fresh_batch.build.reused and again.build.reused
    assert again.build.key == fresh_batch.build.key
    assert again.build.library == fresh_batch.build.library
    # no staging left (and the key remembered for a warm start)
    assert sorted(p.name for p in batch_root.iterdir()) == sorted(
        [fresh_batch.build.key, _build.KNOWN_KEYS])


def test_load_batch_is_cached_per_structure_and_root(fresh_batch, batch_root):
    assert load_batch(FRESH, root=batch_root) is fresh_batch
    # numbers never enter a structure: the same build serves every scenario of it
    scenario = _scenario("circle_conventional", "continuous").with_values({"gains.k1": 7.0})
    assert load_batch(scenario.structure, root=batch_root) is fresh_batch


def test_each_structure_has_its_own_batch_build():
    keys = {load_batch(_scenario(name, control).structure).build.key
            for name in CONFIGURATIONS for control in CONTROL_MODES}
    assert len(keys) == len(CONFIGURATIONS) * len(CONTROL_MODES)


# --- what the cache key of the emitted C covers -------------------------------------

def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def test_generator_identity_is_a_digest_of_the_emitter_and_the_walker():
    expected = _digest(Path(_batch.__file__).read_text() + Path(_walk.__file__).read_text()
                       + inspect.getsource(_batch.hoisted)
                       + inspect.getsource(_batch.with_fast_tanh) + render("tanh.c.in")
                       + text_of("batch_metrics.c.in"))
    assert expected in BATCH_GENERATOR.identity
    assert f"lanes={LANES}" in BATCH_GENERATOR.identity


@pytest.mark.parametrize("module", [_batch, _walk], ids=["_batch", "_walk"])
def test_editing_the_emitter_changes_the_cache_key(monkeypatch, module):
    original = inspect.getsource
    before = _batch._emitter_digest()
    monkeypatch.setattr(inspect, "getsource",
                        lambda obj: original(obj) + ("\n# edited\n" if obj is module else ""))
    after = _batch._emitter_digest()
    assert after != before
    functions = _batch.batch_functions(FRESH)
    key = lambda digest: cache_key(functions, "cc", list(_batch.BATCH_FLAGS),
                                   f"wmrgen-batch {digest} lanes={LANES}")
    assert key(after) != key(before)


# --- the emitter and diverging runs ---------------------------------------------------

@pytest.mark.parametrize("operation, name", [(ca.erf, "OP_ERF"), (ca.log1p, "OP_LOG1P")])
def test_unsupported_opcode_is_named(operation, name):
    a = FRESH.assemble()
    n_signals, n_states = len(a.signals), a.n_states
    X, k, p = ca.SX.sym("X", n_states), ca.SX.sym("k"), ca.SX.sym("p", len(a.entries))
    y = ca.vertcat(X, ca.SX.zeros(n_signals - n_states))
    step_like = ca.Function("step_bad", [X, k, p], [operation(X) + p[0], y])
    # changed on purpose: the message names the opcode by its CasADi name only
    with pytest.raises(NotImplementedError, match=rf"step_bad: opcode {name} has no C template"):
        emit_simulator(step_like, "simulate_batch_bad")


def test_diverging_run_gives_non_finite_signals_not_an_error():
    # k1 dt = 1000: as in test_simulation, the scalar simulator raises SimulationDiverged.
    scenario = _scenario("circle_conventional", "zoh").with_values(
        {"gains.k1": 1e4, "time.dt": 0.1, "robot.r": 1.0})
    with pytest.raises(wmrgen.SimulationDiverged):
        wmrgen.simulate(scenario)
    X0, P = _inputs([scenario])
    y = load_signal_batch(scenario.structure).run(X0, P, scenario.n_steps + 1)
    assert not np.all(np.isfinite(y))


# --- what the kernel is emitted from besides the graphs: its data ----------------------

def test_the_kernel_reads_each_signal_where_the_data_places_it():
    functions = _batch.batch_functions(FRESH)
    data = _batch.batch_data(FRESH)
    names = list(FRESH.assemble().signal_names)
    assert data["signals"] == names  # the names as data, in the step's output order
    source = _batch.batch_source(functions, data)
    for name in _batch.REDUCED_SIGNALS:
        assert f"#define S_{name} {names.index(name)}\n" in source
    with pytest.raises(ValueError, match=rf"records {len(names)} signals, the data names "
                                         rf"{len(names) - 1}"):
        _batch.batch_source(functions, {**data, "signals": names[:-1]})
    swapped = {**data, "signals": [names[1], names[0], *names[2:]]}
    key = lambda d: cache_key(functions, "cc", list(_batch.BATCH_FLAGS),
                              BATCH_GENERATOR.identity, d)
    assert key(swapped) != key(data)


@slow  # a batch build of its own; the key test above runs fast
def test_a_changed_divergence_rule_builds_a_new_kernel_that_carries_it(fresh_batch, batch_root,
                                                                       tmp_path, monkeypatch):
    """The kernel judges runs by wmrgen._metrics' rule: a changed constant is a new key,
    even where the root remembers the key of the structure's unchanged code."""
    root = tmp_path / "root"
    shutil.copytree(batch_root, root)  # FRESH built, its key remembered
    assert _batch.build_batch(FRESH, root).key == fresh_batch.build.key
    source = lambda build: (build.directory / f"{_batch.SOURCE_NAME}.c").read_text()
    assert "#define DIVERGENCE_FACTOR 10.0\n" in source(fresh_batch.build)
    monkeypatch.setattr(_metrics, "DIVERGENCE_FACTOR", 20.0)
    assert _batch.batch_data(FRESH)["divergence_factor"] == 20.0
    build = _batch.build_batch(FRESH, root)
    assert build.key != fresh_batch.build.key and not build.reused
    assert "#define DIVERGENCE_FACTOR 20.0\n" in source(build)
    monkeypatch.setattr(_metrics, "SCALE_FLOOR", 2.0)
    assert "#define SCALE_FLOOR 2.0\n" in _batch.batch_source(_batch.batch_functions(FRESH),
                                                               _batch.batch_data(FRESH))
