"""wmrgen.verify and ``wmrgen verify``: each law's Lyapunov claim per configuration.

The verdicts as they come out: the nominal r = 0 BFLBC is proved; r != 0 and
the disturbance each yield a certified counterexample; the conventional BC
(eq 5), checked against its own Kanayama candidate, is proved too (it used to
be checked against eq (14), whose cross term has no sign). A law defined in
this file, registered as a plug-in, is verified the same way.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import wmrgen.model._registry as registry
from wmrgen.cli import main
from wmrgen.model import LAW_GROUP, LAWS, SQUARE, Candidate, Law, Sector, Term
from wmrgen.model.laws import ConventionalBackstepping
from wmrgen.model._lyapunov import lyapunov
from wmrgen.scenario import Scenario, load_scenario
from wmrgen.sim import simulate
from wmrgen.spec import POSITIVE, Parameter
from wmrgen.errors import ArgumentError
from wmrgen.verify import (GAIN_SPREAD, NEAR_EQUILIBRIUM, OBSERVER_BOUND, OBSERVER_BOUND_SLACK,
                           VARIABLES, BoxRange, Configuration, ObserverBound, Setting, check_box,
                           check_identity, configurations, default_box, estimation_error_bound,
                           observer_bound_excess, observer_identity, observer_rows, table_header,
                           table_row, vdot_function, verify, verify_configuration,
                           write_verdicts)
from tiers import slow

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

#: V_dot re-evaluated (graph vs compiled plant, normaliser and compensation + numpy
#: laws and hand kinematics) agrees up to rounding relative to the sum of the
#: |terms| (which cancel).
VDOT_RTOL = 1e-10
#: The observer error bound uses d' from central differences (error ~ dt^2 |d'''| / 6)
#: and its sup on the grid only, and d_hat carries RK4's O(dt^4) error; the worst
#: excess seen on 0.05 s windows is ~2e-7 m/s.
ESTIMATE_TOL = 1e-5
#: Random points of the box per configuration for the V_dot cross-check.
N_RANDOM = 20

BFLBC = Configuration()
POINT = Configuration(law="point", r=1.0)  # its nominal setting: r on a box around 1
R1 = Configuration(r=1.0)
BC = Configuration(law="bc")
COMPOSITE = Configuration(law="bflbc", ndob=True, r=1.0, disturbance=True)

#: (configuration, identity, certificate, has a counterexample, candidate)
EXPECTED = [
    pytest.param(BFLBC, "proved", "proved", False, "eq (14)", id="bflbc-nominal"),
    pytest.param(R1, "remainder", "failed", True, "eq (14)", id="bflbc-r1"),
    pytest.param(Configuration(disturbance=True), "remainder", "failed", True, "eq (14)",
                 id="bflbc-disturbed"),
    # changed on purpose: BC against its own (Kanayama) candidate is proved
    pytest.param(BC, "proved", "proved", False, "Kanayama, weight 1/k2", id="bc-nominal"),
    pytest.param(COMPOSITE, "remainder", "failed", True, "eq (14)", id="composite"),
]
CONFIGURATIONS = [p.values[0] for p in EXPECTED]
FAILING = [c for c in CONFIGURATIONS if c not in (BFLBC, BC)]


@pytest.fixture(scope="module")
def boxes():
    return {config: default_box(Scenario(), config) for config in CONFIGURATIONS}


@pytest.fixture(scope="module")
def box(boxes):
    return boxes[BFLBC]


@pytest.fixture(scope="module")
def verdicts(boxes):
    return {config: verify_configuration(config, boxes[config]) for config in CONFIGURATIONS}


def rotation(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def law_input(library, config: Configuration, p: dict) -> np.ndarray:
    """u of eq (6) or eq (5) in numpy, with the compiled normaliser and compensation."""
    e_D, e_L, e_theta = p["e_D"], p["e_L"], p["e_theta"]
    if config.law == "bflbc":
        n = library.normaliser(e_D, p["normaliser.E"], p["normaliser.slope"])
        ramp = 1 - math.exp(-p["t"] / p["gains.T"])
        u = np.array([p["gains.kD"] * ramp * n + p["v_r"] * math.cos(e_theta),
                      p["w_r"] + p["gains.kL"] * p["v_r"] * e_L
                      + p["gains.ktheta"] * math.sin(e_theta)])
    else:
        u = np.array([p["gains.k1"] * e_D + p["v_r"] * math.cos(e_theta),
                      p["w_r"] + p["gains.k2"] * p["v_r"] * e_L
                      + p["gains.k3"] * p["v_r"] * math.sin(e_theta)])
    if config.ndob:
        theta = p["theta_d"] - e_theta
        u = u + library.compensation(theta, np.array([p["d_hat_x"], p["d_hat_y"]]), config.r,
                                     np.array([p["observer.C[0]"], p["observer.C[1]"]]))
    return u


def vdot_through_library(library, config: Configuration, p: dict) -> tuple[float, float]:
    """(V_dot, sum of |terms|) at point ``p`` from the compiled plant, normaliser and
    compensation, numpy laws, and the error kinematics differentiated by hand
    (reference at the origin); V weighted by kL (eq 14) or k2 (Kanayama)."""
    e = np.array([p["e_D"], p["e_L"], p["e_theta"]])
    theta = p["theta_d"] - p["e_theta"]
    position = -rotation(theta) @ e[:2]
    pose = np.array([*position, theta])
    u = law_input(library, config, p)
    x_dot, y_dot, theta_dot = library.plant(pose, u, config.r, 1.0 if config.disturbance else 0.0)
    # e_D = c dx + s dy, e_L = -s dx + c dy with (dx, dy) = desired - position
    dx_dot = p["v_r"] * math.cos(p["theta_d"]) - x_dot
    dy_dot = p["v_r"] * math.sin(p["theta_d"]) - y_dot
    c, s = math.cos(theta), math.sin(theta)
    e_D_dot = theta_dot * p["e_L"] + c * dx_dot + s * dy_dot
    e_L_dot = -theta_dot * p["e_D"] - s * dx_dot + c * dy_dot
    e_theta_dot = p["w_r"] - theta_dot
    weight = p["gains.kL"] if config.law == "bflbc" else p["gains.k2"]
    terms = np.array([p["e_D"] * e_D_dot, p["e_L"] * e_L_dot,
                      math.sin(p["e_theta"]) * e_theta_dot / weight])
    return float(terms.sum()), float(np.abs(terms).sum())


@pytest.mark.parametrize(("config", "identity", "certificate", "has_counterexample", "candidate"),
                         EXPECTED)
def test_verdict(verdicts, config, identity, certificate, has_counterexample, candidate):
    verdict = verdicts[config]
    assert (verdict.identity, verdict.certificate) == (identity, certificate)
    assert verdict.lyapunov == candidate
    assert (verdict.remainder is None) == (identity == "proved")
    assert (verdict.counterexample is not None) == has_counterexample
    assert (verdict.near is not None) == has_counterexample


@pytest.mark.parametrize("config", FAILING, ids=lambda c: c.label)
def test_counterexample_is_real(verdicts, boxes, library, config):
    box = boxes[config]
    names = Setting(config).names
    for hit in (verdicts[config].counterexample, verdicts[config].near):
        assert set(hit.point) == set(names)
        assert all(box[n][0] <= v <= box[n][1] for n, v in hit.point.items())
        assert hit.vdot_interval[0] > 0
        graph = float(vdot_function(config)(*[hit.point[n] for n in names])[0])
        independent, scale = vdot_through_library(library, config, hit.point)
        assert graph > 0 and independent > 0
        assert abs(graph - hit.vdot) <= VDOT_RTOL * scale
        assert abs(independent - hit.vdot) <= VDOT_RTOL * scale


@pytest.mark.parametrize("config", FAILING, ids=lambda c: c.label)
def test_near_equilibrium_counterexample_is_near(verdicts, config):
    point = verdicts[config].near.point
    assert all(abs(point[k]) <= NEAR_EQUILIBRIUM for k in ("e_D", "e_L", "e_theta"))


def test_explained_terms_add_up(verdicts):
    """At r = 1 the part of V_dot outside eq (19) is -e_L w, w of eq (6)."""
    verdict = verdicts[R1]
    hit = verdict.counterexample
    assert set(verdict.terms) == {"closed form: e_D n(e_D)", "closed form: sin^2(e_theta)",
                                  "remainder (not in the closed form)"}
    assert sum(verdict.terms.values()) == pytest.approx(hit.vdot, rel=VDOT_RTOL)
    p = hit.point
    w = p["w_r"] + p["gains.kL"] * p["v_r"] * p["e_L"] + p["gains.ktheta"] * math.sin(p["e_theta"])
    scale = sum(abs(v) for v in verdict.terms.values())
    assert abs(verdict.terms["remainder (not in the closed form)"] - (-p["e_L"] * w)) \
        <= VDOT_RTOL * scale


def reject_constant(name):
    raise ValueError(f"verify.json holds {name}, which strict JSON has not")


def test_verify_json_layout(verdicts, tmp_path):
    path = tmp_path / "sub" / "verify.json"
    assert write_verdicts(list(verdicts.values()), path) == path
    written = json.loads(path.read_text(), parse_constant=reject_constant)
    assert len(written) == len(verdicts)
    for entry, verdict in zip(written, verdicts.values()):
        assert {"config", "lyapunov", "identity", "remainder", "certificate", "certificate_steps",
                "box", "counterexample", "counterexample_near_equilibrium"} <= set(entry)
        assert {"law", "ndob", "r", "disturbance", "label"} <= set(entry["config"])
        assert entry["config"]["law"] == verdict.config.law
        assert entry["config"]["ndob"] is verdict.config.ndob
        assert entry["config"]["r"] == verdict.config.r
        assert entry["config"]["disturbance"] == ("paper" if verdict.config.disturbance else "none")
        assert entry["config"]["label"] == verdict.config.label
        assert entry["lyapunov"] == verdict.lyapunov
        assert entry["identity"] in ("proved", "remainder")
        assert entry["certificate"] in ("proved", "failed")
        assert entry["certificate_steps"] == verdict.certificate_steps
        assert (entry["remainder"] is None) == (entry["identity"] == "proved")
        assert entry["remainder"] is None or isinstance(entry["remainder"], str)
        assert set(entry["box"]) == set(Setting(verdict.config).names)
        assert all(len(bounds) == 2 for bounds in entry["box"].values())
        ce = entry["counterexample"]
        assert (ce is None) == (verdict.counterexample is None)
        if ce is not None:
            assert {"point", "vdot", "vdot_interval", "terms"} <= set(ce)
            assert ce["vdot"] > 0 and set(ce["point"]) == set(Setting(verdict.config).names)
            assert ce["vdot_interval"][0] > 0
            near = entry["counterexample_near_equilibrium"]
            assert near["vdot"] > 0 and "terms" not in near


def test_table_rows(verdicts):
    header = table_header().split()
    assert header[:4] == ["configuration", "V", "identity", "certificate"]
    row = table_row(verdicts[BC]).splitlines()
    assert row == [f"{'bc r=0 nominal':<26} {'Kanayama, weight 1/k2':<22} {'proved':<10} "
                   f"{'proved':<12} none (proved on box)"]
    lines = table_row(verdicts[R1]).splitlines()
    assert lines[0].split()[:7] == ["bflbc", "r=1", "nominal", "eq", "(14)", "remainder", "failed"]
    assert "V_dot = " in lines[0] and " > 0 at e_D=" in lines[0]
    assert lines[1].startswith(f"    near E = 0 (|e| <= {NEAR_EQUILIBRIUM:g}): V_dot = ")
    assert lines[2] == f"    V_dot - closed form = {verdicts[R1].remainder}"


def test_long_remainder_is_cut_in_the_table(verdicts):
    remainder = verdicts[COMPOSITE].remainder
    (line,) = [x for x in table_row(verdicts[COMPOSITE]).splitlines()
               if x.startswith("    V_dot - closed form = ")]
    assert len(remainder) > 160
    assert line.endswith(f"... ({len(remainder)} characters, see verify.json)")


@slow  # two whole verifies
def test_verify_runs_the_paper_laws_first_then_the_scenarios():
    """Each law's nominal setting first (the point law's at r = 1, on a box of r), then
    the scenarios'; each against its own candidate, then the paper's eq (14); after
    each configuration's rows, its findings (equilibrium, heading, bound)."""
    rows = []
    scenario = load_scenario(SCENARIOS / "circle_proposed.toml")
    found = verify([scenario], progress=rows.append)
    assert [(v.config, v.lyapunov) for v in found] == [
        (BFLBC, "eq (14)"), (BC, "Kanayama, weight 1/k2"), (BC, "eq (14)"),
        (POINT, "|eps|^2 / 2, point C"), (POINT, "eq (14)"), (COMPOSITE, "eq (14)")]
    assert [v.own for v in found] == [True, True, False, True, False, True]
    table = [r for r in rows if not r.startswith(" ")]
    assert table == [table_row(v) for v in found]
    findings = [r for r in rows if r.startswith("    e = 0 held by some input: ")]
    assert len(findings) == 4 and len(rows) == len(found) + 4
    assert [v.config for v in verify([], progress=None)] == [BFLBC, BC, BC, POINT, POINT]


@slow  # a whole verify with a box override
def test_verify_applies_the_override_where_the_name_exists():
    """An override names one configuration's inputs; other configurations ignore it."""
    found = verify([], box_override={"e_D": (-5.0, 5.0), "gains.k1": (1.0, 2.0)}, progress=None)
    by_law = {v.config.law: v for v in found}
    assert by_law["bflbc"].box["e_D"] == by_law["bc"].box["e_D"] == (-5.0, 5.0)
    assert by_law["bc"].box["gains.k1"] == (1.0, 2.0)
    assert "gains.k1" not in by_law["bflbc"].box


def test_default_box_spreads_the_scenario_values():
    scenario = Scenario().with_values({"gains.kD": 2.0, "observer.C": [1.0, 0.5]})
    box = default_box(scenario, COMPOSITE)
    assert box["gains.kD"] == pytest.approx((2.0 * (1 - GAIN_SPREAD), 2.0 * (1 + GAIN_SPREAD)))
    assert box["observer.C[1]"] == pytest.approx((0.5 * (1 - GAIN_SPREAD), 0.5 * (1 + GAIN_SPREAD)))
    assert set(box) == set(Setting(COMPOSITE).names)
    assert [c for c, _ in configurations([scenario])] == [BFLBC, BC, POINT, COMPOSITE]


@pytest.mark.parametrize(("change", "match"), [
    ({"e_D": None}, "the box lacks e_D"),
    ({"eD": (-5.0, 5.0)}, r"box eD: unknown name \(known: e_D, e_L, .*gains\.kD"),
    # changed on purpose: the rule of every range NAME=LO:HI (the CLI's --box too), one message
    ({"e_D": (-math.inf, math.inf)}, "box e_D: need finite LO <= HI, got -inf:inf"),
    ({"e_L": (5.0, 1.0)}, "box e_L: need finite LO <= HI, got 5.0:1.0"),
    ({"gains.kL": (0.0, 1.0)}, r"box gains.kL: must stay > 0, got \(0.0, 1.0\)"),  # low end
    ({"gains.kL": (-2.0, -1.0)}, r"box gains.kL: must stay > 0, got \(-2.0, -1.0\)"),  # both
    ({"gains.T": (-1.0, 1.0)}, r"box gains.T: must stay > 0"),
    ({"gains.kD": (-1.0, 1.0)}, r"box gains.kD: must stay >= 0"),
    ({"normaliser.E": (0.4, 1.0), "normaliser.slope": (4.0, 5.0)},
     r"box normaliser.E, normaliser.slope: must keep E \* slope >= 2 \(fails at \(0.4, 4.0\)\)"),
    # only one corner of the (E, slope) rectangle leaves the domain: still refused
    ({"normaliser.E": (0.45, 1.0), "normaliser.slope": (4.0, 5.0)},
     r"E \* slope >= 2 \(fails at \(0.45, 4.0\)\)"),
    ({"t": (-1.0, 0.0)}, r"box t: must stay >= 0"),
], ids=["missing", "unknown", "infinite", "lo>hi", "kL-low-end", "kL-both-ends", "T<=0",
        "kD<0", "E*slope<2", "E*slope-one-corner", "t<0"])
def test_check_box_errors(box, change, match):
    """Each refusal is the library's ArgumentError (a ValueError), naming verify and the
    range."""
    bad = {k: v for k, v in {**box, **change}.items() if v is not None}
    with pytest.raises(ArgumentError, match="^verify: .*" + match):
        check_box(bad, BFLBC)
    with pytest.raises(ArgumentError, match="^verify: .*" + match):
        verify_configuration(BFLBC, bad)


def test_check_box_accepts_a_corner_on_the_boundary(box):
    """E slope = 2 exactly at the worst corner is inside the domain (n'(0) = 1 reachable)."""
    check_box({**box, "normaliser.E": (0.5, 1.0), "normaliser.slope": (4.0, 5.0)}, BFLBC)


@pytest.mark.parametrize("config", CONFIGURATIONS, ids=lambda c: c.label)
def test_default_box_is_accepted(boxes, config):
    check_box(boxes[config], config)


def test_box_of_another_law_is_refused(boxes):
    with pytest.raises(ArgumentError, match="the box lacks gains.k1, gains.k2, gains.k3"):
        check_box(boxes[BFLBC], BC)


def test_a_box_name_no_configuration_has_is_an_argument_error():
    with pytest.raises(ArgumentError, match=r"^verify: box e_d: unknown name \(known: .*e_D"):
        verify([], box_override={"e_d": (-5.0, 5.0)}, progress=None)


def test_the_command_shows_what_verify_raised_and_relabels_nothing(tmp_path, monkeypatch):
    """An internal fault of verify (here a ValueError) is not turned into a one-line
    scenario error: it propagates as the fault it is."""
    import wmrgen.verify as verifying

    def broken(*args, **kwargs):
        raise ValueError("an internal fault")

    monkeypatch.setattr(verifying, "verify", broken)
    with pytest.raises(ValueError, match="^an internal fault$"):
        main(["verify", "--out", str(tmp_path), str(SCENARIOS / "circle_proposed.toml")])
    assert not (tmp_path / "verify.json").exists()


def test_observer_identity():
    assert observer_identity() is True


@pytest.fixture(scope="module")
def circle_run(library):
    return simulate(load_scenario(SCENARIOS / "circle_proposed.toml"), library)


@pytest.mark.parametrize(("start", "length"), [(0.0, None), (4.97, 0.05), (10.0, 2.0), (30.0, None)],
                         ids=["whole-run", "0.05s@4.97", "2s@10", "from-30s"])
def test_estimation_error_stays_below_the_bound(circle_run, start, length):
    """The bound of e' = -L e - d', restarted at ``start`` (it holds from any t0)."""
    assert circle_run.scenario["time.control"] == "continuous"
    t = circle_run.t
    window = (t >= start - 1e-9) & (t <= (t[-1] if length is None else start + length) + 1e-9)
    d = np.c_[circle_run.d_x, circle_run.d_y][window]
    d_hat = np.c_[circle_run.d_hat_x, circle_run.d_hat_y][window]
    error, bound = estimation_error_bound(t[window] - t[window][0], d, d_hat,
                                          circle_run.scenario["observer.L"])
    assert np.all(error <= bound + ESTIMATE_TOL), (error - bound).max()


def test_observer_bound_excess_of_the_run(circle_run):
    assert observer_bound_excess(circle_run) <= OBSERVER_BOUND_SLACK


def test_observer_bound_on_runs_gives_a_verdict_per_run(circle_run):
    """The check the command used to make itself: the library's, with its slack and verdict."""
    excess = observer_bound_excess(circle_run)
    held = ObserverBound()
    assert ObserverBound.applies(circle_run.scenario) and held.check("circle_proposed", circle_run)
    assert held.as_dict() == {"bound": OBSERVER_BOUND, "slack": OBSERVER_BOUND_SLACK, "runs": [
        {"scenario": "circle_proposed", "worst_excess": excess, "verdict": "holds"}]}
    strict = ObserverBound(slack=-1.0)  # the bound to be kept with 1 m/s to spare: violated
    assert not strict.check("circle_proposed", circle_run)
    assert strict.runs[0]["verdict"] == "VIOLATED"
    assert strict.rows() == [f"observer on a run of circle_proposed: {OBSERVER_BOUND} VIOLATED "
                             f"(worst excess {excess:.2e} m/s, slack -1)"]
    zoh = circle_run.scenario.with_values({"time.control": "zoh"})
    assert not ObserverBound.applies(zoh)  # the bound of the continuous observer only
    assert not ObserverBound.applies(circle_run.scenario.with_values({"disturbance.model": "none"}))


@slow  # two whole verifies; the bound's own checks above run fast
def test_verify_checks_the_observer_bound_on_the_runs_it_is_given(circle_run):
    scenario = circle_run.scenario
    found = verify([scenario], progress=None, run=lambda s: circle_run)
    checked = [v for v in found if v.findings.observer is not None]
    assert checked and {v.config for v in checked} == {COMPOSITE}
    assert checked[0].findings.observer.runs == [{
        "scenario": "circle_proposed", "worst_excess": observer_bound_excess(circle_run),
        "verdict": "holds"}]
    assert observer_rows(found) == checked[0].findings.observer.rows()  # once per configuration
    assert checked[0].as_dict()["observer_bound"] == checked[0].findings.observer.as_dict()
    without_runs = verify([scenario], progress=None)
    assert all(v.findings.observer is None for v in without_runs) and not observer_rows(without_runs)


@slow  # two whole verifies
def test_box_override_from_text_and_from_python_is_the_same():
    text = verify([], box_override=[BoxRange.parse("e_D=-5:5"), BoxRange.parse("e_D=-4:4")],
                  progress=None)
    plain = verify([], box_override={"e_D": (-4.0, 4.0)}, progress=None)  # the later range wins
    assert [v.box for v in text] == [v.box for v in plain]
    assert all(v.box["e_D"] == (-4.0, 4.0) for v in plain)
    with pytest.raises(ArgumentError, match=r"box e_D: need finite LO <= HI, got 5\.0:1\.0"):
        verify([], box_override={"e_D": (5.0, 1.0)}, progress=None)
    with pytest.raises(ArgumentError, match=r"box e_D must be \(low, high\), got 5\.0"):
        verify([], box_override={"e_D": 5.0}, progress=None)


@slow  # verify of every configuration; the verdicts run in the fast tier
def test_cli_verify_prints_the_table_and_writes_json(tmp_path, capsys):
    assert main(["verify", "--out", str(tmp_path), str(SCENARIOS / "circle_proposed.toml")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:4] == ["configuration", "V", "identity", "certificate"]
    assert lines[-4] == "observer: d_hat' = L (d - d_hat) on the generated ndob_rate graph: proved"
    assert lines[-3].startswith("  (for any input u the observer reads")
    assert lines[-2].startswith("observer on a run of circle_proposed:") and " holds " in lines[-2]
    rows = [(line[:26].strip(), line[27:49].strip(), line[50:].split()[:2])
            for line in lines[1:-4] if not line.startswith(" ")]
    remainders = [line for line in lines if line.startswith("    V_dot - closed form = ")]
    assert len(remainders) == 1 and "see verify.json" in remainders[0]  # the composite law's
    # changed on purpose: each law against its own candidate and the paper's eq (14);
    # bc is proved against its own (Kanayama) candidate, the point law against |eps|^2 / 2
    assert rows == [("bflbc r=0 nominal", "eq (14)", ["proved", "proved"]),
                    ("bc r=0 nominal", "Kanayama, weight 1/k2", ["proved", "proved"]),
                    ("bc r=0 nominal", "eq (14)", ["no", "claim"]),
                    ("point r=1 nominal", "|eps|^2 / 2, point C", ["proved", "proved"]),
                    ("point r=1 nominal", "eq (14)", ["no", "claim"]),
                    ("bflbc+ndob r=1 disturbed", "eq (14)", ["remainder", "failed"])]
    assert out.count("refutes a proof with the paper's V for this law, not its stability") == 2
    assert lines[-1] == f"wrote {tmp_path / 'verify.json'}"
    written = json.loads((tmp_path / "verify.json").read_text(), parse_constant=reject_constant)
    assert [(e["config"]["label"], e["lyapunov"]) for e in written] == [r[:2] for r in rows]
    # the observer's bound on the run, as printed: in verify.json with its slack and verdict
    bound = written[-1]["observer_bound"]
    assert (bound["bound"], bound["slack"]) == (OBSERVER_BOUND, OBSERVER_BOUND_SLACK)
    assert [(r["scenario"], r["verdict"]) for r in bound["runs"]] == [("circle_proposed", "holds")]
    assert f"(worst excess {bound['runs'][0]['worst_excess']:.2e} m/s" in lines[-2]
    assert all(e["observer_bound"] is None for e in written[:-1])  # nominal: no run of theirs
    paper = written[-1]["equilibrium"]
    assert paper["by_scenario"]["circle_proposed"]["on_box"] == "nowhere"  # no law can
    assert paper["condition"] == "-w_r + tanh(w_r)/5 = 0"


# exit codes changed on purpose: a box outside the model's domain is a run error (1),
# a malformed or empty --box a command-line mistake (2, with the usage)
@pytest.mark.parametrize(("box_item", "code", "start", "message"), [
    ("e_D=5:1", 2, "usage: wmrgen verify", "--box 'e_D=5:1': need finite LO <= HI"),
    ("gains.kL=-1:1", 1, "wmrgen: error:", "verify: box gains.kL: must stay > 0"),
    ("nonsense", 2, "usage: wmrgen verify",
     "wmrgen verify: error: --box 'nonsense': expected NAME=LO:HI"),
    ("e_D=1", 2, "usage: wmrgen verify", "--box 'e_D=1': expected NAME=LO:HI"),
    ("e_D=a:b", 2, "usage: wmrgen verify", "--box 'e_D=a:b': LO and HI must be numbers"),
])
def test_cli_verify_bad_box(tmp_path, capsys, box_item, code, start, message):
    exit_code = main(["verify", "--out", str(tmp_path), "--box", box_item,
                      str(SCENARIOS / "circle_proposed.toml")])
    err = capsys.readouterr().err
    assert exit_code == code
    assert message in err and err.startswith(start)
    assert "Traceback" not in err
    assert not (tmp_path / "verify.json").exists()


@pytest.mark.parametrize("config", CONFIGURATIONS, ids=lambda c: c.label)
def test_vdot_graph_matches_library_at_random_points(boxes, library, config, rng):
    """The V_dot graph (AD of the posture error) against the compiled plant, normaliser
    and compensation with numpy laws and hand-derived error kinematics, at random
    points of the box."""
    box, names = boxes[config], Setting(config).names
    assert names[:len(VARIABLES)] == list(VARIABLES)
    vdot = vdot_function(config)
    points = [{n: float(rng.uniform(*box[n])) for n in names} for _ in range(N_RANDOM)]
    graph = np.array([float(vdot(*[p[n] for n in names])[0]) for p in points])
    independent, scale = np.array([vdot_through_library(library, config, p) for p in points]).T
    assert np.all(np.abs(graph - independent) <= VDOT_RTOL * np.maximum(scale, 1.0))


# -- a law defined here, registered as a plug-in ------------------------------

K1, K2, K3 = ConventionalBackstepping.parameters
SATURATION = Parameter("gains.saturation", 0.5, "m", "level of the saturated forward feedback",
                       "test", POSITIVE, symbol="a")


def saturated(x, a):
    """a tanh(x / a): odd, increasing, slope 1 at 0, |.| < a."""
    return a * ca.tanh(x / a)


def kanayama(c):
    return lyapunov(c.e, c.p[K2])


def saturated_claim(c):
    """V' = -k1 e_D sat(e_D) - (k3 / k2) v_r sin^2 e_theta."""
    p, e_D = c.p, c.e[0]
    return [Term("e_D sat(e_D)", -p[K1], e_D * saturated(e_D, p[SATURATION]),
                 Sector("e_D", lambda x: saturated(x, p[SATURATION]))),
            Term("v_r sin^2(e_theta)", -p[K3] / p[K2] * c.ref.v_r, ca.sin(c.e[2]) ** 2,
                 SQUARE)]


def unsaturated_claim(c):
    """The same law claimed as if unsaturated (-k1 e_D^2): a wrong claim."""
    p = c.p
    return [Term("e_D^2", -p[K1], c.e[0] ** 2, SQUARE),
            Term("v_r sin^2(e_theta)", -p[K3] / p[K2] * c.ref.v_r, ca.sin(c.e[2]) ** 2,
                 SQUARE)]


class SaturatedBackstepping(Law):
    """v = k1 a tanh(e_D / a) + v_r cos e_theta, w as in eq (5)."""

    name = "satbc"
    description = "conventional backstepping with a saturated forward feedback (test)"
    parameters = (K1, K2, K3, SATURATION)
    candidates = (Candidate("Kanayama, weight 1/k2", kanayama, saturated_claim),)

    def control(self, c):
        p, e = c.p, c.e
        return ca.vertcat(p[K1] * saturated(e[0], p[SATURATION]) + c.ref.v_r * c.cos_e,
                          c.ref.w_r + p[K2] * c.ref.v_r * e[1] + p[K3] * c.ref.v_r * c.sin_e)


class WronglyClaimed(SaturatedBackstepping):
    name = "satbc-wrong"
    candidates = (Candidate("Kanayama, weight 1/k2", kanayama, unsaturated_claim),)


class EntryPoint:
    """What the registry reads of an importlib.metadata entry point."""

    def __init__(self, obj):
        self.name, self.value, self._obj = obj.name, f"tests:{obj.__name__}", obj

    def load(self):
        return self._obj


@pytest.fixture
def plugin_laws(monkeypatch):
    """SaturatedBackstepping and WronglyClaimed installed in the entry-point group
    wmrgen.laws for one test (the registry reloads its plug-ins)."""
    points = [EntryPoint(SaturatedBackstepping), EntryPoint(WronglyClaimed)]
    monkeypatch.setattr(registry, "entry_points",
                        lambda group: points if group == LAW_GROUP else [])
    monkeypatch.setattr(LAWS, "_all", None)
    assert {"satbc", "satbc-wrong"} <= set(LAWS.names())


def test_plugin_law_is_verified(plugin_laws):
    scenario = Scenario(name="saturated", values={
        "controller.law": "satbc", "controller.ndob": False, "disturbance.model": "none",
        "robot.r": 0.0, "gains.saturation": 0.8})
    rows = []
    found = verify([scenario], progress=rows.append)
    assert [v.config for v in found] == [BFLBC, BC, BC, POINT, POINT, Configuration(law="satbc"),
                                         Configuration(law="satbc")]
    verdict = found[-2]  # its own candidate; the last row is the paper's eq (14)
    steps = verdict.certificate_steps
    assert (verdict.identity, verdict.certificate) == ("proved", "proved"), steps
    assert verdict.lyapunov == "Kanayama, weight 1/k2"
    assert verdict.remainder is None and verdict.counterexample is None
    assert verdict.box["gains.saturation"] == pytest.approx((0.8 * (1 - GAIN_SPREAD),
                                                             0.8 * (1 + GAIN_SPREAD)))
    assert verdict.certificate_steps[0].startswith("factor e_D sat(e_D) >= 0: f odd (symbolic)")
    assert rows[-3] == (f"{'satbc r=0 nominal':<26} {'Kanayama, weight 1/k2':<22} "
                        f"{'proved':<10} {'proved':<12} none (proved on box)")


def test_plugin_law_with_a_wrong_claim_is_caught(plugin_laws):
    """Claiming -k1 e_D^2 for the saturated law: the identity fails with the exact
    remainder -k1 e_D (a tanh(e_D / a) - e_D); V_dot <= 0 still, so no counterexample."""
    config = Configuration(law="satbc-wrong")
    box = {**default_box(Scenario(), BC), "gains.saturation": (0.4, 0.6)}
    verdict = verify_configuration(config, box)
    assert (verdict.identity, verdict.certificate) == ("remainder", "failed")
    assert verdict.certificate_steps == ["the identity does not hold: no closed form to certify"]
    assert verdict.counterexample is None
    result = check_identity(config)
    assert verdict.remainder == str(result.remainder)
    by_name = {x.name: x for x in result.remainder.free_symbols}
    a, k1, e_D = by_name["a"], by_name["k1"], by_name["e_D"]
    assert sp.expand(result.remainder - (-k1 * e_D * (a * sp.tanh(e_D / a) - e_D))) == 0


TIME_LIKE = Parameter("gains.tau", 1.0, "1/s", "a gain whose symbol is the time's", "test",
                      POSITIVE, symbol="t")


class TimeSymbolLaw(SaturatedBackstepping):
    """Its gain's symbol is ``t``; its claim uses the time t where the gain belongs."""

    name = "timesym"
    parameters = (K1, K2, K3, TIME_LIKE)

    def control(self, c):
        return ca.vertcat(c.p[TIME_LIKE] * c.e[0] + c.ref.v_r * c.cos_e,
                          c.ref.w_r + c.p[K2] * c.ref.v_r * c.e[1] + c.p[K3] * c.ref.v_r * c.sin_e)


def time_for_gain_claim(c):
    """-t e_D^2 - (k3 / k2) v_r sin^2: right with the gain, wrong with the time."""
    return [Term("e_D^2", -c.t, c.e[0] ** 2, SQUARE),
            Term("v_r sin^2(e_theta)", -c.p[K3] / c.p[K2] * c.ref.v_r, ca.sin(c.e[2]) ** 2,
                 SQUARE)]


def test_a_parameter_symbol_equal_to_a_variable_name_stays_a_separate_symbol(monkeypatch):
    """sympy symbols are made by name: the gain printed 't' must not merge with the time."""
    points = [EntryPoint(TimeSymbolLaw)]
    monkeypatch.setattr(registry, "entry_points", lambda group: points if group == LAW_GROUP else [])
    monkeypatch.setattr(LAWS, "_all", None)
    config = Configuration(law="timesym")
    wrong = check_identity(config, Candidate("Kanayama", kanayama, time_for_gain_claim))
    assert wrong.claimed and not wrong.proved
    assert {"gains_tau", "t"} <= {s.name for s in wrong.remainder.free_symbols}


# -- the box's v_r and w_r come from the path ------------------------------------------

#: Min and max of v_r, w_r on the same grid: AD of the graph against closed forms.
PROFILE_RTOL = 1e-12


def _lemniscate_speeds(s: Scenario, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gerono: x = cx + a sin u, y = cy + a sin u cos u, u = omega t + phi."""
    a, w = s["path.half_width"], s["path.omega"]
    u = w * t + s["path.phase"]
    dx, dy = a * w * np.cos(u), a * w * np.cos(2 * u)
    ddx, ddy = -a * w**2 * np.sin(u), -2 * a * w**2 * np.sin(2 * u)
    return np.hypot(dx, dy), (dx * ddy - dy * ddx) / (dx**2 + dy**2)


def _wave_speeds(s: Scenario, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = 5 + t, y = 10 + 2 sin(t / 2) (scenarios/expression_wave.toml)."""
    assert (s["path.x"], s["path.y"]) == ("5 + t", "10 + 2*sin(0.5*t)")
    dy, ddy = np.cos(0.5 * t), -0.5 * np.sin(0.5 * t)
    return np.hypot(1.0, dy), ddy / (1.0 + dy**2)


@pytest.mark.parametrize("name, speeds", [("lemniscate_proposed", _lemniscate_speeds),
                                          ("lemniscate_conventional", _lemniscate_speeds),
                                          ("expression_wave", _wave_speeds)])
def test_the_box_takes_v_r_and_w_r_from_the_path_over_its_horizon(name, speeds):
    from wmrgen.sim._reference_check import PROFILE_POINTS
    from wmrgen.verify._verify import configuration_of

    s = load_scenario(SCENARIOS / f"{name}.toml")
    t = np.linspace(0.0, s["time.t_end"], min(s.n_steps + 1, PROFILE_POINTS))
    v_r, w_r = speeds(s, t)
    box = default_box(s, configuration_of(s))
    for got, expected in ((box["v_r"], v_r), (box["w_r"], w_r)):
        scale = np.max(np.abs(expected))
        assert got == pytest.approx((expected.min(), expected.max()), rel=0,
                                    abs=PROFILE_RTOL * scale)


def test_a_configuration_on_several_paths_gets_the_hull_of_their_boxes():
    from wmrgen.verify._verify import configuration_of

    runs = [load_scenario(SCENARIOS / f"{n}.toml") for n in ("circle_proposed",
                                                            "lemniscate_proposed",
                                                            "waypoints_loop")]
    config = configuration_of(runs[0])
    assert all(configuration_of(s) == config for s in runs)
    boxes = [default_box(s, config) for s in runs]
    hull = dict(configurations(runs))[config]
    for name in ("v_r", "w_r"):
        assert hull[name] == (min(b[name][0] for b in boxes), max(b[name][1] for b in boxes))
    assert boxes[0]["v_r"] == pytest.approx((2.0, 2.0))  # the paper's circle: R |omega|
    assert hull["v_r"][0] < 1.0 < hull["v_r"][1]  # the slower paths widen it


@slow  # the circle and the line run in the tests above
@pytest.mark.parametrize("name", ["lemniscate_proposed", "waypoints_loop", "expression_wave",
                                  "lemniscate_conventional"])
def test_verify_runs_on_every_path_kind(name, tmp_path, capsys):
    assert main(["verify", "--out", str(tmp_path), str(SCENARIOS / f"{name}.toml")]) == 0
    written = json.loads((tmp_path / "verify.json").read_text(), parse_constant=reject_constant)
    config = written[-1]
    s = load_scenario(SCENARIOS / f"{name}.toml")
    law = s.structure.law + ("+ndob" if s.structure.compensate else "")
    assert config["config"]["label"].startswith(law + " r=1")
    assert config["counterexample"]["vdot"] > 0  # r = 1: the paper's claim fails on any path
    lo, hi = config["box"]["v_r"]
    assert lo < hi and lo <= config["counterexample"]["point"]["v_r"] <= hi  # on this path


def test_the_bounded_composite_laws_command_bound_holds_over_1000_runs_on_the_box():
    """The a-priori bound of the paper's law with the bounded estimate (verify's
    intervals over the box) against the peaks of 1000 runs whose gains, compensation
    gains and initial poses are drawn inside that box."""
    import wmrgen
    from wmrgen._locations import bundled_scenarios
    from wmrgen.model._observer import D_MAX
    from wmrgen.verify._input_bound import input_bound
    from wmrgen.verify._verify import configuration_of, default_box
    scenario = load_scenario(bundled_scenarios() / "circle_proposed_bounded.toml")
    config = configuration_of(scenario)
    assert config.bounded and config.ndob
    box = default_box(scenario, config)
    bound = input_bound(config, box)
    assert bound.proved, bound.steps
    assert box["d_hat_x"] == (-box[D_MAX.key][1], box[D_MAX.key][1])
    vary = {key: box[key] for key in ("gains.kD", "gains.kL", "gains.ktheta", "observer.C[0]",
                                       "observer.C[1]")}
    # initial errors well inside the box's |e_D|, |e_L| <= 20 m (the path: radius 2 m at (15, 15))
    vary.update({"robot.initial_pose[0]": (5.0, 25.0), "robot.initial_pose[1]": (5.0, 25.0)})
    result = wmrgen.sweep(scenario, vary, n=1000, seed=3, threads=2)
    peaks = np.stack([result.metrics["peak_abs_v"], result.metrics["peak_abs_w"]], axis=1)
    # a run whose |w| passes 10 x its initial scale is judged diverged and the sweep keeps
    # no peaks for it: those runs (a few %) are run again whole, one by one
    flagged = np.flatnonzero(result.metrics["status"] == "diverged")
    assert len(flagged) <= 50
    for i in flagged:
        run = wmrgen.simulate(scenario.with_values(dict(zip(vary, result.values[i]))),
                              allow_divergence=True)
        assert np.all(np.isfinite(run.v)) and run.t[-1] == pytest.approx(scenario["time.t_end"])
        peaks[i] = np.max(np.abs(run.v)), np.max(np.abs(run.w))
    assert np.all(np.isfinite(peaks))
    assert np.max(peaks[:, 0]) <= bound.v_max and np.max(peaks[:, 1]) <= bound.w_max
    print(f"bound |v| <= {bound.v_max:.4g}, |w| <= {bound.w_max:.4g}; the 1000 runs' peaks "
          f"{np.max(peaks[:, 0]):.4g}, {np.max(peaks[:, 1]):.4g}")
