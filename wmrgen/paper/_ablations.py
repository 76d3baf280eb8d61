"""The ablation runs the claims and the inconsistencies quote, and what they change.

What an ablation changes is read from the recorded values of the runs
(scenario.json's ``values``), never from its name: a statement says "with the
slip disturbance off" because the ablation records ``disturbance.model =
"none"`` where the run it is compared with records another model. Where the
values are not recorded, a statement names the run only. Numpy only (no CasADi).
"""

from __future__ import annotations

from ..sim._run_folder import RunFolder
from ._measures import converged

Runs = dict[str, RunFolder]

#: The ablations of claim C2 on the line, each compared with the paper's line run.
LINE_ABLATIONS = ("straight_proposed_no_disturbance", "straight_proposed_c_identity")
#: The same law (BFLBC, no compensation, no slip) on the circle for r != 0 and r = 0:
#: the pair isolates the effect of r when their recorded values differ in r alone.
R_TWINS = ("circle_bflbc_no_ndob_no_disturbance", "circle_bflbc_r0_no_disturbance")


def _number(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) \
        else str(value)


def setting(key: str, value) -> str:
    """A recorded value in words, as it follows "with" (``the slip disturbance off``,
    ``C = 1.3 I in eq (13)``, ``r = 0``); any other key as ``key = value``."""
    if key == "disturbance.model":
        return {"none": "the slip disturbance off",
                "paper": "the slip disturbance of eq (2)-(4) on"}.get(value, f"{key} = {value}")
    if key == "disturbance.scale":
        return f"the slip scaled by {_number(value)}"
    if key == "controller.ndob":
        return "the NDOB compensation on" if value else "no NDOB compensation"
    if key == "observer.C" and isinstance(value, (list, tuple)) and value:
        if len(set(value)) == 1:
            return f"C = {'' if value[0] == 1 else _number(value[0]) + ' '}I in eq (13)"
        return f"C = diag({', '.join(_number(c) for c in value)}) in eq (13)"
    if key == "robot.r":
        return f"r = {_number(value)}"
    if isinstance(value, (list, tuple)):
        value = f"({', '.join(_number(v) for v in value)})"
    return f"{key} = {_number(value)}"


def changed_keys(run: RunFolder, reference: RunFolder) -> list[str] | None:
    """The keys whose recorded value in ``run`` differs from ``reference``'s, in the order
    ``run`` records them; keys ``run`` does not record (such as the slip's scale of a run
    without slip) are left out. None when either run records no values."""
    mine, theirs = run.values, reference.values
    if not mine or not theirs:
        return None
    return [key for key, value in mine.items() if theirs.get(key) != value]


def changes(run: RunFolder, reference: RunFolder) -> list[str] | None:
    """What ``run`` changes from ``reference``, in words (:func:`setting`); None when
    either records no values."""
    keys = changed_keys(run, reference)
    return None if keys is None else [setting(key, run.values[key]) for key in keys]


def twins_single_out_r(runs: Runs) -> bool:
    """Both :data:`R_TWINS` are there and record values that differ in ``robot.r`` alone,
    r != 0 for the first and r = 0 for the second."""
    if not all(name in runs for name in R_TWINS):
        return False
    first, second = (runs[name] for name in R_TWINS)
    if changed_keys(first, second) != ["robot.r"] or set(first.values) != set(second.values):
        return False
    return first.values["robot.r"] != 0 and second.values["robot.r"] == 0


def r_explains_offset(runs: Runs) -> bool:
    """True when the twins single out r, the r != 0 twin stays off the circle and the
    r = 0 twin converges."""
    return (twins_single_out_r(runs) and not converged(runs[R_TWINS[0]].signals)
            and converged(runs[R_TWINS[1]].signals))


def r_twins_text(runs: Runs, compared_with: str) -> str:
    """What the twins show, from their errors and recorded values (call it where
    :func:`r_explains_offset` holds); ``compared_with`` names the run they ablate."""
    first, second = (runs[name] for name in R_TWINS)
    text = (f"{R_TWINS[0]} ({setting('robot.r', first.values['robot.r'])}) stays off the circle "
            f"and {R_TWINS[1]} ({setting('robot.r', second.values['robot.r'])}) converges, "
            "their recorded values differing in r alone")
    what = changes(first, runs[compared_with]) if compared_with in runs else None
    return text + (f" (both with {' and '.join(what)}, unlike {compared_with})" if what else "")
