"""The ``wmrgen`` command line: codegen, sim, and its errors (no tracebacks)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path


from wmrgen.cli import main
from wmrgen.metrics import METRIC_DEFINITIONS

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PAPER_SCENARIOS = ("circle_conventional", "circle_proposed", "straight_proposed")


def test_codegen_reports_reuse(library, capsys):
    assert main(["codegen"]) == 0
    assert "reused" in capsys.readouterr().out


def test_sim_writes_every_paper_scenario(library, tmp_path, capsys):
    assert main(["sim", "--out", str(tmp_path), str(SCENARIOS)]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name in PAPER_SCENARIOS:
        metrics = json.loads((tmp_path / name / "metrics.json").read_text())
        assert set(metrics) == set(METRIC_DEFINITIONS)
        assert (tmp_path / name / "trajectory.csv").stat().st_size > 0
        assert sum(line.startswith(name + " ") for line in lines) == 1  # one summary line each


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_bad_scenario_fails_cleanly_and_writes_nothing(library, tmp_path, capsys):
    good = shutil.copy(SCENARIOS / "circle_proposed.toml", tmp_path / "good.toml")
    bad = _write(tmp_path, "bad.toml", '[robot]\nr = 0.0\n[controller]\nndob = true\n')
    out = tmp_path / "out"
    assert main(["sim", "--out", str(out), str(good), str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "controller.ndob" in err and "Traceback" not in err
    assert not out.exists()


def test_duplicate_names_are_rejected(library, tmp_path, capsys):
    a = _write(tmp_path, "a.toml", 'name = "same"\n')
    b = _write(tmp_path, "b.toml", 'name = "same"\n')
    assert main(["sim", "--out", str(tmp_path / "out"), str(a), str(b)]) == 2
    assert "share the name 'same'" in capsys.readouterr().err


def test_empty_directory_is_a_clear_error(tmp_path, capsys):
    assert main(["sim", str(tmp_path)]) == 2
    assert "no *.toml scenario files" in capsys.readouterr().err


def test_module_entry_point_runs(library, tmp_path):
    completed = subprocess.run([sys.executable, "-m", "wmrgen", "sim", "--out", str(tmp_path),
                                str(SCENARIOS / "straight_proposed.toml")],
                               capture_output=True, text=True, check=False)
    assert completed.returncode == 0, completed.stderr
    assert "straight_proposed" in completed.stdout


def test_codegen_without_a_compiler_warns_and_succeeds(tmp_path, capsys):
    assert main(["codegen", "--compiler", "no-such-compiler-wmrgen", "--build-root", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "no C compiler found" in err and "virtual machine" in err
    assert list(tmp_path.iterdir()) == []
