"""Damaged run folders are named, not tracebacks (the hostile-inputs issue, class 5):
the one reader of a run folder checks its documents and signals against what wmrgen
writes, for every command that reads runs (plot, compare, animate, report)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from wmrgen.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed.toml"


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    out = tmp_path_factory.mktemp("saved")
    assert main(["sim", str(SCENARIO), "--set", "time.t_end=2.0", "--name", "run",
                 "--out", str(out)]) == 0
    return out / "run"


def _scenario(edit):
    def damage(folder: Path):
        path = folder / "scenario.json"
        document = json.loads(path.read_text())
        edit(document)
        path.write_text(json.dumps(document))
    return damage


def _signal(value):
    def damage(folder: Path):
        data = dict(np.load(folder / "trajectory.npz"))
        data["e_D"] = data["e_D"].copy()
        data["e_D"][3] = value
        np.savez(folder / "trajectory.npz", **data)
    return damage


def _metric(value):
    def damage(folder: Path):
        metrics = json.loads((folder / "metrics.json").read_text())
        metrics["peak_abs_v"] = value
        (folder / "metrics.json").write_text(json.dumps(metrics))
    return damage


def _rows(keep):
    """Every column of trajectory.npz cut to the rows ``keep`` picks."""
    def damage(folder: Path):
        data = dict(np.load(folder / "trajectory.npz"))
        np.savez(folder / "trajectory.npz", **{k: keep(v) for k, v in data.items()})
    return damage


DAMAGE = {
    "structure-is-text": (_scenario(lambda d: d.__setitem__("structure", "bflbc")),
                          "scenario.json: structure is str, not what wmrgen writes there"),
    "values-are-a-list": (_scenario(lambda d: d.__setitem__("values", [1, 2])),
                          "scenario.json: values is list"),
    "nested-too-deeply": (lambda f: (f / "scenario.json").write_text("[" * 100_000 + "]" * 100_000),
                          "scenario.json: cannot read: JSON nested too deeply"),
    "nan-signal": (_signal(np.nan), "trajectory.npz: cannot read a run: e_D is nan at row 3"),
    "huge-signal": (_signal(1e308), "trajectory.npz: cannot read a run: e_D is 1e+308 at row 3"),
    "text-figure": (_metric("lots"), "metrics.json: peak_abs_v is 'lots', not a number or null"),
    "unknown-status": (lambda f: _metric_status(f, "fine"), "metrics.json: status is 'fine'"),
    "cut-to-10-points": (_rows(lambda v: v[:10]), "trajectory.npz: cannot read a run: it "
                         "covers t = 0 to 0.09 s of a run from 0 to time.t_end = 2 s"),
    "first-half-gone": (_rows(lambda v: v[len(v) // 2:]), "trajectory.npz: cannot read a run: "
                        "it covers t = 1 to 2 s"),
    "time-reversed": (_rows(lambda v: v[::-1]), "trajectory.npz: cannot read a run: its time "
                      "column t does not rise"),
}


def _metric_status(folder: Path, status):
    metrics = json.loads((folder / "metrics.json").read_text())
    metrics["status"] = status
    (folder / "metrics.json").write_text(json.dumps(metrics))


@pytest.mark.parametrize("case", DAMAGE)
@pytest.mark.parametrize("command", ["plot", "compare", "animate"])
def test_a_damaged_run_is_one_line_naming_the_file(saved, tmp_path, capsys, case, command):
    damage, message = DAMAGE[case]
    folder = shutil.copytree(saved, tmp_path / "run")
    damage(folder)
    out = tmp_path / ("figures" if command != "animate" else "a.gif")
    arguments = {"plot": ["plot", str(folder), "--out", str(out)],
                 "compare": ["compare", str(folder), str(saved), "--out", str(out)],
                 "animate": ["animate", str(folder), "--out", str(out)]}[command]
    capsys.readouterr()
    assert main(arguments) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith(f"wmrgen: error: {folder / message.split(':')[0]}: ")
    assert message.split(": ", 1)[1] in err
    assert not out.exists()


def test_the_report_refuses_a_run_cut_short(tmp_path, capsys):
    """Before, the report over a paper run cut to 10 points exited 0 and said where e_D
    settles from the 10th point."""
    out = tmp_path / "out"
    assert main(["sim", str(SCENARIO), "--out", str(out)]) == 0
    _rows(lambda v: v[:10])(out / "circle_proposed")
    capsys.readouterr()
    assert main(["report", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"wmrgen: error: {out / 'circle_proposed' / 'trajectory.npz'}: cannot "
                          "read a run: it covers t = 0 to 0.09 s of a run from 0 to "
                          "time.t_end = 40 s")
    assert not (out / "report.md").exists()
