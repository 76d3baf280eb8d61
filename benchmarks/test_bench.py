"""Benchmarks (``make bench``): the generated simulator against the best a capable
user would write instead, sweeps, the levers of the generated code, scaling and
build cost. Ratios only, all from this one run; times are minima over rounds.

Workload: the circle scenario with the proposed controller, ``continuous`` mode,
RK4 at dt = 0.01 s, 4000 steps; the batch varies the initial pose. Every
baseline's result is checked against the generated one first, so none is fast
by being wrong. JAX, diffrax and numba are optional (``pip install -e
'.[bench]'`` installs them); a missing one is skipped, never faked.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import careful
import levers
import peers
import wmrgen
from layout import hand_vector
from numpy_batch import simulate_batch
from sweep_helpers import chunk_metrics, map_chunks
from wmrgen._locations import BENCH_JSON
from wmrgen._metrics import Tracker
from wmrgen.testing import load_signal_batch

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "circle_proposed.toml"
#: Fixed-step baselines integrate the same RK4 steps: only rounding differs.
FIXED_STEP_ATOL = 1e-9
#: Adaptive baselines (rtol 1e-8, atol 1e-10) against RK4 at dt = 0.01, whose own
#: global error is ~2e-8 here (measured by halving dt): 1e-6 covers both.
ADAPTIVE_ATOL = 1e-6
#: LSODA at the same rtol is further off: 1e-7 to 1.03e-6 over five initial poses,
#: where DOP853 and Radau agree with RK4 to 2e-8 (its own error, not the RHS's).
LSODA_ATOL = 2e-6
#: The batch workload: varied initial poses, as a robustness study would.
BATCH_RUNS = 2000
BATCH_SEED = 2026
POSE_RANGES = {"robot.initial_pose[0]": (-2.0, 2.0), "robot.initial_pose[1]": (-1.0, 2.0),
               "robot.initial_pose[2]": (-0.5, 0.5)}
#: Two SIMD batches under -ffast-math (the sweep's and the careful C's), each within
#: 1e-12 of the scalar run (tests/test_sweep.py): 1e-9 relative is far above both.
BATCH_RTOL = 1e-9
#: The sweep whose peak memory is recorded, and the batch sizes of the scaling figure.
MEMORY_RUNS = 100_000
SCALING_RUNS = (8, 64, 512, 4096)
CHUNK_SIZES = (8, 64, 512)
#: The sweep run on a LocalCluster of 2 worker processes and on 2 threads.
DASK_RUNS = 200_000
TARGETS = {"careful_c": ("`wmrgen.simulate` / careful C", 1.2, "<="),
           "numba_single": ("numba RK4 / `wmrgen.simulate`", 1.3, ">="),
           "single_peers": ("fastest single-run peer (numba, JAX, diffrax, LSODA, the VM, "
                            "Python) / `wmrgen.simulate`", 1.0, ">="),
           "careful_batch": ("sweep per run, 1 thread, no path key varied / careful batch",
                             1.3, "<="),
           "careful_batch_path": ("sweep per run, 1 thread, a path key varied / careful batch",
                                  1.8, "<="),
           "batch_peers": ("fastest batch peer per run (numba, JAX vmap, diffrax vmap, numpy) "
                           "/ sweep per run, 1 thread", 5.0, ">="),
           "efficiency": ("2-thread parallel efficiency of the sweep", 0.9, ">="),
           "memory": (f"peak RSS of a {MEMORY_RUNS}-run sweep [MB]", 500.0, "<="),
           "dask_throughput": (f"Dask LocalCluster(2) throughput / 2 threads ({DASK_RUNS} runs)",
                               0.9, ">="),
           "dask_memory": ("peak RSS of the Dask sweep's client [MB]", 500.0, "<="),
           "first_build": ("first build of one new structure (waypoints_loop, empty build root, "
                           "graphs and compile included) [s]", 3.0, "<="),
           "cold": ("cold `wmrgen codegen` of every bundled structure [s]", 20.0, "<="),
           "warm": ("warm `wmrgen codegen` [s]", 0.5, "<="),
           "mujoco_loop": ("plain Python loop with the exported C / wmrgen's MuJoCo run", 2.0,
                           ">="),
           "mujoco_realtime": ("simulated / wall time of wmrgen's MuJoCo run", 50.0, ">="),
           "actuated": ("actuated plant / kinematic plant, one run", 1.3, "<="),
           "tuning": ("Nelder-Mead's rollout-equivalents to the gradient tuning's cost / the "
                      "gradient tuning's (paper's law, 4 gains, |w|, |v| <= 5; Nelder-Mead "
                      "stopped at 10x)", 10.0, ">=")}
#: The single-run and batch peers of the "fastest peer" targets (keys of the report).
SINGLE_PEERS = ("numba_rk4", "jax_rk4", "diffrax_single", "scipy_lsoda", "casadi_vm",
                "python_rk4")
BATCH_PEERS = ("numba_batch_per_sim_s_1t", "jax_vmap_per_sim_s", "diffrax_vmap_per_sim_s",
               "numpy_batch_per_sim_s")
#: Rounds of the single runs called side by side for the ratio targets.
SIDE_BY_SIDE_ROUNDS = 100
#: The path key the second sweep varies (with the initial poses): each run its own circle.
PATH_RANGE = {"path.radius": (0.8, 1.2)}
#: The new structure whose first build is timed: a path no bundled paper run uses.
NEW_STRUCTURE = ROOT / "scenarios" / "waypoints_loop.toml"


@pytest.fixture(scope="module")
def scenario():
    return wmrgen.load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def generated(scenario):
    return wmrgen.simulate(scenario).signals


@pytest.fixture(scope="module")
def careful_c(tmp_path_factory):
    return careful.build(tmp_path_factory.mktemp("careful"))


def _record(results, name, benchmark):
    results["per_sim_s"][name] = benchmark.stats.stats.min


# --- one simulation ----------------------------------------------------------------------

def test_generated(benchmark, results, scenario):
    library = wmrgen.load_library(scenario)
    result = benchmark.pedantic(wmrgen.simulate, (scenario, library), rounds=100, warmup_rounds=5)
    assert result.backend == "compiled"
    _record(results, "generated", benchmark)


def test_careful_c(benchmark, results, scenario, careful_c, generated):
    p, X0 = hand_vector(scenario), peers.initial_state(scenario)
    y = benchmark.pedantic(careful_c.simulate, (X0, p, len(generated)), rounds=100,
                           warmup_rounds=5)
    np.testing.assert_allclose(y, generated, rtol=0, atol=FIXED_STEP_ATOL)
    _record(results, "careful_c", benchmark)


def test_hand_c(benchmark, results, scenario, hand_c, generated):
    """The earlier, naive hand C (both laws, recomputed trigonometry): kept for the record."""
    p, X0 = hand_vector(scenario), peers.initial_state(scenario)
    y = np.empty_like(generated)
    run = lambda: hand_c.hand_simulate(X0.ctypes.data, p.ctypes.data, len(y), y.ctypes.data)
    benchmark.pedantic(run, rounds=40, warmup_rounds=3)
    np.testing.assert_allclose(y[-1, 1:4], generated[-1, 1:4], rtol=0, atol=FIXED_STEP_ATOL)
    _record(results, "hand_c", benchmark)


def test_casadi_vm(benchmark, results, scenario, generated):
    library = wmrgen.load_library(scenario, "casadi-vm")
    result = benchmark.pedantic(wmrgen.simulate, (scenario, library), rounds=10, warmup_rounds=1)
    np.testing.assert_allclose(result.signals[-1, 1:4], generated[-1, 1:4], rtol=0,
                               atol=FIXED_STEP_ATOL)
    _record(results, "casadi_vm", benchmark)


@pytest.mark.parametrize("name, atol, rounds, package", [
    ("python_rk4", FIXED_STEP_ATOL, 5, None), ("scipy_lsoda", LSODA_ATOL, 5, "scipy"),
    ("scipy_rk45", ADAPTIVE_ATOL, 5, "scipy"), ("python_control", ADAPTIVE_ATOL, 3, "control"),
    ("numba_rk4", FIXED_STEP_ATOL, 20, "numba"), ("jax_rk4", FIXED_STEP_ATOL, 20, "jax"),
    ("diffrax_single", FIXED_STEP_ATOL, 10, "diffrax")])
def test_peer(benchmark, results, scenario, generated, name, atol, rounds, package):
    if package and not peers.available(package):
        pytest.skip(f"{package} is not installed (pip install -e '.[bench]')")
    function = getattr(peers, name)
    function(scenario)  # compiled (numba, jax) before the clock starts
    final = benchmark.pedantic(function, (scenario,), rounds=rounds)
    np.testing.assert_allclose(final[:3], generated[-1, 1:4], rtol=0, atol=atol)
    _record(results, name, benchmark)


def interleaved_minima(functions: dict, rounds: int) -> dict[str, float]:
    """Least wall time [s] of each function over ``rounds`` rounds that call them in turn:
    the machine is shared and its speed drifts over minutes, so the ratios of the
    targets come from calls made side by side, never from tests run minutes apart."""
    best = dict.fromkeys(functions, float("inf"))
    for _ in range(rounds):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def test_single_run_side_by_side(results, scenario, careful_c, generated):
    """`wmrgen.simulate`, the careful C and numba's RK4 (when installed) in turn, each
    checked first: the ratios of the single-run targets."""
    library = wmrgen.load_library(scenario)
    p, X0 = hand_vector(scenario), peers.initial_state(scenario)
    np.testing.assert_allclose(careful_c.simulate(X0, p, len(generated)), generated, rtol=0,
                               atol=FIXED_STEP_ATOL)
    functions = {"generated": lambda: wmrgen.simulate(scenario, library),
                 "careful_c": lambda: careful_c.simulate(X0, p, len(generated))}
    if peers.available("numba"):
        np.testing.assert_allclose(peers.numba_rk4(scenario)[:3], generated[-1, 1:4], rtol=0,
                                   atol=FIXED_STEP_ATOL)
        functions["numba_rk4"] = lambda: peers.numba_rk4(scenario)
    results["side_by_side"].update(interleaved_minima(functions, SIDE_BY_SIDE_ROUNDS))


# --- many simulations ------------------------------------------------------------------

def _sweep(scenario, n=BATCH_RUNS, threads=1, **options):
    return wmrgen.sweep(scenario, POSE_RANGES, n, seed=BATCH_SEED, threads=threads, **options)


@pytest.fixture(scope="module")
def batch_reference(scenario):
    """The batch's poses (drawn by the sweep) and the sweep's metrics of them."""
    return _sweep(scenario)


def _first_run_final(scenario, pose) -> np.ndarray:
    return wmrgen.simulate(scenario.with_values({"robot.initial_pose": tuple(pose)})).signals[-1]


@pytest.mark.parametrize("threads", [1, 2])
def test_sweep(benchmark, results, scenario, batch_reference, threads):
    result = benchmark.pedantic(_sweep, (scenario, BATCH_RUNS, threads), rounds=5, warmup_rounds=1)
    for key in ("rms_pos_err_last10s", "peak_abs_w"):  # threads change nothing
        np.testing.assert_array_equal(result.metrics[key], batch_reference.metrics[key])
    scalar = wmrgen.simulate(scenario.with_values(
        {"robot.initial_pose": tuple(result.values[0])})).metrics
    assert result.metrics["peak_abs_w"][0] == pytest.approx(scalar["peak_abs_w"], rel=BATCH_RTOL)
    results["batch"][f"per_sim_s_{threads}t"] = benchmark.stats.stats.min / BATCH_RUNS


def test_sweep_with_a_path_key_varied(benchmark, results, scenario):
    """The sweep of the batch's poses with the circle's radius drawn too: no two runs
    share the reference, so the kernel computes it in every lane."""
    ranges = {**POSE_RANGES, **PATH_RANGE}
    run = lambda: wmrgen.sweep(scenario, ranges, BATCH_RUNS, seed=BATCH_SEED, threads=1)
    result = benchmark.pedantic(run, rounds=5, warmup_rounds=1)
    radius = dict(zip(result.keys, result.values[0]))["path.radius"]
    scalar = wmrgen.simulate(scenario.with_values({
        "robot.initial_pose": tuple(result.values[0][:3]), "path.radius": radius})).metrics
    assert result.metrics["peak_abs_w"][0] == pytest.approx(scalar["peak_abs_w"], rel=BATCH_RTOL)
    results["batch"]["per_sim_s_1t_path"] = benchmark.stats.stats.min / BATCH_RUNS


def test_batch_side_by_side(results, scenario, careful_c, batch_reference):
    """The sweep (1 thread; the poses only, then the radius drawn too) and the careful
    batch in turn: the ratios of the batch targets."""
    poses = batch_reference.values
    X0s, p = peers.initial_states(scenario, poses), hand_vector(scenario)
    n_points = scenario.n_steps + 1
    k_first = Tracker(scenario["time.t_end"]).windows(scenario.dt, n_points)[0]
    np.testing.assert_allclose(careful_c.batch(X0s, p, n_points, k_first)[:, 0],
                               batch_reference.metrics["peak_abs_v"], rtol=BATCH_RTOL)
    ranges = {**POSE_RANGES, **PATH_RANGE}
    best = interleaved_minima({
        "sweep_1t": lambda: _sweep(scenario),
        "sweep_1t_path": lambda: wmrgen.sweep(scenario, ranges, BATCH_RUNS, seed=BATCH_SEED),
        "careful_batch": lambda: careful_c.batch(X0s, p, n_points, k_first)}, 5)
    results["side_by_side"].update({f"{k}_per_sim_s": v / BATCH_RUNS for k, v in best.items()})


def test_careful_batch(benchmark, results, scenario, careful_c, batch_reference):
    poses = batch_reference.values
    X0s, p = peers.initial_states(scenario, poses), hand_vector(scenario)
    n_points = scenario.n_steps + 1
    k_first = Tracker(scenario["time.t_end"]).windows(scenario.dt, n_points)[0]
    metrics = benchmark.pedantic(careful_c.batch, (X0s, p, n_points, k_first), rounds=5,
                                 warmup_rounds=1)
    for j, name in enumerate(careful.METRIC_NAMES):
        np.testing.assert_allclose(metrics[:, j], batch_reference.metrics[name], rtol=BATCH_RTOL,
                                   err_msg=name)
    results["batch"]["careful_batch_per_sim_s"] = benchmark.stats.stats.min / BATCH_RUNS


@pytest.mark.parametrize("name, package, threads", [
    ("numba_batch", "numba", 1), ("numba_batch", "numba", 2), ("jax_batch", "jax", None),
    ("diffrax_batch", "diffrax", None)])
def test_peer_batch(benchmark, results, scenario, batch_reference, name, package, threads):
    if not peers.available(package):
        pytest.skip(f"{package} is not installed (pip install -e '.[bench]')")
    X0s = peers.initial_states(scenario, batch_reference.values)
    function = getattr(peers, name)
    args = (scenario, X0s) + ((threads,) if threads else ())
    function(*args)  # compiled for this batch shape before the clock starts
    finals = benchmark.pedantic(function, args, rounds=3)
    np.testing.assert_allclose(finals[0, :3], _first_run_final(scenario, batch_reference.values[0])
                               [1:4], rtol=0, atol=FIXED_STEP_ATOL)
    key = {"numba_batch": f"numba_batch_per_sim_s_{threads}t", "jax_batch": "jax_vmap_per_sim_s",
           "diffrax_batch": "diffrax_vmap_per_sim_s"}[name]
    results["batch"][key] = benchmark.stats.stats.min / BATCH_RUNS


def test_numpy_batch(benchmark, results, scenario, batch_reference):
    poses = batch_reference.values
    out = benchmark.pedantic(simulate_batch, (hand_vector(scenario), poses, scenario.n_steps + 1),
                             rounds=2)
    np.testing.assert_allclose(out["X"][:3, 0], _first_run_final(scenario, poses[0])[1:4],
                               rtol=0, atol=FIXED_STEP_ATOL)
    results["batch"]["numpy_batch_per_sim_s"] = benchmark.stats.stats.min / BATCH_RUNS


# --- the levers, one by one ------------------------------------------------------------

def test_scalar_levers(results, scenario, generated, tmp_path):
    p = np.ascontiguousarray(scenario.parameter_vector())
    (X0,) = wmrgen.load_library(scenario).function("initial_state")(
        np.array(scenario.initial_pose), p)
    rows = {}
    for name, run in levers.scalar_variants(scenario.structure, tmp_path).items():
        y = run(X0, p, len(generated))
        np.testing.assert_allclose(y, generated, rtol=0, atol=FIXED_STEP_ATOL, err_msg=name)
        rows[name] = levers.best_of(lambda: run(X0, p, len(y)), 60)
    results["levers"]["scalar_s"] = rows
    results["levers"]["calls_per_step"] = {
        "glibc tanh": levers.calls_per_step(scenario.structure, tmp_path / "s1", False),
        "wmrgen_tanh": levers.calls_per_step(scenario.structure, tmp_path / "s2", True)}


def test_batch_levers(results, scenario, batch_reference, tmp_path):
    n, n_points = 256, scenario.n_steps + 1
    poses = batch_reference.values[:n]
    P = np.tile(scenario.parameter_vector(), (n, 1))
    tracker = Tracker(scenario["time.t_end"])
    windows = tracker.windows(scenario.dt, n_points)
    simulator = load_signal_batch(scenario.structure)  # every signal, for the numpy Tracker
    initial = wmrgen.load_library(scenario).function("initial_state")
    X0 = np.array([initial(pose, p)[0].ravel() for pose, p in zip(poses, P)])
    names = scenario.assembly.signal_names

    def signals_and_tracker():
        chunks = (((a, a + 64), X0[a:a + 64], P[a:a + 64]) for a in range(0, n, 64))
        return list(map_chunks(simulator, chunks, n_points,
                               lambda y: chunk_metrics(y, names, scenario["time.t_end"])))
    rows = {"signals in memory, judged by the Tracker in numpy": levers.best_of(
        signals_and_tracker, 3) / n}
    for name, kernel in levers.batch_variants(scenario.structure, tmp_path).items():
        out = kernel(poses, P, n_points, windows)
        np.testing.assert_allclose(out[:, 3], batch_reference.metrics["peak_abs_v"][:n],
                                   rtol=BATCH_RTOL, err_msg=name)
        rows[name] = levers.best_of(lambda: kernel(poses, P, n_points, windows), 5) / n
    results["levers"]["batch_s"] = rows
    results["levers"]["chunk_s"] = {size: levers.best_of(
        lambda: _sweep(scenario, 1024, 1, chunk_runs=size), 3) / 1024 for size in CHUNK_SIZES}


def test_scaling(results, scenario):
    table = {}
    for threads in (1, 2):
        for n in SCALING_RUNS:
            rounds = 5 if n <= 512 else 2
            table[f"{threads}:{n}"] = levers.best_of(lambda: _sweep(scenario, n, threads),
                                                     rounds) / n
    results["scaling"] = table


# --- memory and build cost --------------------------------------------------------------

#: Runs a command as its only child and prints that child's peak RSS [kB]:
#: RUSAGE_CHILDREN of this process would be the peak over every earlier child.
_PEAK_RSS = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
             "capture_output=True); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def _timed(command) -> float:
    """Wall seconds of a subprocess."""
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - start


def _peak_rss_mb(command) -> float:
    out = subprocess.run([sys.executable, "-c", _PEAK_RSS, *command], check=True,
                         capture_output=True, text=True, cwd=ROOT)
    return int(out.stdout.split()[-1]) / 1024


def test_codegen_cost(results, tmp_path):
    """Cold and warm `wmrgen codegen` of every bundled structure, and the first build of
    one new structure as `wmrgen codegen` reports it (graphs, C, compile, load check)."""
    command = [sys.executable, "-m", "wmrgen", "codegen", "--build-root", str(tmp_path / "all")]
    results["codegen_s"]["cold"] = _timed(command)
    results["codegen_s"]["warm"] = min(_timed(command) for _ in range(3))
    new = [sys.executable, "-m", "wmrgen", "codegen", str(NEW_STRUCTURE), "--build-root",
           str(tmp_path / "new")]
    out = subprocess.run(new, check=True, capture_output=True, text=True, cwd=ROOT).stdout
    (seconds,) = re.findall(r"built .* in ([0-9.]+) s", out)
    results["codegen_s"]["first_build"] = float(seconds)


def test_sweep_memory(results, tmp_path):
    command = [sys.executable, "-m", "wmrgen", "sweep", str(SCENARIO), "--n", str(MEMORY_RUNS),
               *(a for key, (lo, hi) in POSE_RANGES.items() for a in ("--vary", f"{key}={lo}:{hi}")),
               "--threads", "2", "--out", str(tmp_path)]
    start = time.perf_counter()
    results["sweep_peak_rss_mb"] = _peak_rss_mb(command)
    results["sweep_memory_s"] = time.perf_counter() - start
    rows = sum(1 for _ in open(tmp_path / "circle_proposed-sweep" / "runs.csv")) - 1
    assert rows == MEMORY_RUNS


#: Runs one 200 000-run sweep (threads or a LocalCluster of 2 workers) with its files
#: (keep=False) and prints its seconds and this client process's own peak RSS [kB].
_DASK_SWEEP = """
import resource, sys, time
from pathlib import Path
import wmrgen
def main():
    mode, out = sys.argv[1], Path(sys.argv[2])
    vary = {"robot.initial_pose[0]": (-2.0, 2.0), "robot.initial_pose[1]": (-1.0, 2.0)}
    options = dict(out=out, keep=False, seed=1)
    if mode == "dask":
        from wmrgen.sim._sweep_dask import connect
        client, cluster = connect(None, 2)
        wmrgen.sweep(sys.argv[3], vary, 256, client=client, **options)  # workers warm
        start = time.perf_counter()
        wmrgen.sweep(sys.argv[3], vary, int(sys.argv[4]), client=client, **options)
        seconds = time.perf_counter() - start
        client.close(); cluster.close()
    else:
        start = time.perf_counter()
        wmrgen.sweep(sys.argv[3], vary, int(sys.argv[4]), threads=2, **options)
        seconds = time.perf_counter() - start
    print(seconds, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
if __name__ == "__main__":
    main()
"""


_FRESH = "import subprocess, sys; sys.exit(subprocess.run(sys.argv[1:]).returncode)"


@pytest.mark.parametrize("mode", ["threads", "dask"])
def test_dask_sweep(results, tmp_path, mode):
    if mode == "dask" and not peers.available("distributed"):
        pytest.skip("dask[distributed] is not installed (pip install -e '.[dask]')")
    script = tmp_path / "sweep.py"
    script.write_text(_DASK_SWEEP)
    # started from a fresh small interpreter: a child forked straight from this large
    # pytest process would count this process's pages in its own peak RSS
    out = subprocess.run([sys.executable, "-c", _FRESH, sys.executable, str(script), mode,
                          str(tmp_path / "out"), str(SCENARIO), str(DASK_RUNS)], check=True,
                         capture_output=True, text=True, cwd=ROOT)
    seconds, rss_kb = out.stdout.split()[-2:]
    results["dask"][mode] = {"seconds": float(seconds), "client_peak_rss_mb": int(rss_kb) / 1024,
                             "runs": DASK_RUNS}


#: A run of 1e7 steps (t_end = 1e5 s at dt = 0.01 s), files keeping every LONG_EVERY-th
#: point: its memory must not grow with its length (the outputs stream to disk).
LONG_RUN_STEPS = 10_000_000
LONG_EVERY = 10


def test_long_run_memory(results, tmp_path):
    (tmp_path / "long.toml").write_text(f'name = "long"\n[time]\nt_end = {LONG_RUN_STEPS / 100}\n')
    command = [sys.executable, "-m", "wmrgen", "sim", str(tmp_path / "long.toml"), "--out",
               str(tmp_path / "out"), "--every", str(LONG_EVERY)]
    start = time.perf_counter()
    results["long_run_peak_rss_mb"] = _peak_rss_mb(command)
    results["long_run_s"] = time.perf_counter() - start
    rows = sum(1 for _ in open(tmp_path / "out" / "long" / "trajectory.csv")) - 1
    assert rows == LONG_RUN_STEPS // LONG_EVERY + 1


# --- the report -------------------------------------------------------------------------

def _machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def _versions() -> dict:
    import casadi
    out = {"casadi": casadi.__version__, "numpy": np.__version__}
    for name in ("scipy", "control", "numba", "jax", "diffrax"):
        if peers.available(name):
            out[name] = getattr(__import__(name), "__version__", "?")
    return out


# --- plants -------------------------------------------------------------------------------

#: The paper's circle on MuJoCo (physics step 1 ms), compensation off so that it tracks for
#: the whole 40 s (with it the run diverges at once: the report's On a real plant).
MUJOCO_VALUES = {"time.control": "zoh", "plant.kind": "mujoco", "disturbance.model": "none",
                 "controller.ndob": False, "plant.physics_step": 0.001}
#: wmrgen's MuJoCo run against the plain loop's: the same model, the same controller's
#: C (compiled apart), so the same trajectory to rounding amplified by 4000 contact steps.
MUJOCO_POSE_ATOL = 1e-6


@pytest.fixture(scope="module")
def mujoco_scenario(scenario):
    pytest.importorskip("mujoco")
    return scenario.with_values(MUJOCO_VALUES)


def test_mujoco_generated(benchmark, results, mujoco_scenario):
    library = wmrgen.load_library(mujoco_scenario)
    result = benchmark.pedantic(wmrgen.simulate, (mujoco_scenario, library), rounds=10,
                                warmup_rounds=1)
    assert result.status == "ok"
    results["plants"]["mujoco_generated_s"] = benchmark.stats.stats.min
    results["plants"]["mujoco_simulated_s"] = mujoco_scenario["time.t_end"]
    results["plants"]["mujoco_trajectory"] = result.signals[:, 1:4]


def test_mujoco_python_loop(benchmark, results, mujoco_scenario, tmp_path):
    import mujoco_loop

    loop = mujoco_loop.build(mujoco_scenario, tmp_path)
    rows = benchmark.pedantic(loop.run, rounds=10, warmup_rounds=1)
    results["plants"]["mujoco_python_loop_s"] = benchmark.stats.stats.min
    if "mujoco_trajectory" in results["plants"]:
        np.testing.assert_allclose(rows[:, 1:4], results["plants"]["mujoco_trajectory"],
                                   rtol=0, atol=MUJOCO_POSE_ATOL)


def test_mujoco_physics_only(benchmark, results, mujoco_scenario):
    import mujoco_loop

    benchmark.pedantic(mujoco_loop.physics_only(mujoco_scenario), rounds=10, warmup_rounds=1)
    results["plants"]["mujoco_physics_only_s"] = benchmark.stats.stats.min


@pytest.mark.parametrize("plant", ["kinematic", "actuated"])
def test_plant_cost(benchmark, results, scenario, plant):
    """One 40 s run of the paper's circle as a sampled controller, compensation off."""
    run = scenario.with_values({"time.control": "zoh", "controller.ndob": False,
                                "plant.kind": plant})
    library = wmrgen.load_library(run)
    benchmark.pedantic(wmrgen.simulate, (run, library), rounds=50, warmup_rounds=3)
    results["plants"][f"{plant}_s"] = benchmark.stats.stats.min


def _fastest(times: dict, names) -> float | None:
    """The least time of ``names`` in ``times``; None unless every one was measured (a
    peer that did not run would make the target look met)."""
    values = [times.get(name) for name in names]
    return None if any(v is None for v in values) else min(values)


@pytest.mark.parametrize("noise", [False, True], ids=["quiet", "noisy"])
def test_noisy_sweep(benchmark, results, noise):
    """The batch's poses on the sampled circle (zoh), with and without the sensor's noise:
    the noise's cost per run is stated beside the quiet sweep's."""
    zoh = wmrgen.load_scenario(ROOT / "scenarios" / "circle_proposed_zoh.toml").with_values(
        {"sensor.noise": noise})
    run = lambda: wmrgen.sweep(zoh, POSE_RANGES, BATCH_RUNS, seed=BATCH_SEED, threads=1)
    benchmark.pedantic(run, rounds=3, warmup_rounds=1)
    results["plants"][f"sweep_zoh_{'noisy' if noise else 'quiet'}_per_sim_s"] = (
        benchmark.stats.stats.min / BATCH_RUNS)


def targets(report: dict) -> list[dict]:
    """Each target of the benchmark with its measured value and whether it is met."""
    per_sim, batch, codegen = report["per_sim_s"], report["batch"], report["codegen_s"]
    side = report.get("side_by_side", {})
    sweep_1t = batch.get("per_sim_s_1t")
    ratio = lambda a, b: a / b if a is not None and b else None
    plants = report.get("plants", {})
    mujoco_s = plants.get("mujoco_generated_s")
    measured = {
        "mujoco_loop": ratio(plants.get("mujoco_python_loop_s"), mujoco_s),
        "mujoco_realtime": ratio(plants.get("mujoco_simulated_s"), mujoco_s),
        "actuated": ratio(plants.get("actuated_s"), plants.get("kinematic_s")),
        "careful_c": ratio(side.get("generated"), side.get("careful_c")),
        "numba_single": ratio(side.get("numba_rk4"), side.get("generated")),
        "single_peers": ratio(_fastest(per_sim, SINGLE_PEERS), per_sim.get("generated")),
        "careful_batch": ratio(side.get("sweep_1t_per_sim_s"),
                               side.get("careful_batch_per_sim_s")),
        "careful_batch_path": ratio(side.get("sweep_1t_path_per_sim_s"),
                                    side.get("careful_batch_per_sim_s")),
        "batch_peers": ratio(_fastest(batch, BATCH_PEERS), sweep_1t),
        "first_build": codegen.get("first_build"),
        "efficiency": batch.get("parallel_efficiency_2t"),
        "memory": report.get("sweep_peak_rss_mb"),
        "dask_throughput": ratio(report["dask"].get("threads", {}).get("seconds"),
                                 report["dask"].get("dask", {}).get("seconds")),
        "dask_memory": report["dask"].get("dask", {}).get("client_peak_rss_mb"),
        "cold": codegen.get("cold"), "warm": codegen.get("warm"),
        "tuning": report.get("tuning", {}).get("ratio")}
    rows = []
    for key, (what, bound, sense) in TARGETS.items():
        value = measured[key]
        met = None if value is None else (value <= bound if sense == "<=" else value >= bound)
        rows.append({"target": what, "bound": f"{sense} {bound:g}", "measured": value, "met": met})
    return rows


def test_tuning_against_nelder_mead(results, tmp_path):
    """One tuning of the paper's law by IPOPT with exact gradients, and Nelder-Mead from
    the same start on the same compiled rollout (benchmarks/tuning.py)."""
    import tuning

    results["tuning"] = tuning.compare(tmp_path)


def test_write_report(results):
    per_sim = results["per_sim_s"]
    if "generated" not in per_sim:
        pytest.skip("the generated benchmark did not run")
    ratios = {name: value / per_sim["generated"] for name, value in per_sim.items()}
    batch = dict(results["batch"], n=BATCH_RUNS)
    if {"per_sim_s_1t", "per_sim_s_2t"} <= set(batch):
        batch["parallel_efficiency_2t"] = batch["per_sim_s_1t"] / (2 * batch["per_sim_s_2t"])
    if {"numpy_batch_per_sim_s", "per_sim_s_2t"} <= set(batch):
        batch["speedup_2t_over_numpy_batch"] = batch["numpy_batch_per_sim_s"] / batch["per_sim_s_2t"]
    report = {"machine": _machine(), "date": datetime.date.today().isoformat(),
              "versions": _versions(),
              "scenario": "circle_proposed (continuous, dt = 0.01 s, 4000 steps)",
              "per_sim_s": per_sim, "ratios": ratios, "batch": batch,
              "codegen_s": results["codegen_s"], "sweep_peak_rss_mb": results.get("sweep_peak_rss_mb"),
              "sweep_memory_runs": MEMORY_RUNS, "sweep_memory_s": results.get("sweep_memory_s"),
              "long_run": {"steps": LONG_RUN_STEPS, "every": LONG_EVERY,
                           "peak_rss_mb": results.get("long_run_peak_rss_mb"),
                           "seconds": results.get("long_run_s")},
              "levers": results["levers"], "scaling": results.get("scaling", {}),
              "dask": results["dask"], "side_by_side": results["side_by_side"],
              "plants": {k: v for k, v in results["plants"].items() if k != "mujoco_trajectory"},
              "tuning": results.get("tuning", {})}
    report["targets"] = targets(report)
    out = ROOT / "out" / BENCH_JSON
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    if report["scaling"]:
        scaling_figure(report["scaling"]).savefig(ROOT / "docs" / "bench_scaling.png", dpi=110)
    (ROOT / "docs" / "BENCHMARKS.md").write_text(markdown(report))
    print("\n" + markdown(report))


def scaling_figure(scaling: dict):
    """Time per run [ms] against the sweep's size, on 1 and 2 threads."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.0), layout="constrained")
    axes = figure.add_subplot()
    for threads in (1, 2):
        sizes = [n for n in SCALING_RUNS if f"{threads}:{n}" in scaling]
        axes.plot(sizes, [scaling[f"{threads}:{n}"] * 1e3 for n in sizes], "o-",
                  label=f"{threads} thread{'s' if threads > 1 else ''}")
    axes.set_xscale("log")
    axes.set_xlabel("runs in the sweep")
    axes.set_ylabel("wall time per run [ms]")
    axes.set_title("wmrgen.sweep of circle_proposed (4000 RK4 steps per run)")
    axes.set_ylim(bottom=0)
    axes.grid(True, alpha=0.3)
    axes.legend()
    return figure


def _fmt(value, digits=3):
    return "n/a" if value is None else f"{value:.{digits}g}"


def _ms(value):
    return "n/a" if value is None else f"{value * 1e3:.3f}"


#: What each single-run implementation is, for the table.
DESCRIPTIONS = {
    "generated": "`wmrgen.simulate` (generated C, signals and metrics of every point)",
    "careful_c": "careful hand C (benchmarks/careful.c): one law, shared sincos, tanh and the "
                 "normaliser by exp, constants hoisted, reference reused across steps",
    "hand_c": "earlier hand C (benchmarks/hand_written.c): both laws, trigonometry recomputed",
    "casadi_vm": "the same graphs on CasADi's virtual machine",
    "python_rk4": "scalar Python RK4, `math` on floats",
    "scipy_lsoda": "scipy solve_ivp LSODA, rtol 1e-8, scalar RHS",
    "scipy_rk45": "scipy solve_ivp RK45, rtol 1e-8, scalar RHS",
    "python_control": "python-control nlsys + input_output_response, rtol 1e-8",
    "numba_rk4": "numba @njit RK4", "jax_rk4": "JAX jit RK4 (lax.fori_loop)",
    "diffrax_single": "diffrax diffeqsolve, RK4, constant step",
}


def markdown(report: dict) -> str:
    per_sim, ratios, batch, lev = (report["per_sim_s"], report["ratios"], report["batch"],
                                   report["levers"])
    versions = ", ".join(f"{k} {v}" for k, v in report["versions"].items())
    lines = ["# Benchmarks", "", f"Machine: {report['machine']}. Date: {report['date']}.",
             f"Versions: {versions}.", "",
             f"Workload: {report['scenario']}. Written by `make bench` (out/bench.json); "
             "times are the minimum over rounds, every ratio is between two numbers of the "
             "same run, and each baseline's result was checked against the generated one.", "",
             "## Targets", "", "| target | bound | measured | met |", "|---|---|---|---|"]
    for row in report["targets"]:
        met = {True: "yes", False: "**no**", None: "not measured"}[row["met"]]
        lines.append(f"| {row['target']} | {row['bound']} | {_fmt(row['measured'])} | {met} |")
    side = report.get("side_by_side", {})
    if side:
        lines += ["", "The ratios of the single runs and of the sweeps to the careful C and numba "
                  "come from calls made in turn (the least of "
                  f"{SIDE_BY_SIDE_ROUNDS} rounds, and of 5 for the sweeps): "
                  + ", ".join(f"{k} {_ms(v)} ms" for k, v in side.items())
                  + ". The tables below time each implementation in a test of its own."]
    lines += ["", "## One simulation", "",
              "| implementation | time [ms] | ratio to generated |", "|---|---|---|"]
    for name, seconds in sorted(per_sim.items(), key=lambda item: item[1]):
        lines.append(f"| {DESCRIPTIONS.get(name, name)} | {seconds * 1e3:.3f} | "
                     f"{ratios[name]:.2f} |")
    plants = report.get("plants", {})
    if plants:
        lines += ["", "## Plants", "",
                  "The paper's circle for 40 s as a sampled controller, compensation off "
                  "(`MUJOCO_VALUES`); MuJoCo's physics step 1 ms.", "",
                  "| run | time [ms] |", "|---|---|"]
        plant_rows = [("`wmrgen.simulate`, plant.kind = mujoco", "mujoco_generated_s"),
                      ("plain Python loop: MuJoCo + the exported C through ctypes",
                       "mujoco_python_loop_s"),
                      ("MuJoCo alone: 4000 x mj_step(nstep = 10), no controller",
                       "mujoco_physics_only_s"),
                      ("`wmrgen.simulate`, plant.kind = kinematic", "kinematic_s"),
                      ("`wmrgen.simulate`, plant.kind = actuated", "actuated_s"),
                      (f"`wmrgen.sweep` per run ({BATCH_RUNS} poses, zoh, 1 thread), no "
                       "sensor noise", "sweep_zoh_quiet_per_sim_s"),
                      ("the same sweep with sensor.noise = true", "sweep_zoh_noisy_per_sim_s")]
        lines += [f"| {what} | {_ms(plants.get(key))} |" for what, key in plant_rows
                  if key in plants]
    lines += ["", f"## Many simulations ({batch.get('n')} initial poses)", "",
              "| implementation | time per run [ms] |", "|---|---|"]
    batch_rows = [("`wmrgen.sweep`, 1 thread", "per_sim_s_1t"),
                  ("`wmrgen.sweep`, 1 thread, the circle's radius drawn too (a path key)",
                   "per_sim_s_1t_path"),
                  ("`wmrgen.sweep`, 2 threads", "per_sim_s_2t"),
                  ("careful hand C batch, 8 lanes, 512-bit libmvec, reference tabulated, 1 thread",
                   "careful_batch_per_sim_s"),
                  ("numba prange batch, 1 thread", "numba_batch_per_sim_s_1t"),
                  ("numba prange batch, 2 threads", "numba_batch_per_sim_s_2t"),
                  ("JAX jit(vmap(RK4))", "jax_vmap_per_sim_s"),
                  ("diffrax jit(vmap(diffeqsolve))", "diffrax_vmap_per_sim_s"),
                  ("numpy RK4 vectorised over the batch", "numpy_batch_per_sim_s")]
    lines += [f"| {what} | {_ms(batch.get(key))} |" for what, key in batch_rows if key in batch]
    lines += ["", f"2-thread parallel efficiency: {_fmt(batch.get('parallel_efficiency_2t'))}. "
              f"Peak RSS of a {report['sweep_memory_runs']}-run sweep on 2 threads (runs.csv "
              f"written): {_fmt(report.get('sweep_peak_rss_mb'))} MB in "
              f"{_fmt(report.get('sweep_memory_s'))} s. Peak RSS of a 1e7-step `wmrgen sim` "
              f"(files: every {LONG_EVERY}th point): {_fmt(report['long_run'].get('peak_rss_mb'))} MB.",
              "", "## Levers, one at a time", "",
              "One simulation (the simulator alone: no metrics, no Python around it):", "",
              "| variant | time [ms] |", "|---|---|"]
    lines += [f"| {name} | {_ms(s)} |" for name, s in lev.get("scalar_s", {}).items()]
    calls = lev.get("calls_per_step", {})
    for name, counts in calls.items():
        text = ", ".join(f"{c} {op}" for op, c in counts.items())
        lines.append(f"\nlibm calls per RK4 step with {name}: {text}.")
    lines += ["", "Sweep kernel (256 runs, 1 thread):", "", "| variant | time per run [ms] |",
              "|---|---|"]
    lines += [f"| {name} | {_ms(s)} |" for name, s in lev.get("batch_s", {}).items()]
    lines += ["", "Runs per task of `wmrgen.sweep` (1024 runs, 1 thread):", "",
              "| runs per task | time per run [ms] |", "|---|---|"]
    lines += [f"| {size} | {_ms(s)} |" for size, s in lev.get("chunk_s", {}).items()]
    if report["scaling"]:
        lines += ["", "## Scaling", "", "![time per run against sweep size](bench_scaling.png)", "",
                  "| runs | 1 thread [ms per run] | 2 threads [ms per run] |", "|---|---|---|"]
        for n in SCALING_RUNS:
            lines.append(f"| {n} | {_ms(report['scaling'].get(f'1:{n}'))} | "
                         f"{_ms(report['scaling'].get(f'2:{n}'))} |")
    if report["dask"]:
        lines += ["", f"## A {DASK_RUNS}-run sweep on Dask and on threads", "",
                  "| where | seconds | runs per second | client peak RSS [MB] |",
                  "|---|---|---|---|"]
        for mode, what in (("threads", "2 threads"), ("dask", "LocalCluster, 2 worker processes")):
            row = report["dask"].get(mode)
            if row:
                lines.append(f"| {what} | {_fmt(row['seconds'])} | "
                             f"{_fmt(row['runs'] / row['seconds'])} | "
                             f"{_fmt(row['client_peak_rss_mb'])} |")
    lines += ["", f"Cold `wmrgen codegen` of every bundled structure: "
              f"{_fmt(report['codegen_s'].get('cold'))} s; warm: "
              f"{_fmt(report['codegen_s'].get('warm'))} s; the first build of one new structure "
              f"({NEW_STRUCTURE.stem}): {_fmt(report['codegen_s'].get('first_build'))} s."]
    tuned = report.get("tuning")
    if tuned:
        ipopt, nm = tuned["ipopt"], tuned["nelder_mead"]
        reached = (f"reached it after {nm['reached_at']} rollouts" if tuned["reached"] else
                   f"did not reach it in its {nm['budget']} rollouts (10x); its best cost "
                   f"holding the limits was {_fmt(nm['best_feasible_cost'], 6)}")
        lines += ["", "## Tuning the paper's law", "",
                  "Four gains of circle_proposed under |w| <= 5 rad/s and |v| <= 5 m/s from the "
                  f"paper's gains (benchmarks/tuning.py). IPOPT with exact gradients: cost "
                  f"{_fmt(ipopt['cost'], 6)} ({ipopt['status']}, {ipopt['iterations']} "
                  f"iterations) from {ipopt['rollouts']} rollouts and {ipopt['jacobians']} "
                  f"Jacobians (a Jacobian {_ms(tuned['jacobian_s'])} ms, a rollout "
                  f"{_ms(tuned['rollout_s'])} ms: {_fmt(ipopt['rollout_equivalents'], 5)} "
                  f"rollout-equivalents) in {_fmt(ipopt['seconds'])} s. Nelder-Mead on the "
                  f"penalised cost {reached}, in {_fmt(nm['seconds'])} s."]
    return "\n".join(lines) + "\n"
