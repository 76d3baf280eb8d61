"""The ``wmrgen`` command line through ``main(argv)``: codegen, sim, report, sweep, verify and
keys, and its errors (one line, no traceback). Exit status 0 on success, 1 for a scenario,
build or run error, 2 for a command-line mistake (with the usage)."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from wmrgen._locations import bundled_scenarios
from wmrgen.cli import main
from wmrgen.paper import CIRCLE, CONVENTIONAL, STRAIGHT
from wmrgen.scenario import load_scenario, scenario_reference
from wmrgen.sim import METRIC_DEFINITIONS
from tiers import slow

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
BUNDLED = sorted(p.stem for p in bundled_scenarios().glob("*.toml"))
#: The compiled C and CasADi's VM evaluate the same graph; they differ at most by rounding.
BACKEND_RTOL = 1e-9


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _assert_clean_error(err: str, code: int, command: str = ""):
    """One error line: ``wmrgen: error:`` (1) or the usage and ``wmrgen <cmd>: error:`` (2)."""
    assert "Traceback" not in err
    if code == 1:
        assert err.startswith("wmrgen: error: ") and err.count("\n") == 1
    else:
        assert err.startswith(f"usage: wmrgen {command}")
        assert f"wmrgen {command}: error: " in err


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """``wmrgen sim --paper --out DIR`` once: its exit status, stdout and the files written."""
    out = tmp_path_factory.mktemp("paper")
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["sim", "--paper", "--out", str(out)])
    return SimpleNamespace(code=code, out=out, lines=stdout.getvalue().splitlines(),
                           files={p.relative_to(out).as_posix() for p in out.rglob("*")})


# -- main -----------------------------------------------------------------------

def test_warnings_are_one_line_inside_main_only(monkeypatch, capsys):
    """main shows a warning as one 'wmrgen: warning:' line and gives the process its own
    warning format back when it returns (it is called in-process by tests and notebooks)."""
    import warnings

    import wmrgen.cli._build as build_commands

    def warn(args):
        warnings.warn("something to know", UserWarning)
        return 0

    monkeypatch.setattr(build_commands, "_keys", warn)
    before = warnings.formatwarning
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = lambda message, category, filename, lineno, file=None, \
            line=None: sys.stderr.write(warnings.formatwarning(message, category, filename,
                                                               lineno, line))
        assert main(["keys"]) == 0
    assert capsys.readouterr().err == "wmrgen: warning: something to know\n"
    assert warnings.formatwarning is before


@pytest.mark.parametrize("argv, default", [
    (["sim", "s.toml"], "out"), (["sweep", "s.toml"], "out"), (["verify"], "out"),
    (["sample-times"], "out"), (["compare", "a", "b"], "out/compare"),
])
def test_the_output_folder_option_is_declared_once(argv, default, capsys):
    """``--out`` of the commands that write a folder (out_option): its default, said in
    the help."""
    from wmrgen.cli import parser

    assert parser().parse_args(argv).out == default
    with pytest.raises(SystemExit):
        parser().parse_args([argv[0], "--help"])
    assert f"(default: {default})" in " ".join(capsys.readouterr().out.split())


# -- sim ------------------------------------------------------------------------

def test_sim_paper_runs_every_bundled_scenario(paper_run):
    assert paper_run.code == 0
    assert {STRAIGHT, CIRCLE, CONVENTIONAL} <= set(BUNDLED)
    for name in BUNDLED:
        metrics = json.loads((paper_run.out / name / "metrics.json").read_text())
        assert set(metrics) - {"null_because"} == {*METRIC_DEFINITIONS, "status"}
        assert metrics["status"] in ("ok", "not converged")
        assert (paper_run.out / name / "trajectory.csv").stat().st_size > 0
        assert (paper_run.out / name / "trajectory.npz").is_file()
        summary = [line for line in paper_run.lines if line.startswith(name + " ")]
        assert len(summary) == 1  # one summary line each
        assert load_scenario(bundled_scenarios() / f"{name}.toml").structure.label in summary[0]


def test_sim_does_not_write_the_report(paper_run):
    """`wmrgen sim` only simulates; figures and report.md come from `wmrgen report`."""
    assert {path.partition("/")[0] for path in paper_run.files} == set(BUNDLED)
    assert not {"report.md", "report.json", "figures", "verify.json"} & paper_run.files


@pytest.mark.parametrize("name, law_signal", [(CIRCLE, True), (CONVENTIONAL, False)])
def test_sim_columns_follow_the_structure(paper_run, name, law_signal):
    """BFLBC records its normalised error e_D_norm; a BC run has no such column."""
    header = (paper_run.out / name / "trajectory.csv").read_text().partition("\n")[0].split(",")
    assert ("e_D_norm" in header) is law_signal
    assert len(header) == (19 if law_signal else 18)


@pytest.mark.parametrize("every", ["0", "-3"])
def test_sim_every_is_the_library_rule_under_the_option(library, tmp_path, capsys, every):
    """run_to_folder checks ``every`` before anything runs; the command shows it as a
    usage mistake under --every."""
    out = tmp_path / "out"
    assert main(["sim", "--out", str(out), "--every", every,
                 str(SCENARIOS / "circle_proposed.toml")]) == 2
    err = capsys.readouterr().err
    _assert_clean_error(err, 2, "sim")
    assert err.splitlines()[-1] == (f"wmrgen sim: error: --every must be a whole number >= 1, "
                                    f"got {every}")
    assert not out.exists()


def test_sim_takes_a_directory_of_scenarios(library, tmp_path, capsys):
    one = tmp_path / "one"  # a directory stands for the *.toml files in it
    one.mkdir()
    shutil.copy(SCENARIOS / "straight_proposed.toml", one)
    assert main(["sim", "--out", str(tmp_path / "out"), str(one)]) == 0
    assert (tmp_path / "out" / "straight_proposed" / "metrics.json").is_file()
    assert capsys.readouterr().out.startswith("straight_proposed ")


def test_compiled_and_vm_backends_agree(library, tmp_path):
    scenario = str(SCENARIOS / "straight_proposed.toml")
    for backend in ("compiled", "casadi-vm"):
        assert main(["sim", "--backend", backend, "--out", str(tmp_path / backend), scenario]) == 0
    runs = [np.load(tmp_path / b / "straight_proposed" / "trajectory.npz")
            for b in ("compiled", "casadi-vm")]
    assert runs[0].files == runs[1].files
    for name in runs[0].files:
        np.testing.assert_allclose(runs[1][name], runs[0][name], rtol=BACKEND_RTOL, atol=0,
                                   err_msg=name)


def test_sim_without_scenarios_is_a_usage_error(tmp_path, capsys):
    assert main(["sim", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    _assert_clean_error(err, 2, "sim")
    assert "give scenario files or directories, or --paper" in err
    assert not (tmp_path / "out").exists()


def test_bad_scenario_fails_cleanly_and_writes_nothing(library, tmp_path, capsys):
    good = shutil.copy(SCENARIOS / "circle_proposed.toml", tmp_path / "good.toml")
    bad = _write(tmp_path, "bad.toml", '[robot]\nr = 0.0\n[controller]\nndob = true\n')
    out = tmp_path / "out"
    assert main(["sim", "--out", str(out), str(good), str(bad)]) == 1  # was 2 before exit codes split
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "bad.toml" in err and "controller.ndob" in err
    assert not out.exists()  # not even the good scenario's run


def test_duplicate_names_are_rejected(library, tmp_path, capsys):
    a = _write(tmp_path, "a.toml", 'name = "same"\n')
    b = _write(tmp_path, "b.toml", 'name = "same"\n')
    assert main(["sim", "--out", str(tmp_path / "out"), str(a), str(b)]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "share the name 'same'" in err
    assert not (tmp_path / "out").exists()


def test_empty_directory_is_a_clear_error(tmp_path, capsys):
    assert main(["sim", "--out", str(tmp_path / "out"), str(tmp_path)]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "no *.toml scenario files" in err


def test_a_missing_scenario_file_is_a_scenario_error(tmp_path, capsys):
    assert main(["sim", "--out", str(tmp_path / "out"), str(tmp_path / "absent.toml")]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "absent.toml: cannot read" in err


def test_an_unwritable_output_is_a_clean_error(library, tmp_path, capsys):
    blocker = _write(tmp_path, "file", "not a directory")
    scenario = str(SCENARIOS / "straight_proposed.toml")
    assert main(["sim", "--out", str(blocker), scenario]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "cannot write" in err and str(blocker) in err


def test_an_unknown_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exited:
        main(["simulate"])
    assert exited.value.code == 2
    assert "invalid choice: 'simulate'" in capsys.readouterr().err


def test_module_entry_point_runs(library, tmp_path):
    completed = subprocess.run([sys.executable, "-m", "wmrgen", "sim", "--out", str(tmp_path),
                                str(SCENARIOS / "straight_proposed.toml")],
                               capture_output=True, text=True, check=False)
    assert completed.returncode == 0, completed.stderr
    assert "straight_proposed" in completed.stdout


def test_module_entry_point_exit_codes(tmp_path):
    bad = _write(tmp_path, "bad.toml", "[gains]\nkL = 0.0\n")
    runs = {code: subprocess.run([sys.executable, "-m", "wmrgen", *argv], capture_output=True,
                                 text=True, check=False, cwd=tmp_path)
            for code, argv in ((1, ["sim", str(bad)]), (2, ["sim"]))}
    for code, completed in runs.items():
        assert completed.returncode == code, completed.stderr
        assert "Traceback" not in completed.stderr
    assert "bad.toml: gains.kL: must be > 0" in runs[1].stderr
    assert not (tmp_path / "out").exists()


# -- report ---------------------------------------------------------------------

@slow  # every paper figure drawn; test_report.py checks the report fast
def test_report_writes_figures_and_claims_from_saved_runs(paper_run, tmp_path, capsys):
    for name in (STRAIGHT, CIRCLE, CONVENTIONAL):  # the report needs only the paper's three
        shutil.copytree(paper_run.out / name, tmp_path / name)
    assert main(["report", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    figures = sorted((tmp_path / "figures").glob("*.png"))
    assert figures and f"wrote {len(figures)} figures" in out
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report["metrics"]) == {STRAIGHT, CIRCLE, CONVENTIONAL}
    assert [c["claim"] for c in report["claims"]][-1] == "C8"
    assert (tmp_path / "report.md").read_text().startswith("# Reproduction report")


def test_report_without_runs_says_what_to_run_and_writes_nothing(tmp_path, capsys):
    assert main(["report", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "missing runs: straight_proposed, circle_proposed, circle_conventional" in err
    assert f"run `wmrgen sim --paper --out {tmp_path}` first" in err
    assert list(tmp_path.iterdir()) == []


# -- sweep (usage only; test_sweep runs sweeps) ----------------------------------

@pytest.mark.parametrize("extra, message", [
    # changed on purpose: a grid alone is a sweep too (issue 14)
    # changed on purpose: the messages of the library's rules, under the command's options
    pytest.param([], "nothing to vary; give --vary (keys drawn at random) or --grid (a grid",
                 id="without-vary"),
    pytest.param(["--vary", "gains.kD"], "--vary 'gains.kD': expected KEY=LO:HI", id="no-range"),
    pytest.param(["--vary", "gains.kD=1:2", "--n", "0"],
                 "--n must be a whole number >= 1, got 0", id="no-runs"),
    pytest.param(["--vary", "gains.kD=1:2", "--threads", "0"],
                 "--threads must be a whole number >= 1, got 0", id="no-threads"),
    pytest.param(["--vary", "gains.kD=1:2", "--seed", "-1"],
                 "--seed must be a whole number >= 0, got -1", id="seed"),
])
def test_sweep_usage_mistakes(tmp_path, capsys, extra, message):
    """sweep's own check of its arguments, before the command says what it would run."""
    out = tmp_path / "out"
    assert main(["sweep", str(SCENARIOS / "circle_proposed.toml"), "--out", str(out), *extra]) == 2
    captured = capsys.readouterr()
    _assert_clean_error(captured.err, 2, "sweep")
    assert message in captured.err and captured.out == ""
    assert not out.exists()


def test_sweep_of_a_bad_scenario_is_a_scenario_error(tmp_path, capsys):
    bad = _write(tmp_path, "bad.toml", "[normaliser]\nslope = 1.0\n")
    assert main(["sweep", str(bad), "--vary", "gains.kD=1:2", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "bad.toml: normaliser.slope: must be >= 2 / E" in err
    assert not (tmp_path / "out").exists()


# -- verify ---------------------------------------------------------------------

@slow  # a whole verify; test_verify.py checks the command's output fast
def test_verify_one_scenario_writes_its_verdicts(tmp_path, capsys):
    assert main(["verify", "--out", str(tmp_path), str(SCENARIOS / "straight_proposed.toml")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("configuration") and "observer: d_hat' = L (d - d_hat)" in out
    assert f"wrote {tmp_path / 'verify.json'}" in out
    rows = {row["config"]["label"]: row for row in
            json.loads((tmp_path / "verify.json").read_text())}
    assert "bflbc+ndob r=1 disturbed" in rows and "bflbc r=0 nominal" in rows
    assert all("lyapunov" in row for row in rows.values())
    nominal = rows["bflbc r=0 nominal"]
    assert nominal["identity"] == "proved" and nominal["lyapunov"] == "eq (14)"


@pytest.mark.parametrize("box_item, code, message", [
    pytest.param("e_D=5:1", 2, "--box 'e_D=5:1': need finite LO <= HI", id="empty-range"),
    pytest.param("e_D=0:inf", 2, "--box 'e_D=0:inf': need finite LO <= HI", id="infinite"),
    pytest.param("gains.kL=-1:1", 1, "verify: box gains.kL: must stay > 0", id="outside-the-rule"),
    pytest.param("nonsense", 2, "--box 'nonsense': expected NAME=LO:HI", id="no-range"),
    pytest.param("e_D=1", 2, "--box 'e_D=1': expected NAME=LO:HI", id="one-bound"),
    pytest.param("e_D=a:b", 2, "--box 'e_D=a:b': LO and HI must be numbers", id="not-numbers"),
])
def test_verify_bad_box(tmp_path, capsys, box_item, code, message):
    """A malformed or empty --box is a usage mistake (2), found before any row; a box the
    laws refuse is an error (1)."""
    result = main(["verify", "--out", str(tmp_path), "--box", box_item,
                   str(SCENARIOS / "straight_proposed.toml")])
    assert result == code
    err = capsys.readouterr().err
    _assert_clean_error(err, code, "verify")
    assert message in err
    assert not (tmp_path / "verify.json").exists()


def test_verify_box_name_known_to_no_configuration_is_an_error(tmp_path, capsys):
    """Before the per-configuration boxes, `--box e_d=-5:5` failed with 'unknown name'."""
    assert main(["verify", "--out", str(tmp_path), "--box", "e_d=-5:5",
                 str(SCENARIOS / "straight_proposed.toml")]) == 1
    assert "box e_d: unknown name" in capsys.readouterr().err


def test_verify_of_a_bad_scenario_is_a_scenario_error(tmp_path, capsys):
    bad = _write(tmp_path, "bad.toml", "[gains]\nkL = 0.0\n")
    assert main(["verify", "--out", str(tmp_path / "out"), str(bad)]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "bad.toml: gains.kL: must be > 0" in err
    assert not (tmp_path / "out").exists()


# -- codegen --------------------------------------------------------------------

def test_codegen_reports_reuse(library, capsys):
    assert main(["codegen", str(SCENARIOS / "circle_proposed.toml")]) == 0
    out = capsys.readouterr().out
    assert "reused" in out and library.structure.label in out


def test_codegen_without_a_compiler_warns_and_succeeds(tmp_path, capsys):
    assert main(["codegen", "--compiler", "no-such-compiler-wmrgen", "--build-root", str(tmp_path),
                 str(SCENARIOS / "circle_proposed.toml")]) == 0
    err = capsys.readouterr().err
    assert err.startswith("wmrgen: warning: ") and err.count("\n") == 1
    assert "no C compiler found" in err and "virtual machine" in err
    assert list(tmp_path.iterdir()) == []


def test_codegen_of_a_bad_scenario_builds_nothing(tmp_path, capsys):
    bad = _write(tmp_path, "bad.toml", '[time]\ncontrol = "discrete"\n')
    root = tmp_path / "builds"
    assert main(["codegen", "--build-root", str(root), str(bad)]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert "bad.toml: time.control: must be one of continuous, zoh" in err
    assert not root.exists()


# -- export-c, export-fmu ---------------------------------------------------------

@pytest.mark.parametrize("command, name", [("export-c", "folder"), ("export-fmu", "c.fmu")])
def test_an_export_that_cannot_write_names_the_file(tmp_path, capsys, command, name):
    """An OSError of the export reaches main's one line for files that cannot be written
    (the path and the system's reason), not relabelled as an export error."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    out = blocker / name
    assert main([command, str(SCENARIOS / "circle_proposed.toml"), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    _assert_clean_error(err, 1)
    assert err.startswith(f"wmrgen: error: cannot write {blocker}")
    assert command not in err and blocker.read_text() == "not a folder"


def test_an_export_error_is_the_library_s_own_line(tmp_path, capsys):
    out = tmp_path / "c.zip"
    assert main(["export-fmu", str(SCENARIOS / "circle_proposed.toml"), "--out", str(out)]) == 1
    assert capsys.readouterr().err == f"wmrgen: error: {out}: the file must end in .fmu\n"


# -- keys -----------------------------------------------------------------------

def test_keys_prints_the_scenario_reference(capsys):
    assert main(["keys"]) == 0
    out = capsys.readouterr().out
    assert out == scenario_reference(builtin_only=False)
    assert "`gains.kD`" in out and "`robot.r`" in out


# -- plot -------------------------------------------------------------------------

@slow  # five figures drawn; the missing run's error below runs in the fast tier
def test_plot_draws_any_run(tmp_path):
    scenario = load_scenario(SCENARIOS / "circle_bflbc_r0.toml").with_values({"time.t_end": 2.0})
    from wmrgen.sim import simulate, write_run
    write_run(simulate(scenario), tmp_path / "mine")
    assert main(["plot", str(tmp_path / "mine"), "--out", str(tmp_path / "figs")]) == 0
    assert len(list((tmp_path / "figs" / "mine").glob("*.svg"))) == 5


def test_plot_names_a_missing_run(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nothing")]) == 1
    assert f"{tmp_path / 'nothing' / 'trajectory.npz'}: cannot read a run" in capsys.readouterr().err
