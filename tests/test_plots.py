"""Figures: the plotted data (not pixels) of every figure function, titles, units, files.

The runs here are synthetic: every signal a structure writes is made up in the
test, so a figure that plots the wrong signal (or the right one unrotated) is
caught by comparing ``Line2D`` data with the input arrays. A BFLBC run has the
normalised error ``e_D_norm``; a BC run (the conventional law) has none.
"""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from wmrgen.paper import CIRCLE, CONVENTIONAL, STRAIGHT, paper_figures
from wmrgen.plots import (comparison_figure, control_figure, disturbance_figure, error_figure,
                          save_figures, trajectory_figure)
from wmrgen.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

#: The signals a run of each law writes (the columns of trajectory.npz).
BFLBC_NAMES = Scenario().assembly.signal_names
BC_NAMES = Scenario(values={"controller.law": "bc"}).assembly.signal_names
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


def test_error_figure_of_a_bc_run_has_no_normalised_error():
    """New with per-structure signals: a BC run has no e_D_norm column, so e_D is alone."""
    run = bc_run()
    fig = error_figure(run, TITLE)
    assert [len(ax.lines) for ax in fig.axes] == [1, 1, 1]
    assert_line(fig.axes[0].lines[0], run["t"], run["e_D"])
    assert_line(fig.axes[1].lines[0], run["t"], run["e_L"])
    assert_line(fig.axes[2].lines[0], run["t"], run["e_theta"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["e_D [m]", "e_L [m]", "e_theta [rad]"]
    assert_units(fig)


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
        assert ax.get_ylabel().startswith(key + " [")
    assert_units(fig)
    assert "circle_proposed" in title_of(fig) and "circle_conventional" in title_of(fig)
    legend = fig.axes[0].get_legend()
    assert legend is not None and [t.get_text() for t in legend.get_texts()] == list(labels)


@pytest.mark.parametrize("n_runs", [1, 3])
def test_comparison_figure_draws_one_line_per_run_in_dict_order(n_runs):
    """The dict of label -> run may hold any number of runs; lines follow its order."""
    runs = {f"run {i}": synthetic_run(float(i)) for i in reversed(range(n_runs))}
    fig = comparison_figure(runs, "several")
    for ax, key in zip(fig.axes, COMPARED):
        assert [line.get_label() for line in ax.lines] == list(runs)
        for line, run in zip(ax.lines, runs.values()):
            assert_line(line, run["t"], run[key])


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
    assert source in title, title  # the scenario's name is in the title
    assert_units(fig)


def test_conventional_errors_figure_has_no_normalised_error():
    """fig 9 comes from the BC run, which has no e_D_norm (fig 8 from the BFLBC run has it)."""
    figures = paper_figures(paper_runs())
    assert len(figures["fig09_circle_conventional_errors"].axes[0].lines) == 1
    assert len(figures["fig08_circle_proposed_errors"].axes[0].lines) == 2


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


@pytest.mark.parametrize("dpi", [40, 110])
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


# ------------------------------------------------------------------ imports

def run_python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          check=False, timeout=60, env={**os.environ, **env})


@pytest.mark.parametrize("module", ["wmrgen.plots", "wmrgen.paper"])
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


@pytest.mark.parametrize("module", ["wmrgen.plots", "wmrgen.paper"])
def test_importing_plots_and_paper_keeps_matplotlibs_backend(module):
    done = run_python(BACKEND_PROBE.format(statement=f"import {module}"), MPLBACKEND="svg")
    assert done.returncode == 0, done.stderr


def test_backend_probe_sees_a_backend_switch():
    """The probe above can fail: the old plots module's matplotlib.use('Agg') is caught."""
    done = run_python(BACKEND_PROBE.format(statement="matplotlib.use('Agg')"), MPLBACKEND="svg")
    assert done.returncode != 0 and "backend svg -> agg" in done.stderr
