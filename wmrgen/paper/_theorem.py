"""Claim C8, Theorem 1 (V_dot <= 0), judged from verify.json's rows.

Each law is judged against its own Lyapunov candidate: a point where V_dot > 0
refutes the proof made with that V, not the stability of the loop. The
paper's eq (14) applied to the other laws is reported apart. No CasADi.
"""

from __future__ import annotations


def _is_own(row: dict) -> bool:
    """A row of the law's own candidate (verify.json before the paper's V was added to
    every law has only those)."""
    return row.get("lyapunov_of", "the law") == "the law"


def _proved_label(row: dict) -> str:
    condition = row.get("certificate_condition")
    return row["config"]["label"] + (f" ({condition})" if condition else "")


def claim_c8(verify: list | None):
    """Each law against its own candidate; a point where V_dot > 0 refutes the proof made
    with that V, not the stability of the loop. The paper's eq (14) applied to the other
    laws is reported apart."""
    if not verify:
        return "not yet checked: run `wmrgen verify` (out/verify.json is missing)", {}
    own = [row for row in verify if _is_own(row)]
    failed = [row for row in own if row["certificate"] != "proved"]
    evidence = {"configurations_checked": len(own), "configurations_proved": len(own) - len(failed)}
    for row in failed:
        if row.get("counterexample"):
            evidence[f"vdot_counterexample[{row['config']['label']}]"] = row["counterexample"]["vdot"]
        if row.get("counterexample_near_equilibrium"):
            evidence[f"vdot_near_equilibrium[{row['config']['label']}]"] = \
                row["counterexample_near_equilibrium"]["vdot"]
    paper_v = [row["config"]["label"] for row in verify
               if not _is_own(row) and row.get("counterexample")]
    coda = ("; a point with V_dot > 0 refutes the proof made with that V, not the loop's "
            "stability")
    if paper_v:
        coda += f"; the paper's eq (14) applied to the other laws fails for {', '.join(paper_v)}"
    if not failed:
        return "holds" + coda, evidence
    proved = [_proved_label(row) for row in own if row["certificate"] == "proved"]
    with_point = [r["config"]["label"] for r in failed if r.get("counterexample")]
    without = [r["config"]["label"] for r in failed if not r.get("counterexample")]
    parts = ([f"certified counterexamples the closed loop can reach for {', '.join(with_point)}"]
             if with_point else []) + (
        [f"not proved, and no reachable counterexample found, for {', '.join(without)}"]
        if without else [])
    if proved:
        return (f"holds only when the configuration is one of: {', '.join(proved)}; "
                + "; ".join(parts) + coda), evidence
    return "does not hold: " + "; ".join(parts) + coda, evidence
