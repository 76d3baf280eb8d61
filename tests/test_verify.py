"""wmrgen.verify and ``wmrgen verify``: Theorem 1 per configuration.

The verdicts as they come out: the nominal r = 0 BFLBC is proved; r != 0 and
the disturbance each yield a certified counterexample; the conventional BC
(eq 5) passes the identity with its own closed form but its cross term has no
sign, so it too has a certified counterexample.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.error_dynamics import GAINS, VARIABLES, Configuration, vdot_function
from wmrgen.parameters import Scenario
from wmrgen.verify import (check_box, default_box, estimation_error_bound, observer_identity,
                           verify_configuration, write_json)

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

#: V_dot re-evaluated (graph vs compiled plant and laws + hand kinematics)
#: agrees up to rounding relative to the sum of the |terms| (which cancel).
VDOT_RTOL = 1e-10
#: The observer error bound uses d' from central differences (error ~ dt^2 |d'''| / 6)
#: and its sup on the grid only, and d_hat carries RK4's O(dt^4) error; the worst
#: excess seen on 0.05 s windows is ~2e-7 m/s.
ESTIMATE_TOL = 1e-5
#: Random points of the box per configuration for the V_dot cross-check.
N_RANDOM = 20

#: (configuration, identity, certificate, has a counterexample)
EXPECTED = [
    pytest.param(Configuration(), "proved", "proved", False, id="bflbc-nominal"),
    pytest.param(Configuration(r=1.0), "remainder", "failed", True, id="bflbc-r1"),
    pytest.param(Configuration(disturbance=True), "remainder", "failed", True, id="bflbc-disturbed"),
    pytest.param(Configuration(law="bc"), "proved", "failed", True, id="bc-nominal"),
    pytest.param(Configuration(law="bflbc", ndob=True, r=1.0, disturbance=True),
                 "remainder", "failed", True, id="composite"),
]
CONFIGURATIONS = [p.values[0] for p in EXPECTED]


@pytest.fixture(scope="module")
def box():
    return default_box(Scenario())


@pytest.fixture(scope="module")
def verdicts(box):
    return {config: verify_configuration(config, box) for config in CONFIGURATIONS}


def rotation(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def vdot_through_library(library, config: Configuration, p: dict) -> tuple[float, float]:
    """(V_dot, sum of |terms|) at point ``p`` from the compiled plant, normaliser and
    laws, with the error kinematics differentiated by hand (reference at the origin)."""
    e = np.array([p["e_D"], p["e_L"], p["e_theta"]])
    theta = p["theta_d"] - p["e_theta"]
    position = -rotation(theta) @ e[:2]
    pose = np.array([*position, theta])
    if config.law == "bflbc":
        n = library.normaliser(p["e_D"], p["E"], p["slope"])
        u = library.bflbc_law(p["t"], e, n, p["v_r"], p["w_r"], p["kD"], p["kL"], p["ktheta"], p["T"])
    else:
        u = library.bc_law(e, p["v_r"], p["w_r"], p["k1"], p["k2"], p["k3"])
    if config.ndob:
        u = u + library.compensation(theta, np.array([p["d_hat_x"], p["d_hat_y"]]), config.r,
                                     p["cx"], p["cy"])
    x_dot, y_dot, theta_dot = library.plant(pose, u, config.r, 1.0 if config.disturbance else 0.0)
    # e_D = c dx + s dy, e_L = -s dx + c dy with (dx, dy) = desired - position
    dx_dot = p["v_r"] * math.cos(p["theta_d"]) - x_dot
    dy_dot = p["v_r"] * math.sin(p["theta_d"]) - y_dot
    c, s = math.cos(theta), math.sin(theta)
    e_D_dot = theta_dot * p["e_L"] + c * dx_dot + s * dy_dot
    e_L_dot = -theta_dot * p["e_D"] - s * dx_dot + c * dy_dot
    e_theta_dot = p["w_r"] - theta_dot
    terms = np.array([p["e_D"] * e_D_dot, p["e_L"] * e_L_dot,
                      math.sin(p["e_theta"]) * e_theta_dot / p["kL"]])
    return float(terms.sum()), float(np.abs(terms).sum())


@pytest.mark.parametrize(("config", "identity", "certificate", "has_counterexample"), EXPECTED)
def test_verdict(verdicts, config, identity, certificate, has_counterexample):
    verdict = verdicts[config]
    assert (verdict.identity, verdict.certificate) == (identity, certificate)
    assert (verdict.remainder is None) == (identity == "proved")
    assert (verdict.counterexample is not None) == has_counterexample


@pytest.mark.parametrize("config", [c for c in CONFIGURATIONS if c != Configuration()],
                         ids=lambda c: c.label)
def test_counterexample_is_real(verdicts, box, library, config):
    hit = verdicts[config].counterexample
    assert set(hit.point) == set(VARIABLES + GAINS)
    assert all(box[n][0] <= v <= box[n][1] for n, v in hit.point.items())
    assert hit.vdot_interval[0] > 0
    graph = float(vdot_function(config)(*[hit.point[n] for n in VARIABLES + GAINS])[0])
    independent, scale = vdot_through_library(library, config, hit.point)
    assert graph > 0 and independent > 0
    assert abs(graph - hit.vdot) <= VDOT_RTOL * scale
    assert abs(independent - hit.vdot) <= VDOT_RTOL * scale


def test_explained_terms_add_up(verdicts):
    verdict = verdicts[Configuration(law="bc")]
    assert sum(verdict.terms.values()) == pytest.approx(verdict.counterexample.vdot, rel=VDOT_RTOL)
    assert abs(verdict.terms["remainder (not in the closed form)"]) < VDOT_RTOL * verdict.counterexample.vdot


def test_verify_json_layout(verdicts, tmp_path):
    path = tmp_path / "sub" / "verify.json"
    write_json(list(verdicts.values()), path)
    written = json.loads(path.read_text())
    assert len(written) == len(verdicts)
    for entry, verdict in zip(written, verdicts.values()):
        assert {"config", "identity", "remainder", "certificate", "box", "counterexample"} <= set(entry)
        assert {"law", "ndob", "r", "disturbance"} <= set(entry["config"])
        assert entry["config"]["law"] == verdict.config.law
        assert entry["config"]["ndob"] is verdict.config.ndob
        assert entry["config"]["r"] == verdict.config.r
        assert entry["config"]["disturbance"] == ("paper" if verdict.config.disturbance else "none")
        assert entry["identity"] in ("proved", "remainder")
        assert entry["certificate"] in ("proved", "failed")
        assert (entry["remainder"] is None) == (entry["identity"] == "proved")
        assert entry["remainder"] is None or isinstance(entry["remainder"], str)
        assert all(len(bounds) == 2 for bounds in entry["box"].values())
        ce = entry["counterexample"]
        assert (ce is None) == (verdict.counterexample is None)
        if ce is not None:
            assert {"point", "vdot"} <= set(ce)
            assert ce["vdot"] > 0 and set(ce["point"]) == set(VARIABLES + GAINS)


@pytest.mark.parametrize(("change", "match"), [
    ({"e_D": None}, "the box lacks e_D"),
    ({"e_L": (5.0, 1.0)}, "box e_L: lower bound 5.0 above upper bound 1.0"),
    ({"kL": (0.0, 1.0)}, r"box kL: must stay > 0"),
    ({"T": (-1.0, 1.0)}, r"box T: must stay > 0"),
    ({"E": (0.4, 1.0), "slope": (4.0, 5.0)}, r"E \* slope must stay >= 2"),
    ({"t": (-1.0, 0.0)}, r"box t: must stay >= 0"),
], ids=["missing", "lo>hi", "kL<=0", "T<=0", "E*slope<2", "t<0"])
def test_check_box_errors(box, change, match):
    bad = {k: v for k, v in {**box, **change}.items() if v is not None}
    with pytest.raises(ValueError, match=match):
        check_box(bad)
    with pytest.raises(ValueError, match=match):
        verify_configuration(Configuration(), bad)


def test_default_box_is_accepted(box):
    check_box(box)


def test_check_box_rejects_unknown_names(box):
    with pytest.raises(ValueError, match="eD"):
        check_box({**box, "eD": (-5.0, 5.0)})


def test_check_box_rejects_infinite_bounds(box):
    with pytest.raises(ValueError, match="e_D"):
        check_box({**box, "e_D": (-math.inf, math.inf)})


def test_observer_identity():
    assert observer_identity() is True


@pytest.fixture(scope="module")
def circle_run(library):
    return wmrgen.simulate(wmrgen.load_scenario(SCENARIOS / "circle_proposed.toml"), library)


@pytest.mark.parametrize(("start", "length"), [(0.0, None), (4.97, 0.05), (10.0, 2.0), (30.0, None)],
                         ids=["whole-run", "0.05s@4.97", "2s@10", "from-30s"])
def test_estimation_error_stays_below_the_bound(circle_run, start, length):
    """The bound of e' = -L e - d', restarted at ``start`` (it holds from any t0)."""
    assert circle_run.scenario.time.control == "continuous"
    t = circle_run.t
    window = (t >= start - 1e-9) & (t <= (t[-1] if length is None else start + length) + 1e-9)
    d = np.c_[circle_run.d_x, circle_run.d_y][window]
    d_hat = np.c_[circle_run.d_hat_x, circle_run.d_hat_y][window]
    error, bound = estimation_error_bound(t[window] - t[window][0], d, d_hat,
                                          circle_run.scenario.observer.L)
    assert np.all(error <= bound + ESTIMATE_TOL), (error - bound).max()


def test_cli_verify_prints_the_table_and_writes_json(tmp_path, capsys):
    assert main(["verify", "--out", str(tmp_path), str(SCENARIOS / "circle_proposed.toml")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:3] == ["configuration", "identity", "certificate"]
    assert lines[-3] == "observer: d_hat' = L (d - d_hat) on the generated ndob_rate graph: proved"
    assert lines[-2].startswith("observer on a run of circle_proposed:") and " holds " in lines[-2]
    rows = {line[:32].strip(): line[32:].split()[:2] for line in lines[1:-3]
            if not line.startswith(" ")}
    remainders = [line for line in lines if line.startswith("    V_dot - closed form = ")]
    assert len(remainders) == 1 and "see verify.json" in remainders[0]  # the composite law's
    assert rows == {"bflbc r=0 nominal": ["proved", "proved"],
                    "bc r=0 nominal": ["proved", "failed"],
                    "bflbc+ndob r=1 disturbed": ["remainder", "failed"]}
    assert lines[-1] == f"wrote {tmp_path / 'verify.json'}"
    written = json.loads((tmp_path / "verify.json").read_text())
    assert [entry["config"]["label"] for entry in written] == list(rows)


@pytest.mark.parametrize(("box_item", "message"), [
    ("e_D=5:1", "verify: box e_D: lower bound 5.0 above upper bound 1.0"),
    ("nonsense", "--box 'nonsense': expected NAME=LO:HI"),
    ("e_D=1", "--box 'e_D=1': expected NAME=LO:HI"),
])
def test_cli_verify_bad_box(tmp_path, capsys, box_item, message):
    code = main(["verify", "--out", str(tmp_path), "--box", box_item,
                 str(SCENARIOS / "circle_proposed.toml")])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.startswith("wmrgen: error:")
    assert "Traceback" not in err
    assert not (tmp_path / "verify.json").exists()


@pytest.mark.parametrize("config", CONFIGURATIONS, ids=lambda c: c.label)
def test_vdot_graph_matches_library_at_random_points(box, library, config, rng):
    """The V_dot graph (AD of the posture error) against the compiled plant and laws
    with hand-derived error kinematics, at random points of the box."""
    vdot = vdot_function(config)
    points = [{n: float(rng.uniform(*box[n])) for n in VARIABLES + GAINS} for _ in range(N_RANDOM)]
    graph = np.array([float(vdot(*[p[n] for n in VARIABLES + GAINS])[0]) for p in points])
    independent, scale = np.array([vdot_through_library(library, config, p) for p in points]).T
    assert np.all(np.abs(graph - independent) <= VDOT_RTOL * np.maximum(scale, 1.0))
