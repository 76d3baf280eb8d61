"""The reproduction report: the claims C1-C8 (:mod:`._claims`), the paper's
inconsistencies (:mod:`._inconsistencies`) and what lies beyond the paper
(:mod:`._beyond`), assembled from the saved runs into report.json, rendered
as report.md (:mod:`._markdown`), with the figures.
"""

from __future__ import annotations

from pathlib import Path

from .._io import atomic_write, write_json
from .._locations import FIGURES, REPORT_JSON, REPORT_MD
from .._metrics import METRIC_DEFINITIONS
from ..plots import save_figures
from ..sim._run_folder import RunFolder
from ._beyond import beyond_figure, beyond_findings, equilibrium_finding, table_rows
from ._claims import CLAIM_TEXT, CLAIMS, THRESHOLDS
from ._figures import paper_figures
from ._inconsistencies import inconsistencies
from ._markdown import report_markdown
from ._real_plants import figure as real_plant_figure, load_study
from ._tuning import load_tuning
from ._runs import figures_of, load_runs, load_verify
from ._theorem import claim_c8


def build_report(runs: dict[str, RunFolder], verify: list | None = None,
                 real_plants: dict | None = None, tuning: dict | None = None) -> dict:
    """Claims, inconsistencies and the findings beyond the paper as a JSON-ready dict,
    from the run folders by name (the paper's three among them: :func:`load_runs`
    checks), verify.json's rows, real_plants.json's and tuning.json's studies (None: not
    run)."""
    claims = []
    for claim, (check, figures) in CLAIMS.items():
        verdict, evidence = check(runs, verify) if claim == "C6" else check(runs)
        claims.append({"claim": claim, "statement": CLAIM_TEXT[claim], "verdict": verdict,
                       "evidence": evidence, "figures": [f + ".png" for f in figures]})
    verdict, evidence = claim_c8(verify)
    claims.append({"claim": "C8", "statement": CLAIM_TEXT["C8"], "verdict": verdict,
                   "evidence": evidence, "figures": []})
    return {"claims": claims, "inconsistencies": inconsistencies(runs),
            "beyond": beyond_findings(runs, verify),
            "beyond_table": table_rows(runs),
            "real_plants": real_plants,
            "tuning": tuning and {**tuning, "attainable": equilibrium_finding(verify)},
            "metrics": {name: figures_of(run) for name, run in sorted(runs.items())},
            "metric_definitions": METRIC_DEFINITIONS,
            "thresholds": THRESHOLDS}


def write_report(report: dict, directory: Path) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.json`` into ``directory``."""
    js = write_json(directory / REPORT_JSON, report)
    return atomic_write(directory / REPORT_MD, report_markdown(report)), js


def write_reproduction(directory: Path) -> list[Path]:
    """Figures (``figures/``) and both reports from the runs saved under ``directory``."""
    runs = load_runs(directory)  # raises before anything is written
    study = load_study(directory)
    report = build_report(runs, load_verify(directory), study, load_tuning(directory))
    figures = paper_figures({name: run.signals for name, run in runs.items()},
                            {name: run.declared for name, run in runs.items()})
    beyond = beyond_figure(runs)
    if beyond is not None:
        figures["beyond_circle"] = beyond
    plants = real_plant_figure(study)
    if plants is not None:
        figures["real_plants"] = plants
    written = save_figures(figures, directory / FIGURES)
    return written + list(write_report(report, directory))
