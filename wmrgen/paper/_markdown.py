"""report.md and the claims table (the README's too), rendered from report.json's dict."""

from __future__ import annotations

from .._metrics import METRIC_DEFINITIONS
from ._beyond import beyond_markdown
from . import _real_plants, _tuning


def _number(value) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def claims_table(report: dict) -> str:
    """The claims as a Markdown table: claim, verdict, figures."""
    lines = ["| claim | verdict | figures |", "|---|---|---|"]
    for c in report["claims"]:
        verdict = c["verdict"].replace("|", "\\|")  # a bare | would split the cell
        lines.append(f"| {c['claim']} | {verdict} | {', '.join(c['figures'])} |")
    return "\n".join(lines)


def report_markdown(report: dict) -> str:
    out = ["# Reproduction report", "",
           "Verdicts are computed from the saved runs by `wmrgen/paper/_claims.py`; thresholds are listed "
           "at the end. A run's figures (the metrics below) are its metrics.json, computed from "
           "every grid point; what metrics.json does not hold is measured on the saved samples "
           "(`wmrgen sim --every K` keeps every K-th point).", "", "## Claims", "",
           claims_table(report), ""]
    for c in report["claims"]:
        out += [f"### {c['claim']}: {c['statement']}", "", f"Verdict: **{c['verdict']}**", ""]
        out += [f"- `{k}` = {_number(v)}" for k, v in c["evidence"].items()] + [""]
    out += beyond_markdown(report.get("beyond_table", []), report.get("beyond", []))
    out += _real_plants.markdown(report.get("real_plants"))
    out += _tuning.markdown(report.get("tuning"))
    out += ["## Readings of the paper (README, \"How the paper is read\")", "",
            "R1 xi = (x, y); R2 p(xi) = L xi, z(0) = -L xi(0); R3 the composite law needs r != 0; "
            "R4 reference velocities from the path by AD; R5 Takagi-Sugeno normaliser with logistic "
            "memberships and n'(0) = 1; R6 `continuous` and `zoh` (exact discrete observer); R7 the "
            "observer always runs; R8 initial errors (10, 10, 0) and (15, 12.4, 0); R9 error "
            "dynamics derived from the plant, never copied.", "",
            "## Inconsistencies in the paper", ""]
    for item in report["inconsistencies"]:
        evidence = ", ".join(f"{k} = {_number(v)}" for k, v in item["evidence"].items())
        out.append(f"- **{item['where']}**: {item['issue']}"
                   + (f" (evidence: {evidence})" if evidence else " (in the text)"))
    out += ["", "## Metrics", "", "| scenario | status | " + " | ".join(METRIC_DEFINITIONS) + " |",
            "|---" * (len(METRIC_DEFINITIONS) + 2) + "|"]
    for name, m in report["metrics"].items():
        out.append(f"| {name} | {m.get('status', 'n/a')} | "
                   + " | ".join(_number(m[k]) for k in METRIC_DEFINITIONS) + " |")
    out += ["", "Definitions: " + "; ".join(f"`{k}`: {v}" for k, v in METRIC_DEFINITIONS.items()),
            "", "## Thresholds", ""]
    out += [f"- `{k}` = {v:g}" for k, v in report["thresholds"].items()]
    return "\n".join(out) + "\n"
