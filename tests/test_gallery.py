"""README gallery: small PNGs of the main figures and the claims table between markers."""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from wmrgen.cli import main
from wmrgen.errors import ReadmeError, RunError
from wmrgen.paper import (CIRCLE, CONVENTIONAL, GALLERY, STRAIGHT, claims_table, paper_figures,
                          update_readme, write_gallery)
from wmrgen.paper._beyond import table_markdown
from wmrgen.paper._gallery import (ANIMATION, PLANTS_END, PLANTS_START, REAL_PLANTS, BEYOND, BEYOND_END, BEYOND_FIGURES, BEYOND_START,
                                   COMPARISON, END, GALLERY_DPI, START)
from wmrgen.scenario import Scenario
from tiers import exhaustive, slow

ROOT = Path(__file__).resolve().parents[1]
#: The columns each paper run writes: the BFLBC runs have e_D_norm, the BC run has not.
COLUMNS = {STRAIGHT: Scenario().assembly.signal_names, CIRCLE: Scenario().assembly.signal_names,
           CONVENTIONAL: Scenario(values={"controller.law": "bc"}).assembly.signal_names,
           BEYOND: Scenario().assembly.signal_names,
           "circle_point": Scenario(values={"controller.law": "point"}).assembly.signal_names}
ROW = {"scenario": "circle_point", "law": "point law + NDOB", "path": "circle, eq (21)",
       "slip": True, "rms_pos_err_last10s": 0.0126, "final_abs_e_D": 0.008,
       "final_abs_e_L": 0.0097, "final_abs_e_theta": 0.43, "peak_abs_v": 3.54,
       "peak_abs_w": 2.07, "time_within_1cm_s": None}
REPORT = {"claims": [{"claim": "C4", "verdict": "holds: peak |v| = 73", "figures": ["fig07.png"]},
                     {"claim": "C8", "verdict": "not yet checked", "figures": []}],
          "beyond_table": [ROW]}
MARKED = f"{START}\nold table\n{END}\nmiddle\n{BEYOND_START}\nold\n{BEYOND_END}\n"


def _save_run(directory, name, rng):
    t = np.linspace(0, 2, 21)
    run = {key: rng.normal(size=t.size) for key in COLUMNS[name]}
    run["t"] = t
    run["theta"] = np.clip(run["theta"], -3, 3)
    (directory / name).mkdir(parents=True)
    np.savez(directory / name / "trajectory.npz", **run)
    return run


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    return struct.unpack(">II", data[16:24])


@slow  # every README figure rendered
def test_gallery_renders_the_chosen_figures(tmp_path, rng):
    runs = {name: _save_run(tmp_path / "out", name, rng)
            for name in (STRAIGHT, CIRCLE, CONVENTIONAL, BEYOND, "circle_point")}
    written = write_gallery(tmp_path / "out", tmp_path / "docs")
    docs = tmp_path / "docs"
    assert written == [*(docs / f"{stem}.png" for stem in GALLERY),
                       *(docs / f"{BEYOND}_{stem}.png" for stem in BEYOND_FIGURES),
                       docs / ANIMATION, docs / f"{COMPARISON}.png"]
    assert sorted(p.name for p in docs.iterdir()) == sorted(p.name for p in written)
    figures = paper_figures(runs)
    for path in written[:len(GALLERY)]:
        data = path.read_bytes()
        assert data[:4] == b"\x89PNG"
        # small files: the paper figure at the gallery's resolution
        width, height = figures[path.stem].get_size_inches() * GALLERY_DPI
        assert png_size(data) == (round(width), round(height)), path.name
    assert (docs / ANIMATION).read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_gallery_needs_the_paper_runs(tmp_path, rng):
    _save_run(tmp_path / "out", STRAIGHT, rng)
    with pytest.raises(ValueError, match="no runs for .*make sim"):
        write_gallery(tmp_path / "out", tmp_path / "docs")
    assert not (tmp_path / "docs").exists()


def test_readme_table_is_replaced_between_the_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{MARKED}outro\n")
    report = tmp_path / "report.json"
    report.write_text(json.dumps(REPORT))
    update_readme(readme, report)
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("\noutro\n") and "old table" not in text
    assert "| C4 | holds: peak \\|v\\| = 73 | fig07.png |" in text
    assert "| circle_point | point law + NDOB | circle, eq (21) | yes | 0.0126 |" in text
    assert text == (f"intro\n{START}\n{claims_table(REPORT)}\n{END}\nmiddle\n{BEYOND_START}\n"
                    f"{table_markdown([ROW])}\n{BEYOND_END}\noutro\n")
    update_readme(readme, report)
    assert readme.read_text() == text  # idempotent
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging file


@pytest.mark.parametrize("text", ["no markers here\n", f"only the start {START}\n",
                                  f"only the end {END}\n", f"{START}\n{END}\n"],
                         ids=["none", "start", "end", "no-beyond-markers"])
def test_readme_without_markers_is_an_error(tmp_path, text):
    readme = tmp_path / "README.md"
    readme.write_text(text)
    (tmp_path / "report.json").write_text(json.dumps({"claims": [], "beyond_table": []}))
    with pytest.raises(ValueError, match="markers"):
        update_readme(readme, tmp_path / "report.json")
    assert readme.read_text() == text


@pytest.mark.parametrize("report, error, message", [
    (None, RunError, "report.json: no such file; run `wmrgen report --out "),
    ("{", RunError, "report.json: cannot read: "),
    ("[]", RunError, "report.json: cannot read: expected a JSON object"),
    ('{"claims": []}', RunError, "report.json: cannot read: no beyond_table"),
], ids=["missing", "damaged", "not-an-object", "not-a-report"])
def test_a_missing_or_damaged_report_json_is_a_run_error_naming_it(tmp_path, report, error,
                                                                   message):
    readme = tmp_path / "README.md"
    readme.write_text(MARKED)
    if report is not None:
        (tmp_path / "report.json").write_text(report)
    with pytest.raises(error, match=re.escape(str(tmp_path) + "/" + message)):
        update_readme(readme, tmp_path / "report.json")
    assert readme.read_text() == MARKED


def test_a_missing_readme_is_a_readme_error(tmp_path):
    (tmp_path / "report.json").write_text(json.dumps(REPORT))
    with pytest.raises(ReadmeError, match=re.escape(f"{tmp_path / 'README.md'}: no such file")):
        update_readme(tmp_path / "README.md", tmp_path / "report.json")


@pytest.mark.parametrize("case, message", exhaustive({
    "no-runs": ("no-runs", "no runs for fig04_circle_proposed_trajectory"),
    "no-report": ("no-report", "report.json: no such file; run `wmrgen report --out"),
    "no-markers": ("no-markers", "README.md: markers <!-- claims-table:start -->"),
}, fast={"no-runs"}, unpack=True))
def test_gallery_command_prints_the_librarys_error_in_one_line(tmp_path, rng, capsys, case,
                                                               message):
    """`wmrgen gallery` prints what the library raised (a RunError, a ReadmeError), once,
    with exit status 1: no relabelling."""
    out, readme = tmp_path / "out", tmp_path / "README.md"
    out.mkdir()
    readme.write_text("no markers\n" if case == "no-markers" else MARKED)
    if case != "no-runs":
        for name in (STRAIGHT, CIRCLE, CONVENTIONAL, BEYOND, "circle_point"):
            _save_run(out, name, rng)
    if case == "no-markers":
        (out / "report.json").write_text(json.dumps(REPORT))
    argv = ["gallery", "--out", str(out), "--docs", str(tmp_path / "docs"), "--readme",
            str(readme)]
    assert main(argv) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("wmrgen: error: ") and message in err[0], err
    assert "gallery:" not in err[0] and "Traceback" not in err[0]


def test_the_repository_readme_has_the_markers_and_shows_the_gallery():
    """`wmrgen gallery` can update the real README: one pair of markers, and every
    docs/ image it shows is a GALLERY figure."""
    text = (ROOT / "README.md").read_text()
    assert text.count(START) == 1 and text.count(END) == 1 and text.index(START) < text.index(END)
    assert text.count(BEYOND_START) == 1 and text.index(BEYOND_START) < text.index(BEYOND_END)
    shown = set(re.findall(r"\]\(docs/([\w.-]+)\.(?:png|gif)\)", text))
    # changed on purpose: the sample-time study's figure, written by `make sample-times`,
    # and the grid sweep's heatmap, written by `make gallery`'s sweep (its Makefile rule)
    assert shown == {*GALLERY, *(f"{BEYOND}_{stem}" for stem in BEYOND_FIGURES),
                     ANIMATION.removesuffix(".gif"), COMPARISON, REAL_PLANTS, "sample_times",
                     "sweep_grid"}
    assert text.count(PLANTS_START) == 1 and text.index(PLANTS_START) < text.index(PLANTS_END)
    assert (ROOT / "docs" / "sample_times.png").is_file()
    assert (ROOT / "docs" / "sweep_grid.png").is_file()
    assert "cp $(OUT)/gains_grid-sweep/sweep.png docs/sweep_grid.png" in (
        ROOT / "Makefile").read_text()
