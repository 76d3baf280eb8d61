"""One row of ``wmrgen verify``: a configuration checked against one Lyapunov candidate,
and how it is printed and written to ``verify.json``.

A counterexample is a point of the box where V_dot > 0 that the closed loop can
reach (:mod:`wmrgen.verify._reachable`); it refutes the proof made with that
V, not the stability of the loop. A point found only outside the reachable set
is kept apart and labelled so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .._io import write_json
from ._counterexample import Counterexample
from ._equilibrium import Equilibrium
from ._error_dynamics import Configuration
from ._input_bound import InputBound
from ._observer_check import ObserverBound
from ._zero_dynamics import HeadingOffset

#: Half-width of the errors' ranges in the near-equilibrium search [m, m, rad]:
#: a counterexample there shows V_dot > 0 arbitrarily close to E = 0, not only
#: at the far corners of the box.
NEAR_EQUILIBRIUM = 0.1
#: Longest remainder printed in the table; verify.json always has the whole one.
REMAINDER_SHOWN = 160


@dataclass
class Findings:
    """What holds for a configuration whatever the candidate."""

    equilibrium: Equilibrium
    heading: HeadingOffset | None = None
    bound: InputBound | None = None
    reach: str = ""
    #: the equilibrium on each scenario's own box (its path's v_r and w_r): name -> verdict
    by_scenario: dict = field(default_factory=dict)
    #: the observer's error bound on the runs of the configuration's continuous scenarios
    observer: ObserverBound | None = None

    def as_dict(self) -> dict:
        equilibrium = {**self.equilibrium.as_dict(), "by_scenario": self.by_scenario}
        return {"equilibrium": equilibrium,
                "heading_offset": None if self.heading is None else self.heading.as_dict(),
                "input_bound": None if self.bound is None else self.bound.as_dict(),
                "observer_bound": None if self.observer is None else self.observer.as_dict(),
                "reachable": self.reach}


@dataclass
class Verdict:
    config: Configuration
    lyapunov: str | None  # the candidate's name; None when the law declares none
    identity: str
    remainder: str | None
    certificate: str
    certificate_steps: list[str]
    box: dict
    counterexample: Counterexample | None
    terms: dict | None
    near: Counterexample | None = None  # the same search with errors within NEAR_EQUILIBRIUM
    own: bool = True  # the law's own candidate (False: the paper's eq (14) applied to it)
    condition: str = ""  # "where d_hat = d" for a proof that needs the estimate exact
    unreachable: Counterexample | None = None  # V_dot > 0 found only outside the reachable set
    findings: Findings | None = None

    def as_dict(self) -> dict:
        def point(ce, terms=None):
            if ce is None:
                return None
            out = {"point": ce.point, "vdot": ce.vdot, "vdot_interval": list(ce.vdot_interval)}
            return out | ({"terms": terms} if terms is not None else {})
        found = {} if self.findings is None else self.findings.as_dict()
        return {"config": self.config.as_dict(), "lyapunov": self.lyapunov,
                "lyapunov_of": "the law" if self.own else "the paper, eq (14)",
                "identity": self.identity, "remainder": self.remainder,
                "certificate": self.certificate, "certificate_condition": self.condition,
                "certificate_steps": self.certificate_steps,
                "box": {k: list(v) for k, v in self.box.items()},
                "counterexample": point(self.counterexample, self.terms),
                "counterexample_near_equilibrium": point(self.near),
                "counterexample_unreachable": point(self.unreachable), **found}


def table_header() -> str:
    return (f"{'configuration':<26} {'V':<22} {'identity':<10} {'certificate':<12} "
            "counterexample (reachable)")


def _where(point: dict, names) -> str:
    return ", ".join(f"{k}={point[k]:.3g}" for k in names if k in point)


def table_row(v: Verdict) -> str:
    """One table line, and under it the near-equilibrium point, a point found only
    outside the reachable set, and the exact remainder when the identity fails."""
    names = ("e_D", "e_L", "e_theta", "v_r", "w_r", "t")
    if v.counterexample is not None:
        cell = f"V_dot = {v.counterexample.vdot:.4g} > 0 at {_where(v.counterexample.point, names)}"
    else:
        cell = "none (proved on box)" if v.certificate == "proved" and not v.condition else \
            "none found"
    certificate = v.certificate + ("*" if v.condition else "")
    row = (f"{v.config.label:<26} {v.lyapunov or '-':<22} {v.identity:<10} {certificate:<12} "
           f"{cell}")
    if v.condition:
        row += f"\n{'':<4}* {v.condition}: V_dot <= 0 proved when the observer's estimate is exact"
    if v.near is not None:
        row += (f"\n{'':<4}near E = 0 (|e| <= {NEAR_EQUILIBRIUM:g}): V_dot = {v.near.vdot:.3g} > 0 "
                f"at {_where(v.near.point, names[:3])}")
    if v.unreachable is not None:
        row += (f"\n{'':<4}outside the reachable set only: V_dot = {v.unreachable.vdot:.3g} > 0 at "
                f"{_where(v.unreachable.point, ('d_hat_x', 'd_hat_y', *names[:3]))} "
                "(not a counterexample of the closed loop)")
    if v.counterexample is not None and not v.own:
        row += (f"\n{'':<4}refutes a proof with the paper's V for this law, not its stability")
    if v.remainder:
        shown = v.remainder if len(v.remainder) <= REMAINDER_SHOWN else (
            v.remainder[:REMAINDER_SHOWN] + f" ... ({len(v.remainder)} characters, see verify.json)")
        row += f"\n{'':<4}V_dot - closed form = {shown}"
    return row


def findings_rows(config: Configuration, f: Findings) -> str:
    """The configuration's lines beside its candidates' rows."""
    e = f.equilibrium
    held = {"everywhere": "yes, everywhere on the box", "nowhere": "no law can, anywhere on the box",
            "somewhere": "only where the condition holds", "undecided": "undecided"}[e.on_box]
    lines = [f"{'':<4}e = 0 held by some input: {held}"
             + (f" (needs {e.condition})" if e.condition else "")]
    if f.heading is not None and f.heading.offset is not None:
        runs = "; ".join(f"{r['scenario']} ends at {r['final_e_theta']:.9g} rad, predicted "
                         f"{r['predicted']:.9g}{'' if r['within'] else ' (DIFFERS)'}"
                         for r in f.heading.runs)
        lines.append(f"{'':<4}on (e_D, e_L) = 0 the heading settles at e_theta = {f.heading.offset}"
                     + (f"; runs: {runs}" if runs else ""))
    if f.bound is not None and f.bound.proved:
        runs = "; ".join(f"{r['scenario']} {r['peak_abs_v']:.3g} m/s, {r['peak_abs_w']:.3g} rad/s"
                         f"{'' if r['within'] else ' EXCEEDS IT'}" for r in f.bound.runs)
        lines.append(f"{'':<4}a-priori bound on the box: |v| <= {f.bound.v_max:.4g} m/s, "
                     f"|w| <= {f.bound.w_max:.4g} rad/s" + (f"; runs: {runs}" if runs else ""))
    return "\n".join(lines)


def observer_rows(verdicts: list[Verdict]) -> list[str]:
    """The observer bound's line of each run checked, configuration by configuration."""
    found = {id(v.findings): v.findings for v in verdicts if v.findings is not None}
    return [row for f in found.values() if f.observer is not None for row in f.observer.rows()]


def write_verdicts(verdicts: list[Verdict], path: Path) -> Path:
    return write_json(path, [v.as_dict() for v in verdicts])
