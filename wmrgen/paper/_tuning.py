"""The report's *Gains tuned with exact gradients*: the study of ``out/tuning.json``
(:mod:`wmrgen.tuning._study`) as a table, and what the attainability result says of
its floor."""

from __future__ import annotations

from pathlib import Path

from .._locations import TUNING_JSON
from ..sim._run_folder import read_document
from ._figures import CIRCLE


def load_tuning(directory: Path) -> dict | None:
    """tuning.json of ``directory``, or None when the study has not run there."""
    return read_document(Path(directory) / TUNING_JSON)


def _n(value, digits: int = 4) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def _values(row: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]} {_n(row['start'][k], 3)} -> {_n(v, 4)}"
                     for k, v in row["values"].items())


def _peaks(runs: list[dict]) -> str:
    return (f"{_n(max(r['peak_abs_v'] for r in runs), 3)} / "
            f"{_n(max(r['peak_abs_w'] for r in runs), 3)}")


def table_markdown(study: dict) -> str:
    lines = ["| law | gains (paper's -> tuned) | cost, paper's gains | cost, tuned | "
             "peak v / w, paper's [m/s, rad/s] | peak v / w, tuned | IPOPT | active at the end |",
             "|---|---|---|---|---|---|---|---|"]
    for row in [*study["rows"], study["robust"]]:
        law = row["law"] + (f", worst of {len(row['poses'])} poses" if "poses" in row else "")
        lines.append(f"| {law} | {_values(row)} | {_n(row['cost_before'])} | "
                     f"{_n(row['cost_after'])} | {_peaks(row['before'])} | {_peaks(row['after'])} | "
                     f"{row['status']}, {row['iterations']} iterations | "
                     f"{', '.join(row['active']) or 'none'} |")
    return "\n".join(lines)


def findings(study: dict) -> list[str]:
    """Statements derived from the rows, and the floor from the attainability result
    (``study["attainable"]``: the report's equilibrium finding from verify.json)."""
    rows = {row["law"]: row for row in study["rows"]}
    out = []
    for law, row in rows.items():
        feasible = all(r["peak_abs_w"] <= 5 and r["peak_abs_v"] <= 5 for r in row["before"])
        out.append(f"{law}: the paper's gains {'hold' if feasible else 'break'} the limits "
                   f"(peak |v| / |w| {_peaks(row['before'])}); tuned, cost "
                   f"{_n(row['cost_after'])} against {_n(row['cost_before'])}.")
    point = next((row for law, row in rows.items() if law.startswith("point")), None)
    others = [row for law, row in rows.items() if not law.startswith("point")]
    attainable = study.get("attainable") or {}
    verdict = str(attainable.get("verdict", ""))
    if point and others and verdict.startswith("holds"):
        least = min(others, key=lambda r: r["cost_after"])
        out.append(f"Floor: `wmrgen verify` finds that no input holds e = 0 on the circle "
                   f"(e = 0 holds {attainable['evidence'].get(CIRCLE, 'n/a')} on "
                   "its box), so a law that holds e = 0 only where r w_r = 0 keeps a position "
                   "error whatever its gains: its tracking term stays above 0. The point law "
                   "steers point C itself, whose floor is 0. Tuned under the same limits, the "
                   f"lowest cost of the laws that hold e = 0 is {_n(least['cost_after'])} "
                   f"({least['law']}), the point law's {_n(point['cost_after'])}.")
    elif point and others:
        out.append(f"Floor: not stated, the attainability result is {verdict or 'missing'}.")
    return out


def markdown(study: dict | None) -> list[str]:
    if study is None:
        return ["## Gains tuned with exact gradients", "",
                "Not computed: run `wmrgen tuning-study --out OUT` (`make tuning`).", ""]
    return ["## Gains tuned with exact gradients", "",
            "Each law's gains tuned by `wmrgen tune` on the paper's circle with slip from the "
            f"paper's start, under {', '.join(study['limits'])} at every grid point (and the "
            "divergence guard), cost `tracking + 0.001*command`; the last row tunes the paper's "
            "law for the worst of five initial poses. The numbers are whatever IPOPT reached "
            "(`wmrgen/tuning/_study.py`).", "", table_markdown(study), "",
            *(f"- {f}" for f in findings(study)), ""]
