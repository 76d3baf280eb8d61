"""*On a real plant*: the paper's law, BC and the point law from the paper's start on
the plants that cannot achieve every command at once.

Each bundled scenario of the three laws (``circle_proposed``,
``circle_conventional``, ``circle_point``) and of the remedies (the estimate
bounded, ``circle_proposed_bounded``; the observer reading the achieved
velocity as well, ``circle_proposed_anti_windup``, ``circle_point_anti_windup``) is run as the sampled controller
(``zoh``) on the kinematic plant (the reference), the ``actuated`` and
``dynamic`` plants (with the paper's slip) and MuJoCo (its own traction, no
added slip), with every other key as the file gives it. Diverged runs are kept
in memory, not written as runs: their figures are the point. For each run the
study records its status and divergence, the RMS position error, the peaks of
the commanded and achieved velocities, of the wheel speeds and torques, and the
windup, measured: the achieved fraction alpha_k = w_a,k / w_k of the turn rate at
the first samples, and the loop gain C (1 - alpha_k) through which the composite
compensation feeds the unachieved command back (C: the largest observer.C; 1 for
a law that subtracts the estimate itself; 0 without compensation).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from .._io import write_json
from .._locations import bundled_scenarios
from ..errors import MissingExtra
from ..scenario import load_scenario
from ._simulate import simulate

#: The laws, as the bundled scenario files that run them from the paper's start.
LAWS = {"circle_proposed": "paper's law (BFLBC + NDOB)", "circle_conventional": "conventional BC",
        "circle_point": "point law + NDOB",
        "circle_proposed_bounded": "paper's law, estimate bounded (d_max = 1.05 m/s)",
        "circle_proposed_anti_windup": "paper's law, encoders + bounded estimate",
        "circle_point_anti_windup": "point law, encoders + bounded estimate"}
PLANT_KINDS = ("kinematic", "actuated", "dynamic", "mujoco")
#: Samples at the start over which the windup is measured (0.05 s at dt = 0.01 s).
WINDUP_SAMPLES = 5
#: Seconds of w and w_a kept for the figure of the first instants.
SHOWN = 0.5
#: Every this many samples of point C's path (until a divergence) are kept for the figure.
PATH_EVERY = 5
#: |w_k| below this [rad/s] has no meaningful achieved fraction.
TURNING = 1e-6


def study_scenario(name: str, plant: str):
    """The bundled scenario ``name`` as a sampled controller on ``plant``."""
    scenario = load_scenario(bundled_scenarios() / f"{name}.toml")
    values = {"time.control": "zoh", "plant.kind": plant}
    if plant == "mujoco":
        values["disturbance.model"] = "none"  # MuJoCo's traction is its own slip
    return scenario.with_values(values, name=f"{name}_on_{plant}")


def compensation_gain(scenario) -> float:
    """C of the loop gain C (1 - alpha): see the module docstring."""
    a = scenario.assembly
    if not a.structure.compensate:
        return 0.0
    if a.law.own_compensation:
        return 1.0
    return float(max(scenario["observer.C"]))


def _peak(values: np.ndarray) -> float | None:
    finite = np.abs(values[np.isfinite(values)])
    return float(finite.max()) if finite.size else None


def run_row(name: str, plant: str) -> dict:
    """One run of the study: its figures, its windup and its first instants."""
    scenario = study_scenario(name, plant)
    with warnings.catch_warnings():  # the study runs the windup on purpose; its rows say so
        warnings.simplefilter("ignore", RuntimeWarning)
        result = simulate(scenario, allow_divergence=True)
    d = result.as_dict()
    k_end = len(d["t"]) if result.divergence is None else int(round(result.divergence.t
                                                                    / scenario.dt))
    before = slice(0, max(k_end, 1))
    w = d["w"]
    w_a = d.get("w_achieved", w)  # the kinematic plant achieves the command
    gain = compensation_gain(scenario)
    alpha = [float(w_a[k] / w[k]) if abs(w[k]) > TURNING else None
             for k in range(min(WINDUP_SAMPLES, len(w)))]
    loop = [None if a is None else gain * (1 - a) for a in alpha]
    shown = int(round(SHOWN / scenario.dt)) + 1
    path = slice(0, max(k_end, 1), PATH_EVERY)
    row = {"scenario": name, "law": LAWS[name], "plant": plant, "status": result.status,
           "slip": scenario.structure.slip, "bounded": scenario.structure.bounded,
           "divergence": None if result.divergence is None else {
               "t": result.divergence.t, "signal": result.divergence.signal,
               "reason": result.divergence.reason},
           "rms_pos_err_last10s": result.metrics["rms_pos_err_last10s"],
           "peak_v_commanded": _peak(d["v"][before]), "peak_w_commanded": _peak(w[before]),
           "peak_v_achieved": _peak(d["v_achieved"][before]) if "v_achieved" in d else None,
           "peak_w_achieved": _peak(w_a[before]) if "w_achieved" in d else None,
           "peak_wheel_speed": (max(_peak(d["wheel_speed_R"][before]) or 0.0,
                                    _peak(d["wheel_speed_L"][before]) or 0.0)
                                if "wheel_speed_R" in d else None),
           "peak_torque": (max(_peak(d["torque_R"][before]) or 0.0,
                               _peak(d["torque_L"][before]) or 0.0) if "torque_R" in d else None),
           "compensation_gain": gain, "alpha": alpha, "loop_gain": loop,
           "first": {"t": d["t"][:shown].tolist(), "w": _clean(w[:shown]),
                     "w_achieved": _clean(w_a[:shown]), "v": _clean(d["v"][:shown])},
           "path": {c: _clean(d[c][path]) for c in ("x", "y", "x_d", "y_d")}}
    return row


def _clean(values) -> list:
    return [float(v) if math.isfinite(v) else None for v in values]


def real_plant_study(progress=None) -> dict:
    """Every law on every plant (MuJoCo's rows say so when it is not installed)."""
    rows, missing = [], None
    for name in LAWS:
        for plant in PLANT_KINDS:
            if progress:
                progress(name, plant)
            try:
                rows.append(run_row(name, plant))
            except MissingExtra as exc:
                missing = str(exc)
    return {"rows": rows, "mujoco_missing": missing, "windup_samples": WINDUP_SAMPLES}


def write_real_plants(out: Path, progress=None) -> Path:
    """``out/real_plants.json``: :func:`real_plant_study`."""
    return write_json(Path(out) / "real_plants.json", real_plant_study(progress))
