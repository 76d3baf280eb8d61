"""``wmrgen sweep``: parsing --vary, setting scenario keys, seeded draws, the
sweep's files, and each row against the scalar simulator of the same run."""

from __future__ import annotations

import csv
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.metrics import METRIC_DEFINITIONS, compute_metrics
from wmrgen.parameters import PARAMETER_INDEX, Controller, LinePath, Scenario, TimeGrid
from wmrgen.scenario import ScenarioError
from wmrgen.sweep import PERCENTILES, SUMMARY_METRICS, Variation, draw, parse_variation, \
    run_sweep, set_value

#: Sweep metrics (batch simulator) vs compute_metrics of wmrgen.simulate: the
#: signals agree to ~1e-12 (-ffast-math reassociation, libmvec <= 4 ulp, see
#: test_batch); max/abs/RMS of them move by no more than that. 100x margin.
METRIC_ATOL = 1e-10
#: Circle, paper controller, 12 s so that the 10 s windows of the metrics exist.
SHORT = dataclasses.replace(Scenario(name="short_circle"), time=TimeGrid(t_end=12.0))
VARIED = ("gains.kD=2:4", "robot.initial_pose[0]=-1:1", "robot.initial_pose[2]=-0.5:0.5",
          "observer.C[1]=0.5:2")
N_RUNS = 100  # two chunks of the sweep (64 + 36): two threads have work
SEED = 20261212
#: Sampled conventional law with k1 dt >= 1000 (test_simulation): overflows to inf.
DIVERGING = dataclasses.replace(Scenario(name="diverging"),
                                controller=Controller(law="bc", ndob=False),
                                time=TimeGrid(t_end=40.0, dt=0.1, control="zoh"))


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as handle:
        header, *rows = csv.reader(handle)
    return header, rows


def _varied(scenario: Scenario, keys, values) -> Scenario:
    for key, value in zip(keys, values):
        scenario = set_value(scenario, key, value)
    return scenario


# --- parse_variation -----------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("gains.kD=2:4", Variation("gains.kD", 2.0, 4.0)),
    ("robot.initial_pose[0]=-2:2", Variation("robot.initial_pose[0]", -2.0, 2.0)),
    ("observer.L=1e1:2.5E1", Variation("observer.L", 10.0, 25.0)),
    ("gains.kL=3:3", Variation("gains.kL", 3.0, 3.0)),  # LO = HI: a constant
])
def test_parse_variation(text, expected):
    assert parse_variation(text) == expected


@pytest.mark.parametrize("text, reason", [
    ("gains.kD", "expected KEY=LO:HI"),  # no '='
    ("gains.kD=2", "expected KEY=LO:HI"),  # no ':'
    ("=2:4", "expected KEY=LO:HI"),  # no key
    ("gains.kD=a:4", "LO and HI must be numbers"),
    ("gains.kD=2:", "LO and HI must be numbers"),
    ("gains.kD=1:2:3", "LO and HI must be numbers"),
    ("gains.kD=4:2", "need finite LO <= HI"),
    ("gains.kD=0:inf", "need finite LO <= HI"),
    ("gains.kD=-inf:0", "need finite LO <= HI"),
    ("gains.kD=1e400:1e401", "need finite LO <= HI"),  # overflows to inf
    ("gains.kD=nan:1", "need finite LO <= HI"),
])
def test_parse_variation_errors_name_the_argument(text, reason):
    with pytest.raises(ScenarioError, match=re.escape(f"--vary {text!r}: {reason}")):
        parse_variation(text)


# --- set_value ------------------------------------------------------------------------

@pytest.mark.parametrize("key, value, read, parameter", [
    ("gains.kD", 3.5, lambda s: s.gains.kD, "kD"),
    ("robot.initial_pose[0]", -0.25, lambda s: s.robot.initial_pose, None),  # not in p
    ("observer.C[1]", 0.75, lambda s: s.observer.C, "cy"),
    ("path.radius", 3.0, lambda s: s.path.radius, "path_radius"),
])
def test_set_value_changes_that_key_only(key, value, read, parameter):
    base = Scenario()
    changed = set_value(base, key, value)
    expected = {"robot.initial_pose[0]": (-0.25, 0.6, 0.0), "observer.C[1]": (1.3, 0.75)}
    assert read(changed) == expected.get(key, value)
    assert read(base) != read(changed)  # a copy: the frozen original is untouched
    p_base, p_changed = base.parameter_vector(), changed.parameter_vector()
    differ = np.flatnonzero(p_base != p_changed)
    assert list(differ) == ([] if parameter is None else [PARAMETER_INDEX[parameter]])
    if parameter is not None:
        assert p_changed[PARAMETER_INDEX[parameter]] == value


@pytest.mark.parametrize("scenario, key, message", [
    (Scenario(), "time.dt", "the time grid cannot vary"),
    (Scenario(), "time.t_end", "the time grid cannot vary"),
    (Scenario(), "nowhere.kD", "no such scenario key"),
    (Scenario(), "gains.nope", "no such scenario key"),
    (Scenario(), "name.x", "no such scenario key"),
    (Scenario(path=LinePath()), "path.radius", "no such scenario key"),
    (Scenario(), "robot.initial_pose[3]", r"robot.initial_pose has no element 3"),
    (Scenario(), "gains.kD[0]", r"gains.kD has no element 0"),
    (Scenario(), "controller.law", r"not a number \(it is 'bflbc'\)"),
    (Scenario(), "controller.ndob", r"not a number \(it is True\)"),
    (Scenario(), "robot.initial_pose", r"not a number .*vary one element of a list as key\[i\]"),
    (Scenario(), "gains", "not of the form section.field"),
    (Scenario(), "robot.initial_pose[-1]", "not of the form section.field"),
])
def test_set_value_errors(scenario, key, message):
    with pytest.raises(ScenarioError, match=re.escape(f"--vary {key}: ") + message):
        set_value(scenario, key, 1.0)


# --- draw -----------------------------------------------------------------------------

def test_draw_is_seeded_and_within_the_ranges():
    variations = [parse_variation(text) for text in VARIED]
    values = draw(variations, 500, seed=3)
    assert values.shape == (500, len(VARIED))
    np.testing.assert_array_equal(values, draw(variations, 500, seed=3))
    assert not np.array_equal(values, draw(variations, 500, seed=4))
    lows, highs = np.array([v.low for v in variations]), np.array([v.high for v in variations])
    assert np.all(values >= lows) and np.all(values <= highs)
    assert np.all(values.max(axis=0) - values.min(axis=0) > 0.9 * (highs - lows))  # fills them
    constant = draw([Variation("gains.kL", 2.0, 2.0)], 10, seed=3)
    np.testing.assert_array_equal(constant, 2.0)


# --- run_sweep ------------------------------------------------------------------------

def _sweep(out: Path, seed: int = SEED, threads: int = 1, n: int = N_RUNS, scenario=SHORT,
           varied=VARIED):
    variations = [parse_variation(text) for text in varied]
    return run_sweep(scenario, variations, n, seed=seed, threads=threads, out=out, progress=False)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """One sweep of N_RUNS runs on one thread, and its runs.csv."""
    result = _sweep(tmp_path_factory.mktemp("sweep"))
    return result, *_read_csv(result.directory / "runs.csv")


def test_runs_csv_has_one_row_per_run_in_order(sweep):
    result, header, rows = sweep
    keys = [parse_variation(text).key for text in VARIED]
    assert header == ["run", *keys, *METRIC_DEFINITIONS, "diverged"]
    assert len(rows) == N_RUNS and all(len(row) == len(header) for row in rows)
    assert [int(row[0]) for row in rows] == list(range(N_RUNS))
    values = np.array([[float(x) for x in row[1:1 + len(keys)]] for row in rows])
    np.testing.assert_array_equal(values, draw([parse_variation(t) for t in VARIED], N_RUNS, SEED))
    np.testing.assert_array_equal(values, result.values)
    assert [row[-1] for row in rows] == ["0"] * N_RUNS and not result.diverged.any()
    assert sorted(p.name for p in result.directory.iterdir()) == [
        "runs.csv", "summary.json", "sweep.png", "sweep.svg"]  # no runs.csv.partial left


def test_each_row_matches_the_scalar_simulator(sweep, library):
    result, header, rows = sweep
    keys = header[1:1 + len(VARIED)]
    names = header[1 + len(VARIED):-1]
    worst = 0.0
    for row in rows:
        scenario = _varied(SHORT, keys, [float(x) for x in row[1:1 + len(keys)]])
        expected = compute_metrics(wmrgen.simulate(scenario, library).as_dict())
        assert names == list(expected)  # the metrics.json keys, in order
        got = dict(zip(names, (float(x) for x in row[1 + len(keys):-1])))
        for name in names:
            assert got[name] == pytest.approx(expected[name], rel=0, abs=METRIC_ATOL), \
                f"run {row[0]}: {name}"
            assert got[name] == result.metrics[name][int(row[0])]
            worst = max(worst, abs(got[name] - expected[name]))
    print(f"max |sweep - scalar| over every metric of {len(rows)} runs: {worst:.2e}")


def test_summary_has_the_percentiles_of_the_rows(sweep):
    result, header, rows = sweep
    summary = json.loads((result.directory / "summary.json").read_text())
    assert (summary["scenario"], summary["runs"], summary["diverged"], summary["seed"]) == (
        "short_circle", N_RUNS, 0, SEED)
    assert summary["varied"] == {"gains.kD": [2.0, 4.0], "robot.initial_pose[0]": [-1.0, 1.0],
                                 "robot.initial_pose[2]": [-0.5, 0.5], "observer.C[1]": [0.5, 2.0]}
    assert set(summary["percentiles"]) == set(SUMMARY_METRICS)
    for name in SUMMARY_METRICS:
        column = np.array([float(row[header.index(name)]) for row in rows])
        assert summary["percentiles"][name] == {f"p{q}": np.percentile(column, q)
                                                for q in PERCENTILES}
        assert summary["percentiles"][name]["p5"] <= summary["percentiles"][name]["p95"]


def test_figure_is_written(sweep):
    directory = sweep[0].directory
    assert (directory / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (directory / "sweep.png").stat().st_size > 10_000
    assert "<svg" in (directory / "sweep.svg").read_text()[:1000]


def test_same_seed_same_csv_whatever_the_threads(sweep, tmp_path):
    two = _sweep(tmp_path / "two", threads=2)
    one = (sweep[0].directory / "runs.csv").read_bytes()
    assert (two.directory / "runs.csv").read_bytes() == one


def test_other_seed_other_csv(sweep, tmp_path):
    other = _sweep(tmp_path / "other", seed=SEED + 1, n=10)
    first = (sweep[0].directory / "runs.csv").read_text().splitlines()
    assert (other.directory / "runs.csv").read_text().splitlines()[1] != first[1]
    assert (other.directory / "runs.csv").read_text().splitlines()[0] == first[0]


def test_invalid_run_is_rejected_before_anything_is_written(tmp_path):
    values = draw([parse_variation("gains.kL=-1:1")], 50, seed=0)[:, 0]
    first = int(np.argmax(values <= 0))
    assert values[first] <= 0  # the range does produce an invalid run
    expected = re.escape(f"sweep run {first} (gains.kL={values[first]:g}): gains.kL: must be > 0")
    with pytest.raises(ScenarioError, match=expected + ".*narrow the --vary range"):
        _sweep(tmp_path, n=50, seed=0, varied=["gains.kL=-1:1"])
    assert not (tmp_path / "short_circle-sweep" / "runs.csv").exists()
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("key", ["gains.nope", "time.dt", "controller.law"])
def test_bad_key_is_rejected_before_anything_is_written(tmp_path, key):
    with pytest.raises(ScenarioError, match=re.escape(f"--vary {key}")):
        _sweep(tmp_path, n=4, varied=[f"{key}=1:2"])
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("n, threads, message", [(0, 1, "--n must be at least 1"),
                                                 (4, 0, "--threads must be at least 1")])
def test_bad_counts(tmp_path, n, threads, message):
    with pytest.raises(ScenarioError, match=message):
        _sweep(tmp_path, n=n, threads=threads)


#: peak |w| = 25.8 rad/s in every run to within a few ulp (1 ulp is 3.6e-15 here).
CONSTANT_TO_ROUNDING = 1e-12


def test_metric_equal_in_every_run_up_to_rounding_does_not_break_the_figure(tmp_path):
    # Varying C[1] alone leaves peak |w| = 25.8 (the initial turn) in every run, up to
    # one ulp: a histogram of it must not fail once runs.csv is already written.
    result = _sweep(tmp_path, n=24, varied=["observer.C[1]=0.5:2"])
    assert np.ptp(result.metrics["peak_abs_w"]) < CONSTANT_TO_ROUNDING
    assert (result.directory / "sweep.png").stat().st_size > 0


def test_diverging_runs_are_flagged_not_fatal(tmp_path, library):
    result = _sweep(tmp_path, n=16, seed=1, scenario=DIVERGING, varied=["gains.k1=1e4:2e4"])
    for value in result.values[:, 0]:  # the scalar simulator calls each of these runs diverged
        with pytest.raises(wmrgen.SimulationDiverged):
            wmrgen.simulate(set_value(DIVERGING, "gains.k1", value), library)
    header, rows = _read_csv(result.directory / "runs.csv")
    assert [row[-1] for row in rows] == ["1"] * 16 and result.diverged.all()
    assert all(x == "nan" for row in rows for x in row[2:-1])
    summary = json.loads((result.directory / "summary.json").read_text())
    assert summary["diverged"] == 16
    assert summary["percentiles"] == {name: None for name in SUMMARY_METRICS}
    assert (result.directory / "sweep.png").stat().st_size > 0


def test_diverged_flags_match_the_scalar_simulator_in_a_mixed_sweep(tmp_path, library):
    # t_end = 12 s: most runs overflow to inf, but some are still finite (|e| ~ 1e300).
    scenario = dataclasses.replace(DIVERGING, time=TimeGrid(t_end=12.0, dt=0.1, control="zoh"))
    values = draw([parse_variation("gains.k1=1e4:2e4")], 20, seed=1)[:, 0]
    scalar_diverged = []
    for value in values:
        try:
            wmrgen.simulate(set_value(scenario, "gains.k1", value), library)
            scalar_diverged.append(False)
        except wmrgen.SimulationDiverged:
            scalar_diverged.append(True)
    assert any(scalar_diverged) and not all(scalar_diverged)  # the sweep is mixed
    result = _sweep(tmp_path, n=20, seed=1, scenario=scenario, varied=["gains.k1=1e4:2e4"])
    assert list(result.diverged) == scalar_diverged
    assert (result.directory / "sweep.png").stat().st_size > 0


# --- the command line -----------------------------------------------------------------

@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "cli_circle.toml"
    path.write_text('name = "cli_circle"\n[time]\nt_end = 12.0\n')
    return path


def test_cli_sweep_prints_the_percentile_table(scenario_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(scenario_file), "--n", "24", "--vary", "gains.kD=2:4",
                 "--vary", "robot.initial_pose[1]=0:1", "--seed", "5", "--threads", "2",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    directory = out / "cli_circle-sweep"
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["runs"] == 24 and summary["seed"] == 5
    assert lines[0] == "sweep cli_circle: 24 runs, seed 5, 2 thread(s)"
    assert lines[1].split() == ["metric", *(f"p{q}" for q in PERCENTILES)]
    for line, name in zip(lines[2:], SUMMARY_METRICS):
        row = summary["percentiles"][name]
        assert line.split() == [name, *(f"{row[f'p{q}']:.4g}" for q in PERCENTILES)]
    assert lines[2 + len(SUMMARY_METRICS)].startswith("0 diverged;")
    header, rows = _read_csv(directory / "runs.csv")
    assert header[1:3] == ["gains.kD", "robot.initial_pose[1]"] and len(rows) == 24


def test_cli_sweep_shows_a_progress_bar(scenario_file, tmp_path, capsys):
    assert main(["sweep", str(scenario_file), "--n", "8", "--vary", "gains.kD=2:4",
                 "--threads", "1", "--out", str(tmp_path / "out")]) == 0
    assert "8/8 runs" in capsys.readouterr().err


@pytest.mark.parametrize("arguments, message", [
    (["--vary", "gains.kD"], "--vary 'gains.kD': expected KEY=LO:HI"),
    (["--vary", "gains.kD=4:2"], "--vary 'gains.kD=4:2': need finite LO <= HI"),
    (["--vary", "gains.nope=1:2"], "--vary gains.nope: no such scenario key"),
    ([], "sweep: give at least one --vary KEY=LO:HI"),
    (["--vary", "gains.kD=2:4", "--n", "0"], "--n must be at least 1"),
])
def test_cli_sweep_errors(scenario_file, tmp_path, capsys, arguments, message):
    out = tmp_path / "out"
    assert main(["sweep", str(scenario_file), "--out", str(out), *arguments]) == 2
    err = capsys.readouterr().err
    assert f"wmrgen: error: {message}" in err and "Traceback" not in err
    assert not out.exists()
