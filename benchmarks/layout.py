"""The parameter layout of the hand-written baselines (hand_written.c, numpy_batch.py).

Both baselines keep one flat vector covering both laws and both path shapes,
as a person writing the model by hand would; this builds it from a scenario.
"""

from __future__ import annotations

import numpy as np

NAMES = ("r", "k1", "k2", "k3", "kD", "kL", "ktheta", "T", "E", "slope", "L", "cx", "cy",
         "disturbance_scale", "use_bflbc", "compensate", "path_x0", "path_y0", "path_vx",
         "path_vy", "path_radius", "path_omega", "path_phase", "dt")


def hand_vector(scenario) -> np.ndarray:
    s = scenario.structure
    line = s.path == "line"
    x0, y0 = scenario["path.start"] if line else scenario["path.center"]
    vx, vy = scenario["path.velocity"] if line else (0.0, 0.0)
    radius, omega, phase = ((0.0, 0.0, 0.0) if line else
                            (scenario["path.radius"], scenario["path.omega"], scenario["path.phase"]))
    cx, cy = scenario["observer.C"]
    values = {"r": scenario["robot.r"], "k1": scenario["gains.k1"], "k2": scenario["gains.k2"],
              "k3": scenario["gains.k3"], "kD": scenario["gains.kD"], "kL": scenario["gains.kL"],
              "ktheta": scenario["gains.ktheta"], "T": scenario["gains.T"],
              "E": scenario["normaliser.E"], "slope": scenario["normaliser.slope"],
              "L": scenario["observer.L"], "cx": cx, "cy": cy,
              "disturbance_scale": scenario["disturbance.scale"] if s.slip else 0.0,
              "use_bflbc": float(s.law == "bflbc"), "compensate": float(s.compensate),
              "path_x0": x0, "path_y0": y0, "path_vx": vx, "path_vy": vy, "path_radius": radius,
              "path_omega": omega, "path_phase": phase, "dt": scenario["time.dt"]}
    return np.array([values[n] for n in NAMES], dtype=float)
