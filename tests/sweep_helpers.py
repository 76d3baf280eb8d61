"""What the tests and the benchmarks use around sweeps and the product does not: the
draws a sweep makes, written again from their definition; the Tracker's judgement over
recorded batch signals; batch runs chunked over threads. (``benchmarks/conftest.py``
puts this folder on the path.)"""

from __future__ import annotations

import numpy as np

from wmrgen._metrics import Tracker
from wmrgen.sim._sweep_run import ordered


def draw(variations, n: int, seed: int) -> np.ndarray:
    """(n, len(variations)) uniform draws from the generator seeded with ``seed``, as a
    sweep without a grid draws them."""
    rng = np.random.default_rng(seed)
    lows = np.array([v.low for v in variations])
    highs = np.array([v.high for v in variations])
    return rng.uniform(lows, highs, size=(n, len(variations)))


def chunk_metrics(signals: np.ndarray, names, t_end: float):
    """(metrics, statuses) of a chunk of runs, signals (n_points, n_signals, n_runs);
    a diverged run has NaN metrics: the sweep's judgement (made inside its C kernel)
    on recorded signals."""
    tracker = Tracker(t_end)
    tracker.update({name: signals[:, j, :] for j, name in enumerate(names)}, signals)
    return tracker.metric_arrays(), tracker.statuses()


def map_chunks(simulator, chunks, n_points: int, reduce, threads: int = 1):
    """Yield ``((a, b), reduce(signals))`` for the chunks ``((a, b), X0, P)``, in order.

    ``signals`` has shape (n_points, n_signals, b - a). Each call allocates its
    own buffers, and the C is pure: nothing is shared between threads.
    """
    return ordered(lambda X0, P: reduce(simulator.run(X0, P, n_points)), chunks, threads)


def sweep_files_everywhere(scenario, vary: dict, n: int, seed: int, out) -> dict:
    """The bytes of runs.csv and runs.parquet of one sweep run on 1 thread, on 2 threads
    and on a Dask LocalCluster of 2 worker processes (skipped without Dask), by where."""
    import pytest

    import wmrgen

    files = lambda r: {name: (r.directory / name).read_bytes()
                       for name in ("runs.csv", "runs.parquet")}
    found = {f"{threads} threads": files(wmrgen.sweep(scenario, vary, n, seed=seed,
                                                      threads=threads, out=out / str(threads)))
             for threads in (1, 2)}
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        found["dask"] = files(wmrgen.sweep(scenario, vary, n, seed=seed, client=client,
                                           out=out / "dask"))
    return found


def batch_and_scalar(scenario, root):
    """The signals of ``scenario`` run as one lane of the SIMD batch simulator (built under
    ``root``) and by the scalar simulator: (batch (n_points, n_signals), scalar)."""
    import numpy as np

    import wmrgen
    from wmrgen.codegen import load_library
    from wmrgen.testing import load_signal_batch
    scalar = wmrgen.simulate(scenario)
    p = scenario.parameter_vector()
    X0 = np.ravel(load_library(scenario).function("initial_state")(
        np.array(scenario.initial_pose), p)[0])
    y = load_signal_batch(scenario.structure, root=root).run(X0[None, :], p[None, :],
                                                             scenario.n_steps + 1)
    return y[:, :, 0], scalar.signals
