"""The report's tuning study (``wmrgen tuning-study``, ``out/tuning.json``): the paper's
law, the conventional BC and the point law tuned on the paper's circle with slip,
from the paper's start and gains, under |w| <= 5 rad/s and |v| <= 5 m/s; and the
paper's law tuned for the worst of five initial poses. Each row holds what the
tuning reached, as measured."""

from __future__ import annotations

import math

import numpy as np

from .._io import write_json
from .._locations import TUNING_JSON, bundled_scenarios
from ..scenario import load_scenario
from ._tune import tune

#: The limits of every tuning of the study (the issue's: a robot's wheels allow these).
LIMITS = ("peak_abs_w<=5", "peak_abs_v<=5")
#: Each law's bundled scenario on the paper's circle with slip, and the gains tuned.
LAWS = {"paper's law (BFLBC + NDOB)": ("circle_proposed", ("gains.kD", "gains.kL",
                                                           "gains.ktheta", "gains.T")),
        "conventional BC + NDOB": ("circle_conventional", ("gains.k1", "gains.k2", "gains.k3")),
        "point law + NDOB": ("circle_point", ("gains.kP",))}
#: Each tuning's iterations and seconds at most: IPOPT then stops with what it has (the
#: point law's cost on the circle is rough at the scale IPOPT ends in: its iterations
#: go on without converging).
MAX_ITER = 100
MAX_SECONDS = 120.0
#: The robust tuning's initial poses (x [m], y [m], theta [rad]): the paper's first, then
#: four around it, nearer and farther from the circle, turned either way.
POSES = ((0.0, 0.6, 0.0), (0.0, 0.0, 0.0), (2.0, -1.0, 0.5), (-1.0, 2.0, -0.5),
         (1.0, 1.0, math.pi / 2))


def _peaks(run: dict) -> dict:
    return {"peak_abs_v": float(np.max(np.abs(run["v"]))),
            "peak_abs_w": float(np.max(np.abs(run["w"])))}


def _row(law: str, result) -> dict:
    return {"law": law, "keys": list(result.keys), "start": result.start,
            "values": result.values, "cost": result.cost, "limits": list(result.limits),
            "aggregate": result.aggregate, "cost_before": result.cost_before,
            "cost_after": result.cost_after, "scenario_costs": result.scenario_costs,
            "status": result.status, "iterations": result.iterations,
            "stationarity": result.stationarity, "active": list(result.active),
            "seconds": result.seconds,
            "before": [_peaks(r) for r in result.runs_before],
            "after": [_peaks(r) for r in result.runs_after]}


def tuning_study(progress=None, overrides: dict | None = None, poses=POSES) -> dict:
    """Every row of the study; ``overrides`` (e.g. a shorter ``time.t_end``) apply to each
    scenario, ``progress(text)`` hears of each tuning as it starts."""
    say = progress or (lambda text: None)
    folder, changes = bundled_scenarios(), dict(overrides or {})
    rows = []
    for law, (name, keys) in LAWS.items():
        say(f"{law} on the circle")
        scenario = load_scenario(folder / f"{name}.toml").with_values(changes)
        rows.append(_row(law, tune(scenario, keys, limits=LIMITS, max_iter=MAX_ITER,
                                   max_seconds=MAX_SECONDS)))
    law, (name, keys) = next(iter(LAWS.items()))
    say(f"{law}, the worst of {len(poses)} initial poses")
    base = load_scenario(folder / f"{name}.toml").with_values(changes)
    others = [base.with_values({"robot.initial_pose": list(pose)}, name=f"{name}_pose{i}")
              for i, pose in enumerate(poses[1:], 1)]
    robust = _row(law, tune(base, keys, limits=LIMITS, scenarios=others, aggregate="worst",
                            max_iter=MAX_ITER, max_seconds=MAX_SECONDS))
    robust["poses"] = [list(p) for p in poses]
    return {"limits": list(LIMITS), "rows": rows, "robust": robust}


def write_tuning_study(out, progress=None):
    """``out/tuning.json``: :func:`tuning_study`."""
    from pathlib import Path

    return write_json(Path(out) / TUNING_JSON, tuning_study(progress))
