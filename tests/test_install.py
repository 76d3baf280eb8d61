"""Installed use: a wheel of wmrgen installed outside the checkout runs from any folder,
keeps its builds in the user cache directory (never in site-packages), and ships the
paper's scenarios, so that ``wmrgen verify`` and ``wmrgen sim --paper`` need no files."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

#: The slow tier: a wheel built and installed, and the paper's whole verify run in it.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
#: Files of the checkout a wheel is built from.
SOURCES = ("pyproject.toml", "README.md", "wmrgen", "scenarios")


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder, environment, working folder) of wmrgen installed from a copy of the sources."""
    base = tmp_path_factory.mktemp("install")
    source = base / "source"
    source.mkdir()
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, source / name, symlinks=True,
                            ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(path, source / name)
    site = base / "site"
    completed = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                                "--no-build-isolation", "--target", str(site), str(source)],
                               capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    work = base / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), XDG_CACHE_HOME=str(base / "cache"))
    return site, env, work


def wmrgen(installed, *arguments):
    _, env, work = installed
    completed = subprocess.run([sys.executable, "-m", "wmrgen", *arguments], cwd=work, env=env,
                               capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return completed


def test_the_installed_package_is_the_one_that_runs(installed):
    site, env, work = installed
    where = subprocess.run([sys.executable, "-c", "import wmrgen; print(wmrgen.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True)
    assert Path(where.stdout.strip()).is_relative_to(site)


def test_sim_of_a_users_file_builds_into_the_user_cache(installed):
    site, env, work = installed
    before = _tree(site)
    (work / "my.toml").write_text((ROOT / "scenarios" / "straight_proposed.toml").read_text()
                                  .replace('name = "straight_proposed"', 'name = "my"'))
    wmrgen(installed, "sim", "my.toml", "--out", "out")
    assert (work / "out" / "my" / "trajectory.csv").is_file()
    assert _tree(site) == before  # nothing written into the installed package
    cache = Path(env["XDG_CACHE_HOME"]) / "wmrgen"
    assert any(cache.glob("*/manifest.json"))


def _seeded(installed, tmp_path):
    """``installed`` with a user cache that starts as a copy of the checkout's builds
    (builds are keyed by content, so the installed package reuses those it shares).
    Building from an empty cache is the test above; this one is about the files."""
    site, env, work = installed
    cache = tmp_path / "cache"
    shutil.copytree(ROOT / "generated", cache / "wmrgen", ignore=shutil.ignore_patterns("README.md"))
    return site, dict(env, XDG_CACHE_HOME=str(cache)), work


def test_verify_and_sim_paper_need_no_scenario_files(installed, tmp_path):
    installed = _seeded(installed, tmp_path)
    _, _, work = installed
    completed = wmrgen(installed, "verify", "--out", "v")
    assert "bflbc+ndob r=1 disturbed" in completed.stdout
    assert (work / "v" / "verify.json").is_file()
    completed = wmrgen(installed, "sim", "--paper", "--out", "paper")
    assert "circle_proposed" in completed.stdout
    assert (work / "paper" / "circle_conventional" / "metrics.json").is_file()
