"""Sweeps on a Dask cluster (the optional extra ``wmrgen[dask]``).

Each task is one chunk of runs, :func:`wmrgen.sim._sweep_run.run_chunk`, sent
with its structure, poses and parameter rows (a few kB). The worker builds the
structure's batch library itself, or reuses it: the build cache is keyed by a
hash of the graphs, the compiler and the CPU, so the workers of one machine,
or of machines sharing a build folder, reuse one build, and a worker on
another machine or architecture compiles its own (it needs a C compiler; its
results then agree with this machine's to rounding, not bit for bit). Results
come back in run order, a bounded number of tasks ahead; a task lost with its
worker is run again by the scheduler, so a killed worker changes nothing.
"""

from __future__ import annotations

from collections import deque

#: Tasks in flight per worker: enough to keep each busy while the next is sent.
AHEAD_PER_WORKER = 4


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ImportError("sweeps on Dask need dask[distributed]: pip install 'wmrgen[dask]'") \
            from None
    return distributed


def dask_ordered(client, function, items):
    """Yield ``(bounds, function(*args))`` for the items ``(bounds, *args)`` in order,
    computed on the workers of ``client``."""
    _distributed()
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    pending = deque()
    items = iter(items)
    while True:
        while len(pending) < AHEAD_PER_WORKER * workers:
            item = next(items, None)
            if item is None:
                break
            bounds, *args = item
            pending.append((bounds, client.submit(function, *args, pure=False)))
        if not pending:
            return
        bounds, future = pending.popleft()
        yield bounds, future.result()
        future.release()


def connect(address: str | None, workers: int):
    """A Dask client: of the scheduler at ``address``, or of a new LocalCluster of
    ``workers`` single-threaded worker processes on this machine. Returns
    (client, cluster or None); close both when done."""
    distributed = _distributed()
    if address:
        return distributed.Client(address), None
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")  # any free port: no clash, no warning
    return distributed.Client(cluster), cluster
