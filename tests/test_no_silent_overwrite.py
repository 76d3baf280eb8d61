"""A copied scenario file keeps its ``name``: its run must not silently take the place
of the original's (the everyday-work issue, item 1). ``wmrgen sim`` refuses to replace
a run of another file with other values, unless ``--force``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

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
