"""The reproduction report, end to end on the real scenarios.

Every file in scenarios/ is simulated on the compiled code of its structure and
written with ``write_run``; ``write_reproduction`` then makes the figures and
reports. The tests recompute every claim's evidence from the saved
``trajectory.csv`` files (not through wmrgen.paper or wmrgen's metrics), and
check each verdict against the thresholds the report module exports. Each
claim's logic is also checked on synthetic runs built to land in each branch.
"""

from __future__ import annotations

import inspect
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import wmrgen.paper._ablations as ablations
import wmrgen.paper._claims as checks
import wmrgen.paper._inconsistencies as findings
import wmrgen.paper._report as report
import wmrgen.paper._theorem as theorem
from wmrgen.cli import main
from wmrgen.errors import RunError
from wmrgen.paper import CIRCLE, CONVENTIONAL, STRAIGHT, write_reproduction
from wmrgen.paper._claims import (ACCURATE_RMS, CLAIMED_PEAK_V, CONTINUITY_STEP,
                                  NORMALISED_MATCH, TRACKING_FRACTION, ZERO_AT_START)
from wmrgen.paper._measures import CONVERGED
from wmrgen.scenario import Scenario, load_scenario
from wmrgen.sim import (METRIC_DEFINITIONS, RunFolder, compute_metrics, load_run, simulate,
                        write_run)
from wmrgen.verify import Configuration, own_candidate, verify, write_verdicts
from tiers import exhaustive, slow

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
SCENARIO_FILES = sorted(SCENARIO_DIR.glob("*.toml"))
PAPER_RUNS = (STRAIGHT, CIRCLE, CONVENTIONAL)
#: Ablations the report module quotes as evidence: they run the full 40 s like the paper's three.
EVIDENCE_RUNS = ("straight_proposed_no_disturbance", "straight_proposed_c_identity",
                 "circle_proposed_no_disturbance", "circle_bflbc_r0_no_disturbance",
                 "circle_bflbc_no_ndob_no_disturbance")
#: The other runs the report reads by name (the findings beyond the paper: the other
#: laws, with and without slip, sampled): full length as well, since the report grades
#: only a run that is its bundled scenario (test_the_report_reads_by_name_exactly_...).
GRADED_RUNS = ("circle_conventional_no_disturbance", "circle_point", "circle_point_no_disturbance",
               "circle_point_zoh", "straight_conventional", "straight_conventional_no_disturbance",
               "straight_point", "straight_point_no_disturbance")
FULL_LENGTH = PAPER_RUNS + EVIDENCE_RUNS + GRADED_RUNS
#: Horizon [s] of the other scenarios, where the point is only that they run.
SHORT_T_END = 1.0
CLAIM_IDS = [f"C{i}" for i in range(1, 9)]
#: Longest first; "not shown": a part the data measures but cannot show (C1's continuity).
VERDICT_KINDS = ("holds only when", "does not hold", "not shown", "holds", "not yet checked")

#: Evidence recomputed here vs report.json: same doubles (CSV written with %.17g
#: round-trips exactly) through the same arithmetic, so only summation order and
#: JSON's shortest repr can differ: a few ulp.
EVIDENCE_RTOL = 1e-12
#: Absolute floor for evidence that is itself ~0 (errors of 1e-13 m after convergence).
EVIDENCE_ATOL = 1e-15
#: Grid times are accumulated sums of dt = 0.01: a window edge such as t = 30 s may be
#: off by ~1e-12 s; any slack far below dt / 2 selects the same grid points.
WINDOW_SLACK = 1e-6
#: Short runs end at SHORT_T_END up to the same accumulated rounding [s].
TIME_ATOL = 1e-9
#: The "last 10 s" of the steady-state metrics, and the observer's settling time [s].
LAST_WINDOW = 10.0
OBSERVER_SETTLE = 10.0


# ------------------------------------------------------------------ the runs

def scenario_of(path: Path) -> Scenario:
    """The scenario of ``path``, shortened to SHORT_T_END unless the report quotes it."""
    scenario = load_scenario(path)
    if scenario.name not in FULL_LENGTH:
        scenario = scenario.with_values({"time.t_end": SHORT_T_END})
    return scenario


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    """(directory, paths written by write_reproduction) after running every scenario,
    each on the compiled library of its own structure."""
    out = tmp_path_factory.mktemp("reproduction")
    for path in SCENARIO_FILES:
        scenario = scenario_of(path)
        result = simulate(scenario)
        assert result.backend == "compiled", "the test machine needs a C compiler"
        write_run(result, out / scenario.name)
    return out, write_reproduction(out)


@pytest.fixture(scope="module")
def out(reproduction) -> Path:
    return reproduction[0]


@pytest.fixture(scope="module")
def report_json(out) -> dict:
    return json.loads((out / "report.json").read_text())


@pytest.fixture(scope="module")
def claims(report_json) -> dict[str, dict]:
    return {c["claim"]: c for c in report_json["claims"]}


def read_csv(path: Path) -> dict[str, np.ndarray]:
    header = path.read_text().split("\n", 1)[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return dict(zip(header, data.T))


@pytest.fixture(scope="module")
def runs(out) -> dict[str, dict[str, np.ndarray]]:
    """Every saved run, read back from its trajectory.csv."""
    return {p.parent.name: read_csv(p) for p in sorted(out.glob("*/trajectory.csv"))}


@pytest.fixture(scope="module")
def values(out) -> dict[str, dict]:
    """The values every saved run records in its scenario.json."""
    return {p.parent.name: json.loads(p.read_text())["values"]
            for p in sorted(out.glob("*/scenario.json"))}


# ------------------------------------------------------------------ every scenario file

def test_full_length_runs_are_exactly_the_scenarios_the_report_quotes():
    quoted = {name for module in (checks, findings, ablations)
              for name in re.findall(r'"([a-z0-9_]+)"', inspect.getsource(module))}
    shipped = {p.stem for p in SCENARIO_FILES}
    assert set(FULL_LENGTH) <= shipped
    # every ablation the report names runs the full 40 s, and none is run long for nothing
    assert quoted & shipped == set(EVIDENCE_RUNS)


def test_the_report_reads_by_name_exactly_the_full_length_runs(out, monkeypatch):
    """The runs a claim reads by name (each checked to be its bundled scenario) are the
    ones run full length here; the others run SHORT_T_END, only to show that they run."""
    from wmrgen.paper import _runs
    from wmrgen.paper._report import build_report

    read, real = set(), _runs.GradedRuns.__getitem__
    monkeypatch.setattr(_runs.GradedRuns, "__getitem__",
                        lambda self, name: read.add(name) or real(self, name))
    build_report(_runs.load_runs(out), _runs.load_verify(out))
    assert read == set(FULL_LENGTH)


#: The cases of test_scenario_file_loads_runs_and_is_saved in the fast tier: one per law
#: and one on a real plant's options (the others repeat the same check).
SAVED_FAST = {"circle_proposed", "circle_conventional", "circle_point_shaped"}


@pytest.mark.parametrize("path", exhaustive({p.stem: p for p in SCENARIO_FILES}, SAVED_FAST))
def test_scenario_file_loads_runs_and_is_saved(path, out, runs):
    scenario = scenario_of(path)
    assert scenario.name == path.stem
    t_end = load_scenario(path)["time.t_end"] if scenario.name in FULL_LENGTH else SHORT_T_END
    assert scenario["time.t_end"] == t_end
    names = scenario.assembly.signal_names
    # the columns are the structure's: only a BFLBC run has the normalised error
    assert ("e_D_norm" in names) == (scenario["controller.law"] == "bflbc")
    shaped = 4 if scenario["command.shaping"] else 0  # its two states and the law's demand
    assert len(names) == (19 if scenario["controller.law"] == "bflbc" else 18) + shaped
    directory = out / scenario.name
    for name in ("trajectory.csv", "trajectory.npz", "metrics.json"):
        assert (directory / name).stat().st_size > 0
    assert (directory / "trajectory.csv").read_text().split("\n", 1)[0] == ",".join(names)
    csv = runs[scenario.name]
    with np.load(directory / "trajectory.npz") as npz:
        assert set(npz.files) == set(names)
        for name in names:
            np.testing.assert_array_equal(csv[name], npz[name], err_msg=name)  # %.17g is exact
    t = csv["t"]
    assert len(t) == round(t_end / scenario.dt) + 1
    assert t[0] == 0.0 and math.isclose(t[-1], t_end, rel_tol=0, abs_tol=TIME_ATOL)
    assert all(np.all(np.isfinite(csv[name])) for name in names)
    metrics = json.loads((directory / "metrics.json").read_text())
    assert metrics["peak_abs_v"] == pytest.approx(np.max(np.abs(csv["v"])), rel=EVIDENCE_RTOL)
    assert metrics["v0"] == csv["v"][0] and metrics["w0"] == csv["w"][0]
    assert metrics["final_abs_e_D"] == pytest.approx(abs(csv["e_D"][-1]), rel=EVIDENCE_RTOL,
                                                     abs=EVIDENCE_ATOL)


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_load_run_rebuilds_the_scenario_of_every_folder(path, out, runs):
    loaded = load_run(out / path.stem)
    assert loaded.scenario == scenario_of(path)
    for name in loaded.names:
        np.testing.assert_array_equal(getattr(loaded, name), runs[path.stem][name], err_msg=name)


def _figures(report_json: dict) -> dict[str, float]:
    """Every figure of a report that metrics.json defines: the metrics table, the claims'
    and inconsistencies' evidence named after a metric, the beyond table's."""
    named = lambda key: key.rpartition(".")[2] in METRIC_DEFINITIONS
    found = {f"metrics.{run}.{k}": v for run, m in report_json["metrics"].items()
             for k, v in m.items()}
    for c in report_json["claims"]:
        found |= {f"{c['claim']}.{k}": v for k, v in c["evidence"].items() if named(k)}
    for item in report_json["inconsistencies"]:
        found |= {f"{item['where']}.{k}": v for k, v in item["evidence"].items() if named(k)}
    for row in report_json["beyond_table"]:
        found |= {f"beyond.{row['scenario']}.{k}": v for k, v in row.items() if k in
                  METRIC_DEFINITIONS}
    return found


def test_a_thinned_run_gives_the_report_the_full_grid_figures(tmp_path, capsys):
    """`wmrgen sim --every 10` keeps a tenth of the points: the report's figures are still
    those of every grid point (metrics.json), the same as with `--every 1`."""
    files = [str(SCENARIO_DIR / f"{name}.toml") for name in PAPER_RUNS]
    built = {}
    for every in (1, 10):
        out = tmp_path / f"every{every}"
        assert main(["sim", *files, "--out", str(out), "--every", str(every)]) == 0
        built[every] = report.build_report(report.load_runs(out))
    full, thinned = _figures(built[1]), _figures(built[10])
    assert len(full) > 3 * len(METRIC_DEFINITIONS)  # the metrics table and the claims' figures
    assert thinned == full
    # recomputed from the thinned samples, the figures would differ
    circle = report.load_runs(tmp_path / "every10")[CIRCLE]
    assert compute_metrics(circle.signals)["rms_pos_err_last10s"] != \
        full[f"C3.{CIRCLE}.rms_pos_err_last10s"]


# ------------------------------------------------------------------ report.json structure

def verdict_kind(verdict: str) -> str:
    return next(kind for kind in VERDICT_KINDS if verdict.startswith(kind))


def test_report_json_lists_the_eight_claims_in_order(report_json):
    assert [c["claim"] for c in report_json["claims"]] == CLAIM_IDS
    for c in report_json["claims"]:
        assert {"claim", "verdict", "evidence", "figures"} <= set(c)
        assert isinstance(c["verdict"], str) and isinstance(c["figures"], list)
        assert isinstance(c["evidence"], dict)


@pytest.mark.parametrize("claim", CLAIM_IDS)
def test_verdict_vocabulary_and_evidence_are_numbers(claims, claim):
    c = claims[claim]
    allowed = VERDICT_KINDS if claim == "C8" else VERDICT_KINDS[:-1]
    assert any(c["verdict"].startswith(kind) for kind in allowed), c["verdict"]
    for key, value in c["evidence"].items():
        assert isinstance(key, str) and key
        # no nulls: a run that never settles has `<run>.settled` = 0.0 and no settling time
        assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, value)
        assert math.isfinite(value), (key, value)
        if key.endswith(".settled"):
            assert value in (0.0, 1.0), (key, value)
            run = key[:-len(".settled")]
            assert (f"{run}.settling_time_s" in c["evidence"]) == (value == 1.0), key
        if key.endswith(".settling_time_s"):
            assert c["evidence"][key[:-len(".settling_time_s")] + ".settled"] == 1.0, key


def test_thresholds_in_report_json_are_the_exported_ones(report_json):
    assert report_json["thresholds"] == {
        "CONVERGED": CONVERGED, "ZERO_AT_START": ZERO_AT_START,
        "CONTINUITY_STEP": CONTINUITY_STEP, "ACCURATE_RMS": ACCURATE_RMS,
        "CLAIMED_PEAK_V": CLAIMED_PEAK_V,
        "TRACKING_FRACTION": TRACKING_FRACTION, "NORMALISED_MATCH": NORMALISED_MATCH}


def test_report_metrics_are_the_saved_metrics_of_every_run(report_json, out):
    assert set(report_json["metrics"]) == {p.stem for p in SCENARIO_FILES}
    for name, metrics in report_json["metrics"].items():
        assert metrics == json.loads((out / name / "metrics.json").read_text()), name


# ------------------------------------------------------------------ evidence, recomputed

def last_window(run):
    return run["t"] >= run["t"][-1] - LAST_WINDOW - WINDOW_SLACK


def after_settling(run):
    return run["t"] >= OBSERVER_SETTLE - WINDOW_SLACK


def worst_error(run):
    return np.maximum(np.maximum(np.abs(run["e_D"]), np.abs(run["e_L"])), np.abs(run["e_theta"]))


def settling_time(run):
    """First grid time from which all three errors stay below CONVERGED; None if never
    (report.json then has `<run>.settled` = 0.0 and no settling time)."""
    inside = worst_error(run) < CONVERGED
    if not inside[-1]:
        return None
    k = len(inside)
    while k > 0 and inside[k - 1]:
        k -= 1
    return float(run["t"][k])


def tail_errors(name, run):
    tail = last_window(run)
    evidence = {f"{name}.max_abs_{k}_last10s": float(np.max(np.abs(run[k][tail])))
                for k in ("e_D", "e_L", "e_theta")}
    settled = settling_time(run)
    evidence[f"{name}.settled"] = 0.0 if settled is None else 1.0
    if settled is not None:
        evidence[f"{name}.settling_time_s"] = settled
    return evidence


def converged(run):
    return float(np.max(worst_error(run)[last_window(run)])) < CONVERGED


def steepest_rate(run, key):
    """(max |d signal/dt| over the grid steps, the grid time starting that step [s])."""
    rates = np.abs(np.diff(run[key])) / np.diff(run["t"])
    peak = np.max(rates)
    return float(peak), float(run["t"][np.flatnonzero(rates == peak)[0]])


def rms_position_error(run):
    tail = last_window(run)
    return float(np.sqrt(np.mean(run["e_D"][tail] ** 2 + run["e_L"][tail] ** 2)))


def expect_c1(runs, values):
    """Continuity is only ever shown or not shown, smoothness not measured: "zero at the
    start" and peak |v| against eq (6)'s bound kD E + max v_r refute; else a step between
    samples above CONTINUITY_STEP of the peak leaves the claim not shown."""
    evidence, refuted, step = {}, False, 0.0
    for name in (STRAIGHT, CIRCLE):
        run = runs[name]
        evidence.update({f"{name}.v0": run["v"][0], f"{name}.w0": run["w"][0],
                         f"{name}.peak_abs_v": np.max(np.abs(run["v"])),
                         f"{name}.peak_abs_w": np.max(np.abs(run["w"])),
                         f"{name}.sample_interval_s": run["t"][1] - run["t"][0]})
        refuted |= abs(run["v"][0]) >= ZERO_AT_START or abs(run["w"][0]) >= ZERO_AT_START
        for key in ("v", "w"):
            rate, t = steepest_rate(run, key)
            evidence[f"{name}.max_abs_rate_{key}"] = rate
            evidence[f"{name}.t_of_max_rate_{key}_s"] = t
            evidence[f"{name}.max_step_{key}"] = np.max(np.abs(np.diff(run[key])))
            step = max(step, evidence[f"{name}.max_step_{key}"] / np.max(np.abs(run[key])))
        bound = (values[name]["gains.kD"] * values[name]["normaliser.E"]
                 + np.max(np.abs(run["v_r"])))
        evidence[f"{name}.bound_abs_v"] = bound
        refuted |= np.max(np.abs(run["v"])) > bound
    return evidence, ("does not hold" if refuted else
                      "not shown" if step > CONTINUITY_STEP else "holds")


def expect_c2(runs, values):
    names = (STRAIGHT, "straight_proposed_no_disturbance", "straight_proposed_c_identity")
    evidence = {k: v for name in names for k, v in tail_errors(name, runs[name]).items()}
    if converged(runs[STRAIGHT]):
        return tail_errors(STRAIGHT, runs[STRAIGHT]), "holds"
    if any(converged(runs[name]) for name in names[1:]):
        return evidence, "holds only when"
    return evidence, "does not hold"


def expect_c3(runs, values):
    proposed, conventional = rms_position_error(runs[CIRCLE]), rms_position_error(runs[CONVENTIONAL])
    evidence = {f"{CIRCLE}.rms_pos_err_last10s": proposed,
                f"{CONVENTIONAL}.rms_pos_err_last10s": conventional}
    good = proposed < ACCURATE_RMS and proposed < conventional
    return evidence, "holds" if good else "does not hold"


def expect_c4(runs, values):
    v, t = runs[CONVENTIONAL]["v"], runs[CONVENTIONAL]["t"]
    peak = np.max(np.abs(v))
    evidence = {f"{CONVENTIONAL}.peak_abs_v": peak, f"{CONVENTIONAL}.v0": v[0],
                f"{CONVENTIONAL}.t_of_peak_v_s": t[np.flatnonzero(np.abs(v) == peak)[0]]}
    return evidence, "holds" if peak > CLAIMED_PEAK_V else "does not hold"


def expect_c5(runs, values):
    run = runs[CIRCLE]
    tail = last_window(run)
    gap = np.max(np.abs(run["e_D_norm"] - run["e_D"])[tail])
    evidence = {f"{CIRCLE}.max_abs_e_D_norm_minus_e_D_last10s": gap,
                f"{CIRCLE}.max_abs_e_D_last10s": np.max(np.abs(run["e_D"][tail]))}
    if gap >= NORMALISED_MATCH:
        return evidence, "does not hold"
    return evidence, "holds" if converged(run) else "holds only when"


def expect_c6(runs, values):
    paper = {**tail_errors(CIRCLE, runs[CIRCLE]), **tail_errors(CONVENTIONAL, runs[CONVENTIONAL])}
    if converged(runs[CIRCLE]) and not converged(runs[CONVENTIONAL]):
        return paper, "holds"
    # only a failing verdict quotes the ablations that explain it
    for name in ("circle_proposed_no_disturbance", "circle_bflbc_no_ndob_no_disturbance",
                 "circle_bflbc_r0_no_disturbance"):
        paper.update(tail_errors(name, runs[name]))
    return paper, "does not hold"


def expect_c7(runs, values):
    run = runs[CIRCLE]
    after = after_settling(run)
    ex, ey = run["d_hat_x"] - run["d_x"], run["d_hat_y"] - run["d_y"]
    error = np.sqrt(ex ** 2 + ey ** 2)[after]
    peak = np.max(np.sqrt(run["d_x"] ** 2 + run["d_y"] ** 2)[after])
    c, s = np.cos(run["theta"]), np.sin(run["theta"])
    error_D, error_L = c * ex + s * ey, -s * ex + c * ey  # d_hat - d in the robot's D/L axes
    evidence = {f"{CIRCLE}.max_dhat_err_after10s": np.max(error),
                f"{CIRCLE}.peak_abs_d_after10s": peak,
                f"{CIRCLE}.max_abs_err_D_after10s": np.max(np.abs(error_D[after])),
                f"{CIRCLE}.max_abs_err_L_after10s": np.max(np.abs(error_L[after]))}
    return evidence, "holds" if np.max(error) / peak < TRACKING_FRACTION else "does not hold"


EXPECTED = {"C1": expect_c1, "C2": expect_c2, "C3": expect_c3, "C4": expect_c4,
            "C5": expect_c5, "C6": expect_c6, "C7": expect_c7}


@pytest.mark.parametrize("claim", sorted(EXPECTED))
def test_evidence_recomputed_from_saved_trajectories(claims, runs, values, claim):
    expected, _ = EXPECTED[claim](runs, values)
    reported = claims[claim]["evidence"]
    assert set(reported) == set(expected)
    for key, value in expected.items():
        assert math.isclose(reported[key], float(value), rel_tol=EVIDENCE_RTOL,
                            abs_tol=EVIDENCE_ATOL), (key, reported[key], float(value))


@pytest.mark.parametrize("claim", sorted(EXPECTED))
def test_verdict_follows_the_exported_thresholds(claims, runs, values, claim):
    _, kind = EXPECTED[claim](runs, values)
    assert verdict_kind(claims[claim]["verdict"]) == kind, claims[claim]["verdict"]


def test_c2_names_the_conditions_under_which_it_holds(claims, runs, values):
    """The conditions, and the line run's own setting, come from the recorded values."""
    verdict = claims["C2"]["verdict"]
    if verdict_kind(verdict) != "holds only when":
        pytest.skip(f"C2 verdict is {verdict!r}")
    for name, words in (("straight_proposed_no_disturbance", "the slip disturbance off"),
                        ("straight_proposed_c_identity", "C = I in eq (13)")):
        assert (f"with {words} ({name})" in verdict) == converged(runs[name]), (name, verdict)
    c = values[STRAIGHT]["observer.C"]
    assert c[0] == c[1] and f"C = {c[0]:g} I in eq (13) ({STRAIGHT})" in verdict, verdict


def test_c1_verdict_quotes_the_recomputed_numbers(claims, runs):
    verdict, circle = claims["C1"]["verdict"], runs[CIRCLE]
    rate, t = steepest_rate(circle, "w")
    for quoted in (f"peak |v| = {np.max(np.abs(circle['v'])):.3g} m/s",
                   f"peak |w| = {np.max(np.abs(circle['w'])):.3g} rad/s",
                   f"|dw/dt| = {rate:.3g} rad/s^2 at t = {t:.3g} s"):
        assert quoted in verdict, (quoted, verdict)
    if verdict_kind(verdict) == "does not hold":
        assert verdict.startswith("does not hold (zero at the start"), verdict
        for name in (CIRCLE, STRAIGHT):
            run = runs[name]
            assert f"v(0) = {run['v'][0]:.3g} m/s, w(0) = {run['w'][0]:.3g} rad/s" in verdict, name


def test_c5_verdict_quotes_the_recomputed_gap(claims, runs):
    verdict, tail = claims["C5"]["verdict"], last_window(runs[CIRCLE])
    gap = np.max(np.abs(runs[CIRCLE]["e_D_norm"] - runs[CIRCLE]["e_D"])[tail])
    kind = verdict_kind(verdict)
    quoted = {"holds": f"<= {gap:.2g} m", "holds only when": f"<= {gap:.2g} m",
              "does not hold": f"reaches {gap:.3g} m"}[kind]
    assert quoted in verdict, (quoted, verdict)
    if kind == "holds only when":  # names how large e_D itself stays
        assert f"e_D itself stays up to {np.max(np.abs(runs[CIRCLE]['e_D'][tail])):.3g} m" in verdict


def test_c6_explains_the_offset_only_when_the_ablations_show_it(claims, runs, values):
    verdict = claims["C6"]["verdict"]
    if verdict_kind(verdict) != "does not hold":
        pytest.skip(f"C6 verdict is {verdict!r}")
    twins = ("circle_bflbc_no_ndob_no_disturbance", "circle_bflbc_r0_no_disturbance")
    differ = {k for k in values[twins[0]].keys() | values[twins[1]].keys()
              if values[twins[0]].get(k) != values[twins[1]].get(k)}
    explained = (not converged(runs[CIRCLE]) and not converged(runs[twins[0]])
                 and converged(runs[twins[1]]) and differ == {"robot.r"})
    assert ("-r w e_L" in verdict) == explained, verdict
    if explained:  # each twin's r as recorded
        for name in twins:
            assert f"{name} (r = {values[name]['robot.r']:g})" in verdict, verdict


def test_c4_verdict_quotes_the_recomputed_peak(claims, runs):
    peak = float(np.max(np.abs(runs[CONVENTIONAL]["v"])))
    assert f"{peak:.4g} m/s" in claims["C4"]["verdict"]


# ------------------------------------------------------------------ each claim's logic, synthetic

#: The columns of a BFLBC run and of a BC run (which has no e_D_norm).
BFLBC_COLUMNS = Scenario().assembly.signal_names
BC_COLUMNS = Scenario(values={"controller.law": "bc"}).assembly.signal_names


def made_up(floor=0.0, v0=0.0, w0=0.0, peak_v=None, d_error=0.0, norm_gap=0.0,
            columns=BFLBC_COLUMNS) -> dict[str, np.ndarray]:
    """A 40 s run (dt = 0.1 s) whose errors decay to ``floor`` (|e| <= floor + 5e-13 over
    the last 10 s), with v(0) = v0, w(0) = w0, |d| = 1, d_hat = d + d_error in both
    components and e_D_norm = e_D + norm_gap."""
    t = np.linspace(0.0, 40.0, 401)
    decay = np.exp(-t)
    run = {name: np.zeros_like(t) for name in columns}
    run.update(t=t, e_D=floor + 5 * decay, e_L=floor + 3 * decay, e_theta=floor + decay,
               v=v0 + 0.5 * np.sin(t), w=w0 + 0.3 * np.sin(2 * t), theta=0.5 * t,
               d_x=np.cos(t), d_y=np.sin(t), d_hat_x=np.cos(t) + d_error,
               d_hat_y=np.sin(t) + d_error)
    if peak_v is not None:
        run["v"][3] = peak_v
    if "e_D_norm" in columns:
        run["e_D_norm"] = run["e_D"] + norm_gap
    return run


def saved_metrics(run: dict[str, np.ndarray]) -> dict:
    """What metrics.json holds of a run: its figures by their definitions (computed here,
    not by wmrgen), and its status."""
    after = after_settling(run)
    return {"peak_abs_v": float(np.max(np.abs(run["v"]))),
            "peak_abs_w": float(np.max(np.abs(run["w"]))),
            "v0": float(run["v"][0]), "w0": float(run["w"][0]),
            **{f"final_abs_{k}": float(abs(run[k][-1])) for k in ("e_D", "e_L", "e_theta")},
            "rms_pos_err_last10s": rms_position_error(run),
            "max_dhat_err_after10s": float(np.max(np.hypot(run["d_hat_x"] - run["d_x"],
                                                           run["d_hat_y"] - run["d_y"])[after])),
            "status": "ok"}


def folders(runs: dict[str, dict[str, np.ndarray]],
            recorded: dict[str, dict] | None = None) -> dict[str, RunFolder]:
    """Made-up runs as the report reads saved ones: samples, metrics.json and, for the
    runs named in ``recorded``, a scenario.json recording those values."""
    recorded = recorded or {}
    return {name: RunFolder(Path(name), signals,
                            {"name": name, "values": recorded[name]} if name in recorded else None,
                            saved_metrics(signals))
            for name, signals in runs.items()}


#: Values the ablations record, as the bundled scenarios do (what differs is what matters):
#: the line with the paper's slip and C = 1.3 I, without slip, with C = I; the circle
#: twins without compensation or slip for r = 1 and r = 0, and the paper's circle.
LINE_VALUES = {"controller.ndob": True, "disturbance.model": "paper", "robot.r": 1.0,
               "disturbance.scale": 1.0, "observer.C": [1.3, 1.3]}
NO_SLIP_VALUES = {"controller.ndob": True, "disturbance.model": "none", "robot.r": 1.0,
                  "observer.C": [1.3, 1.3]}
C_IDENTITY_VALUES = {**LINE_VALUES, "observer.C": [1.0, 1.0]}
CIRCLE_VALUES = {**LINE_VALUES, "path.kind": "circle"}
R1_VALUES = {"controller.ndob": False, "disturbance.model": "none", "robot.r": 1.0,
             "path.kind": "circle"}
R0_VALUES = {**R1_VALUES, "robot.r": 0.0}


@pytest.mark.parametrize("v0, w0, kind", [
    (0.0, 0.0, "holds"), (1e-12, -1e-12, "holds"), (2.0, 0.0, "does not hold"),
    (0.0, 0.5, "does not hold"),
], ids=["zero", "rounding", "v0", "w0"])
def test_c1_holds_only_when_both_velocities_start_at_zero(v0, w0, kind):
    runs = {STRAIGHT: made_up(v0=v0, w0=w0), CIRCLE: made_up(v0=v0, w0=w0)}
    verdict, evidence = checks.claim_c1(folders(runs))
    assert verdict_kind(verdict) == kind, verdict
    assert evidence[f"{CIRCLE}.v0"] == v0 and evidence[f"{CIRCLE}.w0"] == w0
    if kind == "does not hold":
        assert f"v(0) = {v0:.3g} m/s, w(0) = {w0:.3g} rad/s" in verdict, verdict


#: eq (6)'s bound on |v| for kD = 3, E = 1 and the made-up runs' v_r = 0 [m/s].
MADE_UP_BOUND = 3.0


@pytest.mark.parametrize("jump, peak, gains, kind, parts", [
    (0.0, None, None, "holds", ("continuous: holds", "not measured for v")),
    (0.0, None, (3.0, 1.0), "holds", ("continuous: holds", "bounded: holds for v")),
    (2.0, None, None, "not shown", ("not shown (continuous): ", "continuous: not shown")),
    (2.0, MADE_UP_BOUND + 0.5, (3.0, 1.0), "does not hold",
     ("does not hold (bounded): ", "continuous: not shown", "bounded: does not hold for v")),
    (0.0, MADE_UP_BOUND + 0.5, (3.0, 1.0), "does not hold", ("bounded: does not hold for v",)),
    # the spike of MADE_UP_BOUND - 0.5 m/s in one sample is a step no sampling shows continuous
    (0.0, MADE_UP_BOUND - 0.5, (3.0, 1.0), "not shown",
     ("not shown (continuous): ", "bounded: holds for v")),
], ids=["no-values", "within-bound", "jump", "jump-and-above-bound", "above-bound",
        "below-bound"])
def test_c1_gives_a_verdict_per_measured_part(jump, peak, gains, kind, parts):
    """Continuity: the largest step between samples against CONTINUITY_STEP of the peak;
    boundedness: peak |v| against kD E + max v_r where the run records kD and E; w's bound
    and smoothness are never claimed. A part refuted makes it "does not hold (part)", a
    measured part not shown "not shown (part)", never "holds"."""
    runs = {name: made_up(peak_v=peak) for name in (STRAIGHT, CIRCLE)}
    runs[CIRCLE]["w"][5:] += jump  # a step of `jump` rad/s between two samples
    document = None if gains is None else {"values": {"gains.kD": gains[0],
                                                      "normaliser.E": gains[1]}}
    verdict, evidence = checks.claim_c1(
        {name: RunFolder(Path(name), run, document, saved_metrics(run))
         for name, run in runs.items()})
    assert verdict_kind(verdict) == kind, verdict
    for part in parts:
        assert part in verdict, (part, verdict)
    assert verdict.startswith("holds for what is measured: ") == (kind == "holds"), verdict
    assert "not measured for w" in verdict and "smooth: not measured" in verdict
    step = max(np.max(np.abs(np.diff(run[key]))) / np.max(np.abs(run[key]))
               for run in runs.values() for key in ("v", "w"))
    assert (step > CONTINUITY_STEP) == ("continuous: not shown" in verdict)
    assert evidence[f"{CIRCLE}.max_step_w"] == np.max(np.abs(np.diff(runs[CIRCLE]["w"])))
    assert (f"{CIRCLE}.bound_abs_v" in evidence) == (gains is not None)
    if gains is not None:
        assert evidence[f"{CIRCLE}.bound_abs_v"] == MADE_UP_BOUND


def _where(items: list[dict]) -> dict[str, dict]:
    return {item["where"]: item for item in items}


def _paper_like(**changes) -> dict[str, RunFolder]:
    """The made-up paper runs with what the inconsistencies are measured on set as in the
    paper's: circle v_r = 2, w_r = 1, initial error (15, 12.4), v(0) = 2, e_D(0) = 15 and
    n(e_D(0)) = 1; C = 1.3 I on the line. ``changes`` overrides some of them."""
    given = {"v_r": 2.0, "w_r": 1.0, "error": (15.0, 12.4), "v0": 2.0, "e_D0": 15.0,
             "n0": 1.0, "C": [1.3, 1.3], **changes}
    circle, line = made_up(v0=given["v0"]), made_up()
    circle["v_r"][:], circle["w_r"][:] = given["v_r"], given["w_r"]
    circle["x_d"][:], circle["y_d"][:] = given["error"]
    circle["e_D"][0], circle["e_D_norm"][0] = given["e_D0"], given["n0"]
    line["v_r"][:] = 1.0
    runs = {CIRCLE: (circle, None), STRAIGHT: (line, {"values": {"observer.C": given["C"]}}),
            CONVENTIONAL: (made_up(columns=BC_COLUMNS), None)}
    return {name: RunFolder(Path(name), run, document, saved_metrics(run))
            for name, (run, document) in runs.items()}


def test_inconsistencies_are_stated_from_their_evidence():
    items = _where(findings.inconsistencies(_paper_like()))
    assert "fits neither path: the circle's v_r = 2 m/s, w_r = 1 rad/s, the line's v_r = 1 m/s, " \
           "w_r = 0 rad/s" in items["section 3"]["issue"]
    assert "(15, 12.4)" in items["section 4.2"]["issue"]
    assert "v(0) = 2 m/s, w(0) = 0 rad/s" in items["section 4, figs 2 and 6"]["issue"]
    assert "differ at the start: e_D(0) = 15 m, n(e_D(0)) = 1 m" in \
        items["eq (17)-(19) on the circle"]["issue"]
    assert "diag(1.3, 1.3)" in items["eq (11)-(13)"]["issue"]
    assert "(-0.3, -0.3) d uncompensated" in items["eq (11)-(13)"]["issue"]
    # the text's own contradictions have no evidence to give
    assert all(not items[where]["evidence"] for where, _ in findings.TEXT_FINDINGS)


@pytest.mark.parametrize("changes, where, expected", [
    ({"v_r": 1.0}, "section 3", "fits the circle only: the line's v_r = 1 m/s, w_r = 0 rad/s"),
    ({"error": findings.PAPER_INITIAL_ERROR}, "section 4.2", None),
    ({"error": (15.0, 14.0)}, "section 4.2", "(15, 14)"),
    ({"v0": 0.0}, "section 4, figs 2 and 6", None),
    ({"n0": 15.0}, "eq (17)-(19) on the circle", None),
    ({"n0": 3.0}, "eq (17)-(19) on the circle", "e_D(0) = 15 m, n(e_D(0)) = 3 m"),
    ({"C": [1.0, 1.0]}, "eq (11)-(13)", None),
    ({"C": [0.5, 1.0]}, "eq (11)-(13)", "(0.5, 0) d uncompensated"),
], ids=["speeds-fit-the-circle", "stated-error", "other-error", "zero-start", "n-equals-e",
        "other-n", "c-identity", "other-c"])
def test_a_changed_evidence_changes_the_statement(changes, where, expected):
    """Each measured statement follows its evidence, and is left out where the runs do not
    show the inconsistency."""
    items = _where(findings.inconsistencies(_paper_like(**changes)))
    if expected is None:
        assert where not in items
    else:
        assert expected in items[where]["issue"], items[where]["issue"]
    assert items.keys() - {where} == _where(findings.inconsistencies(_paper_like())).keys() - {where}


R1_TWIN, R0_TWIN = "circle_bflbc_no_ndob_no_disturbance", "circle_bflbc_r0_no_disturbance"


def _with_twins(runs, floors=(0.2, 0.0), values=(R1_VALUES, R0_VALUES)) -> dict[str, RunFolder]:
    """``runs`` and the two r twins, whose errors settle at ``floors`` and which record
    ``values`` (None: no scenario.json)."""
    twins = {R1_TWIN: made_up(floors[0]), R0_TWIN: made_up(floors[1])}
    recorded = {name: v for name, v in zip(twins, values) if v is not None}
    return {**runs, **folders(twins, recorded)}


def test_eq_16_is_a_text_finding_and_measured_only_where_the_twins_single_out_r():
    runs = _paper_like()
    items = _where(findings.inconsistencies(runs))
    assert items["eq (16)"]["evidence"] == {} and "eq (16) on the circle" not in items
    item = _where(findings.inconsistencies(_with_twins(runs)))["eq (16) on the circle"]
    assert (f"{R1_TWIN} (r = 1) stays off the circle and {R0_TWIN} (r = 0) converges, their "
            "recorded values differing in r alone") in item["issue"], item["issue"]
    assert item["evidence"][f"{R1_TWIN}.rms_pos_err_last10s"] > \
        item["evidence"][f"{R0_TWIN}.rms_pos_err_last10s"]


@pytest.mark.parametrize("floors, values", [
    ((0.2, 0.2), (R1_VALUES, R0_VALUES)), ((0.0, 0.0), (R1_VALUES, R0_VALUES)),
    ((0.2, 0.0), (R1_VALUES, {**R0_VALUES, "disturbance.model": "paper"})),
    ((0.2, 0.0), (R1_VALUES, R1_VALUES)), ((0.2, 0.0), (R0_VALUES, R1_VALUES)),
    ((0.2, 0.0), (None, None)),
], ids=["r0-stays-off", "r1-converges", "differ-in-slip-too", "same-r", "r-swapped",
        "not-recorded"])
def test_twins_that_do_not_single_out_r_say_nothing_of_eq_16(floors, values):
    """The measured statement needs the twins' errors and their recorded r: both runs
    there, differing in robot.r alone, r != 0 off the circle and r = 0 on it."""
    runs = _with_twins(_paper_like(), floors, values)
    assert "eq (16) on the circle" not in _where(findings.inconsistencies(runs))
    assert "-r w e_L" not in checks.claim_c6(runs)[0]


#: The values the line and its ablations record.
C2_RECORDED = {STRAIGHT: LINE_VALUES, "straight_proposed_no_disturbance": NO_SLIP_VALUES,
               "straight_proposed_c_identity": C_IDENTITY_VALUES}


@pytest.mark.parametrize("straight, no_disturbance, c_identity, kind, named", [
    (0.0, None, None, "holds", ()),
    (0.05, 0.0, 0.05, "holds only when", ("slip disturbance off",)),
    (0.05, 0.05, 0.0, "holds only when", ("C = I",)),
    (0.05, 0.0, 0.0, "holds only when", ("slip disturbance off", "C = I")),
    (0.05, 0.05, 0.05, "does not hold", ()),
    (0.05, None, None, "does not hold", ()),
], ids=["converges", "no-disturbance", "c-identity", "both", "neither", "no-ablations"])
def test_c2_verdict_and_the_conditions_it_names(straight, no_disturbance, c_identity, kind, named):
    runs = {STRAIGHT: made_up(straight)}
    for name, floor in (("straight_proposed_no_disturbance", no_disturbance),
                        ("straight_proposed_c_identity", c_identity)):
        if floor is not None:
            runs[name] = made_up(floor)
    verdict, _ = checks.claim_c2(folders(runs, C2_RECORDED))
    assert verdict_kind(verdict) == kind, verdict
    for words in ("slip disturbance off", "C = I"):
        assert (words in verdict) == (words in named), verdict
    if kind != "holds":
        residual = np.max(np.abs(runs[STRAIGHT]["e_D"][last_window(runs[STRAIGHT])]))
        assert f"{residual:.3g} m" in verdict, verdict


@pytest.mark.parametrize("line, ablation, expected", [
    (LINE_VALUES, C_IDENTITY_VALUES,
     "holds only when run with C = I in eq (13) (straight_proposed_c_identity): with C = 1.3 I in "
     "eq (13) (straight_proposed), e_D settles at"),
    ({**LINE_VALUES, "observer.C": [1.2, 1.4]}, C_IDENTITY_VALUES,
     ": with C = diag(1.2, 1.4) in eq (13) (straight_proposed), e_D settles at"),
    (LINE_VALUES, {**LINE_VALUES, "observer.C": [0.5, 1.0]},
     "run with C = diag(0.5, 1) in eq (13) (straight_proposed_c_identity): with C = 1.3 I"),
    (LINE_VALUES, {**LINE_VALUES, "gains.kD": 5.0},
     "run with gains.kD = 5 (straight_proposed_c_identity): e_D settles at"),
    (LINE_VALUES, LINE_VALUES, "run as in straight_proposed_c_identity (which records the values "
                               "of straight_proposed): e_D settles at"),
    (None, C_IDENTITY_VALUES, "run as in straight_proposed_c_identity (what it changes is not "
                              "recorded): e_D settles at"),
], ids=["paper", "other-line-c", "other-ablation-c", "other-key", "same-values", "not-recorded"])
def test_c2_words_its_conditions_from_the_recorded_values(line, ablation, expected):
    """What the ablation changes, and the line run's own setting, are read from the values
    they record, never typed: other values, another statement."""
    runs = {STRAIGHT: made_up(0.05), "straight_proposed_c_identity": made_up(0.0)}
    recorded = {name: v for name, v in ((STRAIGHT, line), ("straight_proposed_c_identity", ablation))
                if v is not None}
    verdict, _ = checks.claim_c2(folders(runs, recorded))
    assert verdict_kind(verdict) == "holds only when", verdict
    assert expected in verdict, verdict


@pytest.mark.parametrize("proposed, conventional, kind, side", [
    (0.01, 0.2, "holds", None), (0.01, 0.005, "does not hold", "below"),
    (0.1, 0.2, "does not hold", "above"),
], ids=["accurate-and-better", "accurate-but-worse", "inaccurate"])
def test_c3_needs_accurate_and_better_than_conventional(proposed, conventional, kind, side):
    runs = {CIRCLE: made_up(proposed), CONVENTIONAL: made_up(conventional, columns=BC_COLUMNS)}
    verdict, evidence = checks.claim_c3(folders(runs))
    assert verdict_kind(verdict) == kind, verdict
    assert math.isclose(evidence[f"{CIRCLE}.rms_pos_err_last10s"],
                        rms_position_error(runs[CIRCLE]), rel_tol=EVIDENCE_RTOL)
    if side:
        assert f"({side} {ACCURATE_RMS} m)" in verdict, verdict


@pytest.mark.parametrize("peak, kind", [
    (CLAIMED_PEAK_V + 0.5, "holds"), (CLAIMED_PEAK_V, "does not hold"),
    (-(CLAIMED_PEAK_V + 0.5), "holds"), (CLAIMED_PEAK_V - 0.5, "does not hold"),
], ids=["above", "at", "negative-above", "below"])
def test_c4_needs_a_peak_above_the_claimed_70(peak, kind):
    runs = {CONVENTIONAL: made_up(peak_v=peak, columns=BC_COLUMNS)}
    verdict, evidence = checks.claim_c4(folders(runs))
    assert verdict_kind(verdict) == kind, verdict
    assert evidence[f"{CONVENTIONAL}.peak_abs_v"] == abs(peak)
    assert evidence[f"{CONVENTIONAL}.t_of_peak_v_s"] == runs[CONVENTIONAL]["t"][3]
    assert f"{abs(peak):.4g} m/s" in verdict


@pytest.mark.parametrize("gap, floor, kind", [
    (1e-4, 0.0, "holds"), (1e-4, 0.05, "holds only when"), (2e-3, 0.0, "does not hold"),
], ids=["matches-and-converges", "matches-not-converged", "gap"])
def test_c5_compares_the_gap_with_normalised_match(gap, floor, kind):
    verdict, evidence = checks.claim_c5(folders({CIRCLE: made_up(floor, norm_gap=gap)}))
    assert verdict_kind(verdict) == kind, verdict
    assert math.isclose(evidence[f"{CIRCLE}.max_abs_e_D_norm_minus_e_D_last10s"], gap,
                        rel_tol=EVIDENCE_RTOL)


@pytest.mark.parametrize("proposed, conventional, twins, verdict_start, explained", [
    (0.0, 0.2, None, "holds", False),
    (0.0, 0.0, None, "does not hold: the conventional BC converges too", False),
    (0.2, 0.2, (0.2, 0.0), "does not hold: over the last 10 s", True),
    (0.2, 0.2, (0.2, 0.2), "does not hold: over the last 10 s", False),
    (0.2, 0.2, (0.0, 0.0), "does not hold: over the last 10 s", False),
    (0.2, 0.2, None, "does not hold: over the last 10 s", False),
], ids=["holds", "both-converge", "r-explains", "r0-stays-off", "r1-converges", "no-twins"])
def test_c6_and_the_r_explanation(proposed, conventional, twins, verdict_start, explained):
    runs = folders({CIRCLE: made_up(proposed),
                    CONVENTIONAL: made_up(conventional, columns=BC_COLUMNS)},
                   {CIRCLE: CIRCLE_VALUES})
    if twins:
        runs = _with_twins(runs, twins)
    verdict, _ = checks.claim_c6(runs)
    assert verdict.startswith(verdict_start), verdict
    assert verdict_kind(verdict) == verdict_kind(verdict_start), verdict
    assert ("-r w e_L" in verdict) == explained, verdict
    if explained:  # the twins' r and what they change from the circle run, as recorded
        assert (f"{R1_TWIN} (r = 1) stays off the circle and {R0_TWIN} (r = 0) converges, their "
                "recorded values differing in r alone (both with no NDOB compensation and the "
                f"slip disturbance off, unlike {CIRCLE})") in verdict, verdict


def _equilibrium_rows(circle_rates: tuple[str, ...], condition: str, circle_why: str,
                      line_why: str) -> list[dict]:
    """verify.json rows as `wmrgen verify` writes their equilibrium, for the circle's and
    the line's configurations."""
    def row(scenario, on_box, why):
        return {"config": {"law": "bflbc", "label": "bflbc+ndob r=1 disturbed"},
                "equilibrium": {"exists": "where", "condition": condition, "on_box": on_box,
                                "derivation": [f"at e = 0: {rate}" for rate in circle_rates]
                                + [f"left without an input: {condition}", why],
                                "by_scenario": {scenario: {"on_box": on_box, "why": why}}}}
    return [row(CIRCLE, "nowhere", circle_why), row(STRAIGHT, "everywhere", line_why)]


@pytest.mark.parametrize("rates, condition, circle_why, line_why", [
    (("e_L' = -w + tanh(w)/5", "e_theta' = -w + w_r"), "-w_r + tanh(w_r)/5 = 0",
     "at w_r = 1: -w_r + tanh(w_r)/5 = -0.8477 != 0", "at w_r = 0: -w_r + tanh(w_r)/5 = 0"),
    (("e_L' = -w/2", "e_theta' = -w + w_r"), "w_r/2 = 0", "at w_r = 3: w_r/2 = 3/2 != 0",
     "at w_r = 0: w_r/2 = 0"),
], ids=["paper-slip", "other-dynamics"])
def test_c6_says_why_no_law_can_in_verify_jsons_own_words(rates, condition, circle_why, line_why):
    """The error dynamics at e = 0, the condition and the circle's and line's values are
    quoted from verify.json's derivation: other dynamics, another statement."""
    runs = folders({CIRCLE: made_up(0.2), CONVENTIONAL: made_up(0.2, columns=BC_COLUMNS)})
    verdict, evidence = checks.claim_c6(runs, _equilibrium_rows(rates, condition, circle_why,
                                                                line_why))
    assert (f"No control law can do it (`wmrgen verify`, equilibrium): at e = 0 the error "
            f"dynamics give {', '.join(rates)}, which an input makes zero together only where "
            f"{condition}; on the circle, {circle_why}: e = 0 is not an equilibrium for any "
            f"input; on the line, {line_why}: it is") in verdict, verdict
    assert "tanh(w)/5" not in verdict or "tanh(w)/5" in rates[0]
    assert (evidence["equilibrium.circle"], evidence["equilibrium.line"]) == ("nowhere", "everywhere")


@pytest.mark.parametrize("d_error, kind", [(0.01, "holds"), (0.1, "does not hold")])
def test_c7_compares_the_estimation_error_with_the_disturbance(d_error, kind):
    run = made_up(d_error=d_error)
    verdict, evidence = checks.claim_c7(folders({CIRCLE: run}))
    assert verdict_kind(verdict) == kind, verdict
    ratio = d_error * math.sqrt(2)  # |d_hat - d| = sqrt(2) d_error against |d| = 1
    assert f"{ratio:.1%} of |d|" in verdict, verdict
    assert math.isclose(evidence[f"{CIRCLE}.max_dhat_err_after10s"], ratio, rel_tol=EVIDENCE_RTOL)


def test_report_from_made_up_runs_has_every_claim_and_no_verify():
    runs = {STRAIGHT: made_up(), CIRCLE: made_up(), CONVENTIONAL: made_up(columns=BC_COLUMNS)}
    built = report.build_report(folders(runs))
    assert [c["claim"] for c in built["claims"]] == CLAIM_IDS
    assert verdict_kind(built["claims"][-1]["verdict"]) == "not yet checked"
    assert set(built["metrics"]) == set(PAPER_RUNS)


def test_c8_is_not_yet_checked_without_verify_json(claims, out):
    assert not (out / "verify.json").exists()
    assert verdict_kind(claims["C8"]["verdict"]) == "not yet checked"
    assert claims["C8"]["figures"] == []


#: The keys of one row of out/verify.json (wmrgen.verify.Verdict.as_dict), and of its
#: config and counterexample; the real-verify test below checks them against the real rows.
#: "lyapunov" (the candidate's name) is new: each law is checked against its own candidate.
ROW_KEYS = {"config", "lyapunov", "identity", "remainder", "certificate", "certificate_steps",
            "box", "counterexample", "counterexample_near_equilibrium",
            # new: whose V, the condition of a proof, points outside the reachable set,
            # and the configuration's findings
            "lyapunov_of", "certificate_condition", "counterexample_unreachable", "equilibrium",
            "heading_offset", "input_bound", "reachable",
            # new: the observer's error bound on the configuration's runs (issue 19)
            "observer_bound"}
CONFIG_KEYS = {"law", "ndob", "r", "disturbance", "bounded", "label"}
COUNTEREXAMPLE_KEYS = {"point", "vdot", "vdot_interval", "terms"}
#: The labels of the configurations the paper's circle scenario makes `wmrgen verify` check.
NOMINAL_BFLBC, NOMINAL_BC, NOMINAL_POINT, PAPER_CONFIG = (
    "bflbc r=0 nominal", "bc r=0 nominal", "point r=1 nominal", "bflbc+ndob r=1 disturbed")
#: Each law's Lyapunov candidate, by name (eq (14) for the BFLBC, Kanayama's for the BC).
LYAPUNOV = {law: own_candidate(Configuration(law)).name for law in ("bflbc", "bc", "point")}


def _row(label, certificate, counterexample=True):
    """A verify.json row for ``label`` ("<law>[+ndob] r=<r> nominal|disturbed")."""
    law_ndob, r, disturbance = label.split()
    config = {"law": law_ndob.split("+")[0], "ndob": law_ndob.endswith("+ndob"),
              "r": float(r.removeprefix("r=")),
              "disturbance": "paper" if disturbance == "disturbed" else "none", "label": label}
    ce = None
    if certificate != "proved" and counterexample:
        point = {"e_D": 20.0, "e_L": -20.0, "e_theta": -3.14, "v_r": 0.0, "w_r": 2.0, "t": 0.0}
        ce = {"point": point, "vdot": 0.25, "vdot_interval": [0.2499, 0.2501],
              "terms": {"closed form: e_D term": -0.5, "remainder (not in the closed form)": 0.75}}
    return {"config": config, "lyapunov": LYAPUNOV[config["law"]],
            "identity": "proved" if not config["ndob"] else "remainder",
            "remainder": None if not config["ndob"] else "cx*d_hat_x*e_D",
            "certificate": certificate, "certificate_steps": ["coefficient <= 0 on the box"],
            "box": {"e_D": [-20.0, 20.0], "e_L": [-20.0, 20.0]}, "counterexample": ce,
            "counterexample_near_equilibrium": None if ce is None else {
                "point": {**ce["point"], "e_D": 0.1, "e_L": -0.1, "e_theta": 0.1},
                "vdot": 0.05, "vdot_interval": [0.0499, 0.0501]}}


@pytest.mark.parametrize("rows, kind", [
    (None, "not yet checked"), ([], "not yet checked"),
    ([_row(PAPER_CONFIG, "proved"), _row(NOMINAL_BFLBC, "proved")], "holds"),
    ([_row(PAPER_CONFIG, "failed"), _row(NOMINAL_BFLBC, "proved")], "holds only when"),
    ([_row(PAPER_CONFIG, "failed", counterexample=False), _row(NOMINAL_BFLBC, "proved")],
     "holds only when"),
    # what `wmrgen verify` of the paper's circle now finds: both nominal laws proved
    ([_row(NOMINAL_BFLBC, "proved"), _row(NOMINAL_BC, "proved"), _row(PAPER_CONFIG, "failed")],
     "holds only when"),
    ([_row(PAPER_CONFIG, "failed"), _row(NOMINAL_BFLBC, "failed")], "does not hold"),
], ids=["missing", "empty", "all-proved", "some-proved", "some-proved-no-counterexample",
        "both-nominal-proved", "none-proved"])
def test_c8_verdict_from_verify_rows(rows, kind):
    verdict, evidence = theorem.claim_c8(rows)
    assert verdict_kind(verdict) == kind, verdict
    if not rows:
        assert evidence == {}
        return
    proved = [r["config"]["label"] for r in rows if r["certificate"] == "proved"]
    failed = [r["config"]["label"] for r in rows if r["certificate"] != "proved"]
    assert evidence["configurations_checked"] == len(rows)
    assert evidence["configurations_proved"] == len(proved)
    # one value per counterexample of a failed row (far and near E = 0), and nothing else
    expected = {f"vdot_counterexample[{r['config']['label']}]": r["counterexample"]["vdot"]
                for r in rows if r["certificate"] != "proved" and r["counterexample"]}
    expected |= {f"vdot_near_equilibrium[{r['config']['label']}]":
                 r["counterexample_near_equilibrium"]["vdot"]
                 for r in rows if r["certificate"] != "proved" and r.get("counterexample_near_equilibrium")}
    assert {k: v for k, v in evidence.items() if k.startswith("vdot_")} == expected
    if kind == "holds only when":  # the proved ones first, then the others
        proved_part, _, failed_part = verdict.partition("; ")
        assert all(label in proved_part for label in proved), verdict
        assert all(label in failed_part and label not in proved_part for label in failed), verdict


@slow  # the real verify of the paper's circle; C8 of made-up rows runs fast
def test_c8_from_the_real_verify_of_the_paper_circle(reproduction, tmp_path):
    """`wmrgen verify` on the paper's circle, written into a copy of the run directory:
    the nominal unicycle BFLBC (Theorem 1's own setting) is proved, and so is the
    nominal BC against its own (Kanayama) candidate (intentional change: the BC used
    to be checked against eq (14) and failed); the paper's simulated configuration
    has certified counterexamples."""
    out, written = reproduction
    run_dir = tmp_path / "runs"
    shutil.copytree(out, run_dir, ignore=shutil.ignore_patterns("figures", "report.*"))
    verdicts = verify([load_scenario(SCENARIO_DIR / f"{CIRCLE}.toml")], progress=None)
    write_verdicts(verdicts, run_dir / "verify.json")
    rows = json.loads((run_dir / "verify.json").read_text())
    # the synthetic rows above have the real rows' shape
    for row in rows:
        assert set(row) == ROW_KEYS and set(row["config"]) == CONFIG_KEYS
        assert row["counterexample"] is None or set(row["counterexample"]) == COUNTEREXAMPLE_KEYS
        if row["lyapunov_of"] == "the law":
            assert row["lyapunov"] == LYAPUNOV[row["config"]["law"]]
        else:
            assert row["lyapunov"] == "eq (14)" and row["config"]["law"] != "bflbc"
    assert LYAPUNOV["bc"] != LYAPUNOV["bflbc"]  # each law has its own candidate
    by_label = {row["config"]["label"]: row for row in rows if row["lyapunov_of"] == "the law"}
    assert set(by_label) == {NOMINAL_BFLBC, NOMINAL_BC, NOMINAL_POINT, PAPER_CONFIG}
    assert by_label[NOMINAL_BFLBC]["certificate"] == "proved"
    assert by_label[NOMINAL_BC]["certificate"] == "proved"
    paper = by_label[PAPER_CONFIG]
    assert paper["certificate"] != "proved" and paper["counterexample"]["vdot_interval"][0] > 0

    again = write_reproduction(run_dir)
    assert {p.name for p in again} == {p.name for p in written}
    c8 = {c["claim"]: c for c in json.loads((run_dir / "report.json").read_text())["claims"]}["C8"]
    verdict = c8["verdict"]
    assert verdict.startswith("holds only when"), verdict
    proved_part, _, rest = verdict.partition("; certified counterexamples the closed loop can "
                                             "reach for ")
    failed_part, _, paper_v = rest.partition("; the paper's eq (14) applied to the other laws "
                                             "fails for ")
    assert NOMINAL_BFLBC in proved_part and NOMINAL_BC in proved_part, verdict
    assert NOMINAL_POINT in proved_part, verdict
    assert PAPER_CONFIG not in proved_part and PAPER_CONFIG in failed_part, verdict
    assert NOMINAL_BC not in failed_part, verdict
    # the paper's V applied to BC and to the point law refutes only a proof made with it
    assert "refutes the proof made with that V, not the loop's stability" in failed_part
    assert NOMINAL_BC in paper_v and NOMINAL_POINT in paper_v, verdict
    own = [r for r in rows if r["lyapunov_of"] == "the law"]
    assert c8["evidence"]["configurations_checked"] == len(own)
    assert c8["evidence"]["configurations_proved"] == sum(r["certificate"] == "proved" for r in own)
    assert c8["evidence"]["configurations_proved"] == 3  # BFLBC and BC at r = 0, the point law
    assert c8["evidence"][f"vdot_counterexample[{PAPER_CONFIG}]"] == paper["counterexample"]["vdot"]
    assert c8["evidence"][f"vdot_counterexample[{PAPER_CONFIG}]"] > 0


# ------------------------------------------------------------------ figures and report.md

def test_write_reproduction_writes_every_paper_figure(reproduction):
    out, written = reproduction
    stems = {"fig02_straight_control", "fig03_straight_errors", "fig04_circle_proposed_trajectory",
             "fig05_circle_conventional_trajectory", "fig06_circle_proposed_control",
             "fig07_circle_conventional_control", "fig08_circle_proposed_errors",
             "fig09_circle_conventional_errors", "fig10_ndob_D", "fig11_ndob_L",
             "comparison_circle", "beyond_circle"}
    expected = {out / "figures" / (s + x) for s in stems for x in (".png", ".svg")}
    assert {p.name for p in (out / "figures").iterdir()} == {p.name for p in expected}
    assert set(written) == expected | {out / "report.md", out / "report.json"}
    assert all(p.stat().st_size > 0 for p in written)
    # written atomically: no staging file is left beside the outputs
    assert not [p for p in out.rglob(".*") if p.is_file()]


@pytest.mark.parametrize("claim", CLAIM_IDS)
def test_claim_figures_exist_and_match_its_statement(claims, out, claim):
    c = claims[claim]
    for name in c["figures"]:
        assert (out / "figures" / name).stat().st_size > 0, name
    # the paper's figure numbers in the statement, e.g. "(figs 2, 6)", each have a file
    numbers = {int(n) for group in re.findall(r"figs? ([\d, ]+)", c.get("statement", ""))
               for n in re.findall(r"\d+", group)}
    listed = {int(m) for name in c["figures"] for m in re.findall(r"^fig(\d\d)_", name)}
    assert numbers == listed, (c.get("statement"), c["figures"])


def test_report_md_has_one_claims_table_row_per_claim(out, claims):
    lines = (out / "report.md").read_text().splitlines()
    assert "| claim | verdict | figures |" in lines
    rows = [line for line in lines if re.match(r"^\| C\d+ \|", line)]
    assert [re.match(r"^\| (C\d+) \|", row).group(1) for row in rows] == CLAIM_IDS
    for row in rows:
        cells = [cell.strip().replace("\\|", "|") for cell in re.split(r"(?<!\\)\|", row)[1:-1]]
        assert len(cells) == 3, row
        claim, verdict, figures = cells
        assert verdict == claims[claim]["verdict"]
        assert figures == ", ".join(claims[claim]["figures"])


# ------------------------------------------------------------------ missing runs

def test_cli_report_without_runs_is_a_clear_error(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    # exit status 1 (was 2): missing runs are a run error, not a command-line mistake
    assert main(["report", "--out", str(empty)]) == 1
    captured = capsys.readouterr()
    assert captured.err.startswith("wmrgen: error:") and "Traceback" not in captured.err
    assert all(name in captured.err for name in PAPER_RUNS) and "wmrgen sim" in captured.err
    assert list(empty.iterdir()) == []  # nothing written


def test_cli_report_with_a_paper_run_missing_is_a_clear_error(out, tmp_path, capsys):
    partial = tmp_path / "partial"
    for name in (STRAIGHT, CIRCLE):
        (partial / name).mkdir(parents=True)
        (partial / name / "trajectory.npz").write_bytes((out / name / "trajectory.npz").read_bytes())
    assert main(["report", "--out", str(partial)]) == 1  # was 2, see above
    err = capsys.readouterr().err
    assert err.startswith("wmrgen: error:")
    assert "circle_conventional" in err and "Traceback" not in err
    assert not (partial / "report.json").exists() and not (partial / "figures").exists()


@pytest.mark.parametrize("damage, file, hint", [
    (lambda d: (d / CIRCLE / "trajectory.npz").write_bytes(b"not a zip"),
     f"{CIRCLE}/trajectory.npz", "run `wmrgen sim --paper --out {out}` first"),
    (lambda d: (d / STRAIGHT / "scenario.json").write_text("{"), f"{STRAIGHT}/scenario.json",
     "run `wmrgen sim --paper --out {out}` first"),
    (lambda d: (d / "verify.json").write_text("{}"), "verify.json",
     "run `wmrgen verify --out {out}` again"),
], ids=["damaged-npz", "damaged-scenario-json", "verify-json-not-a-list"])
def test_cli_report_of_a_damaged_file_names_it_and_what_to_run(out, tmp_path, capsys, damage,
                                                                file, hint):
    """The library's RunError, printed once by the command: the file and the command that
    writes it again (a damaged run is not a scenario error)."""
    runs = tmp_path / "runs"
    for name in PAPER_RUNS:
        shutil.copytree(out / name, runs / name)
    damage(runs)
    before = _contents(runs)
    assert main(["report", "--out", str(runs)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"wmrgen: error: {runs / file}: "), err
    assert err[0].endswith(hint.format(out=runs)), err
    assert _contents(runs) == before


def _contents(directory: Path) -> set[Path]:
    return {p.relative_to(directory) for p in directory.rglob("*")}


def test_write_reproduction_with_a_paper_run_missing_writes_nothing(out, tmp_path):
    partial = tmp_path / "partial"
    for name in (STRAIGHT, CIRCLE):
        (partial / name).mkdir(parents=True)
        (partial / name / "trajectory.npz").write_bytes((out / name / "trajectory.npz").read_bytes())
    before = _contents(partial)
    with pytest.raises(RunError, match="missing runs: circle_conventional; run `wmrgen sim "
                                       "--paper --out "):
        write_reproduction(partial)
    assert _contents(partial) == before  # no figures, no report: it raised before writing


def test_write_reproduction_without_paper_runs_names_them(tmp_path):
    with pytest.raises(ValueError, match="straight_proposed.*circle_proposed.*circle_conventional"):
        write_reproduction(tmp_path)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ beyond the paper

def test_report_json_has_the_beyond_findings_and_table(report_json, out):
    """Every finding is {finding, verdict, evidence}; the table has one row per (path,
    law, slip) run present; the point law's targets are judged (the short runs here
    miss some, which the verdict must say, with by how much)."""
    beyond = report_json["beyond"]
    assert all(set(f) == {"finding", "verdict", "evidence"} for f in beyond)
    targets = [f for f in beyond if f["finding"].startswith("point law: ") and " <= " in
               f["finding"] and "bound" not in f["finding"]]
    assert len(targets) == 6
    assert all(f["verdict"].startswith(("met: ", "missed: ")) for f in targets)
    for f in targets:
        if f["verdict"].startswith("missed: "):
            assert ", above the target " in f["verdict"] and " by " in f["verdict"]
    # no verify.json in this directory: the equilibrium finding says so
    assert beyond[0]["verdict"].startswith("not yet checked")
    table = report_json["beyond_table"]
    assert [r["scenario"] for r in table] == [
        f"{path}_{law}{suffix}" for path in ("circle", "straight")
        for suffix in ("", "_no_disturbance") for law in ("proposed", "conventional", "point")]
    for row in table:
        assert row["peak_abs_v"] == report_json["metrics"][row["scenario"]]["peak_abs_v"]
    markdown = (out / "report.md").read_text()
    assert "## Beyond the paper" in markdown
    assert "![the three laws on the circle](figures/beyond_circle.png)" in markdown
    assert markdown.count("| circle_point | point law + NDOB | circle, eq (21) | yes |") == 1


def test_time_within_one_centimetre():
    from wmrgen.paper._beyond import time_within

    t = np.linspace(0.0, 4.0, 5)
    run = {"t": t, "x": np.array([0.0, 0.5, 0.005, 0.02, 0.001]), "y": np.zeros(5),
           "x_d": np.zeros(5), "y_d": np.zeros(5)}
    assert time_within(run) == 4.0  # 2 cm at t = 3: only the last sample is inside
    run["x"][3] = 0.009
    assert time_within(run) == 2.0
    run["x"][-1] = 0.5
    assert time_within(run) is None
