"""Grid and structured sweeps (wmrgen.sim._sweep_plan): grid axes, their product with
random draws, structural keys and time.dt on a grid, runs.parquet, and sweeps that keep
no runs in memory."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.errors import ArgumentError
from wmrgen.scenario import Scenario, ScenarioError
from wmrgen.sim import METRIC_DEFINITIONS
from wmrgen.sim._sweep_files import read_column
from tiers import slow

#: As in test_sweep: the batch kernel against the scalar simulator, 100x the ~1e-12 seen.
METRIC_ATOL = 1e-10
#: The paper's circle, sampled, 12 s (the 10 s windows exist).
ZOH = Scenario(name="zoh_circle", values={"time.t_end": 12.0, "time.control": "zoh"})


def _cells(result):
    return [tuple(row) for row in result.values]


def test_a_grid_of_time_steps_and_laws_matches_the_scalar_runs():
    dts, laws = [0.01, 0.02, 0.04], ["bflbc", "bc", "point"]
    result = wmrgen.sweep(ZOH, grid={"time.dt": dts, "controller.law": laws})
    assert result.keys == ["time.dt", "controller.law"]
    assert _cells(result) == [(dt, law) for dt in dts for law in laws]  # first axis slowest
    for i, (dt, law) in enumerate(_cells(result)):
        scalar = wmrgen.simulate(ZOH.with_values({"time.dt": dt, "controller.law": law}))
        assert result.statuses[i] == scalar.status
        for name in METRIC_DEFINITIONS:
            assert result.metrics[name][i] == pytest.approx(scalar.metrics[name], rel=0,
                                                            abs=METRIC_ATOL), (dt, law, name)


def test_grid_and_draws_combine(tmp_path):
    result = wmrgen.sweep(ZOH, vary={"gains.kL": (0.5, 1.5)}, n=5, seed=4,
                          grid={"gains.kD": [2.0, 3.0]}, out=tmp_path)
    assert result.keys == ["gains.kD", "gains.kL"] and result.values.shape == (10, 2)
    np.testing.assert_array_equal(result.values[:5, 0], 2.0)
    np.testing.assert_array_equal(result.values[5:, 0], 3.0)
    draws = np.random.default_rng(4).uniform(0.5, 1.5, size=10)  # one generator, run order
    np.testing.assert_array_equal(result.values[:, 1], draws)
    for i in (0, 7):
        kD, kL = result.values[i]
        scalar = wmrgen.simulate(ZOH.with_values({"gains.kD": kD, "gains.kL": kL}))
        assert result.metrics["rms_pos_err_last10s"][i] == pytest.approx(
            scalar.metrics["rms_pos_err_last10s"], rel=0, abs=METRIC_ATOL)


def test_runs_parquet_holds_what_runs_csv_holds(tmp_path):
    result = wmrgen.sweep(ZOH, vary={"observer.L": (20.0, 30.0)}, n=3, seed=1,
                          grid={"controller.law": ["bflbc", "point"]}, out=tmp_path)
    with open(result.directory / "runs.csv", newline="") as handle:
        header, *rows = csv.reader(handle)
    parquet = result.directory / "runs.parquet"
    assert header == ["run", "controller.law", "observer.L", *METRIC_DEFINITIONS, "status"]
    for j, name in enumerate(header):
        column = read_column(parquet, name)
        if name in ("controller.law", "status"):
            assert list(column) == [row[j] for row in rows], name
        else:
            np.testing.assert_array_equal(column, [float(row[j]) for row in rows], err_msg=name)


@slow  # two sweeps of their own
def test_keep_false_holds_no_runs_and_writes_the_same_files(tmp_path):
    vary, grid = {"gains.kL": (0.5, 1.5)}, {"gains.kD": [2.0, 3.0]}
    kept = wmrgen.sweep(ZOH, vary, 20, seed=2, grid=grid, out=tmp_path / "a")
    streamed = wmrgen.sweep(ZOH, vary, 20, seed=2, grid=grid, out=tmp_path / "b", keep=False)
    assert streamed.values is None and streamed.metrics is None
    for name in ("runs.csv", "runs.parquet"):
        assert (kept.directory / name).read_bytes() == (streamed.directory / name).read_bytes()
    drop = lambda s: {k: v for k, v in s.items() if k != "seconds"}
    assert drop(kept.summary) == drop(streamed.summary)
    with pytest.raises(ArgumentError, match="keep=False without out"):  # changed on purpose
        wmrgen.sweep(ZOH, vary, 2, keep=False)


# changed on purpose: arguments wrong whatever the scenario raise ArgumentError (a
# ValueError), those the scenario refuses ScenarioError
@pytest.mark.parametrize("kwargs, error, message", [
    ({}, ArgumentError, r"sweep: nothing to vary; give vary \(keys drawn at random\) or grid"),
    ({"grid": {"gains.kD": [2.0]}, "n": 5}, ArgumentError,
     "sweep: n=5 without vary would repeat identical"),
    ({"vary": {"gains.kD": (2, 3)}}, ArgumentError, "sweep: give n, the number of draws"),
    ({"vary": {"gains.kD": (2, 3)}, "n": 2, "grid": {"gains.kD": [2.0]}}, ArgumentError,
     "sweep: gains.kD is given twice"),
    ({"grid": {"controller.law": ["bc", "nope"]}}, ScenarioError,
     "sweep cell controller.law=nope: .*controller.law"),
    ({"grid": {"time.dt": [0.01, 0.07]}}, ScenarioError,
     "sweep cell time.dt=0.07: .*time.dt: must divide time.t_end = 12.0 into whole steps"),
    ({"grid": {"controller.law": ["bflbc", "bc"]}, "vary": {"gains.kD": (2, 3)}, "n": 2},
     ScenarioError,
     r"sweep cell controller.law=bc: the varied key gains.kD: not a number of this "
     r"scenario's graph"),
    ({"grid": {"gains.kD": "2,3"}}, ArgumentError,
     r"sweep: grid\['gains.kD'\] must be a list of values"),
])
def test_bad_sweeps_give_one_line_errors_before_any_run(tmp_path, kwargs, error, message):
    with pytest.raises(error, match=message) as caught:
        wmrgen.sweep(ZOH, out=tmp_path, **kwargs)
    assert "\n" not in str(caught.value)
    assert not any(tmp_path.iterdir())


def test_cli_grid_sweep_and_its_errors(tmp_path, capsys):
    path = tmp_path / "zoh.toml"
    path.write_text('name = "zoh_cli"\n[time]\nt_end = 12.0\ncontrol = "zoh"\n')
    assert main(["sweep", str(path), "--grid", "time.dt=0.01,0.02", "--grid",
                 "controller.law=bc,point", "--out", str(tmp_path / "out"), "--threads", "1"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "sweep zoh_cli: 2 time.dt x 2 controller.law, seed 0, on 1 thread(s)"
    rows = (tmp_path / "out" / "zoh_cli-sweep" / "runs.csv").read_text().splitlines()
    assert [r.split(",")[1:3] for r in rows[1:]] == [["0.01", "bc"], ["0.01", "point"],
                                                      ["0.02", "bc"], ["0.02", "point"]]
    assert main(["sweep", str(path), "--n", "10", "--grid", "gains.kD=2,3"]) == 2
    assert "--n 10 without --vary would repeat identical runs" in capsys.readouterr().err
    assert main(["sweep", str(path), "--grid", "gains.kD=2:4"]) == 2
    assert "--grid 'gains.kD=2:4': expected KEY=LO:HI:N" in capsys.readouterr().err


# --- the sample-time study ---------------------------------------------------------------

def test_largest_tracking_stops_at_the_first_run_that_does_not_track():
    from wmrgen.sim._sample_times import largest_tracking

    dts = [0.04, 0.01, 0.02, 0.08, 0.1]
    assert largest_tracking(dts, ["ok"] * 5, [0.12, 0.1, 0.11, 0.19, 0.5]) == 0.08
    assert largest_tracking(dts, ["ok", "ok", "ok", "diverged", "ok"], [0.1] * 5) == 0.04
    assert largest_tracking(dts, ["ok", "ok", "not converged", "ok", "ok"], [0.1] * 5) == 0.01
    assert largest_tracking(dts, ["ok"] * 5, [0.1, None, 0.1, 0.1, 0.1]) is None


def test_cli_sample_times_writes_the_study_and_its_figure(tmp_path, capsys):
    import json

    from wmrgen.sim import _sample_times

    study = _sample_times.sample_time_study(Path(__file__).parents[1] / "scenarios",
                                            sample_times=(0.01, 0.05, 0.1))
    assert set(study) == set(_sample_times.LAW_SCENARIOS)
    for row in study.values():
        assert row["dt"] == [0.01, 0.05, 0.1] and len(row["status"]) == 3
        scalar = wmrgen.simulate(wmrgen.load_scenario(
            Path(__file__).parents[1] / "scenarios" / f"{row['scenario']}.toml").with_values(
            {"time.dt": 0.05, "time.control": "zoh"}), allow_divergence=True)
        assert row["status"][1] == scalar.status
    figure = tmp_path / "sample_times.png"
    assert main(["sample-times", "--out", str(tmp_path), "--figure", str(figure),
                 "--threads", "1"]) == 0
    written = json.loads((tmp_path / "sample_times.json").read_text())
    assert "tracks up to dt" in capsys.readouterr().out
    assert figure.stat().st_size > 0 and set(written) == set(_sample_times.LAW_SCENARIOS)
