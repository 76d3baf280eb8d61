"""The paper's inconsistencies: where it contradicts itself or its own data.

Each statement measured on the runs is made from its evidence, and left out
where the runs do not show the inconsistency; the contradictions of the text
alone (:data:`TEXT_FINDINGS`) carry no evidence. Numpy only (no CasADi).
"""

from __future__ import annotations

import numpy as np

from ..sim._run_folder import RunFolder
from ._ablations import R_TWINS, r_explains_offset, r_twins_text
from ._claims import NORMALISED_MATCH, ZERO_AT_START
from ._figures import CIRCLE, STRAIGHT
from ._measures import LAST
from ._runs import figures_of

Runs = dict[str, RunFolder]


#: Places where the paper's text contradicts itself, found by reading it: no run can
#: change them (the runs' evidence is in :func:`inconsistencies`).
TEXT_FINDINGS = (
    ("header", "'Accepted Jan 16, 2015' is before 'Received Sep 27, 2015'"),
    ("eq (7)", "xi is written as the velocities (x_c', y_c'); the observer only makes sense "
               "with xi = (x, y) (reading R1)"),
    ("Theorem 1", "asymptotic stability is concluded from a negative semi-definite V_dot that "
                  "does not involve e_L (needs an invariance/Barbalat argument and persistent "
                  "v_r); the theorem is for eq (6) without disturbance, the experiments use the "
                  "composite law with disturbance"),
    ("eq (17)-(19)", "the proof replaces e_Dnorm = n(e_D) of eq (6) by e_D: with the law as "
                     "stated, V_dot's first term is -kD (1 - exp(-t/T)) e_D n(e_D)"),
    ("eq (16)", "the error dynamics are those of the unicycle r = 0; for r != 0, e_L' gains "
                "the term -r w (V_dot the term -r w e_L), so Theorem 1 does not cover a robot "
                "with r != 0"),
)
#: The paper's reference speeds (section 3) and the initial error it states (section 4.2).
PAPER_SPEEDS = (1.0, 1.0)
PAPER_INITIAL_ERROR = (15.0, 13.0)
#: Two recorded numbers are "the same" within this (double-precision evaluation).
SAME = 1e-9
#: The paths of the paper's runs, as the statements name them.
PATH_OF = {CIRCLE: "circle", STRAIGHT: "line"}


def _speeds(runs: Runs) -> dict | None:
    """Section 3: the reference speeds v_d = w_d = 1 against those of the runs' paths."""
    measured = {PATH_OF[name]: (float(np.mean(runs[name].signals["v_r"])),
                                float(np.mean(runs[name].signals["w_r"])))
                for name in PATH_OF if name in runs}
    misfits = {path: s for path, s in measured.items()
               if max(abs(a - b) for a, b in zip(s, PAPER_SPEEDS)) > SAME}
    if not misfits:
        return None
    fits = [path for path in measured if path not in misfits]
    which = f"fits the {fits[0]} only" if fits else "fits neither path"
    speeds = ", ".join(f"the {path}'s v_r = {v:.3g} m/s, w_r = {w:.3g} rad/s"
                       for path, (v, w) in misfits.items())
    return {"where": "section 3", "issue": f"v_d = w_d = 1 {which}: {speeds} (reading R4)",
            "evidence": {f"{path}.{k}": x for path, s in measured.items()
                         for k, x in zip(("v_r", "w_r"), s)}}


def _initial_error(runs: Runs) -> dict | None:
    """Section 4.2: the stated initial error against the one the circle run starts with."""
    if CIRCLE not in runs:
        return None
    s = runs[CIRCLE].signals
    error = (float(s["x_d"][0] - s["x"][0]), float(s["y_d"][0] - s["y"][0]))
    if max(abs(a - b) for a, b in zip(error, PAPER_INITIAL_ERROR)) <= SAME:
        return None
    return {"where": "section 4.2",
            "issue": f"the stated initial error ({PAPER_INITIAL_ERROR[0]:g}, "
                     f"{PAPER_INITIAL_ERROR[1]:g}, 0) is not the one its initial pose gives: "
                     f"({error[0]:.3g}, {error[1]:.3g}) (reading R8)",
            "evidence": {"circle.initial_error_x": error[0], "circle.initial_error_y": error[1]}}


def _zero_start(runs: Runs) -> dict | None:
    """Figs 2 and 6: "zero value at the starting time" against v(0), w(0) on the circle."""
    if CIRCLE not in runs:
        return None
    m = figures_of(runs[CIRCLE])
    if abs(m["v0"]) < ZERO_AT_START and abs(m["w0"]) < ZERO_AT_START:
        return None
    return {"where": "section 4, figs 2 and 6",
            "issue": f"'zero value at the starting time' is not what eq (6) gives: v(0) = v_r cos "
                     f"e_theta(0), w(0) = w_r + kL v_r e_L(0) + ktheta sin e_theta(0), on the "
                     f"circle v(0) = {m['v0']:.3g} m/s, w(0) = {m['w0']:.3g} rad/s",
            "evidence": {"circle.v0": m["v0"], "circle.w0": m["w0"]}}


def _normalised_in_proof(runs: Runs) -> dict | None:
    """Eq (17)-(19) on the circle: the proof's e_D and the law's n(e_D) at the start,
    stated where they differ (the replacement itself is a TEXT_FINDINGS entry)."""
    s = runs[CIRCLE].signals if CIRCLE in runs else {}
    if "e_D_norm" not in s:
        return None
    e_D, n = float(s["e_D"][0]), float(s["e_D_norm"][0])
    if abs(e_D - n) <= NORMALISED_MATCH:
        return None
    return {"where": "eq (17)-(19) on the circle",
            "issue": f"the proof's e_D is not the law's n(e_D) on the circle, where they differ "
                     f"at the start: e_D(0) = {e_D:.3g} m, n(e_D(0)) = {n:.3g} m",
            "evidence": {"circle.e_D(0)": e_D, "circle.e_Dnorm(0)": n}}


def _unicycle_dynamics(runs: Runs) -> dict | None:
    """Eq (16) on the circle: stated where the r twins show that r decides the offset
    (the unicycle's dynamics themselves are a TEXT_FINDINGS entry)."""
    if not r_explains_offset(runs):
        return None
    rms = {name: figures_of(runs[name])["rms_pos_err_last10s"] for name in R_TWINS}
    evidence = {f"{name}.rms_pos_err_last10s": value for name, value in rms.items()}
    r = runs[CIRCLE].values.get("robot.r") if CIRCLE in runs else None
    offset = isinstance(r, (int, float)) and not isinstance(r, bool) and r != 0
    if offset:
        evidence["circle.robot.r"] = float(r)
    return {"where": "eq (16) on the circle",
            "issue": f"the RMS position error over {LAST} is {rms[R_TWINS[0]]:.3g} m for "
                     f"{R_TWINS[0]} and {rms[R_TWINS[1]]:.3g} m for {R_TWINS[1]}: "
                     f"{r_twins_text(runs, CIRCLE)}; the term -r w that eq (16) leaves out "
                     "decides it" + (f", and {CIRCLE} runs with r = {r:g}" if offset else ""),
            "evidence": evidence}


def _compensation_gain(runs: Runs) -> dict | None:
    """Eq (11)-(13): C != I leaves (I - C) d uncompensated, and the line's residual."""
    if STRAIGHT not in runs or "observer.C" not in runs[STRAIGHT].values:
        return None
    gains = [float(c) for c in runs[STRAIGHT].values["observer.C"]]
    if max(abs(c - 1.0) for c in gains) <= SAME:
        return None
    finals = {name: figures_of(runs[name])["final_abs_e_D"]
              for name in (STRAIGHT, "straight_proposed_c_identity") if name in runs}
    issue = (f"u = eta - g^-1 C d_hat gives xi' = g eta + d - C d_hat: with C = "
             f"diag({', '.join(f'{c:g}' for c in gains)}) a perfect estimate leaves "
             f"({', '.join(f'{1 - c:.3g}' for c in gains)}) d uncompensated; on the line e_D "
             f"ends at {finals[STRAIGHT]:.3g} m")
    if "straight_proposed_c_identity" in finals:
        identity = finals["straight_proposed_c_identity"]
        issue += (f", with C = I at {identity:.3g} m" + ("" if identity < finals[STRAIGHT] else
                                                         " (no closer: the residual has another cause)"))
    return {"where": "eq (11)-(13)", "issue": issue,
            "evidence": {f"{name}.final_abs_e_D": value for name, value in finals.items()}}


def inconsistencies(runs: Runs) -> list[dict]:
    """Places where the paper contradicts itself or its own data: each statement is made
    from its evidence (and left out where the runs do not show it); the text's own
    contradictions (:data:`TEXT_FINDINGS`) have no evidence to give."""
    measured = [_speeds(runs), _normalised_in_proof(runs), _unicycle_dynamics(runs),
                _compensation_gain(runs), _zero_start(runs), _initial_error(runs)]
    return ([{"where": where, "issue": issue, "evidence": {}} for where, issue in TEXT_FINDINGS]
            + [item for item in measured if item is not None])
