"""The small things of a user's everyday work: the subcommand's own usage for an
option it does not take, a file given where a run folder belongs, ``--version``, and
a divergence message that reads as a sentence."""

from __future__ import annotations

from pathlib import Path

import pytest

from wmrgen._metrics import Divergence
from wmrgen.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed.toml"


def test_a_mistyped_option_gets_the_subcommands_usage(capsys):
    assert main(["sim", str(SCENARIO), "--evry", "10"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wmrgen sim ") and "--every K" in err
    assert err.splitlines()[-1] == "wmrgen sim: error: unrecognized arguments: --evry 10"


def test_a_scenario_file_given_to_plot_is_named_as_not_a_run_folder(capsys):
    assert main(["plot", str(SCENARIO)]) == 1
    err = capsys.readouterr().err
    assert err == (f"wmrgen: error: {SCENARIO}: cannot read a run: a file, not a run folder "
                   "(give a folder written by `wmrgen sim`, such as out/<scenario name>)\n")


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("wmrgen ") and out.strip() != "wmrgen"


def test_a_divergence_reads_as_a_sentence():
    text = Divergence(0.4, "v", 59.12, "|v| beyond 10x max(|v(0)|, v_r, 1 m/s)").text()
    assert text == "at t = 0.4 s, where v = 59.12 (|v| beyond 10x max(|v(0)|, v_r, 1 m/s))"
