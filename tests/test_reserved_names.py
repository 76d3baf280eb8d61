"""A run's folder never takes the place of a command's own output (the hostile-inputs
issue, class 6): the reserved names are the one list of what the commands write under
their --out folder, and no command spells such a name itself."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from wmrgen._locations import OUT_NAMES, SWEEP_SUFFIX, TUNE_SUFFIX
from wmrgen.cli import main
from wmrgen.scenario import Scenario, ScenarioError

PACKAGE = Path(__file__).resolve().parents[1] / "wmrgen"


@pytest.mark.parametrize("name", [*OUT_NAMES, f"circle{SWEEP_SUFFIX}", f"circle{TUNE_SUFFIX}"])
def test_a_scenario_named_like_an_output_is_refused(name):
    with pytest.raises(ScenarioError, match=rf"name: '{re.escape(name)}' is taken by wmrgen's "
                                            "own outputs"):
        Scenario(name=name)


@pytest.mark.parametrize("name", ["compare", "sample_times.json", "real_plants.json"])
def test_sim_refuses_the_name_before_it_writes(tmp_path, capsys, name):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'name = "{name}"\n[time]\nt_end = 1.0\n')
    assert main(["sim", str(scenario), "--out", str(tmp_path / "out")]) == 1
    assert "is taken by wmrgen's own outputs" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_no_module_spells_an_output_name_but_the_list():
    names = [n for n in OUT_NAMES if "." in n]  # the files; folders are common words
    spelled = {}
    for path in PACKAGE.rglob("*.py"):
        if path.name == "_locations.py":
            continue
        text = path.read_text()
        found = [n for n in names if re.search(rf"([\"']){re.escape(n)}\1", text)]
        if found:
            spelled[str(path.relative_to(PACKAGE))] = found
    assert spelled == {}
