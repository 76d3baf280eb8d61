"""Figures: the plotted data (not pixels) of every figure function, labels, palette,
titles, units, files; the run folders figures are drawn from; ``wmrgen plot`` and
``SimulationResult.plot()``.

The runs here are synthetic: every signal a structure writes is made up in the
test, so a figure that plots the wrong signal (or the right one unrotated) is
caught by comparing ``Line2D`` data with the input arrays. A BFLBC run has the
normalised error ``e_D_norm``; a BC run (the conventional law) has none.
"""

from __future__ import annotations

import ast
import json
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from wmrgen.cli import main
from wmrgen.paper import CIRCLE, CONVENTIONAL, STRAIGHT, paper_figures
from wmrgen.paper._figures import PAPER_LAW_SIGNALS
from wmrgen.errors import RunError
from wmrgen.plots import (CYCLE, OKABE_ITO, break_wraps, comparison_figure,
                          control_figure, disturbance_figure, error_figure, figure_title,
                          law_signals, legend, overlay_figure, run_figures, save_figures,
                          trajectory_figure)
from wmrgen.scenario import Scenario, load_scenario
from wmrgen.sim import read_run
from wmrgen.spec import CORE_SIGNALS, Signal
from tiers import exhaustive, slow

ROOT = Path(__file__).resolve().parents[1]

#: The signals a run of each law writes (the columns of trajectory.npz), and what the
#: BFLBC declares of its own (e_D_norm, in metres).
BFLBC_NAMES = Scenario().assembly.signal_names
BC_NAMES = Scenario(values={"controller.law": "bc"}).assembly.signal_names
BFLBC_SIGNALS = Scenario().assembly.signals
BC_SIGNALS = Scenario(values={"controller.law": "bc"}).assembly.signals
CORE = {s.name: s for group in CORE_SIGNALS for s in group}
SCENARIOS = ROOT / "scenarios"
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
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Colours a figure may draw with: the Okabe-Ito palette (black for references) and
#: greys (the axes, the grid, legend proxies).
PALETTE = {c.lower() for c in OKABE_ITO.values()}


def synthetic_run(offset: float = 0.0, n: int = 41, names=BFLBC_NAMES) -> dict[str, np.ndarray]:
    """Every signal of ``names`` distinct from every other (and from other offsets)."""
    t = np.linspace(0.0, 4.0, n)
    run = {"t": t}
    for i, name in enumerate(names[1:], start=1):
        run[name] = np.sin(0.7 * i * t + offset) + 0.1 * i + offset
    run["theta"] = 0.8 * t - 1.0 + offset  # sweeps more than a half turn: rotation matters
    return run


def bc_run(offset: float = 0.0) -> dict[str, np.ndarray]:
    return synthetic_run(offset, names=BC_NAMES)


def rotate(run, x_key, y_key):
    """The test's own world-to-robot rotation (D = driving, L = lateral)."""
    c, s = np.cos(run["theta"]), np.sin(run["theta"])
    return c * run[x_key] + s * run[y_key], -s * run[x_key] + c * run[y_key]


def title_of(fig) -> str:
    """Every title of the figure, as one line (titles are broken to fit the width)."""
    titles = [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes]
    return " ".join(t for t in titles if t).replace("\n", " ")


def label(name: str) -> str:
    """The axis label a core signal gets: its mathtext label and unit."""
    return f"{CORE[name].label} [{CORE[name].unit}]"


def finite_points(line) -> tuple[np.ndarray, np.ndarray]:
    """A line's points without the NaN breaks."""
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def wrapping_run(n: int = 401) -> dict[str, np.ndarray]:
    """A run whose heading error turns three times: the wrapped e_theta jumps by ~2 pi."""
    run = synthetic_run(n=n)
    run["e_theta"] = np.angle(np.exp(1j * np.linspace(-1.0, 6 * np.pi, n)))
    return run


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


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    assert data.startswith(PNG_SIGNATURE)
    return struct.unpack(">II", data[16:24])


def test_synthetic_runs_have_the_columns_of_each_law():
    """The BC run lacks exactly the BFLBC's normalised error (18 against 19 columns)."""
    assert set(BFLBC_NAMES) - set(BC_NAMES) == {"e_D_norm"} and set(BC_NAMES) < set(BFLBC_NAMES)
    assert set(synthetic_run()) == set(BFLBC_NAMES) and set(bc_run()) == set(BC_NAMES)


# ------------------------------------------------------------------ each figure function

def test_control_figure_plots_v_and_w():
    run = synthetic_run()
    fig = control_figure(run, TITLE)
    top, bottom = fig.axes
    assert len(top.lines) == 1 and len(bottom.lines) == 1
    assert_line(top.lines[0], run["t"], run["v"])
    assert_line(bottom.lines[0], run["t"], run["w"])
    assert top.get_ylabel() == "$v$ [m/s]" == label("v")
    assert bottom.get_ylabel() == r"$\omega$ [rad/s]" == label("w")
    assert bottom.get_xlabel() == "$t$ [s]" == label("t")
    assert_units(fig)
    assert title_of(fig) == TITLE


ERROR_LABELS = ["$e_D$ [m]", "$e_L$ [m]", r"$e_\theta$ [rad]"]


def test_error_figure_plots_errors_and_the_declared_normalised_error_beside_e_D():
    """The BFLBC declares e_D_norm in metres: it is drawn dashed on the e_D panel,
    with its mathtext label."""
    run = synthetic_run()
    fig = error_figure(run, TITLE, signals=BFLBC_SIGNALS)
    assert [len(ax.lines) for ax in fig.axes] == [2, 1, 1]
    assert_line(fig.axes[0].lines[0], run["t"], run["e_D"])
    assert_line(fig.axes[0].lines[1], run["t"], run["e_D_norm"])
    assert fig.axes[0].lines[1].get_label() == "$n(e_D)$"
    assert fig.axes[0].lines[1].get_linestyle() == "--"
    assert_line(fig.axes[1].lines[0], run["t"], run["e_L"])
    assert_line(fig.axes[2].lines[0], run["t"], run["e_theta"])
    assert [ax.get_ylabel() for ax in fig.axes] == ERROR_LABELS
    assert ERROR_LABELS == [label(name) for name in ("e_D", "e_L", "e_theta")]
    assert_units(fig)
    assert title_of(fig) == TITLE


def test_error_figure_draws_an_undeclared_law_signal_in_a_panel_of_its_own():
    """Without a declaration (a run saved without signal metadata) e_D_norm's unit is
    unknown: it gets an extra panel, labelled with its column name."""
    run = synthetic_run()
    fig = error_figure(run, TITLE)
    assert [len(ax.lines) for ax in fig.axes] == [1, 1, 1, 1]
    assert_line(fig.axes[3].lines[0], run["t"], run["e_D_norm"])
    assert fig.axes[3].get_ylabel() == "e_D_norm"
    assert [ax.get_ylabel() for ax in fig.axes[:3]] == ERROR_LABELS


def test_error_figure_groups_other_law_signals_by_unit():
    """Law signals in metres join e_D; every other unit has its own panel with its unit."""
    run = bc_run()
    t = run["t"]
    run.update(rate=np.cos(t), gain=np.sin(t), offset=t / 10)
    declared = [Signal("rate", "1/s", "a rate", r"$\lambda$"),
                Signal("gain", "1/s", "a gain", r"$\kappa$"), Signal("offset", "m", "", r"$o$")]
    fig = error_figure(run, TITLE, signals=declared)
    assert law_signals(run) == ["rate", "gain", "offset"]
    assert [len(ax.lines) for ax in fig.axes] == [2, 1, 1, 2]
    assert_line(fig.axes[0].lines[1], t, run["offset"])
    assert_line(fig.axes[3].lines[0], t, run["rate"])
    assert_line(fig.axes[3].lines[1], t, run["gain"])
    assert fig.axes[3].get_ylabel() == r"$\lambda$, $\kappa$ [1/s]"
    assert fig.axes[3].get_legend() is not None
    assert_units(fig)


def test_error_figure_of_a_bc_run_has_no_normalised_error():
    """New with per-structure signals: a BC run has no e_D_norm column, so e_D is alone."""
    run = bc_run()
    fig = error_figure(run, TITLE, signals=BFLBC_SIGNALS)
    assert [len(ax.lines) for ax in fig.axes] == [1, 1, 1]
    assert_line(fig.axes[0].lines[0], run["t"], run["e_D"])
    assert_line(fig.axes[1].lines[0], run["t"], run["e_L"])
    assert_line(fig.axes[2].lines[0], run["t"], run["e_theta"])
    assert [ax.get_ylabel() for ax in fig.axes] == ERROR_LABELS
    assert_units(fig)


def test_break_wraps_inserts_a_gap_at_each_wrap_and_keeps_every_value():
    t = np.arange(6.0)
    angle = np.array([2.9, 3.1, -3.1, -2.9, 3.0, 0.0])  # wraps at 1-2 and 3-4
    x, y = break_wraps(t, angle)
    assert np.isnan(y).sum() == 2 and np.isnan(x).sum() == 2
    np.testing.assert_array_equal(y[np.isfinite(y)], angle)
    np.testing.assert_array_equal(x[np.isfinite(x)], t)
    assert np.flatnonzero(np.isnan(y)).tolist() == [2, 5]


@pytest.mark.parametrize("make, axis", [
    (lambda r: error_figure(r), 2),
    (lambda r: comparison_figure({"a": r, "b": synthetic_run(0.5)}), 2),
    (lambda r: overlay_figure({"a": r}, ("e_theta",)), 0),
], ids=["errors", "comparison", "overlay"])
def test_e_theta_has_no_false_jump_at_the_wrap(make, axis):
    """The wrapped e_theta jumps by ~2 pi where it wraps; the plotted line never jumps by
    more than pi between neighbouring points, and shows the recorded values."""
    run = wrapping_run()
    assert np.max(np.abs(np.diff(run["e_theta"]))) > 6.0  # the signal does jump
    line = make(run).axes[axis].lines[0]
    y = np.asarray(line.get_ydata(), float)
    steps = np.abs(np.diff(y))
    assert np.nanmax(steps) < np.pi
    assert np.isnan(y).sum() == 3  # one break per wrap
    t, e_theta = finite_points(line)
    np.testing.assert_array_equal(t, run["t"])
    np.testing.assert_array_equal(e_theta, run["e_theta"])


def test_trajectory_figure_plots_paths_equal_aspect_and_start_points():
    run = synthetic_run()
    fig = trajectory_figure(run, TITLE)
    (ax,) = fig.axes
    reference, robot, reference_start, robot_start, robot_end = ax.lines
    assert_line(reference, run["x_d"], run["y_d"])
    assert_line(robot, run["x"], run["y"])
    assert_line(reference_start, run["x_d"][:1], run["y_d"][:1])
    assert_line(robot_start, run["x"][:1], run["y"][:1])
    assert_line(robot_end, run["x"][-1:], run["y"][-1:])
    for mark in (reference_start, robot_start, robot_end):
        assert mark.get_marker() not in (None, "None", "", " ")  # a visible marker
        assert mark.get_linestyle() in ("None", "", " ")  # no line: a point
    assert robot_end.get_marker() != robot_start.get_marker()  # the end is told apart
    assert reference.get_linestyle() == "--" and to_hex(reference.get_color()) == "#000000"
    assert ax.get_aspect() == 1.0  # equal axes
    assert ax.get_xlabel() == "$x$ [m]" == label("x") and ax.get_ylabel() == "$y$ [m]"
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
    # mathtext from the declared labels of d_x and d_hat_x, turned to the robot's axis
    assert CORE["d_x"].label == "$d_x$" and CORE["d_hat_x"].label == r"$\hat d_x$"
    assert true.get_label() == f"$d_{axis}$ (true)"
    assert estimate.get_label() == rf"$\hat d_{axis}$ (NDOB)"
    assert_units(fig)
    assert title_of(fig) == TITLE


COMPARED = ["e_D", "e_L", "e_theta", "v", "w"]


def test_comparison_figure_plots_both_runs_on_shared_axes():
    proposed, conventional = synthetic_run(0.0), bc_run(1.0)
    labels = ("circle_proposed", "circle_conventional")
    fig = comparison_figure(dict(zip(labels, (proposed, conventional))),
                            "Circle: circle_proposed vs circle_conventional")
    assert len(fig.axes) == len(COMPARED)
    for ax, key in zip(fig.axes, COMPARED):
        first, second = ax.lines
        assert_line(first, proposed["t"], proposed[key])
        assert_line(second, conventional["t"], conventional[key])
        assert [line.get_label() for line in ax.lines] == list(labels)
        assert ax.get_ylabel() == label(key)
    assert_units(fig)
    assert "circle_proposed" in title_of(fig) and "circle_conventional" in title_of(fig)
    (legend,) = fig.legends  # one legend for the figure, below the panels
    assert [t.get_text() for t in legend.get_texts()] == list(labels)


@pytest.mark.parametrize("n_runs", [1, 3])
def test_comparison_figure_draws_one_line_per_run_in_dict_order(n_runs):
    """The dict of label -> run may hold any number of runs; lines follow its order."""
    runs = {f"run {i}": synthetic_run(float(i)) for i in reversed(range(n_runs))}
    fig = comparison_figure(runs, "several")
    for ax, key in zip(fig.axes, COMPARED):
        assert [line.get_label() for line in ax.lines] == list(runs)
        for line, run in zip(ax.lines, runs.values()):
            np.testing.assert_array_equal(finite_points(line)[0], run["t"])
            np.testing.assert_array_equal(finite_points(line)[1], run[key])


@pytest.mark.parametrize("make", [
    lambda r: control_figure(r, TITLE), lambda r: error_figure(r, TITLE),
    lambda r: trajectory_figure(r, TITLE), lambda r: disturbance_figure(r, "D", TITLE),
    lambda r: comparison_figure({"a": r}, TITLE),
], ids=["control", "error", "trajectory", "disturbance", "comparison"])
def test_figures_are_plain_figure_objects_outside_pyplot(make):
    """No pyplot state: a figure has no pyplot manager, so nothing needs closing."""
    fig = make(synthetic_run())
    assert isinstance(fig, Figure)
    assert fig.canvas.manager is None


ALL_FIGURES = {
    "control": lambda r: control_figure(r, TITLE), "errors": lambda r: error_figure(r, TITLE),
    "trajectory": lambda r: trajectory_figure(r, TITLE),
    "disturbance": lambda r: disturbance_figure(r, "L", TITLE),
    "comparison": lambda r: comparison_figure({"a": r, "b": bc_run(1.0), "c": bc_run(2.0)}),
    "run_figures": lambda r: run_figures(r, TITLE)["ndob_D"],
}


@pytest.mark.parametrize("name", sorted(ALL_FIGURES))
def test_figures_draw_in_the_okabe_ito_palette_set_per_axes(name):
    """Every line is drawn in a colour of the palette; each axes cycles through it (a
    line added without a colour takes the next of the palette); and matplotlib's
    global settings are left as they were."""
    before = dict(matplotlib.rcParams)
    fig = ALL_FIGURES[name](synthetic_run())
    assert dict(matplotlib.rcParams) == before
    for ax in fig.axes:
        for line in ax.lines:
            assert to_hex(line.get_color()) in PALETTE, (name, line.get_label())
        added = [to_hex(ax.plot([], [])[0].get_color()) for _ in CYCLE]
        assert set(added) == PALETTE


def test_palette_is_okabe_ito():
    assert {c.lower() for c in CYCLE} == PALETTE == {
        "#000000", "#e69f00", "#56b4e9", "#009e73", "#f0e442", "#0072b2", "#d55e00", "#cc79a7"}


def test_lines_of_a_figure_are_told_apart_by_colour():
    """The panels and lines of one figure do not share a colour (v and w, the errors)."""
    for fig in (control_figure(synthetic_run()), error_figure(synthetic_run(),
                                                              signals=BFLBC_SIGNALS)):
        colours = [to_hex(line.get_color()) for ax in fig.axes for line in ax.lines]
        assert len(set(colours)) == len(colours)


@pytest.mark.parametrize("make", [control_figure, error_figure, trajectory_figure,
                                  lambda r: disturbance_figure(r, "D")],
                         ids=["control", "errors", "trajectory", "disturbance"])
def test_a_figure_without_a_title_has_none(make):
    """Titles are only what the caller passes: no scenario or column name of its own."""
    assert title_of(make(synthetic_run())) == ""


def test_run_figures_of_one_run_by_stem_titled_with_what_they_show():
    run = synthetic_run()
    figures = run_figures(run, "my run: a description", signals=BFLBC_SIGNALS)
    assert set(figures) == {"control", "errors", "trajectory", "ndob_D", "ndob_L"}
    for stem, fig in figures.items():
        assert title_of(fig).endswith("my run: a description"), stem
        assert_units(fig)
    untitled = run_figures(run, signals=BFLBC_SIGNALS)
    assert title_of(untitled["errors"]) == "Posture errors"
    for fig in untitled.values():  # no internal names unless passed
        assert "_" not in title_of(fig)


def test_run_figures_without_the_observer_columns_has_no_observer_figures():
    run = {k: v for k, v in bc_run().items() if not k.startswith("d_")}
    assert set(run_figures(run)) == {"control", "errors", "trajectory"}


def test_long_titles_are_broken_to_fit_the_figure_width():
    title = " ".join(["word"] * 60)
    fig = control_figure(synthetic_run(), title)
    lines = fig.get_suptitle().split("\n")
    assert len(lines) > 1 and " ".join(lines) == title
    assert max(map(len, lines)) <= fig.get_figwidth() * 11


# ------------------------------------------------------------------ the paper's set

def paper_runs():
    return {STRAIGHT: synthetic_run(0.0), CIRCLE: synthetic_run(1.0), CONVENTIONAL: bc_run(2.0)}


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


@pytest.mark.parametrize("stem", exhaustive(sorted(PAPER_FIGURE_SOURCES),
                                            fast={"fig03_straight_errors", "comparison_circle"}))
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
    assert source in title, title  # the scenario's name is in the title
    assert_units(fig)


def test_conventional_errors_figure_has_no_normalised_error():
    """fig 9 comes from the BC run, which has no e_D_norm (fig 8 from the BFLBC run has it,
    beside e_D, labelled n(e_D), from runs saved without signal declarations)."""
    figures = paper_figures(paper_runs())
    assert len(figures["fig09_circle_conventional_errors"].axes) == 3
    assert len(figures["fig09_circle_conventional_errors"].axes[0].lines) == 1
    assert len(figures["fig08_circle_proposed_errors"].axes) == 3
    assert [line.get_label() for line in figures["fig08_circle_proposed_errors"].axes[0].lines] \
        == ["$e_D$", "$n(e_D)$"]


def _makes_a_signal(call: ast.Call) -> bool:
    """``Signal(...)``, ``spec.Signal(...)`` or a changed copy (``dataclasses.replace``)."""
    f = call.func
    if isinstance(f, ast.Name):
        return f.id in ("Signal", "replace")
    return isinstance(f, ast.Attribute) and (f.attr == "Signal" or (
        f.attr == "replace" and isinstance(f.value, ast.Name) and f.value.id == "dataclasses"))


def _signals_made_in(path: Path) -> list[int]:
    """Lines of ``path`` that construct a Signal."""
    return [node.lineno for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Call) and _makes_a_signal(node)]


@pytest.mark.parametrize("path", sorted((ROOT / "wmrgen" / "paper").glob("*.py"))
                         + sorted((ROOT / "wmrgen" / "plots").glob("*.py")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_paper_and_plots_declare_no_signal_of_their_own(path):
    """A figure labels a signal from its one declaration (wmrgen.spec or the law's): no
    module of wmrgen.paper or wmrgen.plots makes a Signal (or a changed copy of one)."""
    assert _signals_made_in(path) == [], path


def test_paper_labels_the_normalised_error_by_the_laws_own_declaration():
    """The signal the paper's figs 3 and 8 label from runs saved without declarations is
    the object the BFLBC law declares, not a copy of it."""
    own = [s for s in BFLBC_SIGNALS if s.name not in CORE]
    assert len(own) == len(PAPER_LAW_SIGNALS) == 1
    assert all(mine is law for mine, law in zip(PAPER_LAW_SIGNALS, own))


def test_paper_figures_are_drawn_by_the_run_figure_functions():
    """Figs 2-11 and `wmrgen plot` share their drawing: the same lines and labels."""
    run = synthetic_run()
    paper = paper_figures({CIRCLE: run})
    mine = run_figures(run, signals=BFLBC_SIGNALS)
    for stem, own in (("fig06_circle_proposed_control", "control"),
                      ("fig08_circle_proposed_errors", "errors"),
                      ("fig04_circle_proposed_trajectory", "trajectory"),
                      ("fig10_ndob_D", "ndob_D"), ("fig11_ndob_L", "ndob_L")):
        a, b = paper[stem], mine[own]
        assert [ax.get_ylabel() for ax in a.axes] == [ax.get_ylabel() for ax in b.axes]
        for ax_a, ax_b in zip(a.axes, b.axes):
            assert [l.get_label() for l in ax_a.lines] == [l.get_label() for l in ax_b.lines]
            for la, lb in zip(ax_a.lines, ax_b.lines):
                np.testing.assert_array_equal(la.get_ydata(), lb.get_ydata())


@pytest.mark.parametrize("present", [
    (STRAIGHT,), (CIRCLE,), (CONVENTIONAL,), (STRAIGHT, CIRCLE), (STRAIGHT, CONVENTIONAL),
    (CIRCLE, CONVENTIONAL), (), ("circle_bflbc_r0",),
], ids=lambda p: "+".join(p) or "none")
def test_paper_figures_with_missing_runs_makes_only_the_relevant_ones(present):
    runs = {name: (bc_run if name == CONVENTIONAL else synthetic_run)(i)
            for i, name in enumerate(present)}
    expected = set().union(*(STEMS_BY_RUN.get(name, set()) for name in present))
    if CIRCLE in present and CONVENTIONAL in present:
        expected.add("comparison_circle")
    assert set(paper_figures(runs)) == expected


# ------------------------------------------------------------------ files

def staging_files(directory: Path) -> list[Path]:
    """Temporary files of an atomic write (``.<name>.*.tmp``) left in ``directory``."""
    return sorted(p for p in directory.iterdir() if p.name.startswith("."))


def test_save_figures_writes_non_empty_png_and_svg(tmp_path):
    run = synthetic_run()
    figures = {"a_control": control_figure(run, TITLE), "b_path": trajectory_figure(run, TITLE)}
    written = save_figures(figures, tmp_path / "figures")
    expected = {tmp_path / "figures" / f"{stem}{suffix}"
                for stem in figures for suffix in (".png", ".svg")}
    assert set(written) == expected and len(written) == len(expected)
    for path in written:
        assert path.stat().st_size > 0
    for stem in figures:
        assert (tmp_path / "figures" / f"{stem}.png").read_bytes().startswith(PNG_SIGNATURE)
        assert "<svg" in (tmp_path / "figures" / f"{stem}.svg").read_text()
    assert set((tmp_path / "figures").iterdir()) == expected  # nothing else, no staging files


@pytest.mark.parametrize("dpi", [40, pytest.param(110, marks=slow)])
def test_save_figures_renders_at_the_given_resolution(tmp_path, dpi):
    fig = control_figure(synthetic_run(), TITLE)
    save_figures({"a": fig}, tmp_path, dpi=dpi)
    width, height = fig.get_size_inches() * dpi
    assert png_size((tmp_path / "a.png").read_bytes()) == (round(width), round(height))


def test_save_figures_replaces_an_earlier_file_whole(tmp_path):
    (tmp_path / "a.png").write_bytes(b"an earlier, longer figure " * 10_000)
    save_figures({"a": control_figure(synthetic_run(), TITLE)}, tmp_path)
    data = (tmp_path / "a.png").read_bytes()
    assert data.startswith(PNG_SIGNATURE) and b"earlier" not in data
    assert staging_files(tmp_path) == []


def test_save_figures_that_fails_to_render_leaves_the_earlier_file(tmp_path):
    """Atomic: a figure that cannot be drawn (bad mathtext) raises and leaves the
    previous PNG and SVG untouched, with no half-written or staging file beside them."""
    fig = control_figure(synthetic_run(), TITLE)
    fig.axes[0].set_title(r"$\frac$")  # fails when drawn, not when set
    for suffix in (".png", ".svg"):
        (tmp_path / f"a{suffix}").write_bytes(b"previous " + suffix.encode())
    with pytest.raises(ValueError, match=r"\\frac"):
        save_figures({"a": fig}, tmp_path)
    for suffix in (".png", ".svg"):
        assert (tmp_path / f"a{suffix}").read_bytes() == b"previous " + suffix.encode()
    assert staging_files(tmp_path) == []


# ------------------------------------------------------------------ run folders

def save_run(directory: Path, run: dict, document: dict | None = None,
             metrics: dict | None = None) -> Path:
    """A run folder as `wmrgen sim` writes it (the files the figures read)."""
    directory.mkdir(parents=True, exist_ok=True)
    np.savez(directory / "trajectory.npz", **run)
    if document is not None:
        (directory / "scenario.json").write_text(json.dumps(document))
    if metrics is not None:
        (directory / "metrics.json").write_text(json.dumps(metrics))
    return directory


DOCUMENT = {"name": "my_circle", "description": "A $5 circle, eq (6)",
            "structure": {"controller.law": "bflbc", "controller.ndob": True,
                          "time.control": "zoh"},
            "values": {"robot.r": 0.5}}
DECLARED = [{"name": "e_D_norm", "unit": "m", "meaning": "normalised", "label": "$n(e_D)$"}]


@pytest.mark.parametrize("signals", [DECLARED, {"e_D_norm": {"unit": "m",
                                                             "label": "$n(e_D)$"}}],
                         ids=["list", "object"])
def test_read_run_takes_law_signal_declarations_from_scenario_json(tmp_path, signals):
    folder = save_run(tmp_path / "run", synthetic_run(), {**DOCUMENT, "signals": signals})
    run = read_run(folder)
    assert [(s.name, s.unit, s.label) for s in run.declared] == [("e_D_norm", "m", "$n(e_D)$")]
    assert (run.name, run.law, run.mode, run.offset) == ("my_circle", "bflbc+ndob", "zoh", 0.5)
    assert figure_title(run) == r"A \$5 circle, eq (6)"  # a dollar is not mathtext
    assert figure_title(run, with_name=True) == r"my_circle: A \$5 circle, eq (6)"
    fig = error_figure(run.signals, figure_title(run), signals=run.declared)
    assert [line.get_label() for line in fig.axes[0].lines] == ["$e_D$", "$n(e_D)$"]


@pytest.mark.parametrize("signals", [BFLBC_SIGNALS, BC_SIGNALS], ids=["bflbc", "bc"])
def test_a_scenario_json_written_before_signals_had_a_source_is_read(tmp_path, signals):
    """scenario.json used to list name, unit, meaning and label only: a core signal then
    takes its source and index from the core declarations, a law's own is the law's."""
    old = [{k: getattr(s, k) for k in ("name", "unit", "meaning", "label")} for s in signals]
    folder = save_run(tmp_path / "run", synthetic_run(names=[s.name for s in signals]),
                      {**DOCUMENT, "signals": old})
    assert read_run(folder).declared == signals
    law = [s for s in read_run(folder).declared if s.name not in CORE]
    assert all((s.source, s.index) == ("law", None) for s in law)


@pytest.mark.parametrize("signal", [s for group in CORE_SIGNALS for s in group],
                         ids=lambda s: s.name)
def test_a_run_folder_needs_every_core_column_but_the_slip_and_its_estimate(tmp_path, signal):
    """The columns a reader needs come from the core declarations: a folder without one is
    refused naming it; the disturbance d and the estimate d_hat are drawn when present."""
    run = synthetic_run()
    del run[signal.name]
    folder = save_run(tmp_path / "run", run, DOCUMENT)
    if signal.source in ("d", "d_hat"):
        assert signal.name not in read_run(folder).signals
    else:
        with pytest.raises(RunError, match=f"trajectory.npz: cannot read a run: no column "
                                           f"{signal.name}$"):
            read_run(folder)


def test_read_run_without_scenario_json_falls_back_to_the_folder_and_column_names(tmp_path):
    run = read_run(save_run(tmp_path / "old_run", synthetic_run()))
    assert (run.name, run.law, run.mode, run.offset, run.declared) == ("old_run", "", "", 0.0, ())
    assert legend(run) == "old_run"
    assert figure_title(run) == figure_title(run, with_name=True) == "old_run"
    assert error_figure(run.signals, signals=run.declared).axes[3].get_ylabel() == "e_D_norm"


@pytest.mark.parametrize("damage, file, message", [
    (lambda d: (d / "trajectory.npz").write_bytes(b"not a zip"), "trajectory.npz",
     "cannot read a run"),
    (lambda d: (d / "trajectory.npz").unlink(), "trajectory.npz", "no such file"),
    (lambda d: (d / "scenario.json").write_text("{"), "scenario.json", "cannot read"),
    (lambda d: (d / "scenario.json").write_text("[1]"), "scenario.json", "a JSON object"),
    (lambda d: (d / "scenario.json").write_text(json.dumps({"signals": [{"unit": "m"}]})),
     "scenario.json", "cannot read its signals"),
    (lambda d: (d / "scenario.json").write_text(json.dumps(
        {"signals": [{"name": "x", "source": "pose", "index": "0"}]})),
     "scenario.json", "cannot read its signals: signal x: index must be a whole number"),
    (lambda d: (d / "scenario.json").write_text(json.dumps(
        {"signals": [{"name": "x", "source": "elsewhere", "index": 0}]})),
     "scenario.json", "cannot read its signals: signal x: source must be one of"),
    (lambda d: np.savez(d / "trajectory.npz", t=np.arange(3.0)), "trajectory.npz",
     "no column x, y"),
], ids=["not-npz", "no-npz", "bad-json", "not-object", "bad-signals", "bad-index",
        "bad-source", "columns"])
def test_a_damaged_run_folder_is_an_error_naming_the_file(tmp_path, damage, file, message):
    folder = save_run(tmp_path / "run", synthetic_run(), DOCUMENT)
    damage(folder)
    with pytest.raises(RunError, match=re.escape(f"{folder / file}: ") + f".*{message}"):
        read_run(folder)


def test_a_missing_run_folder_is_an_error_naming_its_trajectory(tmp_path):
    with pytest.raises(RunError, match=re.escape(str(tmp_path / "nothing" / "trajectory.npz"))
                       + ": cannot read a run: no such folder"):
        read_run(tmp_path / "nothing")


@slow  # every figure of a run drawn and saved
def test_plot_command_titles_figures_from_scenario_json(tmp_path, capsys):
    folder = save_run(tmp_path / "run", synthetic_run(), {**DOCUMENT, "signals": DECLARED})
    assert main(["plot", str(folder)]) == 0
    written = {p.name for p in (folder / "figures").iterdir()}
    assert written == {f"{stem}{suffix}" for stem in ("control", "errors", "trajectory",
                                                      "ndob_D", "ndob_L")
                       for suffix in (".png", ".svg")}
    svg = (folder / "figures" / "errors.svg").read_text()
    assert "5 circle, eq (6)" in svg and "Posture errors" in svg
    assert "my_circle" not in svg  # the scenario's name only when asked
    assert main(["plot", str(folder), "--name"]) == 0
    assert "my_circle: A" in (folder / "figures" / "errors.svg").read_text()
    assert "wrote 10 files" in capsys.readouterr().out


def test_plot_command_stops_before_writing_when_one_run_is_damaged(tmp_path, capsys):
    good = save_run(tmp_path / "good", synthetic_run(), DOCUMENT)
    bad = save_run(tmp_path / "bad", synthetic_run(), DOCUMENT)
    (bad / "scenario.json").write_text("{")
    assert main(["plot", str(good), str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"wmrgen: error: {bad / 'scenario.json'}: cannot read")
    assert err.count("\n") == 1 and not (good / "figures").exists()


# ------------------------------------------------------------------ SimulationResult.plot

def test_simulation_result_plot_returns_the_figures_of_wmrgen_plot():
    """In memory, the law's declarations come with the scenario: n(e_D) beside e_D."""
    from wmrgen.sim import simulate

    scenario = load_scenario(SCENARIOS / "circle_bflbc_r0.toml").with_values({"time.t_end": 1.0})
    result = simulate(scenario)
    figures = result.plot()
    assert set(figures) == {"control", "errors", "trajectory", "ndob_D", "ndob_L"}
    for fig in figures.values():
        assert isinstance(fig, Figure) and fig.canvas.manager is None
        assert "Ablation" in title_of(fig) and "circle_bflbc_r0" not in title_of(fig)
    assert "circle_bflbc_r0: Ablation" in title_of(result.plot(with_name=True)["errors"])
    assert [line.get_label() for line in figures["errors"].axes[0].lines] == ["$e_D$",
                                                                              "$n(e_D)$"]


# ------------------------------------------------------------------ imports

def run_python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          check=False, timeout=60, env={**os.environ, **env})


#: The run folder is read by the figures and the report: it loads no CasADi either.
@pytest.mark.parametrize("module", exhaustive(["wmrgen.plots", "wmrgen.paper",
                                                "wmrgen.sim._run_folder"], fast={"wmrgen.paper"}))
def test_plots_and_paper_do_not_import_casadi_or_pyplot(module):
    code = (f"import sys, {module}; "
            "assert 'casadi' not in sys.modules, 'casadi was imported'; "
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'")
    done = run_python(code)
    assert done.returncode == 0, done.stderr


#: Before/after an import; MPLBACKEND is set to a non-default backend that works
#: without a display, so a module that forces "Agg" would be seen (headless, an
#: unset backend resolves to agg and the switch would go unnoticed).
BACKEND_PROBE = ("import matplotlib; before = matplotlib.get_backend().lower(); {statement}; "
                 "after = matplotlib.get_backend().lower(); "
                 "assert before == after, f'backend {{before}} -> {{after}}'")


@pytest.mark.parametrize("module", exhaustive(["wmrgen.plots", "wmrgen.paper"],
                                               fast=set()))  # a process each; see above
def test_importing_plots_and_paper_keeps_matplotlibs_backend(module):
    done = run_python(BACKEND_PROBE.format(statement=f"import {module}"), MPLBACKEND="svg")
    assert done.returncode == 0, done.stderr


#: A short run's figures in memory, then checks that pyplot was never imported.
RESULT_PLOT = ("import sys, wmrgen; s = wmrgen.load_scenario('scenarios/straight_conventional.toml')"
               ".with_values({'time.t_end': 0.5}); figures = wmrgen.simulate(s).plot(); "
               "[f.savefig(__import__('io').BytesIO(), format='png') for f in figures.values()]; "
               "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'")


@slow  # a Python process of its own; the import checks run in the fast tier
def test_simulation_result_plot_keeps_the_backend_and_pyplot_untouched():
    done = run_python(BACKEND_PROBE.format(statement=RESULT_PLOT), MPLBACKEND="svg")
    assert done.returncode == 0, done.stderr


def test_backend_probe_sees_a_backend_switch():
    """The probe above can fail: the old plots module's matplotlib.use('Agg') is caught."""
    done = run_python(BACKEND_PROBE.format(statement="matplotlib.use('Agg')"), MPLBACKEND="svg")
    assert done.returncode != 0 and "backend svg -> agg" in done.stderr
