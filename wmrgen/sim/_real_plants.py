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
from .._locations import REAL_PLANTS_JSON, bundled_scenarios
from ..codegen import load_library
from ..errors import MissingExtra
from ..scenario import load_scenario
from ._simulate import simulate

#: The laws, as the bundled scenario files that run them from the paper's start.
LAWS = {"circle_proposed": "paper's law (BFLBC + NDOB)", "circle_conventional": "conventional BC",
        "circle_point": "point law + NDOB",
        "circle_proposed_bounded": "paper's law, estimate bounded (d_max = 1.05 m/s)",
        "circle_proposed_anti_windup": "paper's law, encoders + bounded estimate",
        "circle_point_anti_windup": "point law, encoders + bounded estimate",
        "circle_proposed_shaped": "paper's law, command shaped",
        "circle_point_shaped": "point law, command shaped",
        "circle_proposed_anti_windup_shaped": "paper's law, encoders + bounded estimate + "
                                              "command shaped"}
#: The remedies the targets judge (on MuJoCo), the variants run for each.
REMEDIES = ("circle_proposed_anti_windup", "circle_proposed_shaped",
            "circle_proposed_anti_windup_shaped", "circle_point_anti_windup",
            "circle_point_shaped")
#: The paper's law's remedies the targets hold to the kinematic plant's RMS.
PAPER_REMEDIES = ("circle_proposed_anti_windup", "circle_proposed_anti_windup_shaped")
#: The shaper's acceleration limits [rad/s^2] the study scans for SCANNED on MuJoCo (its
#: scenario takes 200 from this scan: a rate limit adds lag to the loop).
ACCEL_SCAN = (60.0, 100.0, 200.0, 1000.0)
SCANNED = "circle_proposed_anti_windup_shaped"
#: The variants that must all stay ok with a remedy on: the scenario's values changed.
VARIANTS = {"stiff grippy servos (kv = 200, mu = 10)": {"plant.servo_gain": 200.0,
                                                        "plant.friction": 10.0},
            "start on the path at rest": "on the path",
            "C = 0.5": {"observer.C": (0.5, 0.5)}, "C = 1.0": {"observer.C": (1.0, 1.0)},
            "C = 1.3": {"observer.C": (1.3, 1.3)},
            "L = 3": {"observer.L": 3.0}, "L = 28": {"observer.L": 28.0},
            "dt = 0.002 s": {"time.dt": 0.002}, "dt = 0.01 s": {"time.dt": 0.01}}
#: The targets' bounds: the paper's law's remedy on MuJoCo against the same law on the
#: kinematic plant, and the point law's own RMS.
RMS_RATIO_MAX = 1.5
POINT_RMS_MAX = 0.05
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


def on_the_path(scenario):
    """``scenario`` started at rest on its reference at t = 0 (pose (x_d, y_d, theta_d))."""
    kinematic = scenario.with_values({"plant.kind": "kinematic"})
    reference = load_library(kinematic).function("reference")
    x, y, theta = (float(np.ravel(v)[0]) for v in reference(np.array([0.0]),
                                                           kinematic.parameter_vector())[:3])
    return scenario.with_values({"robot.initial_pose": (x, y, theta)})


def variant_row(name: str, variant: str) -> dict:
    """The remedy ``name`` on MuJoCo with ``variant`` (:data:`VARIANTS`): status, RMS, peaks."""
    scenario = study_scenario(name, "mujoco")
    change = VARIANTS[variant]
    scenario = on_the_path(scenario) if change == "on the path" else scenario.with_values(change)
    return {"scenario": name, "variant": variant, **_judged(scenario)}


def scan_row(accel: float) -> dict:
    """:data:`SCANNED` on MuJoCo with the shaper's acceleration limit ``accel`` [rad/s^2]."""
    scenario = study_scenario(SCANNED, "mujoco").with_values(
        {"command.wheel_accel_max": accel})
    return {"scenario": SCANNED, "wheel_accel_max": accel, **_judged(scenario)}


def _judged(scenario) -> dict:
    """Status, divergence, RMS and peak wheel speed of one MuJoCo run."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = simulate(scenario, allow_divergence=True)
    d = result.as_dict()
    wheels = np.concatenate([d["wheel_speed_R"], d["wheel_speed_L"]])
    return {"status": result.status,
            "divergence": None if result.divergence is None else result.divergence.text(),
            "rms_pos_err_last10s": result.metrics["rms_pos_err_last10s"],
            "peak_wheel_speed": _peak(wheels),
            "wheel_speed_limit": float(scenario["plant.wheel_speed_max"])}


def real_plant_study(progress=None) -> dict:
    """Every law on every plant, and every remedy's variants on MuJoCo (MuJoCo's rows say
    so when it is not installed)."""
    rows, variants, missing = [], [], None
    for name in LAWS:
        for plant in PLANT_KINDS:
            if progress:
                progress(name, plant)
            try:
                rows.append(run_row(name, plant))
            except MissingExtra as exc:
                missing = str(exc)
    if missing is None:
        for name in REMEDIES:
            for variant in VARIANTS:
                if progress:
                    progress(name, f"mujoco, {variant}")
                variants.append(variant_row(name, variant))
    scan = []
    if missing is None:
        for accel in ACCEL_SCAN:
            if progress:
                progress(SCANNED, f"mujoco, command.wheel_accel_max = {accel:g}")
            scan.append(scan_row(accel))
    study = {"rows": rows, "variants": variants, "accel_scan": scan, "mujoco_missing": missing,
             "windup_samples": WINDUP_SAMPLES}
    study["targets"] = targets(study)
    return study


def _row(study: dict, name: str, plant: str) -> dict | None:
    return next((r for r in study["rows"] if r["scenario"] == name and r["plant"] == plant), None)


def _wheel_limit(name: str) -> float:
    return float(study_scenario(name, "mujoco")["plant.wheel_speed_max"])


def targets(study: dict) -> list[dict]:
    """The issue's targets on MuJoCo, each measured from the study's rows: target,
    required, measured, met (None where MuJoCo's rows are missing)."""
    out = []

    def add(target, required, measured, met):
        out.append({"target": target, "required": required, "measured": measured,
                    "met": met})

    if study["mujoco_missing"]:
        return out
    for name in PAPER_REMEDIES:
        paper, kinematic = _row(study, name, "mujoco"), _row(study, name, "kinematic")
        add(f"{LAWS[name]}: status", "ok", paper["status"], paper["status"] == "ok")
        rms, reference = paper["rms_pos_err_last10s"], kinematic["rms_pos_err_last10s"]
        ratio = None if rms is None or reference is None else rms / reference
        add(f"{LAWS[name]}: RMS over the last 10 s",
            f"<= {RMS_RATIO_MAX:g} x the kinematic plant's ({reference:.3g} m)",
            "n/a" if ratio is None else f"{rms:.3g} m ({ratio:.2f} x)",
            ratio is not None and ratio <= RMS_RATIO_MAX)
    for name in ("circle_point_anti_windup", "circle_point_shaped"):
        row = _row(study, name, "mujoco")
        rms = row["rms_pos_err_last10s"]
        add(f"{LAWS[name]}: status, RMS", f"ok, <= {POINT_RMS_MAX:g} m",
            f"{row['status']}, " + ("n/a" if rms is None else f"{rms:.3g} m"),
            row["status"] == "ok" and rms is not None and rms <= POINT_RMS_MAX)
    for name in REMEDIES:
        row, limit = _row(study, name, "mujoco"), _wheel_limit(name)
        peak = row["peak_wheel_speed"]
        stable = row["divergence"] is None or "MuJoCo" not in row["divergence"]["reason"]
        add(f"{LAWS[name]}: peak wheel speed, MuJoCo stable",
            f"<= {limit:g} rad/s (plant.wheel_speed_max), no instability",
            ("n/a" if peak is None else f"{peak:.3g} rad/s") + ("" if stable else ", unstable"),
            peak is not None and peak <= limit and stable)
    for name in REMEDIES:
        mine = [v for v in study["variants"] if v["scenario"] == name]
        failed = [v for v in mine if v["status"] != "ok"]
        add(f"{LAWS[name]}: every variant ok", f"ok in all {len(mine)} variants",
            "all ok" if not failed else "; ".join(
                f"{v['variant']}: {v['status']}" + (f" ({v['rms_pos_err_last10s']:.3g} m)"
                                                     if v["rms_pos_err_last10s"] else "")
                for v in failed), not failed)
    return out


def write_real_plants(out: Path, progress=None) -> Path:
    """``out/real_plants.json``: :func:`real_plant_study`."""
    return write_json(Path(out) / REAL_PLANTS_JSON, real_plant_study(progress))
