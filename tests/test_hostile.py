"""Hostile scenario files through ``wmrgen sim FILE --out DIR``.

The corpus is ``tests/hostile/``; ``tests/hostile/EXPECTED.toml`` states each file's
outcome. A file either stops before any run (exit 1, one line ``wmrgen: error: FILE:
KEY: REASON``, nothing under --out) or runs: ``ok`` and ``not converged`` exit 0 with
strict metrics.json, CSV and npz; ``diverged`` exits 1 with one line naming the
scenario, the time and the signal, and writes nothing. Whatever the file, no traceback,
at most three lines on stderr, and no stray (or hidden staging) files under --out.

Each case runs the command in this process (``wmrgen.cli.main``, its working
directory a folder of its own, stdout, stderr and warnings captured as the
process would print them); a few smoke tests run ``python -m wmrgen`` itself.
"""

from __future__ import annotations

import json
import math
import contextlib
import io
import re
import subprocess
import sys
import tomllib
import traceback
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tiers import slow
from wmrgen.cli import main
from wmrgen.model import LAWS, PATHS
from wmrgen.scenario import Scenario, accepted_parameters, load_scenario

HOSTILE = Path(__file__).resolve().parent / "hostile"
EXPECTED = tomllib.loads((HOSTILE / "EXPECTED.toml").read_text(encoding="utf-8"))
CLASSES = ("syntax", "encoding", "type", "shape", "range", "unknown", "name", "size", "path", "blowup",
           "accepted")
#: stderr may hold warnings before the one error line, three lines in all.
MAX_STDERR_LINES = 3
#: A "short message": longest stderr line [characters]; values are echoed cut to 60
#: characters, so only the file's path, the key and the allowed values make a line long.
MAX_LINE = 600
#: What a run writes into out/<name>/.
RUN_FILES = {"trajectory.csv", "trajectory.npz", "metrics.json", "scenario.json"}
#: Wall-clock limit of one `python -m wmrgen sim` call [s]; a case takes about 2 s.
CALL_TIMEOUT = 120
DIVERGED = re.compile(r"^wmrgen: error: scenario '(?P<name>[^']+)': the run diverged at "
                      r"t = (?P<t>\S+) s, where (?P<signal>.+?) = (?P<value>\S+) \(")

# Cases too big to keep in the repository: written by the test, same expectation keys.
MB = 1_000_000
LINE_ON_PATH = ('[time]\nt_end = 5.0\n[path]\nkind = "line"\n[robot]\n'
                'initial_pose = [10.0, 10.0, 0.0]\n')
# changed on purpose (the hostile-inputs issue, class 4): a file larger than a scenario
# (MAX_FILE_BYTES) is refused by its size before it is read, whatever it holds; the
# value and name checks these cases made are made below the limit (3 MB).
TOO_BIG = {"class": "size", "error": "", "reason": "more than a scenario file holds"}
GENERATED = {
    "size_25mb_string_value.toml": (
        lambda: '[gains]\nkD = "' + "x" * (25 * MB) + '"\n', TOO_BIG),
    "size_25mb_name.toml": (
        lambda: 'name = "' + "n" * (25 * MB) + '"\n', TOO_BIG),
    "size_10mb_comments.toml": (
        lambda: ("# " + "c" * 98 + "\n") * (10 * MB // 100) + LINE_ON_PATH, TOO_BIG),
    "size_3mb_string_value.toml": (
        lambda: '[gains]\nkD = "' + "x" * (3 * MB) + '"\n',
        {"class": "size", "error": "gains.kD", "reason": "must be a number"}),
    "size_3mb_name.toml": (
        lambda: 'name = "' + "n" * (3 * MB) + '"\n',
        {"class": "size", "error": "name", "reason": "at most 200 characters"}),
    "size_3mb_comments.toml": (
        lambda: ("# " + "c" * 98 + "\n") * (3 * MB // 100) + LINE_ON_PATH,
        {"class": "size", "status": "ok"}),
    "size_100k_key.toml": (
        lambda: "[gains]\n" + "k" * 100_000 + " = 1.0\n",
        {"class": "size", "error": ""}),
}
CORPUS = sorted(p.name for p in HOSTILE.glob("*.toml") if p.name != "EXPECTED.toml")


def _param(name: str, expect: dict):
    marks = [pytest.mark.xfail(strict=True, reason=expect["xfail"])] if "xfail" in expect else []
    if "25mb" in name or name in ("size_3mb_name.toml", "size_3mb_comments.toml"):
        marks.append(slow)  # seconds of parsing each (3 MB: one stays in every tier)
    return pytest.param(name, id=name.removesuffix(".toml"), marks=marks)


def _reject_constant(token: str):
    raise ValueError(f"metrics.json holds the non-JSON token {token}")


def _subprocess_sim(path: Path, cwd: Path, *options: str) -> SimpleNamespace:
    """``python -m wmrgen sim PATH --out cwd/out [options]`` with cwd as the working
    directory."""
    cwd.mkdir(parents=True, exist_ok=True)
    out = cwd / "out"
    command = [sys.executable, "-m", "wmrgen", "sim", str(path), "--out", str(out), *options]
    completed = subprocess.run(command, cwd=cwd, capture_output=True, text=True, errors="replace",
                               timeout=CALL_TIMEOUT, check=False)
    return SimpleNamespace(path=path, cwd=cwd, out=out, code=completed.returncode,
                           stdout=completed.stdout, stderr=completed.stderr)


def _sim(path: Path, cwd: Path) -> SimpleNamespace:
    """``wmrgen sim PATH --out cwd/out`` in this process, in working directory ``cwd``:
    what the process would print and its exit status. An exception that escapes the
    command is written to stderr as the interpreter would (a traceback)."""
    cwd.mkdir(parents=True, exist_ok=True)
    out = cwd / "out"
    stdout, stderr = io.StringIO(), io.StringIO()

    def show(message, category, filename, lineno, file=None, line=None):
        stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    with contextlib.chdir(cwd), contextlib.redirect_stdout(stdout), \
            contextlib.redirect_stderr(stderr), warnings.catch_warnings():
        warnings.resetwarnings()  # as a fresh process: each warning once per place (a
        warnings.simplefilter("default")  # change of filters forgets the ones shown)
        warnings.showwarning = show
        try:
            code = main(["sim", str(path), "--out", str(out)])
        except SystemExit as exc:  # argparse's exit
            code = exc.code
        except BaseException:  # noqa: BLE001 -- a crash is what the check looks for
            traceback.print_exc(file=stderr)
            code = 1
    return SimpleNamespace(path=path, cwd=cwd, out=out, code=code, stdout=stdout.getvalue(),
                           stderr=stderr.getvalue())


@pytest.fixture(scope="module")
def generated_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("generated_cases")
    for name, (text, _) in GENERATED.items():
        (folder / name).write_text(text(), encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def build():
    """One ``wmrgen codegen`` of every runnable case, so that the cases' runs find their
    builds in the cache (and print no build messages). Cases marked xfail may not even load."""
    runnable = [str(HOSTILE / name) for name, e in EXPECTED.items()
                if "status" in e and "xfail" not in e]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["codegen", *runnable]) == 0


def _case(case: str, generated_dir: Path, tmp_path: Path) -> SimpleNamespace:
    path = HOSTILE / case if case in EXPECTED else generated_dir / case
    return _sim(path, tmp_path / case.removesuffix(".toml"))


#: The two lines of a build (wmrgen.codegen's log on the command line).
BUILD_LINE = re.compile(r"wmrgen: (building (library|batch) .+ …|built (library|batch) .+ in "
                        r"[0-9.]+ s)")


def _check_clean(run) -> list[str]:
    """What holds whatever the outcome; returns the stderr lines."""
    # a structure's first build says when it starts and ends (a cold cache), nothing else
    lines = [line for line in run.stderr.splitlines()
             if not BUILD_LINE.fullmatch(line)]
    assert "Traceback" not in run.stderr, run.stderr[-2000:]
    assert len(lines) <= MAX_STDERR_LINES, run.stderr
    for line in lines:
        assert line.startswith(("wmrgen: error: ", "wmrgen: warning: ")), line[:200]
        assert len(line) <= MAX_LINE, f"{len(line)} characters: {line[:200]}..."
    assert [p.name for p in run.cwd.iterdir()] in ([], ["out"])  # nothing outside --out
    if run.out.exists():
        hidden = list(run.out.rglob(".*"))
        assert not hidden, f"stray hidden files: {hidden}"
    return lines


def _check_error(run, expect: dict, lines: list[str]):
    key = expect["error"]
    assert run.code == 1, run.stderr
    assert len(lines) == 1, run.stderr  # validation stops before any warning or run
    prefix = f"wmrgen: error: {run.path}: " + (f"{key}: " if key else "")
    assert lines[0].startswith(prefix), lines[0][:300]
    assert expect.get("reason", "") in lines[0][len(prefix):], lines[0][:300]
    assert run.stdout == ""
    assert not run.out.exists() or not any(run.out.iterdir()), "an error wrote outputs"


def _check_written_run(run, expect: dict, lines: list[str]):
    assert run.code == 0, run.stderr
    assert all(line.startswith("wmrgen: warning: ") for line in lines), run.stderr
    folder = expect.get("folder", run.path.stem)
    assert [p.name for p in run.out.iterdir()] == [folder]
    directory = run.out / folder
    assert {p.name for p in directory.iterdir()} == RUN_FILES
    assert run.stdout.startswith(folder + " ") and f" {expect['status']} " in run.stdout
    metrics = json.loads((directory / "metrics.json").read_text(), parse_constant=_reject_constant)
    assert metrics["status"] == expect["status"]
    for name, value in metrics.items():
        if name not in ("status", "null_because", "divergence"):
            assert value is None or (isinstance(value, float) and math.isfinite(value)), name
    n_points = load_scenario(run.path).n_steps + 1
    csv = (directory / "trajectory.csv").read_text()
    header = csv.partition("\n")[0].split(",")
    table = np.loadtxt(directory / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
    assert table.shape == (n_points, len(header))
    assert np.isfinite(table).all()
    with np.load(directory / "trajectory.npz") as npz:
        assert sorted(npz.files) == sorted(header)
        for i, name in enumerate(header):
            np.testing.assert_array_equal(npz[name], table[:, i], err_msg=name)


def _check_diverged(run, expect: dict, lines: list[str]):
    assert run.code == 1, run.stderr
    assert lines and all(line.startswith("wmrgen: warning: ") for line in lines[:-1]), run.stderr
    match = DIVERGED.match(lines[-1])
    assert match, lines[-1]
    assert match["name"] == expect.get("folder", run.path.stem)
    t_end = load_scenario(run.path)["time.t_end"]
    assert 0.0 <= float(match["t"]) <= t_end
    assert match["signal"].strip()
    if "signal" in expect:
        assert match["signal"] == expect["signal"]
    assert run.stdout == ""
    assert not run.out.exists() or not any(run.out.iterdir()), "a diverged run wrote outputs"


def _check(run, expect: dict):
    lines = _check_clean(run)
    if "error" in expect:
        _check_error(run, expect, lines)
    elif expect["status"] == "diverged":
        _check_diverged(run, expect, lines)
    else:
        _check_written_run(run, expect, lines)


@pytest.mark.parametrize("case", [_param(n, EXPECTED.get(n, {})) for n in CORPUS])
def test_hostile_file(case, build, generated_dir, tmp_path):
    _check(_case(case, generated_dir, tmp_path), EXPECTED[case])


@pytest.mark.parametrize("case", [_param(n, e) for n, (_, e) in GENERATED.items()])
def test_hostile_generated_file(case, build, generated_dir, tmp_path):
    _check(_case(case, generated_dir, tmp_path), GENERATED[case][1])


# -- the process itself: the same outcomes from `python -m wmrgen` -----------------------

#: One case of each outcome, run as the real command.
SMOKE = ("range_kP_zero.toml", pytest.param("accepted_E_slope_exactly_2.toml", marks=slow),
         "blowup_continuous_every_rate_huge.toml")


@pytest.mark.parametrize("case", SMOKE)
def test_the_command_itself_gives_the_same_outcome(case, build, tmp_path):
    run = _subprocess_sim(HOSTILE / case, tmp_path / "work")
    _check(run, EXPECTED[case])
    in_process = _sim(HOSTILE / case, tmp_path / "again")
    assert (run.code, run.stdout.replace(str(run.out), "")) == \
        (in_process.code, in_process.stdout.replace(str(in_process.out), ""))
    assert run.stderr.replace(str(tmp_path / "work"), "") == \
        in_process.stderr.replace(str(tmp_path / "again"), "")


# -- the corpus itself ------------------------------------------------------------------

def test_every_file_has_one_expectation():
    assert set(CORPUS) == set(EXPECTED)
    for name, expect in EXPECTED.items():
        assert expect["class"] in CLASSES, name
        assert ("error" in expect) != ("status" in expect), name
        assert expect.get("status", "ok") in ("ok", "not converged", "diverged"), name


def test_every_class_is_covered():
    classes = {e["class"] for e in EXPECTED.values()} | {e["class"] for _, e in GENERATED.values()}
    assert classes == set(CLASSES)
    statuses = {e["status"] for e in EXPECTED.values() if "status" in e}
    assert statuses == {"ok", "not converged", "diverged"}


def _range_keys() -> set[str]:
    """Keys named by the range cases (``observer.C[1]`` counts for ``observer.C``)."""
    return {e["error"].partition("[")[0] for e in EXPECTED.values()
            if e["class"] == "range" and "error" in e}


@pytest.mark.parametrize("kind", sorted(PATHS.all()))
def test_every_declared_range_rule_is_violated(kind):
    """Each key with a rule beyond "finite" (> 0, >= 0, != 0) has a range case."""
    ruled = {p.key for p in accepted_parameters(kind).values()
             if p.kind in ("number", "list") and p.rule.text != "finite"}
    assert ruled - _range_keys() == set()


@pytest.mark.parametrize("kind", sorted(PATHS.all()))
@pytest.mark.parametrize("law", sorted(LAWS.all()))
def test_every_constraint_is_violated(kind, law):
    """Each cross-key constraint of each structure has a range case at its key."""
    values = {"path.kind": kind, "controller.law": law}
    constraints = Scenario(values=values).assembly.constraints
    named = [e.get("error") for e in EXPECTED.values() if e["class"] == "range"]
    for key in {c.reported for c in constraints}:
        assert named.count(key) >= sum(c.reported == key for c in constraints), key


# -- a diverged run never replaces an earlier result ---------------------------------------

def test_a_diverged_run_leaves_the_earlier_result_of_its_name(build, tmp_path):
    good = tmp_path / "good.toml"
    good.write_text('name = "X"\n' + LINE_ON_PATH)
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "X"\n' + LINE_ON_PATH + "[observer]\nL = 1000.0\n")
    first = _subprocess_sim(good, tmp_path / "work")
    assert first.code == 0, first.stderr
    before = {p.name: p.read_bytes() for p in (first.out / "X").iterdir()}
    assert set(before) == RUN_FILES
    # --force: another file of the same name may replace the run, but a diverged run never
    second = _subprocess_sim(bad, tmp_path / "work", "--force")
    lines = _check_clean(second)
    assert second.code == 1 and DIVERGED.match(lines[-1]) and "'X'" in lines[-1], second.stderr
    assert [p.name for p in second.out.iterdir()] == ["X"]
    assert {p.name: p.read_bytes() for p in (second.out / "X").iterdir()} == before
