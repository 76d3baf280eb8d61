"""The report's *On a real plant*: the study of ``out/real_plants.json``
(:mod:`wmrgen.sim._real_plants`) as a table, its findings derived from the rows,
and a figure of the first instants and of MuJoCo's robot on the circle."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from .._locations import REAL_PLANTS_JSON
from ..plots._style import REFERENCE_COLOR, new_figure
from ..sim._run_folder import read_document

PLANT_TEXT = {"kinematic": "kinematic, eq (1)-(4)", "actuated": "wheel servos (actuated)",
              "dynamic": "rigid body (dynamic)", "mujoco": "MuJoCo"}


def load_study(directory: Path) -> dict | None:
    """real_plants.json of ``directory``, or None when the study has not run there."""
    return read_document(Path(directory) / REAL_PLANTS_JSON)


def _n(value, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def table_markdown(study: dict) -> str:
    """One row per law and plant."""
    lines = ["| law | plant | status | RMS last 10 s [m] | peak v cmd / achieved [m/s] | "
             "peak w cmd / achieved [rad/s] | peak wheel speed [rad/s] | peak torque [N m] | "
             "alpha (first samples) | loop gain C (1 - alpha) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in study["rows"]:
        status = r["status"]
        if r["divergence"]:
            status += f" at {r['divergence']['t']:g} s ({r['divergence']['signal']})"
        alpha = ", ".join(_n(a, 2) for a in r["alpha"][:3])
        loop = ", ".join(_n(g, 3) for g in r["loop_gain"][:3])
        lines.append(f"| {r['law']} | {PLANT_TEXT[r['plant']]} | {status} | "
                     f"{_n(r['rms_pos_err_last10s'])} | {_n(r['peak_v_commanded'])} / "
                     f"{_n(r['peak_v_achieved'])} | {_n(r['peak_w_commanded'])} / "
                     f"{_n(r['peak_w_achieved'])} | {_n(r['peak_wheel_speed'])} | "
                     f"{_n(r['peak_torque'])} | {alpha} | {loop} |")
    if study.get("mujoco_missing"):
        lines.append(f"\nMuJoCo's rows are missing: {study['mujoco_missing']}.")
    return "\n".join(lines)


def targets_markdown(study: dict) -> str:
    """The issue's targets on MuJoCo, measured (a miss says no)."""
    rows = study.get("targets") or []
    if not rows:
        return "The targets need MuJoCo's rows" + (f": {study['mujoco_missing']}."
                                                    if study.get("mujoco_missing") else ".")
    lines = ["| target (MuJoCo) | required | measured | met |", "|---|---|---|---|"]
    lines += [f"| {r['target']} | {r['required']} | {r['measured']} | "
              f"{'yes' if r['met'] else '**no**'} |" for r in rows]
    return "\n".join(lines)


def variants_markdown(study: dict) -> str:
    """Each remedy on MuJoCo under each variant."""
    variants = study.get("variants") or []
    if not variants:
        return ""
    names = list(dict.fromkeys(v["variant"] for v in variants))
    laws = {r["scenario"]: r["law"] for r in study["rows"]}
    lines = ["| remedy | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for scenario in dict.fromkeys(v["scenario"] for v in variants):
        cells = {v["variant"]: f"{v['status']}, {_n(v['rms_pos_err_last10s'])} m, "
                               f"{_n(v['peak_wheel_speed'])} rad/s"
                 for v in variants if v["scenario"] == scenario}
        lines.append(f"| {laws.get(scenario, scenario)} | "
                     + " | ".join(cells.get(n, "") for n in names) + " |")
    return "\n".join(lines)


def scan_markdown(study: dict) -> str:
    """The shaper's acceleration limit against the outcome on MuJoCo."""
    scan = study.get("accel_scan") or []
    if not scan:
        return ""
    lines = ["| command.wheel_accel_max [rad/s^2] | status | RMS last 10 s [m] | "
             "peak wheel speed [rad/s] |", "|---|---|---|---|"]
    lines += [f"| {r['wheel_accel_max']:g} | {r['status']} | {_n(r['rms_pos_err_last10s'])} | "
              f"{_n(r['peak_wheel_speed'])} |" for r in scan]
    return "\n".join(lines)


def findings(study: dict) -> list[str]:
    """Statements derived from the rows (each says what it reads)."""
    rows = study["rows"]
    out = []
    for law in dict.fromkeys(r["law"] for r in rows):
        mine = [r for r in rows if r["law"] == law and r["plant"] != "kinematic"]
        lost = [r for r in mine if r["status"] == "diverged"]
        if lost:
            times = ", ".join(f"{PLANT_TEXT[r['plant']]} at {r['divergence']['t']:g} s "
                              f"({r['divergence']['signal']})" for r in lost)
            gains = [g for r in lost for g in r["loop_gain"] if g is not None]
            out.append(f"{law} diverges on {len(lost)} of {len(mine)} plants: {times}; over "
                       f"the first {study['windup_samples']} samples the robot achieves "
                       f"{_n(min(a for r in lost for a in r['alpha'] if a is not None), 2)} to "
                       f"{_n(max(a for r in lost for a in r['alpha'] if a is not None), 2)} of "
                       f"the commanded turn rate and the compensation's loop gain C (1 - alpha) "
                       f"is {_n(min(gains))} to {_n(max(gains))}"
                       + (" (above 1: the observer books the unachieved command as slip and the "
                          "compensation feeds it back)" if max(gains) > 1 else "") + ".")
        else:
            rms = ", ".join(f"{PLANT_TEXT[r['plant']]} {_n(r['rms_pos_err_last10s'])} m"
                            + ("" if r["status"] == "ok" else f" ({r['status']})")
                            for r in mine)
            gain = max(g for r in mine for g in r["loop_gain"] if g is not None)
            capped = (" (above 1, but the compensation is capped by the bounded estimate)"
                      if gain > 1 and any(r.get("bounded") for r in mine) else "")
            out.append(f"{law} does not diverge on any plant (RMS over the last 10 s: {rms}); its "
                       f"loop gain C (1 - alpha) at the start is {_n(gain)}{capped}.")
    return out


def markdown(study: dict | None) -> list[str]:
    if study is None:
        return ["## On a real plant", "",
                "Not computed: run `wmrgen real-plants --out OUT` (part of `make sim`).", ""]
    return ["## On a real plant", "",
            "The three laws from the paper's start as sampled controllers (zoh) on plants that "
            "cannot achieve every command at once (docs/PLANTS.md): computed by `wmrgen "
            "real-plants` (`wmrgen/sim/_real_plants.py`, which defines alpha and the loop gain).",
            "", table_markdown(study), "", *(f"- {f}" for f in findings(study)), "",
            "### Targets", "",
            "The remedies on MuJoCo against the targets (status, RMS position error over the "
            "last 10 s, peak wheel speed; the variants change one setting of the remedy's "
            "scenario each):", "", targets_markdown(study), "",
            "Every remedy under every variant (status, RMS over the last 10 s, peak wheel "
            "speed):", "", variants_markdown(study), "",
            "The paper's law with all three remedies on MuJoCo, by the shaper's acceleration "
            "limit (a rate limit adds lag to the loop; `circle_proposed_anti_windup_shaped` "
            "takes 200 rad/s^2 from this scan):", "", scan_markdown(study), ""]


def figure(study: dict | None) -> Figure | None:
    """The paper's law's first 0.5 s on every plant (w commanded and achieved), and the
    paths of point C on MuJoCo."""
    if study is None:
        return None
    fig, axes = new_figure((11, 4.5), 1, 2)
    left, right = axes[0]
    for r in study["rows"]:
        if r["scenario"] != "circle_proposed":
            continue
        first = r["first"]
        end = r["divergence"]["t"] if r["divergence"] else first["t"][-1]
        keep = [i for i, t in enumerate(first["t"]) if t <= end]
        t = [first["t"][i] for i in keep]
        line, = left.plot(t, [first["w_achieved"][i] for i in keep],
                          label=f"{PLANT_TEXT[r['plant']]}: achieved")
        left.plot(t, [first["w"][i] for i in keep], color=line.get_color(), linestyle="--",
                  label="commanded" + (f" (diverged at {end:g} s)" if r["divergence"] else ""))
    left.set(xlabel="t [s]", ylabel=r"$\omega$ [rad/s]", yscale="symlog",
             title="paper's law from the paper's start: turn rate")
    left.legend(fontsize=7)
    mujoco = [r for r in study["rows"] if r["plant"] == "mujoco"]
    if mujoco:
        longest = max(mujoco, key=lambda r: len(r["path"]["x"]))["path"]
        right.plot(longest["x_d"], longest["y_d"], color=REFERENCE_COLOR, linestyle="--",
                   label="reference")
    for r in mujoco:
        path = r["path"]
        right.plot(path["x"], path["y"], label=f"{r['law']} ({r['status']})")
    right.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="point C on MuJoCo")
    right.legend(fontsize=7)
    return fig
