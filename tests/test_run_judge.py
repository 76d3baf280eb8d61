"""The Tracker's rule in the library's C (``wmrgen_reduce``, :class:`CompiledJudge`)
against the Tracker in numpy on the same signals: the same figures, status and
divergence (time, signal, value, reason), whether the run comes in one block or many."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen._metrics import Tracker
from wmrgen.sim._simulate import CompiledJudge, judged, signal_blocks

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Sums of squares over thousands of points, added in another order than numpy's
#: pairwise sum: ~1e-16 relative each, 1e-13 far above.
SUM_RTOL = 1e-13
#: Runs that end ok, that do not converge, that diverge (|w|, then not finite) and a
#: shaped command (whose scales include what the law asked for).
CASES = {  # name: (scenario, values, status)
    "ok": ("circle_proposed", {}, "ok"),
    "shaped": ("circle_proposed_shaped", {}, "ok"),
    "not converged": ("straight_conventional", {"gains.k1": 0.01, "gains.k2": 0.01,
                                                "gains.k3": 0.01, "time.t_end": 8.0},
                      "not converged"),
    "diverged": ("circle_conventional", {"gains.k1": 1e4, "time.t_end": 40.0, "time.dt": 0.1,
                                         "time.control": "zoh"}, "diverged"),
    "diverged in continuous mode": ("circle_proposed", {"gains.kL": 400.0, "time.t_end": 5.0},
                                    "diverged"),
}


def _both(scenario, block: int):
    library = wmrgen.load_library(scenario)
    names = scenario.assembly.signal_names
    tracker, judge = Tracker(scenario["time.t_end"]), CompiledJudge(scenario, library)
    for start, signals in signal_blocks(scenario, library, block=block):
        tracker.update({n: signals[:, i] for i, n in enumerate(names)}, signals)
        judge.update(start, signals)
    return judged(tracker), judged(judge)


@pytest.mark.parametrize("block", [100_000, 777], ids=["one block", "blocks of 777"])
@pytest.mark.parametrize("case", CASES)
def test_the_compiled_judge_is_the_tracker(case, block):
    name, values, status = CASES[case]
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml").with_values(values)
    (m_numpy, s_numpy, d_numpy), (m_c, s_c, d_c) = _both(scenario, block)
    assert s_c == s_numpy == status
    assert d_c == d_numpy  # the same grid point, signal, value and reason, or both None
    for key, value in m_numpy.items():
        if value is None or "rms" not in key:
            assert m_c[key] == value, key  # maxima, first and last values: the same doubles
        else:
            assert m_c[key] == pytest.approx(value, rel=SUM_RTOL), key


def test_a_nan_is_named_by_its_signal():
    scenario = wmrgen.load_scenario(SCENARIOS / "circle_proposed.toml").with_values(
        {"time.t_end": 2.0})
    library = wmrgen.load_library(scenario)
    (_, signals), = signal_blocks(scenario, library)
    names = scenario.assembly.signal_names
    signals[120, names.index("d_hat_y")] = np.nan
    signals[121, names.index("v")] = np.inf
    tracker, judge = Tracker(2.0), CompiledJudge(scenario, library)
    tracker.update({n: signals[:, i] for i, n in enumerate(names)}, signals)
    judge.update(0, signals)
    (_, status, divergence), (_, _, expected) = judged(judge), judged(tracker)
    assert status == "diverged"
    assert (divergence.t, divergence.signal, divergence.reason) == (
        expected.t, expected.signal, expected.reason)
    assert divergence.signal == "d_hat_y" and np.isnan(divergence.value) and np.isnan(expected.value)
    assert divergence.reason == "not finite" and divergence.t == signals[120, 0]
