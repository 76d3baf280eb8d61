"""Beyond the paper: what no law can do with r != 0, and a law that does what can be done.

With r != 0 no input holds e = 0 on a curved path (``wmrgen verify`` decides it
exactly: at e = 0, e_L' = -r w (+ slip) and e_theta' = w_r - w). What remains
attainable is point C on the path; the point law (``controller.law = "point"``)
steers it there. This module compares the paper's law, the conventional BC and
the point law on the paper's circle and line, with and without slip, checks
the point law against targets, and measures how much of its residual on the
circle the observer's lag explains. Numpy only, from saved runs: their figures
from metrics.json (every grid point), the rest from the saved samples.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from .._metrics import FINAL_WINDOW
from ..plots import Run
from ..plots._style import REFERENCE_COLOR, color, fit_title, new_figure
from ..sim._run_folder import RunFolder
from ._figures import CIRCLE, STRAIGHT
from ._measures import LAST, final_window
from ._runs import figures_of

Runs = dict[str, RunFolder]

#: The laws compared, as they appear in scenario names, with their legend text.
LAWS = {"proposed": "paper's law (BFLBC + NDOB)", "conventional": "conventional BC, eq (5)",
        "point": "point law + NDOB"}
PATHS = {"circle": "circle, eq (21)", "straight": "line, section 4.1"}
#: "Within 1 cm": the time after which the position error of point C stays below this [m].
WITHIN = 0.01
#: Targets of the point law on the paper's circle with r = 1 (the issue's goals): RMS
#: position error over the final window (FINAL_WINDOW) with the paper's slip [m]; without slip [m], where
#: only the integrator's and the run's finite length remain; peak |v| [m/s], |w| [rad/s];
#: on the line with slip [m].
TARGET_RMS_SLIP = 0.02
TARGET_RMS_NO_SLIP = 1e-6
TARGET_PEAK_V = 5.0
TARGET_PEAK_W = 5.0
TARGET_RMS_LINE = 1e-6
#: The lag model eps' = -kP eps + (d_hat - d) is started this long [s] before the final
#: window, so its own start-up (exp(-kP t), below 1e-4 after 5 s at kP = 2) is gone.
LAG_WARM_UP = 5.0


def scenario_name(path: str, law: str, slip: bool) -> str:
    return f"{path}_{law}" + ("" if slip else "_no_disturbance")


def position_error(run: Run) -> np.ndarray:
    """|p_d - (x, y)| [m], the distance of point C from the reference."""
    return np.hypot(run["x_d"] - run["x"], run["y_d"] - run["y"])


def time_within(run: Run, distance: float = WITHIN) -> float | None:
    """First time [s] after which point C stays within ``distance`` [m]; None if never."""
    inside = position_error(run) <= distance
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(run["t"][outside[-1] + 1]) if outside.size else 0.0


def table_rows(runs: Runs) -> list[dict]:
    """One row per (path, law, slip) run present: RMS, final errors, peaks, time to 1 cm."""
    rows = []
    for path in PATHS:
        for slip in (True, False):
            for law in LAWS:
                name = scenario_name(path, law, slip)
                if name not in runs:
                    continue
                m = figures_of(runs[name])
                rows.append({"scenario": name, "law": LAWS[law], "path": PATHS[path],
                             "slip": slip, "rms_pos_err_last10s": m["rms_pos_err_last10s"],
                             "final_abs_e_D": m["final_abs_e_D"],
                             "final_abs_e_L": m["final_abs_e_L"],
                             "final_abs_e_theta": m["final_abs_e_theta"],
                             "peak_abs_v": m["peak_abs_v"], "peak_abs_w": m["peak_abs_w"],
                             "time_within_1cm_s": time_within(runs[name].signals)})
    return rows


def lag_share(run: Run, kP: float) -> dict[str, float]:
    """How much of the point law's residual the observer's lag explains.

    eps = p_d - xi obeys eps' = -kP n_vec(eps) + (d_hat - d); with |eps| ~ 1 cm,
    n_vec(eps) = eps + O(|eps|^3) (n'(0) = 1), so eps is the observer's error
    through the filter 1 / (s + kP). That filter is run exactly (the error held over
    each step) from the measured eps, LAG_WARM_UP s before the final window
    (FINAL_WINDOW); its RMS over that window against the measured one is the share of
    the lag.
    """
    t = run["t"]
    dt = float(t[1] - t[0])
    eps = np.c_[run["x_d"] - run["x"], run["y_d"] - run["y"]]
    delta = np.c_[run["d_hat_x"] - run["d_x"], run["d_hat_y"] - run["d_y"]]
    start = int(np.searchsorted(t, t[-1] - FINAL_WINDOW - LAG_WARM_UP))
    tail = final_window(run)
    a = math.exp(-kP * dt)
    predicted = np.empty_like(eps)
    predicted[start] = eps[start]
    for k in range(start, len(t) - 1):
        predicted[k + 1] = a * predicted[k] + (1 - a) / kP * delta[k]
    rms = lambda x: float(np.sqrt(np.mean(np.sum(x[tail] ** 2, axis=1))))
    measured, lag = rms(eps), rms(predicted)
    return {"rms_measured": measured, "rms_from_lag": lag, "rms_difference": rms(eps - predicted),
            "share": lag / measured if measured > 0 else math.nan}


def _target(value, limit: float, what: str) -> tuple[bool, str]:
    if value is None:
        return False, f"{what}: no value"
    if value <= limit:
        return True, f"{what} = {value:.3g} (target <= {limit:g})"
    return False, f"{what} = {value:.3g}, above the target {limit:g} by {value - limit:.3g}"


def target_findings(runs: Runs) -> list[dict]:
    """The point law's targets, each met or missed by how much."""
    checks = [("circle_point", "rms_pos_err_last10s", TARGET_RMS_SLIP,
               f"RMS position error over {LAST} on the circle with slip, continuous [m]"),
              ("circle_point_zoh", "rms_pos_err_last10s", TARGET_RMS_SLIP,
               "the same as a sampled controller (zoh) [m]"),
              ("circle_point_no_disturbance", "rms_pos_err_last10s", TARGET_RMS_NO_SLIP,
               "RMS position error on the circle without slip [m]"),
              ("circle_point", "peak_abs_v", TARGET_PEAK_V, "peak |v| on the circle [m/s]"),
              ("circle_point", "peak_abs_w", TARGET_PEAK_W, "peak |w| on the circle [rad/s]"),
              ("straight_point", "rms_pos_err_last10s", TARGET_RMS_LINE,
               "RMS position error on the line with slip [m]")]
    findings = []
    for name, key, limit, what in checks:
        if name not in runs:
            findings.append({"finding": f"point law: {what}", "verdict": f"not run ({name})",
                             "evidence": {}})
            continue
        value = figures_of(runs[name])[key]
        met, text = _target(value, limit, what)
        findings.append({"finding": f"point law: {what} <= {limit:g}",
                         "verdict": ("met: " if met else "missed: ") + text,
                         "evidence": {f"{name}.{key}": value}})
    return findings


def _verify_rows(verify: list | None, law: str) -> list[dict]:
    return [row for row in (verify or []) if row["config"]["law"] == law]


def equilibrium_finding(verify: list | None) -> dict:
    """No input holds e = 0 on the paper's circle with r = 1; on the line one does."""
    finding = "no control law can hold e = 0 on the paper's circle with r = 1; on the line one can"
    verdicts = {}
    for row in verify or []:
        for name, entry in (row.get("equilibrium") or {}).get("by_scenario", {}).items():
            verdicts[name] = entry
    circle, line = verdicts.get(CIRCLE), verdicts.get(STRAIGHT)
    if circle is None or line is None:
        return {"finding": finding, "verdict": "not yet checked: run `wmrgen verify` on the paper's "
                "scenarios", "evidence": {}}
    rows = [r for r in verify if CIRCLE in r["equilibrium"].get("by_scenario", {})]
    derivation = rows[0]["equilibrium"]["derivation"][:-1]
    holds = circle["on_box"] == "nowhere" and line["on_box"] == "everywhere"
    verdict = ("holds" if holds else "does not hold") + (
        f": {'; '.join(derivation)}; on the circle, {circle['why']}; on the line, {line['why']}")
    return {"finding": finding, "verdict": verdict,
            "evidence": {CIRCLE: circle["on_box"], STRAIGHT: line["on_box"]}}


def proof_findings(verify: list | None) -> list[dict]:
    """The point law's own proofs, its heading offset and its input bound, from verify.json."""
    own = [r for r in _verify_rows(verify, "point") if r.get("lyapunov_of") == "the law"]
    if not own:
        return [{"finding": "point law: V = |eps|^2 / 2 proved", "verdict": "not yet checked: run "
                 "`wmrgen verify`", "evidence": {}}]
    proved = [f"{r['config']['label']} (r in [{r['box']['robot.r'][0]:g}, "
              f"{r['box']['robot.r'][1]:g}]" + (f", {r['certificate_condition']})"
                                                if r["certificate_condition"] else ")")
              for r in own if r["certificate"] == "proved"]
    findings = [{"finding": "point law: V = |eps|^2 / 2, V_dot = -kP |eps| n(|eps|) + eps . "
                            "(d_hat - d), proved for r != 0",
                 "verdict": ("holds: " if len(proved) == len(own) else "holds only for: ")
                 + "; ".join(proved),
                 "evidence": {r["config"]["label"]: r["certificate"] for r in own}}]
    for row in own:
        heading = row.get("heading_offset") or {}
        if heading.get("offset") and heading.get("runs"):
            checked = "; ".join(f"{r['scenario']} ends at {r['final_e_theta']:.9g} rad, "
                                f"predicted {r['predicted']:.9g}" for r in heading["runs"])
            good = all(r["within"] for r in heading["runs"])
            findings.append({"finding": f"point law: without slip the heading settles at "
                                        f"e_theta = {heading['offset']}",
                             "verdict": ("holds" if good else "does not hold") + f": {checked}",
                             "evidence": {r["scenario"]: r["final_e_theta"] for r in heading["runs"]}})
        bound = row.get("input_bound") or {}
        if bound.get("proved") and bound.get("runs"):
            good = all(r["within"] for r in bound["runs"])
            findings.append({"finding": f"point law ({row['config']['label']}): a-priori bound "
                                        f"|v| <= {bound['v_max']:.4g} m/s, |w| <= "
                                        f"{bound['w_max']:.4g} rad/s on the box",
                             "verdict": ("holds on every run: " if good else "EXCEEDED: ")
                             + "; ".join(f"{r['scenario']} peak |v| {r['peak_abs_v']:.3g}, |w| "
                                         f"{r['peak_abs_w']:.3g}" for r in bound["runs"]),
                             "evidence": {"v_max": bound["v_max"], "w_max": bound["w_max"]}})
    return _unique(findings)


def _unique(findings: list[dict]) -> list[dict]:
    seen, out = set(), []
    for f in findings:
        if f["finding"] not in seen:
            seen.add(f["finding"])
            out.append(f)
    return out


def lag_finding(runs: Runs) -> dict:
    finding = "point law: the residual on the circle with slip is the observer's lag"
    run = runs.get("circle_point")
    if run is None or "gains.kP" not in run.values:
        return {"finding": finding, "verdict": "not run (circle_point)", "evidence": {}}
    share = lag_share(run.signals, float(run.values["gains.kP"]))
    verdict = (f"{share['share']:.1%} of it: the observer's error d_hat - d through eps' = -kP eps "
               f"+ (d_hat - d) gives an RMS of {share['rms_from_lag']:.4g} m over {LAST} "
               f"against {share['rms_measured']:.4g} m measured (they differ by "
               f"{share['rms_difference']:.2g} m RMS)")
    return {"finding": finding, "verdict": verdict,
            "evidence": {f"circle_point.{k}": v for k, v in share.items()}}


def beyond_findings(runs: Runs, verify: list | None) -> list[dict]:
    """The list of {finding, verdict, evidence} of report.json's ``beyond``."""
    return [equilibrium_finding(verify), *target_findings(runs), lag_finding(runs),
            *proof_findings(verify)]


def beyond_figure(runs: Runs) -> Figure | None:
    """On the paper's circle with slip: the three laws' paths of point C, and their
    position errors on a log scale."""
    present = {law: runs[scenario_name("circle", law, True)].signals for law in LAWS
               if scenario_name("circle", law, True) in runs}
    if len(present) < 2:
        return None
    fig, axes = new_figure((11.0, 5.0), 1, 2)
    path_ax, error_ax = axes[0]
    first = next(iter(present.values()))
    path_ax.plot(first["x_d"], first["y_d"], "--", color=REFERENCE_COLOR, linewidth=1.0,
                 label="reference")
    for i, (law, run) in enumerate(present.items()):
        path_ax.plot(run["x"], run["y"], color=color(i), label=LAWS[law])
        error_ax.semilogy(run["t"], np.maximum(position_error(run), 1e-16), color=color(i),
                          label=LAWS[law])
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.set_xlabel("$x$ [m]")
    path_ax.set_ylabel("$y$ [m]")
    path_ax.set_title("point C on the circle")
    error_ax.axhline(WITHIN, color=REFERENCE_COLOR, linewidth=0.8, linestyle=":",
                     label="1 cm")
    error_ax.set_xlabel("$t$ [s]")
    error_ax.set_ylabel(r"$|p_d - \xi|$ [m]")
    error_ax.set_title("position error of point C")
    error_ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(fit_title("Beyond the paper: the three laws on the circle of eq (21) with the "
                           "paper's slip (r = 1)", fig))
    return fig


def table_markdown(rows: list[dict]) -> str:
    """The comparison table in Markdown (the report's and the README's)."""
    def cell(value) -> str:
        if value is None:
            return "never"
        if isinstance(value, bool):
            return "yes" if value else "no"
        return f"{value:.3g}" if isinstance(value, float) else str(value)

    head = ["scenario", "law", "path", "slip", f"RMS last {FINAL_WINDOW:g} s [m]", "final e_D [m]",
            "final e_L [m]", "final e_theta [rad]", "peak v [m/s]", "peak w [rad/s]",
            "within 1 cm from [s]"]
    keys = ["scenario", "law", "path", "slip", "rms_pos_err_last10s", "final_abs_e_D",
            "final_abs_e_L", "final_abs_e_theta", "peak_abs_v", "peak_abs_w", "time_within_1cm_s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def beyond_markdown(rows: list[dict], findings: list[dict]) -> list[str]:
    """The report's section: the table, the figure, the findings."""
    out = ["## Beyond the paper", "",
           "With r != 0 no input holds e = 0 on a curved path; point C on the path is what "
           "can be attained, and the point law (`controller.law = \"point\"`) steers it there. "
           "Final errors are absolute values at the end of the run.", "", table_markdown(rows),
           "", "![the three laws on the circle](figures/beyond_circle.png)", ""]
    out += [f"- **{f['finding']}**: {f['verdict']}" for f in findings]
    return out + [""]
