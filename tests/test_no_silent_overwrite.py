"""A copied scenario file keeps its ``name``: its run must not silently take the place
of the original's (the everyday-work issue, items 1 and 4). ``wmrgen sim`` and ``wmrgen
sweep`` refuse to replace a run or sweep of another file with other values, unless
``--force``."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from wmrgen._locations import bundled_scenarios
from wmrgen.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "circle_bflbc_r0.toml"
SHORT = ["--set", "time.t_end=2.0", "--name", "circle_bflbc_r0"]


def _copy(tmp_path: Path, kD: str | None) -> Path:
    copy = tmp_path / "mine.toml"
    shutil.copy(SCENARIO, copy)
    if kD is not None:
        text = copy.read_text()
        assert "\nkD = " in text
        copy.write_text("\n".join(f"kD = {kD}" if line.startswith("kD = ") else line
                                  for line in text.splitlines()) + "\n")
    return copy


def _given(out: Path) -> dict:
    return json.loads((out / "circle_bflbc_r0" / "scenario.json").read_text())["given"]


def test_a_copy_with_other_values_does_not_replace_the_original(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sim", str(SCENARIO), *SHORT, "--out", str(out)]) == 0
    before = (out / "circle_bflbc_r0" / "trajectory.npz").read_bytes()
    copy = _copy(tmp_path, "5.0")
    capsys.readouterr()
    assert main(["sim", str(copy), *SHORT, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"wmrgen: error: {out / 'circle_bflbc_r0'}: holds a run of "
                          f"{SCENARIO} with other values (gains.kD) than {copy}")
    assert "--force" in err and err.count("\n") == 1
    assert (out / "circle_bflbc_r0" / "trajectory.npz").read_bytes() == before
    assert main(["sim", str(copy), *SHORT, "--out", str(out), "--force"]) == 0
    assert _given(out)["gains.kD"] == 5.0


def test_the_same_file_edited_replaces_its_own_run(tmp_path):
    out, copy = tmp_path / "out", _copy(tmp_path, "5.0")
    assert main(["sim", str(copy), *SHORT, "--out", str(out)]) == 0
    _copy(tmp_path, "4.5")
    assert main(["sim", str(copy), *SHORT, "--out", str(out)]) == 0
    assert _given(out)["gains.kD"] == 4.5


def test_a_copy_with_the_same_values_is_the_same_experiment(tmp_path):
    out = tmp_path / "out"
    assert main(["sim", str(SCENARIO), *SHORT, "--out", str(out)]) == 0
    assert main(["sim", str(_copy(tmp_path, None)), *SHORT, "--out", str(out)]) == 0


def test_a_copys_sweep_does_not_replace_the_originals_sweep(tmp_path, capsys):
    out = tmp_path / "out"
    sweep = ["--grid", "gains.kD=2,3", "--set", "time.t_end=2.0", "--name", "c",
             "--out", str(out)]
    assert main(["sweep", str(SCENARIO), *sweep]) == 0
    before = (out / "c-sweep" / "runs.parquet").read_bytes()
    copy = _copy(tmp_path, None)
    assert main(["sweep", str(copy), *sweep[:-4], "--set", "gains.kL=2.5", *sweep[-4:]]) == 1
    err = capsys.readouterr().err
    assert f"{out / 'c-sweep'}: holds a sweep of {SCENARIO} with other values (gains.kL)" in err
    assert (out / "c-sweep" / "runs.parquet").read_bytes() == before
    assert main(["sweep", str(copy), *sweep[:-4], "--set", "gains.kL=2.5", *sweep[-4:],
                 "--force"]) == 0
    summary = json.loads((out / "c-sweep" / "summary.json").read_text())
    assert summary["given"]["gains.kL"] == 2.5 and summary["source"] == str(copy)


def test_the_report_grades_a_bundled_name_only_when_it_is_the_bundled_scenario(tmp_path):
    from wmrgen.errors import RunError
    from wmrgen.paper._runs import check_bundled
    from wmrgen.sim import read_run

    bundled = bundled_scenarios() / "circle_bflbc_r0.toml"
    out = tmp_path / "out"
    assert main(["sim", str(bundled), "--out", str(out)]) == 0
    check_bundled(read_run(out / "circle_bflbc_r0"), out)  # the bundled file's own run
    copy = _copy(tmp_path, "5.0")
    assert main(["sim", str(copy), "--out", str(out), "--force"]) == 0
    with pytest.raises(RunError, match=r"circle_bflbc_r0: is not the bundled scenario "
                                       r"circle_bflbc_r0 \(gains.kD = 5.0 \(bundled: 3.0\); "
                                       rf"run from {re.escape(str(copy))}\)"):
        check_bundled(read_run(out / "circle_bflbc_r0"), out)
