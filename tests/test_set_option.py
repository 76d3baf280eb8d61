"""``--set KEY=VALUE`` and ``--name``: a variant of a scenario without a file of its own,
validated like the file's keys, its run named after what was set."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.cli._common import parse_sets, set_name
from tiers import slow

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "circle_bflbc_r0.toml"
SHORT = "time.t_end=2.0"


def test_values_are_read_as_toml_else_as_text():
    assert parse_sets(["gains.kD=4", "sensor.noise=true", "robot.initial_pose=[0, 1, 0.5]",
                       "controller.law=bc", 'time.control="zoh"']) == {
        "gains.kD": 4, "sensor.noise": True, "robot.initial_pose": [0, 1, 0.5],
        "controller.law": "bc", "time.control": "zoh"}
    assert set_name("circle", {"gains.kD": 4.0, "robot.initial_pose[1]": -1.5}) == \
        "circle_gains.kD-4_robot.initial_pose_1_--1.5"
    # the README's and --name's help's example
    assert set_name("circle_proposed", parse_sets(["gains.kD=4"])) == "circle_proposed_gains.kD-4"


def test_sim_runs_the_variant_under_its_own_name(tmp_path, capsys):
    assert main(["sim", str(SCENARIO), "--set", "gains.kD=4", "--set", SHORT,
                 "--out", str(tmp_path)]) == 0
    name = "circle_bflbc_r0_gains.kD-4_time.t_end-2"
    assert [p.name for p in tmp_path.iterdir()] == [name]
    document = json.loads((tmp_path / name / "scenario.json").read_text())
    assert document["given"]["gains.kD"] == 4 and document["name"] == name
    expected = wmrgen.simulate(wmrgen.load_scenario(SCENARIO).with_values(
        {"gains.kD": 4, "time.t_end": 2.0}))
    metrics = json.loads((tmp_path / name / "metrics.json").read_text())
    assert metrics["peak_abs_v"] == pytest.approx(expected.metrics["peak_abs_v"], rel=1e-12)


def test_name_replaces_the_suffix(tmp_path):
    assert main(["sim", str(SCENARIO), "--set", SHORT, "--name", "short", "--out",
                 str(tmp_path)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["short"]


# changed on purpose: the error names the file and what changed it, "<file>, changed by
# --set gains.kD=-1: gains.kD: ...", where it began "--set gains.kD=-1: <file>: ..."
@pytest.mark.parametrize("text, code, message", [
    ("gains.kD=-1", 1, f"wmrgen: error: {SCENARIO}, changed by --set gains.kD=-1: gains.kD: "),
    ("gains.nope=1", 1, f"wmrgen: error: {SCENARIO}, changed by --set gains.nope=1: gains.nope"),
    ("gains.kD", 2, "wmrgen sim: error: --set 'gains.kD': expected KEY=VALUE"),
])
def test_a_wrong_set_is_one_line_naming_the_option(tmp_path, capsys, text, code, message):
    assert main(["sim", str(SCENARIO), "--set", text, "--out", str(tmp_path)]) == code
    err = capsys.readouterr().err
    assert message in err and err.strip().splitlines()[-1].startswith(message.split(":")[0])
    assert not any(tmp_path.iterdir())


def test_a_named_sweep_keeps_the_previous_one(tmp_path):
    common = ["sweep", str(SCENARIO), "--n", "8", "--vary", "gains.kD=2:4", "--set", SHORT,
              "--out", str(tmp_path)]
    assert main([*common, "--name", "first"]) == 0
    assert main([*common, "--name", "second"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["first-sweep", "second-sweep"]


@slow  # an export build
def test_export_c_takes_the_set_values(tmp_path):
    assert main(["export-c", str(SCENARIO), "--set", "gains.kD=4.5",
                 "--out", str(tmp_path / "c")]) == 0
    assert "p->gains_kD = 4.5;" in (tmp_path / "c" / "wmr.c").read_text()  # its default


def test_a_set_name_writes_large_numbers_short_and_stays_within_the_name_limit():
    """``--set path.phase=1e300`` named the run with the number's 301 digits, so the user
    was told the name is too long instead of what is wrong with the phase."""
    from wmrgen.cli._common import set_name
    from wmrgen.scenario._scenario import MAX_NAME

    assert set_name("c", {"path.phase": 1e300}) == "c_path.phase-1e_300"
    assert set_name("c", {"gains.kD": 4.0}) == "c_gains.kD-4"
    many = {f"gains.k{i}": float(i) + 0.123456789 for i in range(40)}
    long_name = set_name("circle_proposed", many)
    assert len(long_name) == MAX_NAME and long_name.startswith("circle_proposed_gains.k0-")
    # two variants that differ only past the cut keep distinct names (the digest)
    assert long_name != set_name("circle_proposed", {**many, "gains.k39": 9.5})
