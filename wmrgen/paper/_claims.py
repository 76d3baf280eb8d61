"""The paper's claims C1-C7, each judged from the saved runs (C8, from verify.json,
is :mod:`._theorem`'s).

A claim's check returns (verdict, evidence): the verdict starts with "holds",
"holds only when", "does not hold", "not shown" (a part the data measures but
cannot show) or "not yet checked" and quotes the numbers it rests on; the
evidence holds them by name. The runs' figures come from metrics.json (every
grid point, :func:`~wmrgen.paper._runs.figures_of`), the rest from the saved
samples; what an ablation changes comes from the runs' recorded values
(:mod:`._ablations`), what the paper's text says is marked as such. Each
threshold is named and says why it is what it is. Numpy only (no CasADi).
"""

from __future__ import annotations

import math

import numpy as np

from ..plots import robot_frame
from ..sim._run_folder import RunFolder
from ._ablations import (LINE_ABLATIONS, R_TWINS, changed_keys, r_explains_offset, r_twins_text,
                         setting)
from ._beyond import equilibrium_finding
from ._figures import CIRCLE, CONVENTIONAL, STRAIGHT
from ._measures import (CONVERGED, LAST, SETTLED, after_settling, converged, errors_evidence,
                        final_window, max_rate)
from ._runs import figures_of

Runs = dict[str, RunFolder]

#: A velocity "is zero at the start" when |v(0)|, |w(0)| are below this [m/s, rad/s]
#: (double-precision evaluation of the law; any physical value is far larger).
ZERO_AT_START = 1e-9
#: A velocity is continuous on the samples when no step between neighbouring samples
#: exceeds this fraction of its peak |value|. A jump shows as one step at any sampling;
#: the paper's proposed runs, kept at every 0.01 s grid point, move at most 30 % of the
#: peak in one step (w at the start on the circle), so a jump of half the peak stands
#: out. Coarser samples (``--every K``) can leave a steep start unresolved: the part is
#: then "not shown", never refuted.
CONTINUITY_STEP = 0.5
#: "Tracks accurately": RMS position error over the final window (FINAL_WINDOW) below
#: this [m], 2.5 % of the circle's 2 m radius.
ACCURATE_RMS = 0.05
#: The conventional BC's forward velocity jump claimed in section 4.2 [m/s].
CLAIMED_PEAK_V = 70.0
#: "The NDOB estimates track the disturbance": max estimation error from OBSERVER_SETTLE
#: on below this fraction of the disturbance's peak magnitude over the same window.
TRACKING_FRACTION = 0.1
#: The normalised error "converges to the natural error": max |e_D_norm - e_D| [m]
#: over the final window below this (same scale as CONVERGED).
NORMALISED_MATCH = 1e-3
CLAIM_TEXT = {
    "C1": "The proposed controller's velocity signals are continuous, bounded and smooth, "
          "with zero value at the starting time (figs 2, 6)",
    "C2": "Straight path: the posture error goes to zero (fig 3)",
    "C3": "Circle: the proposed controller tracks accurately under disturbance (fig 4), "
          "better than the conventional BC (fig 5)",
    "C4": "The conventional BC's forward velocity exceeds 70 m/s at the start (fig 7)",
    "C5": "The normalised error converges to the natural error (fig 8)",
    "C6": "The proposed controller drives the errors to zero, the conventional one does not "
          "(figs 8, 9)",
    "C7": "The NDOB estimates track the true disturbances (figs 10, 11)",
    "C8": "Theorem 1: V_dot <= 0",
}


def _c1_run(name: str, folder: RunFolder) -> tuple[dict, dict]:
    """C1's evidence of one run, and what it shows: ``step`` (the largest step between
    neighbouring samples as a fraction of the peak, of v or w), ``bounded`` (peak |v|
    within eq (6)'s bound; None where the run does not record kD and E), ``zero``."""
    run, m = folder.signals, figures_of(folder)
    evidence = {f"{name}.v0": m["v0"], f"{name}.w0": m["w0"],
                f"{name}.peak_abs_v": m["peak_abs_v"], f"{name}.peak_abs_w": m["peak_abs_w"]}
    steps = {}
    for key in ("v", "w"):
        rate, t = max_rate(run, key)
        evidence[f"{name}.max_abs_rate_{key}"] = rate
        evidence[f"{name}.t_of_max_rate_{key}_s"] = t
        steps[key] = float(np.max(np.abs(np.diff(run[key]))))
        evidence[f"{name}.max_step_{key}"] = steps[key]
    evidence[f"{name}.sample_interval_s"] = float(run["t"][1] - run["t"][0])
    shows = {"step": max((steps[k] / m[f"peak_abs_{k}"] for k in steps
                          if m[f"peak_abs_{k}"] > 0), default=0.0),
             "bounded": None,
             "zero": abs(m["v0"]) < ZERO_AT_START and abs(m["w0"]) < ZERO_AT_START}
    values = folder.values
    if "gains.kD" in values and "normaliser.E" in values:
        bound = values["gains.kD"] * values["normaliser.E"] + float(np.max(np.abs(run["v_r"])))
        evidence[f"{name}.bound_abs_v"] = bound
        shows["bounded"] = m["peak_abs_v"] <= bound
    return evidence, shows


def claim_c1(runs: Runs):
    """One verdict per part the data can measure. Continuous: no step between
    neighbouring samples above CONTINUITY_STEP of the peak (a larger one leaves it
    not shown, never refuted). Bounded: peak |v| (every grid point) within eq (6)'s
    bound kD E + max v_r; eq (6) bounds w only through e_L, so no bound on w is
    measured. Zero at the start: |v(0)|, |w(0)| below ZERO_AT_START. Smoothness is
    not measured: samples do not show a derivative's continuity. The verdict names the
    parts refuted ("does not hold (...)"), else those not shown ("not shown (...)")."""
    evidence, shows = {}, {}
    for name in (STRAIGHT, CIRCLE):
        found, shows[name] = _c1_run(name, runs[name])
        evidence.update(found)
    e = lambda name, key: evidence[f"{name}.{key}"]
    continuous = all(shows[name]["step"] <= CONTINUITY_STEP for name in shows)
    text = {"continuous": (
        f"{'holds' if continuous else 'not shown'} on the samples: the largest step between "
        f"neighbouring samples is {shows[CIRCLE]['step']:.0%} of the peak on the circle, "
        f"{shows[STRAIGHT]['step']:.0%} on the line (bound {CONTINUITY_STEP:.0%}; samples "
        f"{e(CIRCLE, 'sample_interval_s'):.3g} s apart); the steepest change is "
        f"|dw/dt| = {e(CIRCLE, 'max_abs_rate_w'):.3g} rad/s^2 at t = "
        f"{e(CIRCLE, 't_of_max_rate_w_s'):.3g} s")}
    refuted = []
    if all(shows[name]["bounded"] is not None for name in shows):
        bounded = all(shows[name]["bounded"] for name in shows)
        refuted += [] if bounded else ["bounded"]
        text["bounded"] = (
            f"{'holds' if bounded else 'does not hold'} for v: peak |v| = "
            f"{e(CIRCLE, 'peak_abs_v'):.3g} m/s against eq (6)'s bound kD E + max v_r = "
            f"{e(CIRCLE, 'bound_abs_v'):.3g} m/s on the circle, {e(STRAIGHT, 'peak_abs_v'):.3g} "
            f"against {e(STRAIGHT, 'bound_abs_v'):.3g} m/s on the line")
    else:
        text["bounded"] = (f"not measured for v (the runs do not record the law's kD and E): "
                           f"peak |v| = {e(CIRCLE, 'peak_abs_v'):.3g} m/s on the circle")
    text["bounded"] += (f"; not measured for w, which eq (6) bounds only through e_L (it grows "
                        f"with e_L(0)): peak |w| = {e(CIRCLE, 'peak_abs_w'):.3g} rad/s on the "
                        "circle")
    zero = all(shows[name]["zero"] for name in shows)
    starts = (f"v(0) = {e(CIRCLE, 'v0'):.3g} m/s, w(0) = {e(CIRCLE, 'w0'):.3g} rad/s on the "
              f"circle (v(0) = {e(STRAIGHT, 'v0'):.3g} m/s, w(0) = {e(STRAIGHT, 'w0'):.3g} "
              "rad/s on the line)")
    if zero:
        text["zero at the start"] = f"holds: {starts}"
    else:
        refuted.append("zero at the start")
        text["zero at the start"] = (
            f"does not hold: {starts}, since eq (6) gives v(0) = v_r cos e_theta(0) and "
            "w(0) = w_r + kL v_r e_L(0) + ktheta sin e_theta(0); only the feedback term "
            "kD (1 - exp(-t/T)) e_Dnorm starts at zero")
    text["smooth"] = "not measured (samples do not show a derivative's continuity)"
    not_shown = [] if continuous else ["continuous"]
    verdict = (f"does not hold ({', '.join(refuted)})" if refuted else
               f"not shown ({', '.join(not_shown)})" if not_shown else "holds for what is measured")
    return (f"{verdict}: " + "; ".join(f"{part}: {what}" for part, what in text.items()),
            evidence)


def _condition(name: str, run: RunFolder, reference: RunFolder) -> tuple[str, list[str]]:
    """How ``run`` (an ablation of ``reference``) is run, in words, and the keys it changes."""
    keys = changed_keys(run, reference)
    if keys is None:
        return f"as in {name} (what it changes is not recorded)", []
    if not keys:
        return f"as in {name} (which records the values of {reference.name})", []
    return f"with {' and '.join(setting(k, run.values[k]) for k in keys)} ({name})", keys


def claim_c2(runs: Runs):
    """The line's errors over the final window; where they stay, the ablations of
    LINE_ABLATIONS that converge name the conditions by what their recorded values
    change, and the line run's own values of those keys are quoted."""
    line = runs[STRAIGHT]
    evidence = errors_evidence(STRAIGHT, line.signals)
    if converged(line.signals):
        return "holds", evidence
    conditions, keys = [], []
    for name in LINE_ABLATIONS:
        if name in runs:
            evidence.update(errors_evidence(name, runs[name].signals))
            if converged(runs[name].signals):
                condition, changed = _condition(name, runs[name], line)
                conditions.append(condition)
                keys += [k for k in changed if k not in keys]
    residual = evidence[f"{STRAIGHT}.max_abs_e_D_last10s"]
    if conditions:
        own = [setting(k, line.values[k]) for k in keys if k in line.values]
        return (f"holds only when run {' or '.join(conditions)}: "
                + (f"with {' and '.join(own)} ({STRAIGHT}), " if own else "")
                + f"e_D settles at {residual:.3g} m"), evidence
    return f"does not hold: e_D stays at {residual:.3g} m", evidence


def claim_c3(runs: Runs):
    m_p, m_c = figures_of(runs[CIRCLE]), figures_of(runs[CONVENTIONAL])
    evidence = {f"{CIRCLE}.rms_pos_err_last10s": m_p["rms_pos_err_last10s"],
                f"{CONVENTIONAL}.rms_pos_err_last10s": m_c["rms_pos_err_last10s"]}
    accurate = m_p["rms_pos_err_last10s"] < ACCURATE_RMS
    better = m_p["rms_pos_err_last10s"] < m_c["rms_pos_err_last10s"]
    if accurate and better:
        return "holds", evidence
    return (f"does not hold: the proposed controller's RMS position error over {LAST} "
            f"is {m_p['rms_pos_err_last10s']:.3g} m ({'above' if not accurate else 'below'} "
            f"{ACCURATE_RMS} m), the conventional BC's {m_c['rms_pos_err_last10s']:.3g} m"), evidence


def claim_c4(runs: Runs):
    """The peak from metrics.json (every grid point); its time from the saved samples."""
    run, m = runs[CONVENTIONAL].signals, figures_of(runs[CONVENTIONAL])
    peak = m["peak_abs_v"]
    evidence = {f"{CONVENTIONAL}.peak_abs_v": peak, f"{CONVENTIONAL}.v0": m["v0"],
                f"{CONVENTIONAL}.t_of_peak_v_s": float(run["t"][np.argmax(np.abs(run["v"]))])}
    if peak > CLAIMED_PEAK_V:
        return f"holds: peak |v| = {peak:.4g} m/s at t = {evidence[CONVENTIONAL + '.t_of_peak_v_s']:.3g} s", evidence
    return f"does not hold: peak |v| = {peak:.4g} m/s", evidence


def claim_c5(runs: Runs):
    run = runs[CIRCLE].signals
    if "e_D_norm" not in run:
        return (f"not checked: the {CIRCLE} run has no normalised error e_D_norm (its law is not "
                "the BFLBC of eq (6))"), {}
    tail = final_window(run)
    gap = float(np.max(np.abs(run["e_D_norm"][tail] - run["e_D"][tail])))
    evidence = {f"{CIRCLE}.max_abs_e_D_norm_minus_e_D_last10s": gap,
                f"{CIRCLE}.max_abs_e_D_last10s": float(np.max(np.abs(run["e_D"][tail])))}
    if gap < NORMALISED_MATCH and converged(run):
        return f"holds: |e_D_norm - e_D| <= {gap:.2g} m over {LAST}", evidence
    if gap < NORMALISED_MATCH:
        return (f"holds only when |e_D| is small: |e_D_norm - e_D| <= {gap:.2g} m over {LAST} "
                f"because n(e) = e + O(e^3) (n'(0) = 1, reading R5), while e_D itself stays up "
                f"to {evidence[CIRCLE + '.max_abs_e_D_last10s']:.3g} m"), evidence
    return f"does not hold: |e_D_norm - e_D| reaches {gap:.3g} m over {LAST}", evidence


def _equilibria(verify: list, name: str) -> dict:
    """verify.json's equilibrium of the configuration that ran scenario ``name``."""
    return next(r["equilibrium"] for r in verify
                if name in (r.get("equilibrium") or {}).get("by_scenario", {}))


def _no_law_can(verify: list) -> str:
    """Why no input holds e = 0 on the circle, in verify.json's own derivation."""
    circle, line = _equilibria(verify, CIRCLE), _equilibria(verify, STRAIGHT)
    rates = [step.removeprefix("at e = 0: ") for step in circle.get("derivation", [])
             if step.startswith("at e = 0: ")]
    return ("No control law can do it (`wmrgen verify`, equilibrium):"
            + (f" at e = 0 the error dynamics give {', '.join(rates)}," if rates else "")
            + f" which an input makes zero together only where {circle['condition']}; on the "
            f"circle, {circle['by_scenario'][CIRCLE]['why']}: e = 0 is not an equilibrium for "
            f"any input; on the line, {line['by_scenario'][STRAIGHT]['why']}: it is")


def claim_c6(runs: Runs, verify: list | None = None):
    """The circle's errors against the conventional BC's; where the proposed law's stay,
    what the r twins show (:func:`~._ablations.r_explains_offset`) and, from verify.json,
    why no law can hold e = 0 there."""
    evidence = {**errors_evidence(CIRCLE, runs[CIRCLE].signals),
                **errors_evidence(CONVENTIONAL, runs[CONVENTIONAL].signals)}
    proposed = converged(runs[CIRCLE].signals)
    conventional = converged(runs[CONVENTIONAL].signals)
    if proposed and not conventional:
        return "holds", evidence
    text = ("does not hold: the conventional BC converges too" if proposed else
            f"does not hold: over {LAST} the proposed controller's |e_D| reaches "
            f"{evidence[CIRCLE + '.max_abs_e_D_last10s']:.3g} m, |e_L| "
            f"{evidence[CIRCLE + '.max_abs_e_L_last10s']:.3g} m, |e_theta| "
            f"{evidence[CIRCLE + '.max_abs_e_theta_last10s']:.3g} rad")
    for name in ("circle_proposed_no_disturbance", *R_TWINS):
        if name in runs:
            evidence.update(errors_evidence(name, runs[name].signals))
    if not proposed and r_explains_offset(runs):
        text += (f"; {r_twins_text(runs, CIRCLE)}: r decides it; the paper's eq (16) is the "
                 "unicycle's (r = 0), without the term -r w of e_L' and -r w e_L of V_dot "
                 "(in the text)")
    attainable = equilibrium_finding(verify)
    if not proposed and attainable["verdict"].startswith("holds"):
        text += ". " + _no_law_can(verify)
        evidence["equilibrium.circle"] = attainable["evidence"][CIRCLE]
        evidence["equilibrium.line"] = attainable["evidence"][STRAIGHT]
    return text, evidence


def claim_c7(runs: Runs):
    """The largest estimation error from metrics.json (every grid point); the size of
    the disturbance and the error's components from the saved samples."""
    run, m = runs[CIRCLE].signals, figures_of(runs[CIRCLE])
    after = after_settling(run)
    size = float(np.max(np.hypot(run["d_x"], run["d_y"])[after]))
    d_D, d_L = robot_frame(run, "d_x", "d_y")
    h_D, h_L = robot_frame(run, "d_hat_x", "d_hat_y")
    error = m["max_dhat_err_after10s"]
    evidence = {f"{CIRCLE}.max_dhat_err_after10s": error,
                f"{CIRCLE}.peak_abs_d_after10s": size,
                f"{CIRCLE}.max_abs_err_D_after10s": float(np.max(np.abs(h_D - d_D)[after])),
                f"{CIRCLE}.max_abs_err_L_after10s": float(np.max(np.abs(h_L - d_L)[after]))}
    ratio = error / size if size > 0 else math.inf
    if ratio < TRACKING_FRACTION:
        return f"holds: the estimation error {SETTLED} is at most {ratio:.1%} of |d|", evidence
    return f"does not hold: the estimation error {SETTLED} reaches {ratio:.1%} of |d|", evidence


CLAIMS = {"C1": (claim_c1, ["fig02_straight_control", "fig06_circle_proposed_control"]),
          "C2": (claim_c2, ["fig03_straight_errors"]),
          "C3": (claim_c3, ["fig04_circle_proposed_trajectory", "fig05_circle_conventional_trajectory",
                            "comparison_circle"]),
          "C4": (claim_c4, ["fig07_circle_conventional_control"]),
          "C5": (claim_c5, ["fig08_circle_proposed_errors"]),
          "C6": (claim_c6, ["fig08_circle_proposed_errors", "fig09_circle_conventional_errors"]),
          "C7": (claim_c7, ["fig10_ndob_D", "fig11_ndob_L"])}


#: Every threshold above by name, as report.json lists them.
THRESHOLDS = {"CONVERGED": CONVERGED, "ZERO_AT_START": ZERO_AT_START,
              "CONTINUITY_STEP": CONTINUITY_STEP, "ACCURATE_RMS": ACCURATE_RMS,
              "CLAIMED_PEAK_V": CLAIMED_PEAK_V, "TRACKING_FRACTION": TRACKING_FRACTION,
              "NORMALISED_MATCH": NORMALISED_MATCH}
