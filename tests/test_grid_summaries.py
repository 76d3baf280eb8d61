"""Grid sweeps summarised per cell (the everyday-work issue, item 5): summary.json's
cells, cells.csv and cells.md, the console table, and a sweep.png that fits the grid
(a heatmap of two numeric axes, one panel per law, log scales over decades, units)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from matplotlib.collections import QuadMesh

import wmrgen
from wmrgen.cli import main
from wmrgen.plots import grid_figure
from wmrgen.scenario import Scenario
from wmrgen.sim._sweep_cells import key_units

#: The paper's circle, sampled, 12 s (the 10 s windows exist).
ZOH = Scenario(name="grid", values={"time.t_end": 12.0, "time.control": "zoh"})


def _runs(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_each_cell_has_its_own_percentiles_not_the_pooled_ones(tmp_path):
    """Recomputed from runs.csv, grouped by cell: each cell's p5/p50/p95, and counts."""
    result = wmrgen.sweep(ZOH, vary={"robot.initial_pose[0]": (-1.0, 1.0)}, n=6, seed=2,
                          out=tmp_path,
                          grid={"controller.law": ["bflbc", "point"], "gains.kD": [2.0, 4.0]})
    summary = json.loads((result.directory / "summary.json").read_text())
    rows = _runs(result.directory / "runs.csv")
    assert [c["point"] for c in summary["cells"]] == [
        {"controller.law": law, "gains.kD": kD} for law in ("bflbc", "point") for kD in (2.0, 4.0)]
    for cell in summary["cells"]:
        mine = [r for r in rows if r["controller.law"] == cell["point"]["controller.law"]
                and float(r["gains.kD"]) == cell["point"]["gains.kD"]]
        assert cell["runs"] == len(mine) == 6
        assert cell["statuses"]["diverged"] == sum(r["status"] == "diverged" for r in mine)
        kept = [float(r["rms_pos_err_last10s"]) for r in mine if r["status"] != "diverged"]
        expected = {f"p{q}": float(np.percentile(kept, q)) for q in (5, 50, 95)}
        assert cell["percentiles"]["rms_pos_err_last10s"] == expected
    laws = {c["point"]["controller.law"]: c["percentiles"]["rms_pos_err_last10s"]["p50"]
            for c in summary["cells"] if c["point"]["gains.kD"] == 2.0}
    pooled = summary["percentiles"]["rms_pos_err_last10s"]["p50"]
    assert laws["bflbc"] != pooled and laws["point"] != pooled  # per cell, not pooled


def test_cells_csv_and_md_hold_one_row_per_cell_with_units(tmp_path):
    result = wmrgen.sweep(ZOH, out=tmp_path, grid={"gains.kD": [2.0, 3.0, 4.0],
                                                   "time.dt": [0.01, 0.02]})
    summary = json.loads((result.directory / "summary.json").read_text())
    rows = _runs(result.directory / "cells.csv")
    assert len(rows) == 6 and list(rows[0])[:3] == ["gains.kD", "time.dt", "runs"]
    assert "rms_pos_err_last10s_p50" in rows[0]
    assert "rms_pos_err_last10s_p5" not in rows[0]  # one run per cell: the median alone
    for row, cell in zip(rows, summary["cells"]):
        assert float(row["gains.kD"]) == cell["point"]["gains.kD"]
        assert float(row["rms_pos_err_last10s_p50"]) == \
            cell["percentiles"]["rms_pos_err_last10s"]["p50"]
    table = (result.directory / "cells.md").read_text().splitlines()
    assert table[0].startswith("| gains.kD [1/s] | time.dt [s] | runs | diverged |")
    assert r"peak \|v\| [m/s]" in table[0]  # a bar in a header is escaped
    assert len([line for line in table if line.startswith("| ")]) == 1 + 6


def test_a_sweep_without_a_grid_writes_no_cell_table(tmp_path):
    result = wmrgen.sweep(ZOH, vary={"gains.kD": (2.0, 4.0)}, n=4, out=tmp_path)
    assert "cells" not in json.loads((result.directory / "summary.json").read_text())
    assert not (result.directory / "cells.csv").exists()


def _cells(kDs, dts, laws, value):
    return [{"point": {"gains.kD": kD, "time.dt": dt, "controller.law": law}, "runs": 1,
             "statuses": {"ok": 1, "not converged": 0, "diverged": 0},
             "percentiles": {"rms_pos_err_last10s": None if value(kD, dt) is None else
                             {f"p{q}": value(kD, dt) for q in (5, 50, 95)}}}
            for kD in kDs for dt in dts for law in laws]


def test_two_numeric_axes_make_a_heatmap_per_law_on_log_scales_with_units():
    kDs, dts, laws = [1.0, 2.0, 4.0], [0.001, 0.01, 0.1], ["bflbc", "bc"]
    cells = _cells(kDs, dts, laws, lambda kD, dt: None if dt == 0.1 else 10 * dt / kD)
    figure = grid_figure(cells, [("gains.kD", tuple(kDs)), ("time.dt", tuple(dts)),
                                 ("controller.law", tuple(laws))], "t",
                         {"gains.kD": "1/s", "time.dt": "s"})
    panels = [ax for ax in figure.axes if ax.get_label() != "<colorbar>"]
    assert [ax.get_title() for ax in panels] == ["controller.law = bflbc", "controller.law = bc"]
    for ax in panels:
        mesh = [c for c in ax.collections if isinstance(c, QuadMesh)]
        assert len(mesh) == 1
        assert ax.get_xlabel() == "gains.kD [1/s]" and ax.get_ylabel() == "time.dt [s]"
        assert ax.get_yscale() == "log" and ax.get_xscale() == "linear"  # 2 decades, 0.6
        values = mesh[0].get_array()
        assert values.mask.sum() == 3  # the diverged row is left out ...
        crosses = [line for line in ax.get_lines() if line.get_marker() == "x"]
        assert len(crosses) == 1 and len(crosses[0].get_xdata()) == 3  # ... and marked x
        assert type(mesh[0].norm).__name__ == "LogNorm"  # medians span 2 decades


def test_one_numeric_axis_is_a_line_and_names_alone_are_bars():
    cells = [{"point": {"gains.kD": kD}, "runs": 4,
              "statuses": {"ok": 4, "not converged": 0, "diverged": 0},
              "percentiles": {"rms_pos_err_last10s": {"p5": kD, "p50": 2 * kD, "p95": 3 * kD}}}
             for kD in (1.0, 2.0)]
    ax = grid_figure(cells, [("gains.kD", (1.0, 2.0))], "t", {"gains.kD": "1/s"}).axes[0]
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), [2.0, 4.0])
    assert len(ax.collections) == 1  # the 5th to 95th percentile band
    cells = [{"point": {"controller.law": law}, "runs": 1,
              "statuses": {"ok": 1, "not converged": 0, "diverged": 0},
              "percentiles": {"rms_pos_err_last10s": {"p5": x, "p50": x, "p95": x}}}
             for law, x in (("bflbc", 0.4), ("bc", 0.2))]
    ax = grid_figure(cells, [("controller.law", ("bflbc", "bc"))], "t").axes[0]
    assert [p.get_height() for p in ax.patches] == [0.4, 0.2]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["bflbc", "bc"]


def test_units_come_from_the_declarations():
    units = key_units(ZOH, ["gains.kD", "time.dt", "robot.initial_pose[0]",
                            "robot.initial_pose[2]", "controller.law", "no.such_key"])
    assert units == {"gains.kD": "1/s", "time.dt": "s", "robot.initial_pose[0]": "m",
                     "robot.initial_pose[2]": "rad", "controller.law": "", "no.such_key": ""}


def test_the_cli_prints_one_line_per_cell(tmp_path, capsys):
    (tmp_path / "g.toml").write_text('name = "g"\n[time]\nt_end = 12.0\ncontrol = "zoh"\n')
    assert main(["sweep", str(tmp_path / "g.toml"), "--grid", "controller.law=bflbc,bc",
                 "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "out" / "g-sweep" / "summary.json").read_text())
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("controller.law"))
    for line, cell in zip(lines[header + 1:header + 3], summary["cells"]):
        law, diverged, rms = line.split()[:3]
        assert law == cell["point"]["controller.law"]
        assert float(rms) == pytest.approx(cell["percentiles"]["rms_pos_err_last10s"]["p50"],
                                           rel=1e-3)  # printed to 4 digits
    assert "cells.csv, cells.md, sweep.png" in out


def test_the_readme_states_the_rules_the_code_applies():
    from pathlib import Path

    from wmrgen.cli._runs import SHOWN_CELLS
    from wmrgen.plots._sweep_figures import DECADES

    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    assert f"one line per cell on the console (up to {SHOWN_CELLS} cells)" in readme
    assert DECADES == 1.0 and "log scales where values span a decade" in readme
    makefile = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    grid = makefile.split("GRID_SWEEP := ", 1)[1].splitlines()[0]
    assert f"wmrgen sweep scenarios/circle_proposed.toml {grid} --name gains_grid" in readme
