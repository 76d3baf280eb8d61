"""The extension point: the example plug-in of ``examples/custom_law`` installed from a copy
outside the repository adds a law that ``sim``, ``verify`` and ``export-c`` take, and
nothing under ``wmrgen/`` names it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plugin_site import plugin_site
from tiers import slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_law"
#: The exported C against the simulator in zoh mode: the same graph, generated twice.
EQUIVALENCE_ATOL = 1e-12


def _run(command, cwd, env, check=True):
    completed = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    if check:
        assert completed.returncode == 0, completed.stdout + completed.stderr
    return completed


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """(working folder, environment) with the example installed into its own site folder."""
    work = tmp_path_factory.mktemp("plugin")
    shutil.copytree(EXAMPLE, work / "custom_law")
    before = sorted(p.name for p in (work / "custom_law").iterdir())
    site = work / "site"
    # offline, as docs/EXTENDING.md says: no index, no dependencies, the installed flit_core
    _run([sys.executable, "-m", "pip", "install", "--quiet", "--no-index", "--no-deps",
          "--no-build-isolation", "--target", str(site), str(work / "custom_law")], work,
         dict(os.environ))
    # the install leaves the example's folder as it was (no build/, no .egg-info)
    assert sorted(p.name for p in (work / "custom_law").iterdir()) == before
    env = dict(os.environ, PYTHONPATH=str(site))
    return work, env


def wmrgen(plugin, *arguments, check=True):
    work, env = plugin
    return _run([sys.executable, "-m", "wmrgen", *arguments], work, env, check)


def test_nothing_under_wmrgen_names_the_plugin():
    found = subprocess.run(["git", "grep", "-l", "-e", "bc_sat", "-e", "saturated_bc", "--",
                            "wmrgen"], cwd=ROOT, capture_output=True, text=True)
    assert found.stdout == ""


@slow  # the example package installed by pip
def test_sim_runs_the_plugin_law(plugin):
    work, _ = plugin
    completed = wmrgen(plugin, "sim", "custom_law/saturated_bc.toml", "--out", "out")
    assert "bc_sat" in completed.stdout
    metrics = json.loads((work / "out" / "circle_saturated_bc" / "metrics.json").read_text())
    # the saturated feedback keeps |v| <= v_r + v_max = 2 + 1 m/s (eq (5) alone starts at 62)
    assert metrics["peak_abs_v"] <= 3.0 + 1e-9
    wmrgen(plugin, "plot", "out/circle_saturated_bc")
    figures = work / "out" / "circle_saturated_bc" / "figures"
    assert {p.name for p in figures.glob("*.png")} == {
        "control.png", "errors.png", "trajectory.png", "ndob_D.png", "ndob_L.png"}


@slow  # the example package installed by pip, and a verify of its law
def test_verify_proves_the_plugin_claim_for_the_unicycle(plugin):
    work, _ = plugin
    wmrgen(plugin, "verify", "custom_law/saturated_bc.toml", "--out", "out")
    rows = {(row["config"]["label"], row["lyapunov_of"]): row for row in
            json.loads((work / "out" / "verify.json").read_text())}
    nominal = rows["bc_sat r=0 nominal", "the law"]
    assert nominal["identity"] == "proved" and nominal["certificate"] == "proved"
    assert nominal["lyapunov"].startswith("Kanayama")
    assert rows["bc_sat r=1 disturbed", "the law"]["counterexample"]["vdot"] > 0
    # and against the paper's eq (14), which refutes only a proof made with that V
    assert rows["bc_sat r=0 nominal", "the paper, eq (14)"]["identity"] == "no claim"


@slow  # the example package installed by pip
def test_export_c_of_the_plugin_matches_the_simulator(plugin):
    work, env = plugin
    short = work / "short.toml"
    text = (work / "custom_law" / "saturated_bc.toml").read_text()
    short.write_text(text.replace("t_end = 40.0", "t_end = 4.0\ncontrol = \"zoh\""))
    wmrgen(plugin, "export-c", str(short), "--out", "ctrl")
    _run(["make", "-s", "-C", "ctrl", "run"], work, env)
    wmrgen(plugin, "sim", str(short), "--out", "sim")
    exported = np.loadtxt(work / "ctrl" / "trajectory.csv", delimiter=",", skiprows=1)
    simulated = np.loadtxt(work / "sim" / "circle_saturated_bc" / "trajectory.csv", delimiter=",",
                           skiprows=1)
    assert exported.shape == simulated.shape
    assert np.max(np.abs(exported - simulated)) <= EQUIVALENCE_ATOL


def test_without_the_plugin_the_law_is_an_error_with_a_hint(tmp_path):
    completed = _run([sys.executable, "-m", "wmrgen", "sim", str(EXAMPLE / "saturated_bc.toml"),
                      "--out", str(tmp_path)], tmp_path, dict(os.environ), check=False)
    assert completed.returncode == 1
    assert "controller.law" in completed.stderr and "wmrgen.laws" in completed.stderr


PATH_MODULE = '''
import casadi as ca
from wmrgen.components import POSITIVE, Parameter, Path

SIZE = Parameter("path.size", 3.0, "m", "half width", rule=POSITIVE)

class FigureEight(Path):
    name = "figure_eight"
    description = "a figure eight"
    parameters = (SIZE,)

    def position(self, t, p):
        return 10.0 + p[SIZE] * ca.vertcat(ca.sin(t), ca.sin(t) * ca.cos(t))
'''


def test_a_path_plugin_runs_in_sim_and_export(tmp_path):
    """The path example of docs/EXTENDING.md, registered through a dist-info's entry point."""
    env = plugin_site(tmp_path, "my_paths", PATH_MODULE,
                      "[wmrgen.paths]\nfigure_eight = my_paths:FigureEight\n")
    (tmp_path / "eight.toml").write_text('name = "eight"\n[time]\nt_end = 2.0\ncontrol = "zoh"\n'
                                         '[path]\nkind = "figure_eight"\nsize = 2.0\n'
                                         '[robot]\ninitial_pose = [10.0, 10.0, 0.8]\n')
    _run([sys.executable, "-m", "wmrgen", "sim", "eight.toml", "--out", "out"], tmp_path, env)
    data = np.loadtxt(tmp_path / "out" / "eight" / "trajectory.csv", delimiter=",", skiprows=1)
    t, x_d = data[:, 0], data[:, 6]
    np.testing.assert_allclose(x_d, 10.0 + 2.0 * np.sin(t), rtol=0, atol=1e-12)
    _run([sys.executable, "-m", "wmrgen", "export-c", "eight.toml", "--out", "ctrl"], tmp_path, env)
    assert "path_size" in (tmp_path / "ctrl" / "wmr.h").read_text()
