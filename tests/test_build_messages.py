"""A build says when it starts and when it ends (one line each on the command line, a
log record ``wmrgen.build`` in the API), and a sweep's time estimate starts after it."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import wmrgen
from wmrgen.cli import main
from tiers import slow

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "circle_bflbc_r0.toml"
LABEL = wmrgen.load_scenario(SCENARIO).structure.label
#: The two lines of one build: its start, then its end with the seconds it took.
BUILD_LINES = (rf"wmrgen: building (library|batch) {re.escape(LABEL)} …\n"
               rf"wmrgen: built \1 {re.escape(LABEL)} in [0-9.]+ s\n")


def test_a_cold_sim_says_it_builds_and_a_warm_one_says_nothing(tmp_path, capsys):
    arguments = ["sim", str(SCENARIO), "--out", str(tmp_path / "out"),
                 "--build-root", str(tmp_path / "cache")]
    assert main(arguments) == 0
    err = capsys.readouterr().err
    assert re.fullmatch(BUILD_LINES, err), err
    assert re.match(r"wmrgen: building library", err)
    assert main(arguments) == 0
    assert capsys.readouterr().err == ""  # reused: nothing to say
    assert not logging.getLogger("wmrgen.build").handlers  # main leaves no handler behind


def test_the_api_logs_the_build(tmp_path, caplog):
    scenario = wmrgen.load_scenario(SCENARIO)
    with caplog.at_level(logging.INFO, logger="wmrgen.build"):
        wmrgen.load_library(scenario, root=tmp_path)
    assert [r.getMessage().split(" in ")[0] for r in caplog.records] == [
        f"building library {LABEL} …", f"built library {LABEL}"]


@slow  # a batch build of its own
def test_a_cold_sweep_builds_before_its_progress_starts(tmp_path, capsys):
    assert main(["sweep", str(SCENARIO), "--n", "16", "--vary", "gains.kD=2:4",
                 "--build-root", str(tmp_path / "cache"), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    built, progress = err.index("wmrgen: built batch"), err.index("runs")
    assert built < progress, err  # the estimate of the time left is of runs, not of the build
    assert re.search(BUILD_LINES, err), err
