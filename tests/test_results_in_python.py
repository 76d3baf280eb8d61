"""From files back to Python, and results a notebook shows (the everyday-work issue,
items 2 and 7): load_sweep, to_pandas on runs and sweeps, SweepResult.plot, figures
that render themselves, an animation as HTML."""

from __future__ import annotations

import csv
import sys

import numpy as np
import pytest

import wmrgen
from wmrgen.errors import MissingExtra, RunError
from wmrgen.plots import InlineAnimation
from wmrgen.scenario import Scenario

pd = pytest.importorskip("pandas", reason="the test set-up installs wmrgen[pandas]")

SHORT = Scenario(name="short", values={"time.t_end": 12.0})
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run():
    return wmrgen.simulate(SHORT)


def test_a_run_as_a_dataframe_has_every_signal(run):
    frame = run.to_pandas()
    assert list(frame.columns) == list(run.names) and list(frame.columns)[0] == "t"
    np.testing.assert_array_equal(frame["e_D"].to_numpy(), run.e_D)


def test_figures_render_themselves_and_the_dict_shows_them_all(run):
    """One figure as PNG, and a dict of two as HTML with both (the notebook test, in the
    slow tier, shows all five of a run in a real kernel)."""
    from wmrgen.plots._figures import Figures

    figures = run.plot()
    assert isinstance(figures, Figures) and set(figures) >= {"control", "errors", "trajectory"}
    assert figures["trajectory"]._repr_png_().startswith(PNG)
    two = Figures({k: figures[k] for k in ("control", "errors")})
    html = two._repr_html_()
    assert html.count("<img") == 2 and "<figcaption>errors</figcaption>" in html


def test_an_animation_is_html_with_one_image_per_frame(run):
    animation = run.animate(fps=4, duration=2.0)
    assert isinstance(animation, InlineAnimation) and animation.frames == 8
    assert animation._repr_html_().count("data:image/png;base64,") == 8


def test_a_too_long_inline_animation_says_what_to_do(run):
    with pytest.raises(wmrgen.WmrgenError, match="speed=.*duration="):
        run.animate(fps=50, speed=1.0)


def test_a_saved_sweep_loads_back_as_the_result_it_was(tmp_path):
    result = wmrgen.sweep(SHORT, vary={"gains.kD": (2.0, 4.0)}, n=16, seed=3, out=tmp_path)
    loaded = wmrgen.load_sweep(result.directory)
    assert loaded.keys == result.keys and loaded.units == {"gains.kD": "1/s"}
    np.testing.assert_array_equal(loaded.values, result.values)
    for name, column in result.metrics.items():
        np.testing.assert_array_equal(loaded.metrics[name], column)
    assert loaded.summary == result.summary
    assert [ax.get_xlabel() for ax in loaded.plot().axes][5] == "gains.kD [1/s]"  # its scatter
    frame = loaded.to_pandas()
    with open(result.directory / "runs.csv", newline="") as handle:
        header = next(csv.reader(handle))
    assert list(frame.columns) == header
    pd.testing.assert_frame_equal(frame, result.to_pandas(), check_dtype=False)


def test_a_grid_sweep_kept_only_in_files_plots_from_them(tmp_path):
    result = wmrgen.sweep(SHORT, grid={"gains.kD": [2.0, 3.0], "gains.kL": [1.0, 2.0]},
                          out=tmp_path, keep=False)
    assert result.metrics is None
    figure = result.plot()
    assert [ax.get_xlabel() for ax in figure.axes][:1] == ["gains.kD [1/s]"]


def test_a_folder_that_is_no_sweep_is_named(tmp_path):
    with pytest.raises(RunError, match=str(tmp_path)):
        wmrgen.load_sweep(tmp_path)


def test_without_pandas_one_line_names_the_extra(run, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now fails
    with pytest.raises(MissingExtra, match=r"pip install 'wmrgen\[pandas\]'"):
        run.to_pandas()
