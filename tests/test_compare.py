"""``wmrgen compare``: several saved runs overlaid, legends from what was run, the metrics
table (compare.md, compare.csv), and the errors of a missing or damaged run folder.

The runs are two short non-paper runs of different structures (BFLBC without
compensation on the circle, conventional BC on the line), written by
``simulate`` + ``write_run`` as ``wmrgen sim`` writes them.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_hex

from wmrgen.cli import main
from wmrgen.plots import OKABE_ITO, compare_figures, legends, metrics_rows
from wmrgen.plots._runs import LEGEND_LINE
from wmrgen.scenario import load_scenario
from wmrgen.sim import METRIC_DEFINITIONS, read_run, simulate, write_run
from tiers import slow

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: A few hundred grid points, shorter than the 10 s after which the observer error is
#: measured (a null metric must be an empty cell), and quick.
T_END = 1.5
RUNS = ("circle_bflbc_r0", "straight_conventional")
FIGURES = ("trajectories", "errors", "inputs")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> list[Path]:
    out = tmp_path_factory.mktemp("runs")
    folders = []
    for name in RUNS:
        scenario = load_scenario(SCENARIOS / f"{name}.toml").with_values({"time.t_end": T_END})
        write_run(simulate(scenario), out / name)
        folders.append(out / name)
    return folders


@pytest.fixture(scope="module")
def compared(runs, tmp_path_factory):
    """`wmrgen compare RUN RUN --out DIR` once: (exit status, DIR)."""
    out = tmp_path_factory.mktemp("compare") / "result"
    return main(["compare", *map(str, runs), "--out", str(out)]), out


def scenario_of(folder: Path) -> dict:
    return json.loads((folder / "scenario.json").read_text())


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def assert_one_error_line(err: str, file: Path, what: str):
    assert "Traceback" not in err
    assert err.startswith(f"wmrgen: error: {file}: ") and what in err, err
    assert err.count("\n") == 1


def test_compare_writes_the_figures_and_both_tables(compared):
    code, out = compared
    assert code == 0
    assert {p.name for p in out.iterdir()} == {
        *(f"{stem}{suffix}" for stem in FIGURES for suffix in (".png", ".svg")),
        "compare.md", "compare.csv"}


def test_legends_name_each_runs_law_mode_and_description(runs):
    folders = [read_run(folder) for folder in runs]
    entries = legends(folders)
    for entry, folder in zip(entries, runs):
        document = scenario_of(folder)
        law = document["structure"]["controller.law"]
        assert entry.startswith(f"{law}, {document['structure']['time.control']}: ")
        assert document["description"].split()[0] in entry
    assert entries[0].startswith("bflbc, continuous: Ablation: BFLBC eq (6)")
    assert entries[1].startswith("bc, continuous: Ablation: conventional BC eq (5)")
    for entry, folder in zip(entries, runs):  # the whole description, wrapped, never cut
        description = " ".join(scenario_of(folder)["description"].split())
        assert description in " ".join(entry.split("\n"))
        assert "..." not in entry and max(map(len, entry.split("\n"))) <= LEGEND_LINE
    figures = compare_figures(folders)
    for stem, fig in figures.items():
        (legend,) = fig.legends
        texts = [t.get_text() for t in legend.get_texts()]
        assert texts[:2] == entries, stem


def test_compare_overlays_the_runs_signals(runs):
    folders = [read_run(folder) for folder in runs]
    figures = compare_figures(folders)
    for stem, keys in (("errors", ("e_D", "e_L", "e_theta")), ("inputs", ("v", "w"))):
        fig = figures[stem]
        assert len(fig.axes) == len(keys)
        for ax, key in zip(fig.axes, keys):
            assert len(ax.lines) == len(folders)
            for line, folder, colour in zip(ax.lines, folders,
                                            (OKABE_ITO["blue"], OKABE_ITO["vermillion"])):
                y = np.asarray(line.get_ydata(), float)
                np.testing.assert_array_equal(y[np.isfinite(y)], folder.signals[key])
                assert to_hex(line.get_color()) == colour.lower()
    (ax,) = figures["trajectories"].axes
    assert ax.get_aspect() == 1.0
    robots = [line for line in ax.lines if not line.get_label().startswith("_")
              and line.get_label() != "reference"]
    assert [line.get_label() for line in robots] == legends(folders)
    for line, folder in zip(robots, folders):
        np.testing.assert_array_equal(line.get_xdata(), folder.signals["x"])
        np.testing.assert_array_equal(line.get_ydata(), folder.signals["y"])


def test_csv_has_one_row_per_run_and_every_metric(compared, runs):
    _, out = compared
    rows = read_csv(out / "compare.csv")
    assert list(rows[0]) == ["name", "law", "mode", "status", *METRIC_DEFINITIONS]
    assert [row["name"] for row in rows] == list(RUNS)
    assert [(row["law"], row["mode"]) for row in rows] == [("bflbc", "continuous"),
                                                           ("bc", "continuous")]
    for row, folder in zip(rows, runs):
        metrics = json.loads((folder / "metrics.json").read_text())
        assert row["status"] == metrics["status"]
        for name in METRIC_DEFINITIONS:
            if metrics[name] is None:  # a 1.5 s run has no 10 s window
                assert row[name] == ""
            else:  # full precision: the number reads back exactly
                assert float(row[name]) == metrics[name]
    assert rows[0]["max_dhat_err_after10s"] == ""


def test_markdown_table_has_a_row_per_run(compared):
    _, out = compared
    text = (out / "compare.md").read_text()
    header = "| name | law | mode | status | " + " | ".join(METRIC_DEFINITIONS) + " |"
    assert header in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and line != header]
    assert [row.split(" | ")[0] for row in rows] == [f"| {name}" for name in RUNS]
    assert "![trajectories](trajectories.png)" in text


@slow  # a comparison of its own; the fixture's is checked in the fast tier
def test_a_run_without_scenario_json_is_named_by_its_folder(runs, tmp_path, capsys):
    old = tmp_path / "an_old_run"
    shutil.copytree(runs[1], old)
    (old / "scenario.json").unlink()
    assert main(["compare", str(runs[0]), str(old), "--out", str(tmp_path / "out")]) == 0
    rows = read_csv(tmp_path / "out" / "compare.csv")
    assert [(row["name"], row["law"], row["mode"]) for row in rows][1] == ("an_old_run", "", "")
    assert legends([read_run(runs[0]), read_run(old)])[1] == "an_old_run"


def test_two_runs_of_one_scenario_get_distinct_legends(runs, tmp_path):
    twin = tmp_path / "again" / RUNS[0]
    shutil.copytree(runs[0], twin)
    first, second = legends([read_run(runs[0]), read_run(twin)])
    assert first != second and str(twin) in second


@slow  # a comparison of its own
def test_default_out_is_out_compare(runs, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", *map(str, runs)]) == 0
    assert (tmp_path / "out" / "compare" / "compare.csv").is_file()


def damage_npz(folder: Path):
    (folder / "trajectory.npz").write_bytes(b"PK\x03\x04 truncated")


@pytest.mark.parametrize("damage, file, what", [
    (lambda f: shutil.rmtree(f), "trajectory.npz", "no such folder"),
    (damage_npz, "trajectory.npz", "cannot read a run"),
    (lambda f: (f / "metrics.json").write_text('{"status": '), "metrics.json", "cannot read"),
    (lambda f: (f / "metrics.json").unlink(), "metrics.json", "no such file"),
    (lambda f: (f / "scenario.json").write_text("nan]"), "scenario.json", "cannot read"),
], ids=["missing-folder", "damaged-npz", "damaged-metrics", "no-metrics", "damaged-scenario"])
def test_a_missing_or_damaged_run_is_one_line_naming_the_file(runs, tmp_path, capsys, damage,
                                                              file, what):
    broken = tmp_path / "broken"
    shutil.copytree(runs[1], broken)
    damage(broken)
    out = tmp_path / "out"
    assert main(["compare", str(runs[0]), str(broken), "--out", str(out)]) == 1
    assert_one_error_line(capsys.readouterr().err, broken / file, what)
    assert not out.exists()  # every run is read before anything is written


def test_compare_needs_two_runs(runs, capsys):
    assert main(["compare", str(runs[0])]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wmrgen compare") and "at least two run folders" in err


def test_metrics_rows_keep_a_missing_metric_empty(runs, tmp_path):
    """A run whose metrics.json lacks a figure (an older wmrgen) has None in its row."""
    old = tmp_path / "old"
    shutil.copytree(runs[1], old)
    metrics = json.loads((old / "metrics.json").read_text())
    del metrics["peak_abs_w"]
    (old / "metrics.json").write_text(json.dumps(metrics))
    columns, rows = metrics_rows([read_run(old, metrics=True), read_run(runs[0], metrics=True)])
    index = columns.index("peak_abs_w")
    assert rows[0][index] is None and rows[1][index] is not None
