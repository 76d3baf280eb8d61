"""The sample-time study: the largest zoh sample time at which each law still tracks
the paper's circle (``wmrgen sample-times``, ``make sample-times``).

Each law's own scenario of the paper's circle (the proposed controller, the
conventional one, the point law of "Beyond the paper") is swept on a grid of
sample times that divide its 40 s into whole steps, in ``zoh`` mode. A law
still tracks at dt when its run there is ``ok`` (neither diverged nor above
the not-converged bound of :mod:`wmrgen._metrics`) and its RMS position error
over the last 10 s is at most :data:`TRACKING_GROWTH` times the law's own at the
smallest dt, and so is every run at a smaller dt. (The status alone is too
lenient here: the runs start 19 m from the circle, so "not converged" begins
at 9.5 m.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..scenario import load_scenario
from ._sweep import sweep

#: Sample times [s] dividing 40 s into whole steps, from the paper's 0.01 s up.
SAMPLE_TIMES = (0.01, 0.02, 0.025, 0.04, 0.05, 0.08, 0.1, 0.125, 0.16, 0.2, 0.25, 0.4, 0.5)
#: How much worse than at the smallest dt a law may track and still count as tracking.
TRACKING_GROWTH = 2.0
#: Each law's scenario of the paper's circle (file stem under scenarios/).
LAW_SCENARIOS = {"proposed (BFLBC + NDOB)": "circle_proposed",
                 "conventional (BC)": "circle_conventional",
                 "point law + NDOB": "circle_point"}


def largest_tracking(dts, statuses, rms) -> float | None:
    """The largest dt whose run, and every run at a smaller dt, is ``ok`` with an RMS
    error within TRACKING_GROWTH times the one at the smallest dt."""
    best, bound = None, None
    for dt, status, error in sorted(zip(dts, statuses, rms)):
        if bound is None and error is not None:
            bound = TRACKING_GROWTH * error
        if status != "ok" or error is None or error > bound:
            break
        best = dt
    return best


def sample_time_study(scenarios: Path, threads: int = 1, client=None,
                      sample_times=SAMPLE_TIMES) -> dict:
    """Per law: the grid's dt, the runs' status and RMS position error over the last
    10 s, and the largest dt that still tracks."""
    study = {}
    for law, stem in LAW_SCENARIOS.items():
        scenario = load_scenario(Path(scenarios) / f"{stem}.toml")
        result = sweep(scenario, grid={"time.dt": list(sample_times), "time.control": ["zoh"]},
                       threads=threads, client=client)
        dts = [float(v) for v in result.values[:, 0]]
        statuses = [str(s) for s in result.statuses]
        rms = [None if not np.isfinite(x) else float(x)
               for x in result.metrics["rms_pos_err_last10s"]]
        study[law] = {"scenario": stem, "dt": dts, "status": statuses, "rms": rms,
                      "largest_tracking_dt": largest_tracking(dts, statuses, rms)}
    return study
