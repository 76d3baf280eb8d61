"""``wmrgen sweep`` (wmrgen.sim._sweep, _sweep_plan, _sweep_run): where each varied key
goes, seeded draws, checks of the drawn values, the sweep's files, and each row against
the scalar simulator of the same run (the arguments themselves: test_sweep_spec)."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from sweep_helpers import chunk_metrics, draw
from wmrgen.cli import main
from wmrgen.errors import ArgumentError
from wmrgen.scenario import Scenario, ScenarioError
from wmrgen.sim import METRIC_DEFINITIONS, compute_metrics
from wmrgen.sim._sweep_files import PERCENTILES, SUMMARY_METRICS
from wmrgen.sim._sweep_plan import sweep_inputs, varied_columns
from wmrgen.sim._sweep_run import kernel_metrics
from wmrgen.sim._sweep_spec import Variation
from tiers import slow

#: Sweep metrics (batch simulator) vs compute_metrics of wmrgen.simulate: the
#: signals agree to ~1e-12 (-ffast-math reassociation, libmvec <= 4 ulp, see
#: test_batch); max/abs/RMS of them move by no more than that. 100x margin.
METRIC_ATOL = 1e-10
#: Circle, paper controller, 12 s so that the 10 s windows of the metrics exist.
SHORT = Scenario(name="short_circle", values={"time.t_end": 12.0})
VARIED = ("gains.kD=2:4", "robot.initial_pose[0]=-1:1", "robot.initial_pose[2]=-0.5:0.5",
          "observer.C[1]=0.5:2")
N_RUNS = 100  # two chunks of the sweep (64 + 36): two threads have work
SEED = 20261212
#: Sampled conventional law with k1 dt >= 1000 (test_simulation): overflows to inf.
DIVERGING = Scenario(name="diverging", values={
    "controller.law": "bc", "controller.ndob": False, "time.t_end": 40.0, "time.dt": 0.1,
    "time.control": "zoh"})


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as handle:
        header, *rows = csv.reader(handle)
    return header, rows


def _varied(scenario: Scenario, keys, values) -> Scenario:
    """``scenario`` with each key set to its value (elements of one list among them)."""
    return scenario.with_values({key: float(value) for key, value in zip(keys, values)})


# --- varied_columns and sweep_inputs (set_value's successors) ------------------------

@pytest.mark.parametrize("scenario, key, value", [
    (Scenario(), "gains.kD", 3.5),
    (Scenario(), "robot.initial_pose[0]", -0.25),  # not in p: the initial pose
    (Scenario(), "robot.initial_pose[2]", 0.5),
    (Scenario(), "observer.C[1]", 0.75),
    (Scenario(), "path.radius", 3.0),
    (Scenario(), "robot.r", 0.5),
    (Scenario(values={"controller.law": "bc"}), "gains.k1", 6.0),
    (Scenario(values={"path.kind": "line"}), "path.velocity[1]", 0.5),
])
def test_sweep_inputs_change_that_key_only(scenario, key, value):
    """One drawn value lands where Scenario.with_values puts it, and nowhere else."""
    (place,) = varied_columns(scenario, [Variation(key, value, value)])
    poses, P = sweep_inputs(scenario, [Variation(key, value, value)], np.array([[value]]))
    changed = scenario.with_values({key: value})  # the other implementation of the same change
    np.testing.assert_array_equal(P[0], changed.parameter_vector())
    np.testing.assert_array_equal(poses[0], changed.initial_pose)
    p_base = scenario.parameter_vector()
    differ = np.flatnonzero(p_base != P[0])
    names = [e.name for e in scenario.assembly.entries]
    if key.startswith("robot.initial_pose"):
        assert place == ("pose", int(key[-2])) and list(differ) == []
        assert list(np.flatnonzero(poses[0] != np.array(scenario.initial_pose))) == [place[1]]
    else:
        assert place == ("p", names.index(key)) and list(differ) == [names.index(key)]
        assert P[0, names.index(key)] == value
        np.testing.assert_array_equal(poses[0], scenario.initial_pose)


def test_sweep_inputs_put_every_run_in_its_row():
    variations = [Variation.parse(text) for text in VARIED]
    values = draw(variations, 11, seed=5)
    poses, P = sweep_inputs(SHORT, variations, values)
    assert poses.shape == (11, 3) and P.shape == (11, len(SHORT.assembly.entries))
    keys = [v.key for v in variations]
    for i, row in enumerate(values):
        changed = _varied(SHORT, keys, row)
        np.testing.assert_array_equal(P[i], changed.parameter_vector())
        np.testing.assert_array_equal(poses[i], changed.initial_pose)


#: The runtime keys of the default structure, as the error message lists them.
DEFAULT_KEYS = ", ".join(e.name for e in Scenario().assembly.entries)


@pytest.mark.parametrize("scenario, key", [
    (Scenario(), "gains.k1"),  # the conventional law's gain: not in a bflbc graph
    (Scenario(values={"controller.law": "bc"}), "gains.kD"),  # and the other way round
    (Scenario(), "time.t_end"),  # a setting: fixes the horizon of every run
    (Scenario(), "nowhere.kD"),
    (Scenario(), "gains.nope"),
    (Scenario(), "name.x"),
    (Scenario(values={"path.kind": "line"}), "path.radius"),  # the circle's key
    (Scenario(values={"disturbance.model": "none"}), "disturbance.scale"),  # not in the graph
    (Scenario(values={"controller.ndob": False}), "observer.C[0]"),  # no compensation
    (Scenario(), "robot.initial_pose[3]"),
    (Scenario(), "observer.C[2]"),
    (Scenario(), "gains.kD[0]"),
    (Scenario(), "controller.law"),  # structural: one build per value
    (Scenario(), "controller.ndob"),
    (Scenario(), "robot.initial_pose"),  # a list: vary one element as key[i]
    (Scenario(), "observer.C"),
    (Scenario(), "gains"),
    (Scenario(), "robot.initial_pose[-1]"),
])
def test_a_key_that_is_not_a_runtime_number_is_refused(scenario, key):
    names = ", ".join(e.name for e in scenario.assembly.entries)
    message = re.escape(f"the varied key {key}: not a number of this scenario's graph (its "
                        f"runtime keys: {names}; and robot.initial_pose[0..2])")
    with pytest.raises(ScenarioError, match=message):
        varied_columns(scenario, [Variation(key, 1.0, 2.0)])


def test_the_message_lists_the_runtime_keys_of_the_structure():
    with pytest.raises(ScenarioError) as caught:
        varied_columns(Scenario(), [Variation("gains.k1", 1.0, 2.0)])
    text = str(caught.value)
    for name in ("gains.kD", "gains.kL", "observer.C[1]", "robot.r", "path.radius"):
        assert name in text
    assert "gains.k1," not in text and "gains.k2" not in text


def test_a_drawn_time_step_must_divide_the_run(tmp_path):
    """changed on purpose: time.dt may vary (issue 14); a drawn dt that leaves no whole
    number of steps is refused, with the run and the value named, before any run."""
    with pytest.raises(ScenarioError, match=r"^sweep run 0 \(time\.dt=0\.0\d+\): time\.dt: must "
                                            r"divide time\.t_end = 12\.0 into whole steps"):
        _sweep(tmp_path, n=4, varied=["time.dt=0.011:0.019"])
    assert not (tmp_path / f"{SHORT.name}-sweep").exists()


@slow  # a sweep of its own on a second grid
def test_a_varied_time_step_runs_on_its_own_grid(tmp_path, library):
    result = _sweep(tmp_path, n=3, varied=["time.dt=0.02:0.02"])
    expected = wmrgen.simulate(SHORT.with_values({"time.dt": 0.02}))
    for name in METRIC_DEFINITIONS:
        assert result.metrics[name][0] == pytest.approx(expected.metrics[name], rel=0,
                                                        abs=METRIC_ATOL), name


# --- draw -----------------------------------------------------------------------------

def test_draw_is_seeded_and_within_the_ranges():
    variations = [Variation.parse(text) for text in VARIED]
    values = draw(variations, 500, seed=3)
    assert values.shape == (500, len(VARIED))
    np.testing.assert_array_equal(values, draw(variations, 500, seed=3))
    assert not np.array_equal(values, draw(variations, 500, seed=4))
    lows, highs = np.array([v.low for v in variations]), np.array([v.high for v in variations])
    assert np.all(values >= lows) and np.all(values <= highs)
    assert np.all(values.max(axis=0) - values.min(axis=0) > 0.9 * (highs - lows))  # fills them
    constant = draw([Variation("gains.kL", 2.0, 2.0)], 10, seed=3)
    np.testing.assert_array_equal(constant, 2.0)


# --- wmrgen.sweep ----------------------------------------------------------------------

def _sweep(out: Path, seed: int = SEED, threads: int = 1, n: int = N_RUNS, scenario=SHORT,
           varied=VARIED):
    variations = [Variation.parse(text) for text in varied]
    return wmrgen.sweep(scenario, variations, n, seed=seed, threads=threads, out=out)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """One sweep of N_RUNS runs on one thread, and its runs.csv."""
    result = _sweep(tmp_path_factory.mktemp("sweep"))
    return result, *_read_csv(result.directory / "runs.csv")


def test_runs_csv_has_one_row_per_run_in_order(sweep):
    result, header, rows = sweep
    keys = [Variation.parse(text).key for text in VARIED]
    assert header == ["run", *keys, *METRIC_DEFINITIONS, "status"]
    assert len(rows) == N_RUNS and all(len(row) == len(header) for row in rows)
    assert [int(row[0]) for row in rows] == list(range(N_RUNS))
    values = np.array([[float(x) for x in row[1:1 + len(keys)]] for row in rows])
    np.testing.assert_array_equal(values, draw([Variation.parse(t) for t in VARIED], N_RUNS, SEED))
    np.testing.assert_array_equal(values, result.values)
    assert [row[-1] for row in rows] == ["ok"] * N_RUNS and not result.diverged.any()
    # changed on purpose: the figure is written as PNG only (no sweep.svg); no staging left;
    # runs.parquet beside runs.csv (issue 14)
    assert sorted(p.name for p in result.directory.iterdir()) == [
        "runs.csv", "runs.parquet", "summary.json", "sweep.png"]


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
    assert summary == result.summary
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


@slow  # two more sweeps; the fixture's sweep is checked row by row
def test_same_seed_same_csv_whatever_the_threads(sweep, tmp_path):
    two = _sweep(tmp_path / "two", threads=2)
    one = (sweep[0].directory / "runs.csv").read_bytes()
    assert (two.directory / "runs.csv").read_bytes() == one


@slow  # another sweep
def test_other_seed_other_csv(sweep, tmp_path):
    other = _sweep(tmp_path / "other", seed=SEED + 1, n=10)
    first = (sweep[0].directory / "runs.csv").read_text().splitlines()
    assert (other.directory / "runs.csv").read_text().splitlines()[1] != first[1]
    assert (other.directory / "runs.csv").read_text().splitlines()[0] == first[0]


@slow  # the proposed law's rows are checked in the fast tier
def test_a_sweep_of_the_conventional_law_matches_the_scalar_simulator(tmp_path):
    # 18 signals (no e_D_norm): the metrics read the columns by the structure's names
    scenario = Scenario(name="short_bc", values={"time.t_end": 12.0, "controller.law": "bc",
                                                 "controller.ndob": False})
    result = _sweep(tmp_path, n=10, scenario=scenario,
                    varied=["gains.k1=2:6", "robot.initial_pose[1]=0:1"])
    for i, (k1, y0) in enumerate(result.values):
        expected = compute_metrics(wmrgen.simulate(scenario.with_values(
            {"gains.k1": k1, "robot.initial_pose[1]": y0})).as_dict())
        for name, value in expected.items():
            assert result.metrics[name][i] == pytest.approx(value, rel=0, abs=METRIC_ATOL), \
                f"run {i}: {name}"


@pytest.mark.parametrize("varied, key, reason", [
    ("gains.kL=-1:1", "gains.kL", "must be > 0"),  # the declared rule of the key
    ("observer.C[1]=-1:1", "observer.C[1]", "must be >= 0"),
    ("normaliser.slope=1:3", "normaliser.slope", "must be >= 2 / E = 2"),  # E * slope >= 2
    # the composite law's constraint, reported on the key that brings it in
    ("robot.r=0:0", "controller.ndob", "the composite law eq (11)-(13) needs robot.r != 0"),
])
def test_a_drawn_value_outside_its_range_is_refused_before_any_run(tmp_path, varied, key, reason):
    variation = Variation.parse(varied)
    values = draw([variation], 50, seed=0)[:, 0]
    scenario = lambda x: SHORT.with_values({variation.key: float(x)})
    invalid = []
    for x in values:  # which draws the scenario itself refuses: the sweep must agree
        try:
            scenario(x)
            invalid.append(False)
        except ScenarioError:
            invalid.append(True)
    first = invalid.index(True)  # the range does produce an invalid run
    expected = re.escape(f"sweep run {first} ({variation.key}={values[first]:g}): {key}: {reason}")
    with pytest.raises(ScenarioError, match=expected + ".*narrow the ranges drawn from"):
        _sweep(tmp_path, n=50, seed=0, varied=[varied])
    assert not any(tmp_path.iterdir())  # nothing written, no run started


@pytest.mark.parametrize("key", ["gains.nope", "time.t_end", "controller.law", "gains.k1"])
def test_bad_key_is_rejected_before_anything_is_written(tmp_path, key):
    with pytest.raises(ScenarioError, match=re.escape(f"the varied key {key}: ")
                       + ".*runtime keys: " + re.escape(DEFAULT_KEYS)):
        _sweep(tmp_path, n=4, varied=[f"{key}=1:2"])
    assert not any(tmp_path.iterdir())


# changed on purpose: wmrgen.sweep names its own arguments (the CLI says --n, --threads);
# an argument wrong whatever the scenario is an ArgumentError (a ValueError), no ScenarioError
@pytest.mark.parametrize("n, threads, message", [
    (0, 1, "sweep: n must be a whole number >= 1, got 0"),
    (4, 0, "sweep: threads must be a whole number >= 1, got 0"),
    (2.5, 1, "sweep: n must be a whole number >= 1, got 2.5")])
def test_bad_counts(tmp_path, n, threads, message):
    with pytest.raises(ArgumentError, match=message):
        _sweep(tmp_path, n=n, threads=threads)
    assert not any(tmp_path.iterdir())


#: peak |w| = 25.8 rad/s in every run to within a few ulp (1 ulp is 3.6e-15 here).
CONSTANT_TO_ROUNDING = 1e-12


@slow  # a sweep and a figure of its own
def test_metric_equal_in_every_run_up_to_rounding_does_not_break_the_figure(tmp_path):
    # Varying C[1] alone leaves peak |w| = 25.8 (the initial turn) in every run, up to
    # one ulp: a histogram of it must not fail once runs.csv is already written.
    result = _sweep(tmp_path, n=24, varied=["observer.C[1]=0.5:2"])
    assert np.ptp(result.metrics["peak_abs_w"]) < CONSTANT_TO_ROUNDING
    assert (result.directory / "sweep.png").stat().st_size > 0


def test_diverging_runs_are_flagged_not_fatal(tmp_path):
    result = _sweep(tmp_path, n=16, seed=1, scenario=DIVERGING, varied=["gains.k1=1e4:2e4"])
    for value in result.values[:, 0]:  # the scalar simulator calls each of these runs diverged
        with pytest.raises(wmrgen.SimulationDiverged):
            wmrgen.simulate(DIVERGING.with_values({"gains.k1": float(value)}))
    header, rows = _read_csv(result.directory / "runs.csv")
    assert [row[-1] for row in rows] == ["diverged"] * 16 and result.diverged.all()
    assert all(x == "nan" for row in rows for x in row[2:-1])
    summary = json.loads((result.directory / "summary.json").read_text())
    assert summary["diverged"] == 16
    assert summary["percentiles"] == {name: None for name in SUMMARY_METRICS}
    assert (result.directory / "sweep.png").stat().st_size > 0


#: RK4's stability limit on the negative real axis, |lambda dt| = 2.785: the feedback
#: k1 on e_D of eq (5) is integrated stably below it and blows up above it.
RK4_LIMIT = 2.785293563405282


def test_statuses_match_the_scalar_simulator_in_a_mixed_sweep(tmp_path):
    """k1 dt across RK4's stability limit: the runs below it track, those above diverge
    (finite blow-ups included, which a check for non-finite values alone let pass), and
    every row's status is the scalar simulator's."""
    scenario = Scenario(name="rk4_limit", values={
        "controller.law": "bc", "controller.ndob": False, "time.t_end": 12.0})
    values = draw([Variation.parse("gains.k1=1:600")], 40, seed=1)[:, 0]
    with pytest.warns(RuntimeWarning, match="gains.k1 x time.dt"):
        scalar = [wmrgen.simulate(scenario.with_values({"gains.k1": float(v)}),
                                  allow_divergence=True).status for v in values]
    product = values * scenario["time.dt"]
    assert {s for s, x in zip(scalar, product) if x < 0.9 * RK4_LIMIT} == {"ok"}
    assert {s for s, x in zip(scalar, product) if x > 1.1 * RK4_LIMIT} == {"diverged"}
    result = _sweep(tmp_path, n=40, seed=1, scenario=scenario, varied=["gains.k1=1:600"])
    # changed on purpose: up to 10 % past the limit RK4 amplifies each step's rounding
    # a little, so the batch (-ffast-math) and the scalar runs part at O(1) within 2 s
    # and whether |v| reaches 10x its scale by t_end is decided by rounding; there
    # both must only agree that the run does not track
    band = (product > RK4_LIMIT) & (product <= 1.1 * RK4_LIMIT)
    batch = list(result.statuses)
    assert [b for b, edge in zip(batch, band) if not edge] == [
        s for s, edge in zip(scalar, band) if not edge]
    assert all(b != "ok" and s != "ok" for b, s, edge in zip(batch, scalar, band) if edge)
    summary = json.loads((result.directory / "summary.json").read_text())
    assert summary["statuses"] == {s: batch.count(s) for s in ("ok", "not converged", "diverged")}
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
    assert lines[0] == "sweep cli_circle: 24 draws, seed 5, on 2 thread(s)"  # changed on purpose: grids
    assert lines[1].split() == ["metric", *(f"p{q}" for q in PERCENTILES)]
    for line, name in zip(lines[2:], SUMMARY_METRICS):
        row = summary["percentiles"][name]
        assert line.split() == [name, *(f"{row[f'p{q}']:.4g}" for q in PERCENTILES)]
    assert lines[2 + len(SUMMARY_METRICS)].startswith("24 ok, 0 not converged, 0 diverged;")
    header, rows = _read_csv(directory / "runs.csv")
    assert header[1:3] == ["gains.kD", "robot.initial_pose[1]"] and len(rows) == 24


@slow  # the CLI sweep's table is checked in the fast tier
def test_cli_sweep_shows_a_progress_bar(scenario_file, tmp_path, capsys):
    assert main(["sweep", str(scenario_file), "--n", "8", "--vary", "gains.kD=2:4",
                 "--threads", "1", "--out", str(tmp_path / "out")]) == 0
    assert "8/8 runs" in capsys.readouterr().err


# changed on purpose: command-line mistakes exit 2 with the usage and "wmrgen sweep: error:";
# a key the scenario's graph does not have is a scenario error, exit 1 with "wmrgen: error:"
@pytest.mark.parametrize("arguments, status, message", [
    (["--vary", "gains.kD"], 2, "wmrgen sweep: error: --vary 'gains.kD': expected KEY=LO:HI"),
    (["--vary", "gains.kD=4:2"], 2, "wmrgen sweep: error: --vary 'gains.kD=4:2': need finite "
                                    "LO <= HI"),
    # changed on purpose: the library's rule and message, the CLI naming its option
    ([], 2, "wmrgen sweep: error: nothing to vary; give --vary (keys drawn at random) or "
         "--grid (a grid of values)"),
    (["--vary", "gains.kD=2:4", "--n", "0"], 2,
     "wmrgen sweep: error: --n must be a whole number >= 1, got 0"),
    (["--vary", "gains.nope=1:2"], 1, "wmrgen: error: the varied key gains.nope: not a number of "
                                      "this scenario's graph"),
    (["--vary", "gains.k1=1:2"], 1, "wmrgen: error: the varied key gains.k1: not a number of "
                                    "this scenario's graph"),
    (["--vary", "gains.kL=-1:1", "--n", "50"], 1, "wmrgen: error: sweep run "),
])
def test_cli_sweep_errors(scenario_file, tmp_path, capsys, arguments, status, message):
    out = tmp_path / "out"
    assert main(["sweep", str(scenario_file), "--out", str(out), *arguments]) == status
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert ("usage: wmrgen sweep" in err) == (status == 2)
    assert not out.exists()


@slow  # the circle and the line are swept in the tests above
@pytest.mark.parametrize("name, varied", [
    ("lemniscate_proposed", ["gains.kD=2:4", "path.omega=0.3:0.6", "path.half_width=2:4"]),
    ("lemniscate_conventional", ["gains.k1=2:6", "path.center[0]=14:16"]),
    ("waypoints_loop", ["gains.kD=2:4", "robot.initial_pose[1]=8:10"]),  # points: structure
    ("expression_wave", ["gains.kL=5:15", "robot.initial_pose[2]=-0.5:0.5"]),
])
def test_a_sweep_on_each_path_kind_matches_the_scalar_simulator(name, varied, tmp_path):
    scenario = wmrgen.load_scenario(Path(__file__).resolve().parents[1] / "scenarios"
                                    / f"{name}.toml").with_values({"time.t_end": 12.0})
    result = _sweep(tmp_path, n=6, scenario=scenario, varied=varied)
    keys = [Variation.parse(text).key for text in varied]
    for i, row in enumerate(result.values):
        expected = compute_metrics(wmrgen.simulate(_varied(scenario, keys, row)).as_dict())
        for metric, value in expected.items():
            assert result.metrics[metric][i] == pytest.approx(value, rel=0, abs=METRIC_ATOL), \
                f"run {i}: {metric}"


# --- the public API and the in-kernel reductions ---------------------------------------

def test_api_returns_arrays_and_writes_nothing_without_out(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = wmrgen.sweep(SHORT, vary={"gains.kD": (2.0, 4.0), "observer.L": (20, 30)}, n=9,
                          seed=SEED)
    assert result.directory is None and not any(tmp_path.iterdir())
    assert result.keys == ["gains.kD", "observer.L"] and result.values.shape == (9, 2)
    assert set(result.metrics) == {*METRIC_DEFINITIONS, "status"}
    assert all(result.metrics[k].shape == (9,) for k in result.metrics)
    assert list(result.statuses) == ["ok"] * 9
    lows, highs = result.values.min(axis=0), result.values.max(axis=0)
    assert lows[0] >= 2.0 and highs[0] <= 4.0 and lows[1] >= 20 and highs[1] <= 30


def test_api_takes_a_scenario_file_and_checks_its_arguments(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "from_file"\n[time]\nt_end = 12.0\n')
    assert wmrgen.sweep(path, {"gains.kD": (2, 3)}, n=2).values.shape == (2, 1)
    # changed on purpose: ArgumentError (a ValueError), not ScenarioError: the file is fine
    with pytest.raises(ArgumentError, match=r"vary\['gains.kD'\] must be \(low, high\)"):
        wmrgen.sweep(path, {"gains.kD": 2.0}, n=2)
    with pytest.raises(ArgumentError, match="sweep: threads must be a whole number"):
        wmrgen.sweep(path, {"gains.kD": (2, 3)}, n=2, threads=True)



@pytest.mark.parametrize("name", ["circle_proposed", "circle_conventional", "straight_point"])
def test_kernel_reductions_equal_the_tracker_on_the_batch_signals(rng, name):
    """The same batch graph, judged two ways: reduced in C during the run, and by the
    Tracker over the recorded signals of the same runs."""
    from wmrgen.codegen._batch import load_batch
    from wmrgen.sim._sweep_run import kernel_metrics
    from wmrgen.testing import load_signal_batch

    scenario = wmrgen.load_scenario(Path(__file__).parents[1] / "scenarios" / f"{name}.toml")
    simulator = load_batch(scenario.structure)
    poses = rng.uniform([-1.0, -1.0, -np.pi], [1.0, 2.0, np.pi], (11, 3))
    P = np.tile(scenario.parameter_vector(), (11, 1))
    initial = wmrgen.load_library(scenario).function("initial_state")
    X0 = np.array([initial(pose, p)[0].ravel() for pose, p in zip(poses, P)])
    n_points, t_end = scenario.n_steps + 1, scenario["time.t_end"]
    signals = load_signal_batch(scenario.structure).run(X0, P, n_points)  # the same runs
    expected, expected_status = chunk_metrics(signals,
                                              scenario.assembly.signal_names, t_end)
    got, status = kernel_metrics(simulator, poses, P, n_points, scenario.dt, t_end)
    assert list(status) == list(expected_status)
    for key in METRIC_DEFINITIONS:
        # two compiled kernels under -ffast-math (contracted and reordered apart) and
        # sums in time order against numpy's pairwise ones: the batch tolerance above
        np.testing.assert_allclose(got[key], expected[key], rtol=0, atol=METRIC_ATOL,
                                   err_msg=key)


def test_kernel_flags_divergence_like_the_tracker():
    from wmrgen.codegen._batch import load_batch

    scenario = DIVERGING.with_values({"gains.k1": 1e4})
    with pytest.warns(RuntimeWarning):
        expected = wmrgen.simulate(scenario, allow_divergence=True)
    poses = np.array([scenario.initial_pose, (0.0, 0.0, 0.0)], dtype=float)
    P = np.tile(scenario.parameter_vector(), (2, 1))
    metrics, status = kernel_metrics(load_batch(scenario.structure), poses, P,
                                     scenario.n_steps + 1, scenario.dt, scenario["time.t_end"])
    assert expected.status == status[0] == "diverged"
    assert all(np.isnan(metrics[k][0]) for k in METRIC_DEFINITIONS)
