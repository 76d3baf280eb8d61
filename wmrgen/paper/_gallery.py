"""The README gallery: small PNGs of the main figures under ``docs/``, a run on a
path beyond the paper's (the lemniscate) with its animation, the three laws on
the circle beyond the paper, and the claims and comparison tables of the last
report, all regenerated from ``out/``."""

from __future__ import annotations

from pathlib import Path

from .._io import atomic_write, save_figure
from ..errors import ReadmeError, RunError
from ..plots import figure_title, render_animation, run_figures
from ..sim._run_folder import read_document, read_runs
from ._beyond import beyond_figure, table_markdown
from ._figures import paper_figures
from ._markdown import claims_table
from . import _real_plants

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
BEYOND_START, BEYOND_END = "<!-- beyond-table:start -->", "<!-- beyond-table:end -->"
PLANTS_START, PLANTS_END = "<!-- real-plants-table:start -->", "<!-- real-plants-table:end -->"
#: The figure of the study on real plants (report's figures/real_plants).
REAL_PLANTS = "real_plants"
#: The comparison figure of the three laws on the circle (report's figures/beyond_circle).
COMPARISON = "beyond_circle"


def write_gallery(out: Path, docs: Path) -> list[Path]:
    """Render the GALLERY figures, the BEYOND run's figures and its animation from the
    runs in ``out`` into ``docs``."""
    runs = read_runs(out)
    figures = paper_figures({name: run.signals for name, run in runs.items()},
                            {name: run.declared for name, run in runs.items()})
    missing = [stem for stem in GALLERY if stem not in figures]
    if missing or BEYOND not in runs:
        raise RunError(f"{out}: no runs for {', '.join(missing or [BEYOND])}; run "
                       "`make sim` first")
    written = [save_figure(figures[stem], docs / f"{stem}.png", dpi=GALLERY_DPI)
               for stem in GALLERY]
    beyond = runs[BEYOND]
    drawn = run_figures(beyond.signals, figure_title(beyond), signals=beyond.declared)
    written += [save_figure(drawn[stem], docs / f"{BEYOND}_{stem}.png", dpi=GALLERY_DPI)
                for stem in BEYOND_FIGURES]
    written.append(render_animation(beyond.signals, docs / ANIMATION, ANIMATION_FPS,
                                    offset=beyond.offset, speed=ANIMATION_SPEED))
    comparison = beyond_figure(runs)
    if comparison is not None:
        written.append(save_figure(comparison, docs / f"{COMPARISON}.png", dpi=GALLERY_DPI))
    plants = _real_plants.figure(_real_plants.load_study(out))
    if plants is not None:
        written.append(save_figure(plants, docs / f"{REAL_PLANTS}.png", dpi=GALLERY_DPI))
    return written


def _between(text: str, start: str, end: str, content: str, where: Path) -> str:
    if start not in text or end not in text:
        raise ReadmeError(f"{where}: markers {start} ... {end} not found")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{content}\n{end}{tail}"


def update_readme(readme: Path, report_json: Path) -> None:
    """Replace the text between the claims-table markers of ``readme`` with the claims
    table, and between the beyond-table markers with the comparison table.
    :class:`RunError` when report.json is missing or damaged, :class:`ReadmeError`
    when the README or its markers are."""
    report = read_document(report_json)
    if report is None:
        raise RunError(f"{report_json}: no such file; run `wmrgen report --out "
                       f"{report_json.parent}` first")
    missing = [key for key in ("claims", "beyond_table") if key not in report]
    if missing:
        raise RunError(f"{report_json}: cannot read: no {' or '.join(missing)} (not a report "
                       "written by `wmrgen report`)")
    if not readme.is_file():
        raise ReadmeError(f"{readme}: no such file")
    text = _between(readme.read_text(), START, END, claims_table(report), readme)
    text = _between(text, BEYOND_START, BEYOND_END, table_markdown(report["beyond_table"]),
                    readme)
    if report.get("real_plants"):
        text = _between(text, PLANTS_START, PLANTS_END,
                        _real_plants.table_markdown(report["real_plants"]) + "\n\n"
                        + "\n".join(f"- {f}" for f in _real_plants.findings(report["real_plants"]))
                        + "\n\nThe targets, on MuJoCo:\n\n"
                        + _real_plants.targets_markdown(report["real_plants"]),
                        readme)
    atomic_write(readme, text)
