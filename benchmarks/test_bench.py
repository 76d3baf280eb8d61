"""Benchmarks (``make bench``): the generated simulator against what users would
pick instead, sweeps, and build cost. Ratios only, all from this one run.

Workload: the circle scenario with the proposed controller, ``continuous``
mode, RK4 at dt = 0.01 s, 4000 steps. Every baseline's final state is checked
against the generated one first, so none is fast by being wrong.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import baselines
import wmrgen
from layout import hand_vector
from numpy_batch import simulate_batch
from wmrgen.codegen._batch import load_batch
from wmrgen.sim._sweep import CHUNK_RUNS, chunk_metrics, map_chunks

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "circle_proposed.toml"
#: Fixed-step baselines integrate the same RK4 steps: only rounding differs.
FIXED_STEP_ATOL = 1e-9
#: Adaptive baselines (rtol 1e-8, atol 1e-10) against RK4 at dt = 0.01, whose own
#: global error is ~2e-8 here (measured by halving dt): 1e-6 covers both.
ADAPTIVE_ATOL = 1e-6
#: The batch workload: varied initial poses, as a robustness study would.
BATCH_RUNS = 2000
#: SIMD batch against the scalar simulator: -ffast-math reassociation, libmvec ulps.
BATCH_ATOL = 1e-9
TARGETS = {"hand_c": 1.3, "scipy_lsoda": 1 / 10, "casadi_vm": 1 / 4}


@pytest.fixture(scope="module")
def scenario():
    return wmrgen.load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def generated_final(scenario):
    return wmrgen.simulate(scenario).signals[-1, 1:4]


def _record(results, name, benchmark):
    results["per_sim_s"][name] = benchmark.stats.stats.min


def test_generated(benchmark, results, scenario):
    library = wmrgen.load_library(scenario)
    result = benchmark.pedantic(wmrgen.simulate, (scenario, library), rounds=40, warmup_rounds=3)
    assert result.backend == "compiled"
    _record(results, "generated", benchmark)


def test_hand_c(benchmark, results, scenario, hand_c, generated_final):
    p = hand_vector(scenario)
    X0 = baselines.initial_state(scenario)
    y = np.empty((scenario.n_steps + 1, 19))
    run = lambda: hand_c.hand_simulate(X0.ctypes.data, p.ctypes.data, len(y), y.ctypes.data)
    benchmark.pedantic(run, rounds=40, warmup_rounds=3)
    np.testing.assert_allclose(y[-1, 1:4], generated_final, rtol=0, atol=FIXED_STEP_ATOL)
    _record(results, "hand_c", benchmark)


def test_casadi_vm(benchmark, results, scenario, generated_final):
    library = wmrgen.load_library(scenario, "casadi-vm")
    result = benchmark.pedantic(wmrgen.simulate, (scenario, library), rounds=10, warmup_rounds=1)
    np.testing.assert_allclose(result.signals[-1, 1:4], generated_final, rtol=0, atol=FIXED_STEP_ATOL)
    _record(results, "casadi_vm", benchmark)


@pytest.mark.parametrize("name, atol", [("python_rk4", FIXED_STEP_ATOL),
                                        ("scipy_lsoda", ADAPTIVE_ATOL),
                                        ("python_control", ADAPTIVE_ATOL)])
def test_python_baselines(benchmark, results, scenario, generated_final, name, atol):
    final = benchmark.pedantic(getattr(baselines, name), (scenario,), rounds=3)
    np.testing.assert_allclose(final[:3], generated_final, rtol=0, atol=atol)
    _record(results, name, benchmark)


@pytest.fixture(scope="module")
def batch_inputs(scenario):
    rng = np.random.default_rng(2026)
    poses = np.column_stack([rng.uniform(-2, 2, BATCH_RUNS), rng.uniform(-1, 2, BATCH_RUNS),
                             rng.uniform(-0.5, 0.5, BATCH_RUNS)])
    p = scenario.parameter_vector()
    initial = wmrgen.load_library(scenario).function("initial_state")
    X0 = np.array([initial(pose, p)[0].ravel() for pose in poses])
    return poses, X0, np.tile(p, (BATCH_RUNS, 1))


def _sweep(scenario, X0, P, threads):
    simulator = load_batch(scenario.structure)
    n_points = scenario.n_steps + 1
    names, t_end = scenario.assembly.signal_names, scenario["time.t_end"]
    chunks = (((a, a + CHUNK_RUNS), X0[a:a + CHUNK_RUNS], P[a:a + CHUNK_RUNS])
              for a in range(0, len(X0), CHUNK_RUNS))
    return [m for _, (m, _) in map_chunks(simulator, chunks, n_points,
                                          lambda y: chunk_metrics(y, names, t_end), threads)]


@pytest.mark.parametrize("threads", [1, 2])
def test_batch_sweep(benchmark, results, scenario, batch_inputs, threads):
    poses, X0, P = batch_inputs
    chunks = benchmark.pedantic(_sweep, (scenario, X0, P, threads), rounds=5, warmup_rounds=1)
    first = wmrgen.simulate(scenario.with_values({"robot.initial_pose": tuple(poses[0])}))
    assert abs(chunks[0]["final_abs_e_L"][0] - abs(first.e_L[-1])) < BATCH_ATOL
    results["batch"][f"per_sim_s_{threads}t"] = benchmark.stats.stats.min / BATCH_RUNS


def test_numpy_batch(benchmark, results, scenario, batch_inputs):
    poses, _, _ = batch_inputs
    out = benchmark.pedantic(simulate_batch, (hand_vector(scenario), poses, scenario.n_steps + 1),
                             rounds=2)
    first = wmrgen.simulate(scenario.with_values({"robot.initial_pose": tuple(poses[0])}))
    np.testing.assert_allclose(out["X"][:3, 0], first.signals[-1, 1:4], rtol=0, atol=FIXED_STEP_ATOL)
    results["batch"]["numpy_batch_per_sim_s"] = benchmark.stats.stats.min / BATCH_RUNS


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
    command = [sys.executable, "-m", "wmrgen", "codegen", "--build-root", str(tmp_path)]
    results["codegen_s"]["cold"] = _timed(command)
    results["codegen_s"]["warm"] = _timed(command)


def test_sweep_memory(results, tmp_path):
    command = [sys.executable, "-m", "wmrgen", "sweep", str(SCENARIO), "--n", str(BATCH_RUNS),
               "--vary", "robot.initial_pose[0]=-2:2", "--vary", "robot.initial_pose[1]=-1:2",
               "--threads", "2", "--out", str(tmp_path)]
    results["sweep_peak_rss_mb"] = _peak_rss_mb(command)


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
              "scenario": "circle_proposed (continuous, dt = 0.01 s, 4000 steps)",
              "per_sim_s": per_sim, "ratios": ratios, "batch": batch,
              "codegen_s": results["codegen_s"], "sweep_peak_rss_mb": results.get("sweep_peak_rss_mb"),
              "long_run": {"steps": LONG_RUN_STEPS, "every": LONG_EVERY,
                           "peak_rss_mb": results.get("long_run_peak_rss_mb"),
                           "seconds": results.get("long_run_s")}}
    out = ROOT / "out" / "bench.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    (ROOT / "docs" / "BENCHMARKS.md").write_text(markdown(report))
    print("\n" + markdown(report))


def _fmt(value, digits=3):
    return "n/a" if value is None else f"{value:.{digits}g}"


def markdown(report: dict) -> str:
    per_sim, ratios, batch = report["per_sim_s"], report["ratios"], report["batch"]
    lines = ["# Benchmarks", "", f"Machine: {report['machine']}. Date: {report['date']}.",
             f"Workload: {report['scenario']}. Written by `make bench` (out/bench.json); "
             "times are the minimum over rounds, ratios are against `generated` in the same run.", "",
             "| implementation | time per simulation [ms] | ratio to generated | target |",
             "|---|---|---|---|"]
    targets = {"hand_c": "generated within 1.3x (ratio >= 0.77)",
               "scipy_lsoda": "generated >= 10x faster", "casadi_vm": "generated >= 4x faster"}
    for name, seconds in per_sim.items():
        lines.append(f"| {name} | {seconds * 1e3:.3f} | {ratios[name]:.2f} | {targets.get(name, '')} |")
    lines += ["", f"Batch of {batch.get('n')} simulations (varied initial poses):", "",
              "| measure | value | target |", "|---|---|---|",
              f"| per simulation, 1 thread [ms] | {_fmt(batch.get('per_sim_s_1t', 0) * 1e3)} | |",
              f"| per simulation, 2 threads [ms] | {_fmt(batch.get('per_sim_s_2t', 0) * 1e3)} | |",
              f"| numpy RK4 vectorised over the batch, per simulation [ms] | "
              f"{_fmt(batch.get('numpy_batch_per_sim_s', 0) * 1e3)} | |",
              f"| speed-up of 2 threads over the numpy batch | {_fmt(batch.get('speedup_2t_over_numpy_batch'))} | >= 2 |",
              f"| 2-thread parallel efficiency | {_fmt(batch.get('parallel_efficiency_2t'))} | >= 0.85 |",
              f"| peak RSS of the 2000-run sweep [MB] | {_fmt(report.get('sweep_peak_rss_mb'))} | <= 500 |",
              f"| peak RSS of a 1e7-step `wmrgen sim` (files: every {LONG_EVERY}th point) [MB] | "
              f"{_fmt(report['long_run'].get('peak_rss_mb'))} | <= 500 |",
              f"| cold `wmrgen codegen` [s] | {_fmt(report['codegen_s'].get('cold'))} | <= 20 |",
              f"| warm `wmrgen codegen` [s] | {_fmt(report['codegen_s'].get('warm'))} | <= 1 |"]
    return "\n".join(lines) + "\n"
