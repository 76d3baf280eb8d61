"""Regression: every bundled scenario reproduces the trajectories recorded before
the closed loop was assembled from components (issue: components as data).

``data/trajectories_before_components.json.gz`` holds every 40th grid point
(t = 0, 0.4, ..., 40 s) of each scenario's signals, written by the earlier,
monolithic graph. A run may drop a column its law does not compute; every
column it keeps must agree.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

import wmrgen

DATA = Path(__file__).parent / "data" / "trajectories_before_components.json.gz"
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Same arithmetic, reordered by the specialised graphs (one law, no 0 * x
#: terms): rounding differences grow over 4000 RK4 steps to ~1e-14 relative.
SNAPSHOT_ATOL = 1e-12


def _snapshot() -> dict:
    with gzip.open(DATA, "rt") as handle:
        return json.load(handle)


@pytest.mark.parametrize("name", sorted(_snapshot()))
def test_trajectory_matches_snapshot(name):
    recorded = _snapshot()[name]
    result = wmrgen.simulate(wmrgen.load_scenario(SCENARIOS / f"{name}.toml"))
    signals = result.as_dict()
    step = recorded["every"]
    for column, values in recorded["columns"].items():
        if column not in signals:
            continue
        np.testing.assert_allclose(signals[column][::step], values, rtol=0, atol=SNAPSHOT_ATOL,
                                   err_msg=f"{name}: column {column}")
