"""wmrgen tune: the exact gradient of the compiled rollout against central differences
of the same compiled run, a tuned result that is a local optimum, a tuned file that
`wmrgen sim` runs to the cost the optimiser reported, limits held at every sample, and
bad arguments named before anything is built."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.scenario import load_scenario
from tiers import slow
from wmrgen.tuning import Cost, Limit, cost_of
from wmrgen.tuning._rollout import compiled, rollout

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Short runs: the gradient's accuracy does not depend on the length, its cost does.
SHORT = {"time.t_end": 6.0}
#: Three structures and the keys tuned in each (the issue's three).
STRUCTURES = {
    "bflbc+ndob circle": ("circle_proposed", {}, ("gains.kD", "gains.kL", "gains.ktheta",
                                                  "gains.T")),
    "bc line": ("straight_conventional", {}, ("gains.k1", "gains.k2", "gains.k3")),
    "point waypoints": ("waypoints_loop", {"controller.law": "point"}, ("gains.kP",
                                                                        "observer.L")),
}
#: The gradient against central differences, relative to the largest component: the
#: differences' truncation error (h^2 f''') and rounding (eps f / h) at FD_STEP are both
#: near 1e-10 of it, far inside.
GRADIENT_RTOL = 1e-6
#: The central differences' step, relative to each key's value.
FD_STEP = 1e-5
#: The optimiser's objective (the compiled rollout) against the cost of the tuned file as
#: `wmrgen sim` runs it: the two compiled codes differ by rounding only.
REPRODUCED_RTOL = 1e-9


def _scenario(name, values):
    return load_scenario(SCENARIOS / f"{name}.toml").with_values({**SHORT, **values})


@slow  # a rollout library built for each
@pytest.mark.parametrize("case", STRUCTURES.values(), ids=list(STRUCTURES))
def test_the_gradient_is_that_of_the_compiled_run(case, tmp_path):
    name, values, keys = case
    scenario = _scenario(name, values)
    roll = rollout(scenario, keys, Cost.parse("tracking + 0.01*command + transient"),
                   (Limit("w", 5.0),))
    run = compiled(roll, tmp_path)
    theta = roll.start()
    J, g = run(theta, roll.q)
    gradient = np.array(run.jacobian()(theta, roll.q, J, g)[0]).ravel()
    differences = []
    for j, value in enumerate(theta):
        h = FD_STEP * max(1.0, abs(value))
        up, down = theta.copy(), theta.copy()
        up[j], down[j] = value + h, value - h
        differences.append((float(run(up, roll.q)[0]) - float(run(down, roll.q)[0])) / (2 * h))
    scale = np.max(np.abs(gradient))
    assert scale > 0
    assert np.max(np.abs(gradient - np.array(differences))) <= GRADIENT_RTOL * scale, \
        (gradient, differences)


def test_the_rollout_is_the_run_wmrgen_sim_makes():
    """The tuning's cost is the cost of the run `wmrgen sim` makes (one formula, two
    evaluations: the rollout's graph on CasADi's VM and numpy over the run's signals)."""
    scenario = _scenario("circle_proposed", {})
    cost = Cost.parse("tracking + 0.001*command + heading")
    roll = rollout(scenario, ("gains.kD",), cost, ())
    J = float(roll.function(roll.start(), roll.q)[0])
    from_run = cost_of(wmrgen.simulate(scenario).as_dict(), scenario.dt, cost)[0]
    assert J == pytest.approx(from_run, rel=REPRODUCED_RTOL)


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """The CLI's tuning of two gains of the straight line under |w| <= 2 rad/s."""
    out = tmp_path_factory.mktemp("tune")
    scenario = out / "line.toml"
    scenario.write_text((SCENARIOS / "straight_proposed.toml").read_text()
                        .replace('name = "straight_proposed"', 'name = "line"'))
    code = main(["tune", str(scenario), "--set", "time.t_end=8", "--keys", "gains.kD,gains.kL",
                 "--limit", "peak_abs_w<=2", "--out", str(out)])
    assert code == 0
    folder = out / "line_gains.kD-8-tune" if False else next(out.glob("*-tune"))
    return folder, json.loads((folder / "history.json").read_text())


@slow  # the tuning of the fixture
def test_the_tuned_file_runs_in_sim_to_the_reported_cost(tuned, tmp_path):
    folder, history = tuned
    toml = next(folder.glob("*_tuned.toml"))
    scenario = load_scenario(toml)
    for key, value in history["values"].items():
        assert scenario[key] == value  # written exactly
    run = wmrgen.simulate(scenario)
    cost = cost_of(run.as_dict(), scenario.dt, Cost.parse(history["cost"]))[0]
    assert cost == pytest.approx(history["cost_optimiser"], rel=REPRODUCED_RTOL)
    assert cost == pytest.approx(history["cost_after"], rel=1e-12)
    assert main(["sim", str(toml), "--out", str(tmp_path)]) == 0
    assert np.max(np.abs(run.w)) <= 2.0  # the limit at every sample


#: The tuned result's first-order optimality: the Lagrangian's gradient at the end (IPOPT's
#: multipliers) against the cost's gradient at the start (IPOPT stops at 1e-8, scaled).
STATIONARITY = 1e-6


@slow  # the tuning of the fixture
def test_the_tuned_result_is_a_local_optimum(tuned):
    """Under |w| <= 2 the limit is active: the Lagrangian is stationary there."""
    folder, history = tuned
    assert history["status"] == "Solve_Succeeded"
    assert "peak_abs_w<=2" in history["active"]
    assert history["stationarity"] <= STATIONARITY


@slow  # a tuning of its own
def test_the_gradient_vanishes_where_nothing_is_active(tmp_path):
    """Two gains of the paper's line without limits, the command weighted so that the
    optimum is inside every guard: the plain gradient vanishes there."""
    scenario = _scenario("straight_proposed", {"time.t_end": 12.0})
    keys = ("gains.kD", "gains.kL")
    result = wmrgen.tune(scenario, keys, cost="tracking + 1*command", root=tmp_path)
    assert result.status == "Solve_Succeeded" and result.active == (), result.active
    roll = rollout(scenario, keys, Cost.parse(result.cost), ())
    run = compiled(roll, tmp_path)

    def gradient(values):
        theta = np.array([values[k] for k in keys])
        J, g = run(theta, roll.q)
        return np.array(run.jacobian()(theta, roll.q, J, g)[0]).ravel()
    start, end = gradient(result.start), gradient(result.values)
    assert np.max(np.abs(end)) <= STATIONARITY * np.max(np.abs(start))
    assert result.stationarity <= STATIONARITY
    assert result.cost_after < result.cost_before


@pytest.mark.parametrize("arguments, said", [
    (["--keys", "gains.kX"], "--keys: gains.kX is not a runtime key of circle_proposed"),
    (["--keys", "controller.law"], "--keys: controller.law is not a runtime key"),
    (["--keys", "gains.kD", "--bounds", "gains.kD=-1:5"],
     "--bounds gains.kD=-1:5: outside the key's range (>= 0)"),
    (["--keys", "gains.kD", "--bounds", "gains.kL=1:5"], "--bounds: gains.kL is not a tuned key"),
    (["--keys", "gains.kD", "--cost", "tracking + speed"], "unknown term 'speed'"),
    (["--keys", "gains.kD", "--limit", "peak_abs_torque<=5"],
     "--limit peak_abs_torque<=5: circle_proposed has no signal torque"),
    (["--keys", "gains.kD", "--limit", "peak_w<=5"], "write peak_abs_SIGNAL<=VALUE"),
    # k1 dt = 1000: the sampled conventional law overshoots a thousandfold a step
    (["--keys", "gains.k2", "--set", "gains.k1=1e4", "--set", "time.dt=0.1",
      "--set", "time.control=zoh"], "is not finite at the start"),
])
def test_bad_arguments_are_one_line_before_any_build(arguments, said, tmp_path, capsys):
    root = tmp_path / "builds"
    file = "circle_conventional" if "gains.k2" in arguments else "circle_proposed"
    code = main(["tune", str(SCENARIOS / f"{file}.toml"), *arguments,
                 "--build-root", str(root), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (1, 2) and len(err) >= 1 and "Traceback" not in "\n".join(err)
    assert said in err[-1], err
    assert not root.exists() and not (tmp_path / "out").exists()


@slow  # four tunings
def test_the_report_study_tunes_each_law_and_the_report_shows_it(tmp_path):
    """The study's rows on short runs (two poses for the robust row), as tuning.json, and
    the report's section derived from them."""
    from wmrgen._io import write_json
    from wmrgen.paper._markdown import report_markdown
    from wmrgen.paper._tuning import findings, load_tuning, markdown
    from wmrgen.tuning._study import LAWS, LIMITS, POSES, tuning_study

    study = tuning_study(overrides={"time.t_end": 6.0}, poses=POSES[:2])
    assert [row["law"] for row in study["rows"]] == list(LAWS)
    for row in [*study["rows"], study["robust"]]:
        assert row["limits"] == list(LIMITS)
        for run in row["after"]:  # the limits at every sample of every tuned run
            assert run["peak_abs_w"] <= 5.0 and run["peak_abs_v"] <= 5.0
    assert len(study["robust"]["after"]) == 2 and study["robust"]["aggregate"] == "worst"
    write_json(tmp_path / "tuning.json", study)
    loaded = load_tuning(tmp_path)
    text = "\n".join(markdown(loaded))
    assert "## Gains tuned with exact gradients" in text and "worst of 2 poses" in text
    assert any(f.startswith("Floor: not stated") for f in findings(loaded))  # no verify
    attained = {**loaded, "attainable": {"verdict": "holds: ...",
                                         "evidence": {"circle_proposed": "nowhere"}}}
    floor = [f for f in findings(attained) if f.startswith("Floor:")]
    assert floor and "e = 0 holds nowhere on its box" in floor[0]
    assert "Not computed: run `wmrgen tuning-study" in "\n".join(markdown(None))


def test_two_scenarios_of_one_name_are_refused(tmp_path):
    from wmrgen.errors import ArgumentError

    scenario = SCENARIOS / "circle_proposed.toml"
    with pytest.raises(ArgumentError, match="two scenarios are named circle_proposed"):
        wmrgen.tune(scenario, ["gains.kD"], scenarios=[scenario], root=tmp_path)


@slow  # a process stopped while IPOPT iterates
def test_sigterm_while_ipopt_iterates_stops_the_command(tmp_path):
    """Python runs the handler in IPOPT's iteration callback, where CasADi takes any
    exception for a request to stop: the stop is raised again after IPOPT returns."""
    import signal
    import subprocess
    import sys
    import time

    from wmrgen.cli._main import TERMINATED

    process = subprocess.Popen(
        [sys.executable, "-m", "wmrgen", "tune", str(SCENARIOS / "circle_proposed.toml"),
         "--keys", "gains.kD,gains.kL", "--limit", "peak_abs_w<=5", "--out", str(tmp_path)],
        stderr=subprocess.PIPE, text=True)
    lines = []
    while not any(" iteration   2 " in line for line in lines):
        line = process.stderr.readline()
        assert line, "".join(lines)
        lines.append(line)
    process.send_signal(signal.SIGTERM)
    err = process.stderr.read()
    assert process.wait(timeout=120) == TERMINATED, err
    assert "terminated" in err and "Traceback" not in err
    assert not list(tmp_path.glob("*-tune"))  # nothing written
