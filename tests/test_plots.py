"""Figures: the plotted data (not pixels) of every figure function, titles, units, files.

The runs here are synthetic: every signal of SIGNAL_NAMES is made up in the
test, so a figure that plots the wrong signal (or the right one unrotated) is
caught by comparing ``Line2D`` data with the input arrays.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from wmrgen.parameters import SIGNAL_NAMES
from wmrgen.plots import (CIRCLE, CONVENTIONAL, STRAIGHT, comparison_figure, control_figure,
                          disturbance_figure, error_figure, paper_figures, save_figures,
                          trajectory_figure)

ROOT = Path(__file__).resolve().parents[1]

#: Rotated disturbance vs the test's own rotation: both are a couple of double
#: multiplications and an addition of the same inputs (|values| <= ~3), so only
#: rounding (a few ulp) can separate them.
ROTATION_ATOL = 1e-12
#: A unit is a bracketed suffix of an axis label, e.g. "v [m/s]".
UNIT = re.compile(r"\[[^\]]+\]\s*$")
#: The stems paper_figures makes from each paper run alone.
STEMS_BY_RUN = {
    STRAIGHT: {"fig02_straight_control", "fig03_straight_errors"},
    CIRCLE: {"fig04_circle_proposed_trajectory", "fig06_circle_proposed_control",
             "fig08_circle_proposed_errors", "fig10_ndob_D", "fig11_ndob_L"},
    CONVENTIONAL: {"fig05_circle_conventional_trajectory", "fig07_circle_conventional_control",
                   "fig09_circle_conventional_errors"},
}
ALL_STEMS = set().union(*STEMS_BY_RUN.values()) | {"comparison_circle"}
TITLE = "circle_proposed (synthetic run)"


def synthetic_run(offset: float = 0.0, n: int = 41) -> dict[str, np.ndarray]:
    """Every signal distinct from every other (and from other offsets)."""
    t = np.linspace(0.0, 4.0, n)
    run = {"t": t}
    for i, name in enumerate(SIGNAL_NAMES[1:], start=1):
        run[name] = np.sin(0.7 * i * t + offset) + 0.1 * i + offset
    run["theta"] = 0.8 * t - 1.0 + offset  # sweeps more than a half turn: rotation matters
    return run


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def rotate(run, x_key, y_key):
    """The test's own world-to-robot rotation (D = driving, L = lateral)."""
    c, s = np.cos(run["theta"]), np.sin(run["theta"])
    return c * run[x_key] + s * run[y_key], -s * run[x_key] + c * run[y_key]


def title_of(fig) -> str:
    titles = [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes]
    return " ".join(t for t in titles if t)


def assert_line(line, x, y, atol=0.0):
    np.testing.assert_allclose(line.get_xdata(), x, rtol=0, atol=atol)
    np.testing.assert_allclose(line.get_ydata(), y, rtol=0, atol=atol)


def assert_units(fig):
    """Every y label and every non-empty x label carries a unit; the bottom axis has an x label."""
    for ax in fig.axes:
        assert UNIT.search(ax.get_ylabel()), f"y label without unit: {ax.get_ylabel()!r}"
        if ax.get_xlabel():
            assert UNIT.search(ax.get_xlabel()), f"x label without unit: {ax.get_xlabel()!r}"
    assert UNIT.search(fig.axes[-1].get_xlabel())


# ------------------------------------------------------------------ each figure function

def test_control_figure_plots_v_and_w():
    run = synthetic_run()
    fig = control_figure(run, TITLE)
    top, bottom = fig.axes
    assert len(top.lines) == 1 and len(bottom.lines) == 1
    assert_line(top.lines[0], run["t"], run["v"])
    assert_line(bottom.lines[0], run["t"], run["w"])
    assert top.get_ylabel() == "v [m/s]" and bottom.get_ylabel() == "w [rad/s]"
    assert bottom.get_xlabel() == "t [s]"
    assert_units(fig)
    assert title_of(fig) == TITLE


def test_error_figure_plots_errors_and_normalised_error():
    run = synthetic_run()
    fig = error_figure(run, TITLE)
    assert [len(ax.lines) for ax in fig.axes] == [2, 1, 1]
    assert_line(fig.axes[0].lines[0], run["t"], run["e_D"])
    assert_line(fig.axes[0].lines[1], run["t"], run["e_D_norm"])
    assert_line(fig.axes[1].lines[0], run["t"], run["e_L"])
    assert_line(fig.axes[2].lines[0], run["t"], run["e_theta"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["e_D [m]", "e_L [m]", "e_theta [rad]"]
    assert_units(fig)
    assert title_of(fig) == TITLE


def test_trajectory_figure_plots_paths_equal_aspect_and_start_points():
    run = synthetic_run()
    fig = trajectory_figure(run, TITLE)
    (ax,) = fig.axes
    reference, robot, reference_start, robot_start = ax.lines
    assert_line(reference, run["x_d"], run["y_d"])
    assert_line(robot, run["x"], run["y"])
    assert_line(reference_start, run["x_d"][:1], run["y_d"][:1])
    assert_line(robot_start, run["x"][:1], run["y"][:1])
    for start in (reference_start, robot_start):
        assert start.get_marker() not in (None, "None", "", " ")  # a visible marker
        assert start.get_linestyle() in ("None", "", " ")  # no line: a point
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert title_of(fig) == TITLE


@pytest.mark.parametrize("axis, index", [("D", 0), ("L", 1)])
def test_disturbance_figure_plots_robot_frame_components(axis, index):
    run = synthetic_run()
    fig = disturbance_figure(run, axis, TITLE)
    (ax,) = fig.axes
    true, estimate = ax.lines
    assert_line(true, run["t"], rotate(run, "d_x", "d_y")[index], atol=ROTATION_ATOL)
    assert_line(estimate, run["t"], rotate(run, "d_hat_x", "d_hat_y")[index], atol=ROTATION_ATOL)
    # the rotation is not the identity on this run: the world-frame component would differ
    assert np.max(np.abs(true.get_ydata() - run[("d_x", "d_y")[index]])) > 0.1
    assert axis in ax.get_ylabel() and "[m/s]" in ax.get_ylabel()
    assert_units(fig)
    assert title_of(fig) == TITLE


def test_comparison_figure_plots_both_runs_on_shared_axes():
    proposed, conventional = synthetic_run(0.0), synthetic_run(1.0)
    fig = comparison_figure(proposed, conventional, "Circle: circle_proposed vs circle_conventional")
    keys = ["e_D", "e_L", "e_theta", "v", "w"]
    assert len(fig.axes) == len(keys)
    for ax, key in zip(fig.axes, keys):
        first, second = ax.lines
        assert_line(first, proposed["t"], proposed[key])
        assert_line(second, conventional["t"], conventional[key])
        assert ax.get_ylabel().startswith(key + " [")
    assert_units(fig)
    assert "circle_proposed" in title_of(fig) and "circle_conventional" in title_of(fig)


# ------------------------------------------------------------------ the paper's set

def paper_runs():
    return {STRAIGHT: synthetic_run(0.0), CIRCLE: synthetic_run(1.0),
            CONVENTIONAL: synthetic_run(2.0)}


#: stem -> (run it must be drawn from, (axis, line) of a signal, that signal, words in its
#: title, case-insensitive)
PAPER_FIGURE_SOURCES = {
    "fig02_straight_control": (STRAIGHT, (0, 0), "v", ("straight", "proposed")),
    "fig03_straight_errors": (STRAIGHT, (0, 0), "e_D", ("straight", "proposed")),
    "fig04_circle_proposed_trajectory": (CIRCLE, (0, 1), "y", ("circle", "proposed")),
    "fig05_circle_conventional_trajectory": (CONVENTIONAL, (0, 1), "y", ("circle", "conventional")),
    "fig06_circle_proposed_control": (CIRCLE, (1, 0), "w", ("circle", "proposed")),
    "fig07_circle_conventional_control": (CONVENTIONAL, (0, 0), "v", ("circle", "conventional")),
    "fig08_circle_proposed_errors": (CIRCLE, (0, 1), "e_D_norm", ("circle", "proposed")),
    "fig09_circle_conventional_errors": (CONVENTIONAL, (2, 0), "e_theta", ("circle", "conventional")),
    "fig10_ndob_D": (CIRCLE, (0, 0), "d_D", ("circle", "proposed", "along D")),
    "fig11_ndob_L": (CIRCLE, (0, 1), "d_hat_L", ("circle", "proposed", "along L")),
    "comparison_circle": (CONVENTIONAL, (3, 1), "v", ("circle", "proposed", "conventional")),
}


def test_paper_figures_makes_exactly_the_paper_stems():
    assert set(paper_figures(paper_runs())) == ALL_STEMS == set(PAPER_FIGURE_SOURCES)


@pytest.mark.parametrize("stem", sorted(PAPER_FIGURE_SOURCES))
def test_paper_figure_draws_the_right_run(stem):
    runs = paper_runs()
    source, (axis, line), key, words = PAPER_FIGURE_SOURCES[stem]
    run = runs[source]
    fig = paper_figures(runs)[stem]
    if key in ("d_D", "d_hat_L"):
        x_key, y_key = ("d_x", "d_y") if key == "d_D" else ("d_hat_x", "d_hat_y")
        expected = rotate(run, x_key, y_key)[0 if key.endswith("D") else 1]
    else:
        expected = run[key]
    np.testing.assert_allclose(fig.axes[axis].lines[line].get_ydata(), expected,
                               rtol=0, atol=ROTATION_ATOL)
    title = title_of(fig)
    assert all(word.lower() in title.lower() for word in words), title
    assert_units(fig)


@pytest.mark.parametrize("present", [
    (STRAIGHT,), (CIRCLE,), (CONVENTIONAL,), (STRAIGHT, CIRCLE), (STRAIGHT, CONVENTIONAL),
    (CIRCLE, CONVENTIONAL), (), ("circle_bflbc_r0",),
], ids=lambda p: "+".join(p) or "none")
def test_paper_figures_with_missing_runs_makes_only_the_relevant_ones(present):
    runs = {name: synthetic_run(i) for i, name in enumerate(present)}
    expected = set().union(*(STEMS_BY_RUN.get(name, set()) for name in present))
    if CIRCLE in present and CONVENTIONAL in present:
        expected.add("comparison_circle")
    assert set(paper_figures(runs)) == expected


def test_save_figures_writes_non_empty_png_and_svg_and_closes(tmp_path):
    run = synthetic_run()
    figures = {"a_control": control_figure(run, TITLE), "b_path": trajectory_figure(run, TITLE)}
    numbers = [fig.number for fig in figures.values()]
    written = save_figures(figures, tmp_path / "figures")
    expected = {tmp_path / "figures" / f"{stem}{suffix}"
                for stem in figures for suffix in (".png", ".svg")}
    assert set(written) == expected and len(written) == len(expected)
    for path in written:
        assert path.stat().st_size > 0
    for stem in figures:
        assert (tmp_path / "figures" / f"{stem}.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
        assert "<svg" in (tmp_path / "figures" / f"{stem}.svg").read_text()
    assert not any(plt.fignum_exists(n) for n in numbers)


def test_plots_and_report_do_not_import_casadi():
    code = ("import sys, wmrgen.plots, wmrgen.report; "
            "assert 'casadi' not in sys.modules, 'casadi was imported'")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
