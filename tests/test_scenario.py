"""Scenarios (wmrgen.scenario): valid files load to the expected values, the defaults are the
paper's (section 3), every user-facing error is a ScenarioError naming the file (or source)
and the key, a Scenario built in Python is validated like a file, and its structure and
parameter vector follow from the declared keys."""

from __future__ import annotations

import math
import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from wmrgen.model import MAX_STEPS, STRUCTURAL, Structure
from wmrgen.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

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


#: The values of SPEC_EXAMPLE, as a scenario holds them (floats, tuples).
SPEC_VALUES = {
    "time.t_end": 40.0, "time.dt": 0.01, "time.control": "continuous",
    "path.kind": "circle", "path.center": (15.0, 15.0), "path.radius": 2.0, "path.omega": 1.0,
    "path.phase": 1.5707963267948966,
    "robot.r": 1.0, "robot.initial_pose": (0.0, 0.6, 0.0),
    "disturbance.model": "paper", "disturbance.scale": 1.0,
    "controller.law": "bflbc", "controller.ndob": True,
    "gains.k1": 4.0, "gains.k2": 2.5, "gains.k3": 1.0, "gains.kD": 3.0, "gains.kL": 1.0,
    "gains.ktheta": 1.5, "gains.T": 1.0,
    "normaliser.E": 1.0,
    "observer.L": 28.0, "observer.C": (1.3, 1.3),
}

#: The values of NON_DEFAULT.
NON_DEFAULT_VALUES = {
    "time.t_end": 20.0, "time.dt": 0.05, "time.control": "zoh",
    "path.kind": "line", "path.start": (1.0, -2.5), "path.velocity": (0.5, 0.25),
    "robot.r": 0.0, "robot.initial_pose": (0.5, -1.0, 0.25),
    "disturbance.model": "none", "disturbance.scale": 0.5,
    "controller.law": "bc", "controller.ndob": False,
    "gains.k1": 5.0, "gains.k2": 1.5, "gains.k3": 0.5, "gains.kD": 2.0, "gains.kL": 0.5,
    "gains.ktheta": 2.0, "gains.T": 0.25,
    "normaliser.E": 2.5, "normaliser.slope": 1.0,
    "observer.L": 10.0, "observer.C": (0.5, 2.0),
}


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def file_error(path: Path, match: str) -> str:
    """The regex of an error about ``path``: '<file>: <key>: <reason>'."""
    return "^" + re.escape(str(path)) + ": " + match


# -- valid files ---------------------------------------------------------------

def test_spec_example_loads_to_expected_values(tmp_path):
    scenario = load_scenario(write(tmp_path, SPEC_EXAMPLE))
    assert scenario == Scenario("circle_proposed", "Section 4.2, proposed controller", SPEC_VALUES)
    assert scenario.values == SPEC_VALUES
    # the example is the paper's circle: every value that shapes a run is the default's
    assert scenario.effective_values() == Scenario().effective_values()
    assert scenario.structure == Scenario().structure


def test_non_default_file_loads_to_expected_values(tmp_path):
    scenario = load_scenario(write(tmp_path, NON_DEFAULT))
    assert scenario == Scenario("line-zoh_bc.r0", "ablation", NON_DEFAULT_VALUES)
    assert scenario.values == NON_DEFAULT_VALUES
    # integers in the file become floats
    assert type(scenario["time.t_end"]) is float and type(scenario["observer.C"][1]) is float
    assert type(scenario["path.start"][0]) is float
    assert scenario.n_steps == 400 and scenario.dt == 0.05
    assert scenario.initial_pose == (0.5, -1.0, 0.25)
    assert scenario.structure == Structure(law="bc", compensate=False, path="line", control="zoh",
                                           disturbance="none")
    # with model = "none" the slip is out of the graph, so its scale shapes nothing (it was an
    # effective scale of 0 before the graph was assembled per structure)
    assert "disturbance.scale" not in scenario.effective_values()
    assert "disturbance.scale" not in [e.name for e in scenario.assembly.entries]


def test_defaults_are_the_papers_parameters(tmp_path):
    """Section 3: r = 1, k1 = 4, k2 = 2.5, k3 = 1, kD = 3, kL = 1, ktheta = 1.5,
    cx = cy = 1.3, T = 1, L = 28; 0-40 s in steps of 0.01 s; section 4.2's circle
    eq (21) from (0, 0.6, 0) with the proposed controller under disturbance."""
    scenario = load_scenario(write(tmp_path, "", name="empty.toml"))
    assert scenario == Scenario(name="empty") and scenario.values == {}
    assert scenario["robot.r"] == 1.0
    assert (scenario["gains.k1"], scenario["gains.k2"], scenario["gains.k3"]) == (4.0, 2.5, 1.0)
    assert (scenario["gains.kD"], scenario["gains.kL"], scenario["gains.ktheta"]) == (3.0, 1.0, 1.5)
    assert scenario["gains.T"] == 1.0
    assert scenario["observer.C"] == (1.3, 1.3) and scenario["observer.L"] == 28.0
    assert (scenario["time.t_end"], scenario.dt, scenario.n_steps) == (40.0, 0.01, 4000)
    assert scenario["time.control"] == "continuous"
    assert scenario["path.kind"] == "circle"
    assert (scenario["path.center"], scenario["path.radius"], scenario["path.omega"],
            scenario["path.phase"]) == ((15.0, 15.0), 2.0, 1.0, math.pi / 2)
    assert scenario.initial_pose == (0.0, 0.6, 0.0)
    assert (scenario["controller.law"], scenario["controller.ndob"]) == ("bflbc", True)
    assert (scenario["disturbance.model"], scenario["disturbance.scale"]) == ("paper", 1.0)
    assert (scenario["normaliser.E"], scenario["normaliser.slope"]) == (1.0, 4.0)  # reading R5: E = 1
    assert Scenario().name == "circle_proposed" and Scenario().description == ""


def test_line_defaults_are_section_4_1s(tmp_path):
    scenario = load_scenario(write(tmp_path, '[path]\nkind = "line"\n'))
    assert (scenario["path.start"], scenario["path.velocity"]) == ((10.0, 10.0), (1.0, 0.0))
    with pytest.raises(KeyError, match=r"no key 'path\.radius'"):
        scenario["path.radius"]  # a line has no radius


def test_name_defaults_to_file_stem_and_file_name_wins_otherwise(tmp_path):
    unnamed = write(tmp_path, "[gains]\nk1 = 3.0\n", name="my_run.toml")
    assert load_scenario(unnamed).name == "my_run"
    assert load_scenario(write(tmp_path, 'name = "other"\n', name="my_run.toml")).name == "other"


def test_a_file_stem_that_is_no_valid_name_needs_a_name(tmp_path):
    path = write(tmp_path, "", name="my run.toml")
    with pytest.raises(ScenarioError, match=file_error(path, r"name: missing, and the file name "
                                                             r"cannot stand in for it \(must be "
                                                             r"letters.*got 'my run'\)")):
        load_scenario(path)
    assert load_scenario(write(tmp_path, 'name = "ok"\n', name="my run.toml")).name == "ok"


@pytest.mark.parametrize("law", ["bflbc", "bc"])
def test_unicycle_without_compensation_is_accepted(tmp_path, law):
    """reading R3: r = 0 is fine as long as the composite law is not asked for."""
    text = f'[robot]\nr = 0.0\n[controller]\nlaw = "{law}"\nndob = false\n'
    scenario = load_scenario(write(tmp_path, text))
    assert scenario["robot.r"] == 0.0 and scenario["controller.ndob"] is False


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes('\ufeffdescription = "café"\n[gains]\nk1 = 2.0\n'.encode("utf-8"))
    scenario = load_scenario(path)
    assert scenario.description == "café" and scenario["gains.k1"] == 2.0


def test_the_gains_of_the_law_not_chosen_are_accepted_and_left_out(tmp_path):
    """A file may keep both laws' gains; only the chosen law's reach the graph."""
    scenario = load_scenario(write(tmp_path, '[controller]\nlaw = "bc"\n[gains]\nkD = 9.0\n'))
    assert scenario["gains.kD"] == 9.0
    names = [e.name for e in scenario.assembly.entries]
    assert "gains.k1" in names and "gains.kD" not in names
    assert "gains.kD" not in scenario.effective_values()


def test_parse_scenario_takes_a_document_and_names_its_source():
    assert parse_scenario({"name": "doc", "gains": {"k1": 2}})["gains.k1"] == 2.0
    with pytest.raises(ScenarioError, match=r"^my source: gains\.kL: must be > 0"):
        parse_scenario({"name": "doc", "gains": {"kL": 0.0}}, "my source")


def test_parse_scenario_without_a_name_takes_the_default_name():
    """Before the restructuring a document without `name` took Scenario()'s name."""
    assert parse_scenario({"gains": {"k1": 2}})["gains.k1"] == 2.0


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_are_valid(path):
    assert load_scenario(path).name == path.stem


# -- errors in files -----------------------------------------------------------

#: (TOML snippet, regex of "key: reason" that must follow "<file>: " in the message).
ERRORS = [
    # unknown keys
    pytest.param('colour = "red"\n', r"colour: unknown key \(allowed: command, controller, description",
                 id="unknown-top-level"),
    # (installed plug-ins may add their gains, laws and kinds to the lists below)
    pytest.param("[gains]\nk4 = 1.0\n", r"gains\.k4: unknown key \(allowed: T, k1, k2, k3, kD, "
                                         r"kL, kP, ktheta", id="unknown-gain"),
    pytest.param("[time]\nsteps = 10\n", r"time\.steps: unknown key", id="unknown-time-key"),
    *(pytest.param(f'[path]\nkind = "line"\n{key} = {value}\n',
                   rf"path\.{key}: unknown key \(allowed: kind, start, velocity\)",
                   id=f"circle-{key}-on-line")
      for key, value in (("radius", "2.0"), ("center", "[15.0, 15.0]"), ("omega", "1.0"),
                         ("phase", "0.0"))),
    pytest.param('[path]\nkind = "circle"\nstart = [1.0, 2.0]\n', r"path\.start: unknown key",
                 id="start-on-circle"),
    pytest.param("[path]\nvelocity = [1.0, 0.0]\n", r"path\.velocity: unknown key",
                 id="velocity-on-default-circle"),
    pytest.param("[normaliser]\nc = 1.0\n", r"normaliser\.c: unknown key \(allowed: E, slope\)",
                 id="unknown-normaliser-key"),
    # wrong types
    pytest.param('[gains]\nk1 = "4.0"\n', r"gains\.k1: must be a number", id="string-for-number"),
    pytest.param("[gains]\nkD = true\n", r"gains\.kD: must be a number", id="bool-for-number"),
    pytest.param("[time]\ndt = [0.01]\n", r"time\.dt: must be a number", id="list-for-number"),
    pytest.param("[time]\nt_end = { a = 1 }\n", r"time\.t_end: must be a number",
                 id="table-for-number"),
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
    pytest.param("description = 3\n", r"description: must be a string", id="number-for-description"),
    pytest.param("[time]\ncontrol = 1\n", r"time\.control: must be a string", id="number-for-mode"),
    pytest.param("gains = 3\n", r"gains: must be a table", id="section-not-a-table"),
    pytest.param('path = "circle"\n', r"path: must be a table", id="path-not-a-table"),
    # a non-string kind: the type check now comes before the choice (was "must be one of")
    pytest.param("[path]\nkind = 3\n", r"path\.kind: must be a string", id="number-for-kind"),
    pytest.param('[path]\nkind = ["line"]\n', r"path\.kind: must be a string", id="list-for-kind"),
    pytest.param("[gains]\nk1 = inf\n", r"gains\.k1: must be .*finite", id="infinite"),
    pytest.param("[time]\ndt = nan\n", r"time\.dt: must be .*finite", id="nan"),
    pytest.param("[gains]\nk1 = 1" + "0" * 400 + "\n", r"gains\.k1: must be .*finite",
                 id="integer-beyond-float"),
    pytest.param("[robot]\nr = " + "[" * 100 + "]" * 100 + "\n", r"robot\.r: must be a number",
                 id="nested-array-for-number"),
    # out of range
    pytest.param("[time]\ndt = 0.0\n", r"time\.dt: must be > 0", id="dt-zero"),
    pytest.param("[time]\ndt = -0.01\n", r"time\.dt: must be > 0", id="dt-negative"),
    pytest.param("[time]\nt_end = 0.0\n", r"time\.t_end: must be > 0", id="t_end-zero"),
    pytest.param("[time]\nt_end = 40.0\ndt = 0.03\n",
                 r"time\.dt: must divide time\.t_end = 40\.0 into whole steps, got 0\.03",
                 id="dt-not-divisor"),
    pytest.param("[time]\nt_end = 1.0\ndt = 0.3\n", r"time\.dt: must divide time\.t_end",
                 id="dt-not-divisor-short"),
    pytest.param("[time]\ndt = 1e-7\n", rf"time\.dt: gives .* steps, more than {MAX_STEPS}",
                 id="too-many-steps"),
    pytest.param("[time]\nt_end = 1e300\ndt = 1e-10\n", r"time\.dt: gives .* steps, more than",
                 id="steps-overflow"),
    *(pytest.param(f"[gains]\n{key} = -1.0\n", rf"gains\.{key}: must be >= 0",
                   id=f"negative-{key}") for key in ("k1", "k3", "kD", "ktheta")),
    # k2 is now declared > 0: it divides the Kanayama candidate (1 - cos e_theta) / k2
    pytest.param("[gains]\nk2 = 0.0\n", r"gains\.k2: must be > 0", id="k2-zero"),
    pytest.param("[gains]\nk2 = -1.0\n", r"gains\.k2: must be > 0", id="k2-negative"),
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
    # the rule's text is now the declared rule's ("!= 0"; was "non-zero")
    pytest.param("[path]\nomega = 0.0\n", r"path\.omega: must be != 0", id="omega-zero"),
    pytest.param('[path]\nkind = "line"\nvelocity = [0.0, 0.0]\n',
                 r"path\.velocity: must be non-zero",
                 id="line-standing-still"),
    pytest.param('[time]\ncontrol = "discrete"\n',
                 r"time\.control: must be one of continuous, zoh, got 'discrete'",
                 id="unknown-mode"),
    pytest.param('[controller]\nlaw = "pid"\n',
                 r"controller\.law: must be one of bflbc, bc(, [\w-]+)*, got 'pid' "
                 r"\(plug-ins add more through the entry-point group wmrgen\.laws\)",
                 id="unknown-law"),
    pytest.param('[disturbance]\nmodel = "wind"\n',
                 r"disturbance\.model: must be one of paper, none, got 'wind'", id="unknown-model"),
    # registry order: the default kind first
    pytest.param('[path]\nkind = "spiral"\n',
                 r"path\.kind: must be one of circle, line(, [\w-]+)*, got 'spiral' "
                 r"\(plug-ins add more through the entry-point group wmrgen\.paths\)",
                 id="unknown-kind"),
    # names: one safe path component (wording changed with the declarations)
    pytest.param('name = "my scenario"\n', r"name: must be letters, digits", id="name-with-space"),
    pytest.param('name = ""\n', r"name: must be letters, digits", id="name-empty"),
    pytest.param('name = "../up"\n', r"name: must be letters, digits", id="name-with-slash"),
    pytest.param('name = ".hidden"\n', r"name: .*not starting with '\.' or '-'", id="name-dot"),
    pytest.param('name = "-rf"\n', r"name: .*not starting with '\.' or '-'", id="name-dash"),
    # the composite law needs r != 0 (reading R3)
    pytest.param("[robot]\nr = 0.0\n[controller]\nndob = true\n",
                 r"controller\.ndob: .*needs robot\.r != 0.*set ndob = false or r > 0",
                 id="composite-law-with-r-zero"),
    pytest.param("[robot]\nr = 0.0\n", r"controller\.ndob: .*robot\.r != 0",
                 id="composite-by-default-with-r-zero"),
    pytest.param('[robot]\nr = 0.0\n[controller]\nlaw = "bc"\n',
                 r"controller\.ndob: .*robot\.r != 0", id="composite-bc-with-r-zero"),
    # not TOML at all
    pytest.param("name = \n", r"not valid TOML", id="syntax-missing-value"),
    pytest.param("[gains\nk1 = 1.0\n", r"not valid TOML", id="syntax-unclosed-table"),
    pytest.param('name = "a"\nname = "b"\n', r"not valid TOML", id="syntax-duplicate-key"),
    pytest.param("[robot]\nr = " + "[" * 100_000 + "]" * 100_000 + "\n",
                 r"not valid TOML: nested too deeply", id="deeply-nested-array"),
]


@pytest.mark.parametrize("snippet, match", ERRORS)
def test_errors_name_the_file_and_the_key(tmp_path, snippet, match):
    path = write(tmp_path, snippet, name="bad.toml")
    with pytest.raises(ScenarioError, match=file_error(path, match)):
        load_scenario(path)


def test_a_file_that_is_not_utf8_is_named(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('description = "café"\n'.encode("latin-1"))
    with pytest.raises(ScenarioError, match=file_error(path, r"not UTF-8 text \(byte 18\)")):
        load_scenario(path)


def test_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ScenarioError, match=file_error(path, "cannot read")):
        load_scenario(path)


def test_a_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError, match=file_error(tmp_path, "cannot read")):
        load_scenario(tmp_path)


def test_an_overflowing_step_count_is_an_error_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ScenarioError, match=r"time\.dt: gives inf steps"):
            Scenario(values={"time.t_end": 1e300, "time.dt": 1e-10})


# -- scenarios built in Python -------------------------------------------------

#: A subset of ERRORS whose snippets hold only sections: as a dict they must fail the same way.
SECTION_ERRORS = [p for p in ERRORS
                  if p.id not in {"unknown-top-level", "number-for-name", "number-for-description",
                                  "section-not-a-table", "path-not-a-table"}
                  and not p.id.startswith(("name-", "syntax-", "deeply-"))]


def flattened(document: dict) -> dict:
    return {f"{section}.{key}": value for section, table in document.items()
            for key, value in table.items()}


@pytest.mark.parametrize("snippet, match", SECTION_ERRORS)
def test_a_scenario_built_in_python_is_validated_like_a_file(tmp_path, snippet, match):
    path = write(tmp_path, snippet, name="bad.toml")
    with pytest.raises(ScenarioError) as from_file:
        load_scenario(path)
    with pytest.raises(ScenarioError, match=r"^scenario 'built': " + match) as from_python:
        Scenario("built", values=flattened(tomllib.loads(snippet)))
    # the same message after the source
    assert str(from_python.value).removeprefix("scenario 'built'") == \
        str(from_file.value).removeprefix(str(path))


@pytest.mark.parametrize("kwargs, match", [
    pytest.param({"name": "a b"}, r"^scenario 'a b': name: must be letters", id="bad-name"),
    pytest.param({"name": "ok", "description": 3}, r"^scenario 'ok': description: must be a string",
                 id="bad-description"),
    pytest.param({"name": "ok", "values": {"gains.k4": 1.0}}, r"^scenario 'ok': gains\.k4: unknown",
                 id="unknown-key"),
    pytest.param({"name": "ok", "values": {"kD": 1.0}}, r"^scenario 'ok': kD: unknown key",
                 id="key-without-section"),
    pytest.param({"name": "ok", "values": {"observer.C": (1.0,)}},
                 r"^scenario 'ok': observer\.C: must be a list of 2 numbers", id="short-tuple"),
    pytest.param({"name": "ok", "values": {"gains.kL": 0.0}, "source": "my source"},
                 r"^my source: gains\.kL: must be > 0", id="named-source"),
])
def test_errors_of_a_python_built_scenario_name_the_scenario(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario(**kwargs)


def test_values_must_be_a_mapping():
    with pytest.raises(TypeError, match="values must be a mapping"):
        Scenario(values=[("gains.kD", 1.0)])


def test_values_are_converted_on_construction():
    scenario = Scenario(values={"gains.kD": 2, "observer.C": [1, 2]})
    assert scenario.values == {"gains.kD": 2.0, "observer.C": (1.0, 2.0)}
    assert type(scenario["gains.kD"]) is float


def test_reading_an_unknown_key_is_a_key_error_naming_the_scenario():
    with pytest.raises(KeyError, match=r"scenario 'circle_proposed': no key 'gains\.k4'"):
        Scenario()["gains.k4"]


# -- with_values ----------------------------------------------------------------

def test_with_values_returns_a_validated_copy():
    base = Scenario()
    changed = base.with_values({"gains.kD": 2.0, "robot.initial_pose[0]": 1.0,
                                "observer.C[1]": 0.5, "time.control": "zoh"})
    assert changed["gains.kD"] == 2.0 and changed.initial_pose == (1.0, 0.6, 0.0)
    assert changed["observer.C"] == (1.3, 0.5)
    assert changed.structure.control == "zoh"
    assert changed.name == base.name and base.values == {}  # the original is unchanged
    assert base.with_values({}, name="renamed").name == "renamed"


def test_with_values_sets_several_elements_of_one_list():
    """Element updates of one list accumulate, on top of a whole-list update before them."""
    changed = Scenario().with_values({"robot.initial_pose[0]": 1.0, "robot.initial_pose[2]": 0.5})
    assert changed.initial_pose == (1.0, 0.6, 0.5)
    changed = Scenario().with_values({"robot.initial_pose": (1.0, 2.0, 3.0),
                                      "robot.initial_pose[2]": 0.5})
    assert changed.initial_pose == (1.0, 2.0, 0.5)


def test_with_values_keeps_earlier_values_and_the_source(tmp_path):
    scenario = load_scenario(write(tmp_path, "[gains]\nkD = 2.0\n", name="mine.toml"))
    changed = scenario.with_values({"gains.kL": 0.5})
    assert (changed["gains.kD"], changed["gains.kL"]) == (2.0, 0.5)
    # changed on purpose: the error says the value came from with_values, not the file
    with pytest.raises(ScenarioError, match="^" + re.escape(f"{tmp_path / 'mine.toml'}, changed "
                                                            "by with_values: gains.kL: must be > 0")):
        scenario.with_values({"gains.kL": 0.0})
    assert changed.source == str(tmp_path / "mine.toml")  # the copy keeps where it was read


@pytest.mark.parametrize("updates, match", [
    pytest.param({"gains.kL": 0.0}, r"gains\.kL: must be > 0", id="out-of-range"),
    pytest.param({"gains.k4": 1.0}, r"gains\.k4: unknown key", id="unknown-key"),
    pytest.param({"robot.initial_pose[1]": "a"}, r"robot\.initial_pose\[1\]: must be a number",
                 id="bad-element"),
    pytest.param({"observer.C[0]": -1.0}, r"observer\.C\[0\]: must be >= 0", id="element-range"),
    pytest.param({"robot.initial_pose[3]": 1.0},
                 r"robot\.initial_pose\[3\]: robot\.initial_pose has no element 3",
                 id="element-beyond-the-list"),
    pytest.param({"gains.kD[0]": 1.0}, r"gains\.kD\[0\]: gains\.kD has no element 0",
                 id="element-of-a-number"),
    pytest.param({"robot.r": 0.0}, r"controller\.ndob: .*robot\.r != 0", id="constraint"),
    pytest.param({"normaliser.slope": 1.0}, r"normaliser\.slope: must be >= 2 / E",
                 id="E-times-slope"),
    pytest.param({"path.kind": "line", "path.radius": 2.0}, r"path\.radius: unknown key",
                 id="circle-key-on-line"),
])
def test_with_values_rejects_like_a_file(updates, match):
    # changed on purpose: the error says the value came from with_values
    with pytest.raises(ScenarioError,
                       match=r"^scenario 'circle_proposed', changed by with_values: " + match):
        Scenario().with_values(updates)


def test_changing_the_path_kind_drops_no_keys_silently():
    """A circle key given before stays and is refused once the kind is a line."""
    with pytest.raises(ScenarioError, match=r"path\.radius: unknown key \(allowed: kind, start"):
        Scenario(values={"path.radius": 3.0}).with_values({"path.kind": "line"})


# -- structure and parameter vector ---------------------------------------------

@pytest.mark.parametrize("field, key, value", [
    ("law", "controller.law", "bc"),
    ("compensate", "controller.ndob", False),
    ("path", "path.kind", "line"),
    ("control", "time.control", "zoh"),
    ("disturbance", "disturbance.model", "none"),
])
def test_structure_is_derived_from_the_structural_keys(field, key, value):
    assert STRUCTURAL[field].key == key
    assert Scenario().structure == Structure()  # the paper's proposed controller on the circle
    changed = Scenario().with_values({key: value})
    assert changed.structure == Structure(**{field: value})
    assert changed.assembly is Structure(**{field: value}).assemble()  # one assembly per structure


@pytest.mark.parametrize("updates", [
    {"gains.kD": 2.0}, {"robot.r": 0.5}, {"observer.C[0]": 0.0}, {"time.t_end": 10.0},
    {"robot.initial_pose": (1.0, 2.0, 3.0)}, {"gains.k1": 1.0}, {"path.radius": 5.0},
], ids=lambda u: next(iter(u)))
def test_runtime_and_setting_keys_leave_the_structure(updates):
    assert Scenario().with_values(updates).structure == Scenario().structure


def test_parameter_vector_follows_the_entries():
    scenario = Scenario().with_values({"gains.kD": 2.0, "observer.C[1]": 0.25, "robot.r": 0.5})
    names = [e.name for e in scenario.assembly.entries]
    p = scenario.parameter_vector()
    assert p.shape == (len(names),) and p.dtype == np.float64
    assert dict(zip(names, p)) == {
        "robot.r": 0.5, "disturbance.scale": 1.0, "time.dt": 0.01,
        "path.center[0]": 15.0, "path.center[1]": 15.0, "path.radius": 2.0, "path.omega": 1.0,
        "path.phase": math.pi / 2, "gains.kD": 2.0, "gains.kL": 1.0, "gains.ktheta": 1.5,
        "gains.T": 1.0, "normaliser.E": 1.0, "normaliser.slope": 4.0,
        "observer.C[0]": 1.3, "observer.C[1]": 0.25, "observer.L": 28.0}


def test_effective_values_are_the_keys_that_shape_a_run():
    scenario = Scenario(values={"path.kind": "line", "controller.law": "bc",
                                "controller.ndob": False})
    effective = scenario.effective_values()
    assert set(effective) >= {p.key for p in STRUCTURAL.values()}
    assert {"time.t_end", "robot.initial_pose", "gains.k1", "path.start"} <= set(effective)
    # neither the other law's gains nor the compensation's C shape this run
    assert not {"gains.kD", "normaliser.E", "observer.C", "path.radius"} & set(effective)
    assert all(effective[key] == scenario[key] for key in effective)
