"""The example notebook runs in a real kernel (nbclient) and shows its figures, the sweep
and the animation without ``%matplotlib`` or pyplot (the everyday-work issue, item 2)."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

from tiers import slow

#: The slow tier: a real kernel (a process of its own); tests/test_results_in_python.py
#: checks the same rich display in-process in the fast tier.
pytestmark = slow

nbformat = pytest.importorskip("nbformat", reason="the test extra installs nbformat")
nbclient = pytest.importorskip("nbclient", reason="the test extra installs nbclient")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NOTEBOOK = EXAMPLES / "notebook.ipynb"
#: A cell's longest run [s]: the sweep may build its batch library (~10 s on a busy
#: machine); the rest takes a second or two.
CELL_TIMEOUT = 300


@pytest.fixture(scope="module")
def executed():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    source = "\n".join(c.source for c in notebook.cells if c.cell_type == "code")
    assert not re.search(r"%matplotlib|import matplotlib\.pyplot|from matplotlib import pyplot",
                         source)
    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env_path  # this venv's
    try:
        nbclient.NotebookClient(notebook, timeout=CELL_TIMEOUT, kernel_name="python3",
                                resources={"metadata": {"path": str(EXAMPLES)}}).execute()
    finally:
        os.environ["PATH"] = env_path
    return notebook


def _outputs(cell):
    return [o for o in cell.outputs if o.output_type in ("execute_result", "display_data")]


def _cell(notebook, starts: str):
    (cell,) = [c for c in notebook.cells if c.cell_type == "code" and c.source.startswith(starts)]
    return cell


def test_every_cell_runs_without_an_error(executed):
    for cell in executed.cells:
        if cell.cell_type == "code":
            assert not [o for o in cell.outputs if o.output_type == "error"], cell.source


def test_a_figure_and_the_sweep_show_as_png_without_matplotlib_inline(executed):
    for starts in ('figures = result.plot()', 'grid = wmrgen.sweep('):
        (output,) = _outputs(_cell(executed, starts))
        assert output.data["image/png"].startswith("iVBORw0KGgo")  # base64 of the PNG magic


def test_the_dict_of_figures_shows_every_figure(executed):
    (output,) = _outputs(next(c for c in executed.cells if c.source == "figures"))
    html = output.data["text/html"]
    for name in ("control", "errors", "trajectory", "ndob_D", "ndob_L"):
        assert f"<figcaption>{name}</figcaption>" in html
    assert html.count("data:image/png;base64,") == 5


def test_the_animation_plays_inline(executed):
    (output,) = _outputs(_cell(executed, "result.animate("))
    html = output.data["text/html"]
    assert "Animation" in html and html.count("data:image/png;base64,") == 50  # 5 s at 10 fps


def test_the_dataframes_show_as_tables(executed):
    for starts in ("result.to_pandas()", "grid.to_pandas()"):
        (output,) = _outputs(_cell(executed, starts))
        assert "<table" in output.data["text/html"]
