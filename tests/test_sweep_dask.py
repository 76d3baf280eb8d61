"""Sweeps on Dask (wmrgen.sim._sweep_dask) against sweeps on threads: byte-identical
files on a LocalCluster of 1 and of 2 worker processes, and after a worker is killed in
the middle of a sweep (the scheduler runs its chunks again)."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.scenario import Scenario

distributed = pytest.importorskip("distributed")

SHORT = Scenario(name="dask_circle", values={"time.t_end": 12.0})
VARY = {"gains.kD": (2.0, 4.0), "robot.initial_pose[0]": (-1.0, 1.0)}
SEED = 11
FILES = ("runs.csv", "runs.parquet")
#: Long enough (about 1.5 s here) that the kill 0.3 s in lands mid-sweep; checked below.
KILLED_RUNS = 20_000


def _files(result) -> dict[str, bytes]:
    return {name: (result.directory / name).read_bytes() for name in FILES}


#: The slow tier: clusters of worker processes, one killed.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def on_threads(tmp_path_factory):
    out = tmp_path_factory.mktemp("threads")
    return {n: _files(wmrgen.sweep(SHORT, VARY, n, seed=SEED, threads=2, out=out / str(n)))
            for n in (300, KILLED_RUNS)}


@pytest.fixture(scope="module", params=[1, 2], ids=["1 worker", "2 workers"])
def client(request):
    with distributed.LocalCluster(n_workers=request.param, threads_per_worker=1,
                                  processes=True, dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        yield client


def test_a_local_cluster_writes_the_bytes_threads_write(client, on_threads, tmp_path):
    result = wmrgen.sweep(SHORT, VARY, 300, seed=SEED, client=client, out=tmp_path)
    assert _files(result) == on_threads[300]
    assert list(result.statuses) == ["ok"] * 300


def test_a_killed_worker_changes_nothing(client, on_threads, tmp_path):
    pids = list(client.run(os.getpid).values())
    done, killed_mid_sweep = threading.Event(), []

    def kill_one():  # once the sweep is under way
        time.sleep(0.3)
        if not done.is_set():
            os.kill(pids[0], signal.SIGKILL)
            killed_mid_sweep.append(True)

    killer = threading.Thread(target=kill_one)
    killer.start()
    try:
        result = wmrgen.sweep(SHORT, VARY, KILLED_RUNS, seed=SEED, client=client, out=tmp_path)
    finally:
        done.set()
        killer.join()
    assert killed_mid_sweep, "the sweep ended before the worker was killed: raise KILLED_RUNS"
    assert _files(result) == on_threads[KILLED_RUNS]
    client.wait_for_workers(len(pids), timeout=60)  # the nanny restarted it
    assert pids[0] not in client.run(os.getpid).values()


def test_cli_dask_runs_a_local_cluster(tmp_path, capsys, on_threads):
    path = tmp_path / "s.toml"
    path.write_text('name = "dask_circle"\n[time]\nt_end = 12.0\n')
    arguments = ["sweep", str(path), "--n", "300", "--seed", str(SEED), "--vary", "gains.kD=2:4",
                 "--vary", "robot.initial_pose[0]=-1:1", "--threads", "2", "--out",
                 str(tmp_path / "out"), "--dask"]
    assert main(arguments) == 0
    assert "on a local Dask cluster of 2 workers" in capsys.readouterr().out
    written = (tmp_path / "out" / "dask_circle-sweep" / "runs.csv").read_bytes()
    assert written == on_threads[300]["runs.csv"]
