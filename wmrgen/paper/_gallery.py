"""The README gallery: small PNGs of the main figures under ``docs/``, a run on a
path beyond the paper's (the lemniscate) with its animation, and the claims
table of the last report, all regenerated from ``out/``."""

from __future__ import annotations

import json
from pathlib import Path

from .._io import atomic_write, save_figure
from ..plots import read_run, render_animation, run_figures
from ._figures import paper_figures
from ._report import claims_table, load_runs

#: Figures shown in the README, by file stem.
GALLERY = ("fig04_circle_proposed_trajectory", "fig05_circle_conventional_trajectory",
           "comparison_circle", "fig08_circle_proposed_errors", "fig10_ndob_D")
#: Resolution of the committed PNGs (small files, still legible).
GALLERY_DPI = 60
#: The run beyond the paper's paths the gallery shows, its figures and its animation.
BEYOND = "lemniscate_proposed"
BEYOND_FIGURES = ("trajectory", "errors")
#: The committed animation: 10 frames per second of a run played at twice its speed
#: (200 frames for 40 s), small enough for a README.
ANIMATION = "animation_lemniscate.gif"
ANIMATION_FPS, ANIMATION_SPEED = 10, 2.0
START, END = "<!-- claims-table:start -->", "<!-- claims-table:end -->"


def write_gallery(out: Path, docs: Path) -> list[Path]:
    """Render the GALLERY figures, the BEYOND run's figures and its animation from the
    runs in ``out`` into ``docs``."""
    figures = paper_figures(load_runs(out))
    missing = [stem for stem in GALLERY if stem not in figures]
    if missing or not (out / BEYOND / "trajectory.npz").is_file():
        raise ValueError(f"{out}: no runs for {', '.join(missing or [BEYOND])}; run "
                         "`make sim` first")
    written = [save_figure(figures[stem], docs / f"{stem}.png", dpi=GALLERY_DPI)
               for stem in GALLERY]
    beyond = read_run(out / BEYOND)
    drawn = run_figures(beyond.signals, beyond.title, signals=beyond.declared)
    written += [save_figure(drawn[stem], docs / f"{BEYOND}_{stem}.png", dpi=GALLERY_DPI)
                for stem in BEYOND_FIGURES]
    written.append(render_animation(beyond.signals, docs / ANIMATION, ANIMATION_FPS,
                                    offset=beyond.offset, speed=ANIMATION_SPEED))
    return written


def update_readme(readme: Path, report_json: Path) -> None:
    """Replace the text between the claims-table markers of ``readme`` with the table."""
    text = readme.read_text()
    if START not in text or END not in text:
        raise ValueError(f"{readme}: markers {START} ... {END} not found")
    table = claims_table(json.loads(report_json.read_text()))
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    atomic_write(readme, f"{head}{START}\n{table}\n{END}{tail}")
