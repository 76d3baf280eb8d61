"""Scenario files (the contract in the README): valid files load to the expected dataclasses,
the defaults are the paper's (section 3), and every user-facing error is a
ScenarioError naming the file and the key."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import pytest

from wmrgen.parameters import (CirclePath, Controller, Disturbance, Gains, LinePath, Normaliser,
                               Observer, Robot, Scenario, TimeGrid)
from wmrgen.scenario import ScenarioError, check_runnable, load_scenario, parse_scenario

#: The example scenario of the product specification, verbatim.
SPEC_EXAMPLE = """\
name = "circle_proposed"
description = "Section 4.2, proposed controller"
[time]
t_end = 40.0
dt = 0.01
control = "continuous"        # or "zoh"
[path]
kind = "circle"               # x = cx - R cos(w t + phi), y = cy - R sin(w t + phi)
center = [15.0, 15.0]
radius = 2.0
omega = 1.0
phase = 1.5707963267948966
# kind = "line": start = [10.0, 10.0], velocity = [1.0, 0.0]
[robot]
r = 1.0
initial_pose = [0.0, 0.6, 0.0]
[disturbance]
model = "paper"               # or "none"
scale = 1.0
[controller]
law = "bflbc"                 # or "bc"
ndob = true                   # compensation u = eta + mu d_hat
[gains]
k1 = 4.0
k2 = 2.5
k3 = 1.0
kD = 3.0
kL = 1.0
ktheta = 1.5
T = 1.0
[normaliser]
E = 1.0
[observer]
L = 28.0
C = [1.3, 1.3]
"""

#: Every other value changed; integers where floats are expected must be accepted.
NON_DEFAULT = """\
name = "line-zoh_bc.r0"
description = "ablation"
[time]
t_end = 20
dt = 0.05
control = "zoh"
[path]
kind = "line"
start = [1, -2.5]
velocity = [0.5, 0.25]
[robot]
r = 0
initial_pose = [0.5, -1.0, 0.25]
[disturbance]
model = "none"
scale = 0.5
[controller]
law = "bc"
ndob = false
[gains]
k1 = 5
k2 = 1.5
k3 = 0.5
kD = 2.0
kL = 0.5
ktheta = 2.0
T = 0.25
[normaliser]
E = 2.5
slope = 1.0
[observer]
L = 10
C = [0.5, 2]
"""


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_spec_example_loads_to_expected_values(tmp_path):
    expected = Scenario(
        name="circle_proposed", description="Section 4.2, proposed controller",
        time=TimeGrid(t_end=40.0, dt=0.01, control="continuous"),
        path=CirclePath(center=(15.0, 15.0), radius=2.0, omega=1.0, phase=1.5707963267948966),
        robot=Robot(r=1.0, initial_pose=(0.0, 0.6, 0.0)),
        disturbance=Disturbance(model="paper", scale=1.0),
        controller=Controller(law="bflbc", ndob=True),
        gains=Gains(k1=4.0, k2=2.5, k3=1.0, kD=3.0, kL=1.0, ktheta=1.5, T=1.0),
        normaliser=Normaliser(E=1.0, slope=4.0),
        observer=Observer(L=28.0, C=(1.3, 1.3)),
    )
    assert load_scenario(write(tmp_path, SPEC_EXAMPLE)) == expected


def test_non_default_file_loads_to_expected_values(tmp_path):
    scenario = load_scenario(write(tmp_path, NON_DEFAULT))
    assert scenario == Scenario(
        name="line-zoh_bc.r0", description="ablation",
        time=TimeGrid(t_end=20.0, dt=0.05, control="zoh"),
        path=LinePath(start=(1.0, -2.5), velocity=(0.5, 0.25)),
        robot=Robot(r=0.0, initial_pose=(0.5, -1.0, 0.25)),
        disturbance=Disturbance(model="none", scale=0.5),
        controller=Controller(law="bc", ndob=False),
        gains=Gains(k1=5.0, k2=1.5, k3=0.5, kD=2.0, kL=0.5, ktheta=2.0, T=0.25),
        normaliser=Normaliser(E=2.5, slope=1.0),
        observer=Observer(L=10.0, C=(0.5, 2.0)),
    )
    assert isinstance(scenario.time.t_end, float) and isinstance(scenario.observer.C[1], float)
    assert scenario.time.n_steps == 400
    assert scenario.disturbance.effective_scale == 0.0


def test_defaults_are_the_papers_parameters(tmp_path):
    """Section 3: r = 1, k1 = 4, k2 = 2.5, k3 = 1, kD = 3, kL = 1, ktheta = 1.5,
    cx = cy = 1.3, T = 1, L = 28; 0-40 s in steps of 0.01 s; section 4.2's circle
    eq (21) from (0, 0.6, 0) with the proposed controller under disturbance."""
    scenario = load_scenario(write(tmp_path, "", name="empty.toml"))
    assert scenario == Scenario(name="empty")
    assert scenario.robot.r == 1.0
    assert (scenario.gains.k1, scenario.gains.k2, scenario.gains.k3) == (4.0, 2.5, 1.0)
    assert (scenario.gains.kD, scenario.gains.kL, scenario.gains.ktheta) == (3.0, 1.0, 1.5)
    assert scenario.gains.T == 1.0
    assert scenario.observer.C == (1.3, 1.3) and scenario.observer.L == 28.0
    assert (scenario.time.t_end, scenario.time.dt, scenario.time.n_steps) == (40.0, 0.01, 4000)
    assert scenario.path == CirclePath(center=(15.0, 15.0), radius=2.0, omega=1.0,
                                       phase=math.pi / 2)
    assert scenario.robot.initial_pose == (0.0, 0.6, 0.0)
    assert (scenario.controller.law, scenario.controller.ndob) == ("bflbc", True)
    assert (scenario.disturbance.model, scenario.disturbance.scale) == ("paper", 1.0)
    assert (scenario.normaliser.E, scenario.normaliser.slope) == (1.0, 4.0)  # reading R5: E = 1


def test_name_defaults_to_file_stem_and_file_name_wins_otherwise(tmp_path):
    unnamed = write(tmp_path, "[gains]\nk1 = 3.0\n", name="my_run.toml")
    assert load_scenario(unnamed).name == "my_run"
    assert load_scenario(write(tmp_path, 'name = "other"\n', name="my_run.toml")).name == "other"


@pytest.mark.parametrize("law", ["bflbc", "bc"])
def test_unicycle_without_compensation_is_accepted(tmp_path, law):
    """reading R3: r = 0 is fine as long as the composite law is not asked for."""
    text = f'[robot]\nr = 0.0\n[controller]\nlaw = "{law}"\nndob = false\n'
    scenario = load_scenario(write(tmp_path, text))
    assert scenario.robot.r == 0.0 and scenario.controller.ndob is False


def test_parse_scenario_takes_a_document_and_names_its_source():
    assert parse_scenario({"gains": {"k1": 2}}).gains.k1 == 2.0
    with pytest.raises(ScenarioError, match=r"^my source: gains\.kL: must be > 0"):
        parse_scenario({"gains": {"kL": 0.0}}, "my source")


def test_check_runnable_names_a_python_built_scenario():
    bad = replace(Scenario(name="built"), gains=Gains(kL=0.0))
    with pytest.raises(ScenarioError, match=r"^scenario 'built': gains\.kL: must be > 0"):
        check_runnable(bad)


#: (TOML snippet, regex of "key: reason" that must follow "<file>: " in the message).
ERRORS = [
    # unknown keys
    pytest.param('colour = "red"\n', r"colour: unknown key", id="unknown-top-level"),
    pytest.param("[gains]\nk4 = 1.0\n", r"gains\.k4: unknown key", id="unknown-gain"),
    pytest.param("[time]\nsteps = 10\n", r"time\.steps: unknown key", id="unknown-time-key"),
    pytest.param('[path]\nkind = "line"\nradius = 2.0\n', r"path\.radius: unknown key",
                 id="radius-on-line"),
    pytest.param('[path]\nkind = "circle"\nstart = [1.0, 2.0]\n', r"path\.start: unknown key",
                 id="start-on-circle"),
    pytest.param("[path]\nvelocity = [1.0, 0.0]\n", r"path\.velocity: unknown key",
                 id="velocity-on-default-circle"),
    # wrong types
    pytest.param('[gains]\nk1 = "4.0"\n', r"gains\.k1: must be a number", id="string-for-number"),
    pytest.param("[gains]\nkD = true\n", r"gains\.kD: must be a number", id="bool-for-number"),
    pytest.param("[time]\ndt = [0.01]\n", r"time\.dt: must be a number", id="list-for-number"),
    pytest.param("[controller]\nndob = 1\n", r"controller\.ndob: must be true or false",
                 id="number-for-bool"),
    pytest.param('[controller]\nndob = "yes"\n', r"controller\.ndob: must be true or false",
                 id="string-for-bool"),
    pytest.param("[robot]\ninitial_pose = [0.0, 0.6]\n",
                 r"robot\.initial_pose: must be a list of 3 numbers", id="list-too-short"),
    pytest.param("[observer]\nC = [1.3, 1.3, 1.3]\n", r"observer\.C: must be a list of 2 numbers",
                 id="list-too-long"),
    pytest.param("[path]\ncenter = 15.0\n", r"path\.center: must be a list of 2 numbers",
                 id="number-for-list"),
    pytest.param('[robot]\ninitial_pose = [0.0, "a", 0.0]\n',
                 r"robot\.initial_pose\[1\]: must be a number", id="string-in-list"),
    pytest.param("[robot]\ninitial_pose = [0.0, 0.0, true]\n",
                 r"robot\.initial_pose\[2\]: must be a number", id="bool-in-list"),
    pytest.param("name = 3\n", r"name: must be a string", id="number-for-name"),
    pytest.param("[time]\ncontrol = 1\n", r"time\.control: must be a string", id="number-for-mode"),
    pytest.param("gains = 3\n", r"gains: must be a table", id="section-not-a-table"),
    pytest.param('path = "circle"\n', r"path: must be a table", id="path-not-a-table"),
    pytest.param("[path]\nkind = 3\n", r"path\.kind: must be one of line, circle",
                 id="number-for-kind"),
    pytest.param('[path]\nkind = ["line"]\n', r"path\.kind: must be one of line, circle",
                 id="list-for-kind"),
    pytest.param("[gains]\nk1 = inf\n", r"gains\.k1: must be .*finite", id="infinite"),
    pytest.param("[time]\ndt = nan\n", r"time\.dt: must be .*finite", id="nan"),
    pytest.param("[gains]\nk1 = 1" + "0" * 400 + "\n", r"gains\.k1: must be .*finite",
                 id="integer-beyond-float"),
    # out of range
    pytest.param("[time]\ndt = 0.0\n", r"time\.dt: must be > 0", id="dt-zero"),
    pytest.param("[time]\ndt = -0.01\n", r"time\.dt: must be > 0", id="dt-negative"),
    pytest.param("[time]\nt_end = 0.0\n", r"time\.t_end: must be > 0", id="t_end-zero"),
    pytest.param("[time]\nt_end = 40.0\ndt = 0.03\n",
                 r"time\.dt: must divide time\.t_end = 40\.0 into whole steps",
                 id="dt-not-divisor"),
    pytest.param("[time]\nt_end = 1.0\ndt = 0.3\n", r"time\.dt: must divide time\.t_end",
                 id="dt-not-divisor-short"),
    pytest.param("[time]\ndt = 1e-7\n", r"time\.dt: gives .* steps, more than 10000000",
                 id="too-many-steps"),
    pytest.param("[time]\nt_end = 1e300\ndt = 1e-10\n", r"time\.dt: gives .* steps, more than",
                 id="steps-overflow"),
    *(pytest.param(f"[gains]\n{key} = -1.0\n", rf"gains\.{key}: must be >= 0",
                   id=f"negative-{key}") for key in ("k1", "k2", "k3", "kD", "ktheta")),
    pytest.param("[gains]\nkL = 0.0\n", r"gains\.kL: must be > 0", id="kL-zero"),
    pytest.param("[gains]\nkL = -1.0\n", r"gains\.kL: must be > 0", id="kL-negative"),
    pytest.param("[gains]\nT = 0.0\n", r"gains\.T: must be > 0", id="T-zero"),
    pytest.param("[normaliser]\nE = 1.0\nslope = 1.9\n", r"normaliser\.slope: must be >= 2 / E = 2",
                 id="E-slope-below-2"),
    pytest.param("[normaliser]\nE = 2.5\nslope = 0.79\n",
                 r"normaliser\.slope: must be >= 2 / E = 0\.8", id="E-2.5-slope-below-2"),
    pytest.param("[normaliser]\nE = 0.0\n", r"normaliser\.E: must be > 0", id="E-zero"),
    pytest.param("[normaliser]\nE = -1.0\nslope = -4.0\n", r"normaliser\.E: must be > 0",
                 id="E-negative-product-positive"),
    pytest.param("[robot]\nr = -0.5\n", r"robot\.r: must be >= 0", id="r-negative"),
    pytest.param("[disturbance]\nscale = -1.0\n", r"disturbance\.scale: must be >= 0",
                 id="scale-negative"),
    pytest.param("[observer]\nL = 0.0\n", r"observer\.L: must be > 0", id="L-zero"),
    pytest.param("[observer]\nC = [-1.3, 1.3]\n", r"observer\.C\[0\]: must be >= 0",
                 id="C-negative"),
    pytest.param("[path]\nradius = 0.0\n", r"path\.radius: must be > 0", id="radius-zero"),
    pytest.param("[path]\nradius = -2.0\n", r"path\.radius: must be > 0", id="radius-negative"),
    pytest.param("[path]\nomega = 0.0\n", r"path\.omega: must be non-zero", id="omega-zero"),
    pytest.param('[path]\nkind = "line"\nvelocity = [0.0, 0.0]\n',
                 r"path\.velocity: must be non-zero",
                 id="line-standing-still"),
    pytest.param('[time]\ncontrol = "discrete"\n',
                 r"time\.control: must be one of continuous, zoh, got 'discrete'",
                 id="unknown-mode"),
    pytest.param('[controller]\nlaw = "pid"\n',
                 r"controller\.law: must be one of bflbc, bc, got 'pid'",
                 id="unknown-law"),
    pytest.param('[disturbance]\nmodel = "wind"\n',
                 r"disturbance\.model: must be one of paper, none, got 'wind'", id="unknown-model"),
    pytest.param('[path]\nkind = "spiral"\n',
                 r"path\.kind: must be one of line, circle, got 'spiral'",
                 id="unknown-kind"),
    pytest.param('name = "my scenario"\n', r"name: must be non-empty letters",
                 id="name-with-space"),
    pytest.param('name = ""\n', r"name: must be non-empty letters", id="name-empty"),
    # the composite law needs r != 0 (reading R3)
    pytest.param("[robot]\nr = 0.0\n[controller]\nndob = true\n",
                 r"controller\.ndob: .*needs robot\.r != 0.*set ndob = false or r > 0",
                 id="composite-law-with-r-zero"),
    pytest.param("[robot]\nr = 0.0\n", r"controller\.ndob: .*robot\.r != 0",
                 id="composite-by-default-with-r-zero"),
    # not TOML at all
    pytest.param("name = \n", r"not valid TOML", id="syntax-missing-value"),
    pytest.param("[gains\nk1 = 1.0\n", r"not valid TOML", id="syntax-unclosed-table"),
    pytest.param('name = "a"\nname = "b"\n', r"not valid TOML", id="syntax-duplicate-key"),
]


@pytest.mark.parametrize("snippet, match", ERRORS)
def test_errors_name_the_file_and_the_key(tmp_path, snippet, match):
    path = write(tmp_path, snippet, name="bad.toml")
    with pytest.raises(ScenarioError, match="^" + re.escape(str(path)) + ": " + match):
        load_scenario(path)


def test_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ScenarioError, match="^" + re.escape(str(path)) + ": cannot read"):
        load_scenario(path)


def test_a_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError, match="^" + re.escape(str(tmp_path)) + ": cannot read"):
        load_scenario(tmp_path)


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_are_valid(path):
    assert load_scenario(path).name == path.stem
