"""README gallery: small PNGs of the main figures and the claims table between markers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wmrgen.gallery import END, GALLERY, START, update_readme, write_gallery
from wmrgen.parameters import SIGNAL_NAMES
from wmrgen.plots import CIRCLE, CONVENTIONAL, STRAIGHT


def _save_run(directory, name, rng):
    t = np.linspace(0, 2, 21)
    run = {key: rng.normal(size=t.size) for key in SIGNAL_NAMES}
    run["t"] = t
    (directory / name).mkdir(parents=True)
    np.savez(directory / name / "trajectory.npz", **run)


def test_gallery_renders_the_chosen_figures(tmp_path, rng):
    for name in (STRAIGHT, CIRCLE, CONVENTIONAL):
        _save_run(tmp_path / "out", name, rng)
    written = write_gallery(tmp_path / "out", tmp_path / "docs")
    assert sorted(p.stem for p in written) == sorted(GALLERY)
    assert all(p.stat().st_size > 0 and p.read_bytes()[:4] == b"\x89PNG" for p in written)


def test_gallery_needs_the_paper_runs(tmp_path, rng):
    _save_run(tmp_path / "out", STRAIGHT, rng)
    with pytest.raises(ValueError, match="no runs for .*make sim"):
        write_gallery(tmp_path / "out", tmp_path / "docs")
    assert not (tmp_path / "docs").exists()


def test_readme_table_is_replaced_between_the_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{START}\nold table\n{END}\noutro\n")
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"claims": [{"claim": "C4", "verdict": "holds: peak |v| = 73",
                                              "figures": ["fig07.png"]}]}))
    update_readme(readme, report)
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("\noutro\n") and "old table" not in text
    assert "| C4 | holds: peak \\|v\\| = 73 | fig07.png |" in text
    update_readme(readme, report)
    assert readme.read_text() == text  # idempotent


def test_readme_without_markers_is_an_error(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("no markers here\n")
    (tmp_path / "report.json").write_text(json.dumps({"claims": []}))
    with pytest.raises(ValueError, match="markers"):
        update_readme(readme, tmp_path / "report.json")
    assert readme.read_text() == "no markers here\n"
